"""Haptic teleoperation: PHANTOM master, contact environments, the bilateral loop (docs/model.md
§12).

Layers: imports errors, _rng, _version, io, plant, control and calibration only (DESIGN.md).

* :mod:`~hydrolab.haptics.device` — :class:`HapticDevice` protocol (OpenHaptics HDAPI tick in
  SI units), :class:`SimulatedPhantom` (Premium 1.5 6DOF, docs/model.md §12.1, unverified figures),
  :class:`ScriptedOperator`, the import-guarded :class:`OpenHapticsDevice`;
* :mod:`~hydrolab.haptics.contact` — :class:`TestBall` (Hunt–Crossley, the Table 10 stand-in),
  :class:`StiffWall`, :class:`FreeSpace`;
* :mod:`~hydrolab.haptics.teleop` — the 1 kHz bilateral loop (compiled lock-step kernel and the
  per-tick device path), force reflection from the calibrated F/T sensor, passivity observer;
* :mod:`~hydrolab.haptics.supervised` — the slave under the intelligent switch of
  :mod:`hydrolab.control` (:class:`SwitchSupervisor`, :class:`TeleopSwitchSettings`);
* :mod:`~hydrolab.haptics.scenarios` — named scenarios and :func:`teleoperate`;
* :mod:`~hydrolab.haptics.results` — metrics and :class:`TeleopResult`.

References
----------
.. [1] K. H. Hunt, F. R. E. Crossley, *J. Appl. Mech.* 42(2), 440-445, 1975.
.. [2] B. Hannaford, J.-H. Ryu, *IEEE Trans. Robot. Autom.* 18(1), 1-10, 2002.
.. [3] D. A. Lawrence, *IEEE Trans. Robot. Autom.* 9(5), 624-637, 1993.
"""

from hydrolab.haptics.contact import ENVIRONMENTS, FreeSpace, StiffWall, TestBall
from hydrolab.haptics.device import (
    PHANTOM_PREMIUM_15_6DOF,
    SPEC_UNVERIFIED,
    HapticDevice,
    OpenHapticsDevice,
    PhantomSpec,
    ScriptedOperator,
    SimulatedPhantom,
)
from hydrolab.haptics.results import TeleopResult
from hydrolab.haptics.scenarios import SCENARIOS, Scenario, get_scenario, teleoperate
from hydrolab.haptics.supervised import SwitchSupervisor, TeleopSwitchSettings
from hydrolab.haptics.teleop import SensorSetup, TeleopSettings

__all__ = [
    "ENVIRONMENTS", "FreeSpace", "HapticDevice", "OpenHapticsDevice", "PHANTOM_PREMIUM_15_6DOF",
    "PhantomSpec", "SCENARIOS", "SPEC_UNVERIFIED", "Scenario", "ScriptedOperator",
    "SensorSetup", "SimulatedPhantom", "StiffWall", "SwitchSupervisor", "TeleopResult",
    "TeleopSettings", "TeleopSwitchSettings", "TestBall", "get_scenario", "teleoperate",
]
