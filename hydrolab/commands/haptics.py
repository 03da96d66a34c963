"""CLI sub-command of the haptic teleoperation workflow (issue 6, docs/model.md §12).

``hydrolab teleop --scenario NAME --out RUN.csv``  run a scenario, write the run, print metrics
``hydrolab teleop --list``                         show the scenarios
``hydrolab teleop --scenario NAME --switch ...``   the slave under the intelligent switch

The true F/T sensor is the synthetic Omega160 (seed 0), drifted by ``--drift`` percent; the
loop applies its own matrix, or the calibration of ``--sensor S.cal`` (so a stale or poor
calibration shows as a haptic force error). The run is an experiment log (CSV with ``#``
metadata, SI units) written atomically.
"""

from __future__ import annotations

import sys

from hydrolab.commands._common import nonneg_int, out_path, positive_float
from hydrolab.errors import ParameterError

ORDER = 60


def _sensor_setup(args):
    from hydrolab.calibration.sensor import drifted, synthetic_omega160
    from hydrolab.haptics.teleop import SensorSetup

    if not 0 <= args.drift <= 50:
        raise ParameterError(f"--drift must be a percentage in [0, 50], got {args.drift:g}")
    true = synthetic_omega160(seed=0)
    if args.drift:
        true = drifted(true, args.drift, seed=args.drift_seed)
    if args.sensor is None:
        return SensorSetup(true=true, label="true matrix" if not args.drift else
                           f"true matrix of the {args.drift:g} % drifted sensor")
    from hydrolab.io.atical import read_cal

    cal = read_cal(args.sensor)
    return SensorSetup(true=true, matrix=cal.matrix_si, label=str(args.sensor))


def _cmd_teleop(args) -> int:
    from hydrolab.haptics.scenarios import SCENARIOS, get_scenario, teleoperate

    if args.list:
        for name, sc in SCENARIOS.items():
            print(f"{name:14s} {sc.duration:5.1f} s  {sc.description}")
        return 0
    if args.scenario is None or args.out is None:
        raise ParameterError("teleop needs --scenario NAME and --out RUN.csv (or --list)")
    sc = get_scenario(args.scenario)
    if args.duration is not None and args.duration > 600:
        raise ParameterError(f"--duration must be at most 600 s, got {args.duration:g}")
    sensor = _sensor_setup(args)
    if args.switch and args.realtime:
        raise ParameterError("--switch runs lock-step only; drop --realtime")
    res = teleoperate(sc, duration=args.duration, sensor=sensor, seed=args.seed,
                      realtime=args.realtime, switch=True if args.switch else None)
    res.save_csv(args.out)
    if args.json is not None:
        res.save_json(args.json)
    print(res.summary())
    print(f"wrote {args.out}")
    if not res.success:
        print(f"hydrolab: run failed: {res.message}", file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    """Add ``teleop`` to the ``hydrolab`` command."""
    p = subparsers.add_parser(
        "teleop", help="haptic teleoperation: PHANTOM master, hydraulic slave, F/T sensor",
        description="Run a teleoperation scenario (docs/model.md §12.4) with the simulated "
                    "PHANTOM and print the tracking, force, saturation and passivity metrics.")
    p.add_argument("--scenario", help="scenario name (see --list)")
    p.add_argument("--list", action="store_true", help="list the scenarios and exit")
    p.add_argument("--duration", type=positive_float, help="seconds (default the scenario's)")
    p.add_argument("--sensor", metavar="S.cal",
                   help="calibration (.cal) the loop applies to the sensor's voltages")
    p.add_argument("--drift", type=float, default=0.0,
                   help="drift (%%) of the true sensor from the synthetic Omega160 (default 0)")
    p.add_argument("--drift-seed", type=nonneg_int, default=7, help="seed of the drift (default 7)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="noise seed (default 0)")
    p.add_argument("--realtime", action="store_true",
                   help="hold 1 kHz to the wall clock and report tick jitter")
    p.add_argument("--switch", action="store_true",
                   help="put the slave under the intelligent switch (search rounds on the "
                        "simulator, gated hand-overs, monitor; events in the log's metadata)")
    p.add_argument("--out", type=out_path, metavar="RUN.csv", help="output run (CSV log)")
    p.add_argument("--json", type=out_path, metavar="M.json", help="also write metrics JSON")
    p.set_defaults(func=_cmd_teleop)
