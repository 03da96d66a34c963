"""The packed arrays the plant kernels read, their layouts generated from the dataclasses.

Each configuration object names its fields once; the kernels read its packed array through
a :func:`hydrolab._layout.layout` generated from those fields (``P[SP.cs]``: numba freezes the
global named tuple of offsets into compile-time constants, so this costs nothing against a
literal index). A new field of :class:`~hydrolab.plant.params.ServoParams` (a new entry of
:data:`~hydrolab.plant.params.PARAM_INFO`) or of :class:`~hydrolab.plant.options.ModelOptions`
gets its slot here without an edit.

* :data:`SP` — the parameter vector ``P``, :meth:`ServoParams.to_vector` (canonical order,
  :data:`~hydrolab.plant.params.PARAM_NAMES`).
* :data:`OPT` — the options array ``O`` of :func:`pack_options`: the fields of
  :class:`~hydrolab.plant.options.ModelOptions` (their kernel codes,
  :meth:`ModelOptions.to_array`), a contact flag and the fields of :class:`ContactModel`
  (prefixed ``contact_``), the fields of :class:`SubstepSettings`.
* :data:`VC` — the per-parameter-set valve cache of :func:`hydrolab.plant.kernels.valve_cache`.
* :data:`PL` — the plant pack the workflow kernels (closed loop, teleoperation) take: ``P``,
  ``O``, the valve cache and the sample period in one array
  (:func:`hydrolab.plant.kernels.plant_pack`, :func:`hydrolab.plant.kernels.plant_views`); a
  batch of parameter sets is a matrix of such rows (:func:`hydrolab.plant.kernels.plant_packs`).
* :data:`SIG` — the per-sample signals of an open-loop run, one row each (:func:`signals`).
* :data:`RUN` — the outcome of an open-loop run (status, failing sample, sub-steps, stops).

Numba's disk cache is keyed on each module's own source: after a layout changes (a field
added or moved) run ``make clean-cache`` so that no compiled kernel keeps the old offsets.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass, fields

import numpy as np

from hydrolab._layout import layout
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import PARAM_NAMES


@dataclass(frozen=True)
class ContactModel:
    """Hunt–Crossley contact ``F = −(k δⁿ + lam δⁿ dδ/dt)``, ``δ = xp − x_c > 0``, pushing the
    piston back (never pulling); :func:`hydrolab.plant.kernels.contact_force`.

    Attributes
    ----------
    x_c : float
        Contact position (m).
    k : float
        Stiffness (N m^-n).
    n : float
        Exponent (-).
    lam : float
        Hunt–Crossley damping (N s m^-(n+1)).
    """

    x_c: float
    k: float
    n: float
    lam: float


@dataclass(frozen=True)
class SubstepSettings:
    """Settings of the RK4 sub-step rule ``n_sub = ceil(h·λ/c)``
    (:func:`hydrolab.plant.kernels.substeps_needed`).

    Attributes
    ----------
    substep_factor : float
        The factor ``c`` (smaller is more accurate).
    max_substeps : int
        Cap on the sub-steps of one sample.
    """

    substep_factor: float = 1.0
    max_substeps: int = 2000


def _names(cls, prefix=""):
    return [prefix + f.name for f in fields(cls)]


#: Slots of the parameter vector ``P`` (one per :data:`~hydrolab.plant.params.PARAM_NAMES`).
SP = layout("ServoPack", PARAM_NAMES)
#: Slots of the options array ``O`` (:func:`pack_options`).
OPT = layout("OptionsPack", [*_names(ModelOptions), "contact", *_names(ContactModel, "contact_"),
                             *_names(SubstepSettings)])
#: Slots of the valve cache: the entries of Φ(h/2) (``a``) and Φ(h) (``b``), Φ = exp(A τ) of
#: Eq. 1, the bulk-modulus bound and the hydraulic natural frequency bound.
VC = layout("ValveCache", ["a11", "a12", "a21", "a22", "b11", "b12", "b21", "b22", "bmax", "wh"])
#: The layouts' sizes as plain ints (what a compiled kernel can read; ``layout.size`` is a
#: class attribute numba does not see).
N_PARAMS = SP.size
N_OPTIONS = OPT.size
N_CACHE = VC.size
#: Slots of the plant pack ``pl`` (:func:`hydrolab.plant.kernels.plant_pack`): the parameter
#: vector, the options, the valve cache of ``P`` at ``h`` and the sample period ``h`` (s).
PL = layout("PlantPack", (("P", N_PARAMS), ("O", N_OPTIONS), ("cache", N_CACHE), "h"))
N_PLANT = PL.size
#: Rows of the per-sample signal array ``sig`` of the open-loop kernels (:func:`signals`; one
#: column per sample, each held over its sample): the valve command ``u`` (V), the offsets of
#: the supply and tank pressure (Pa) and of the moving mass (kg) from the parameter set's own
#: ``ps``, ``pt``, ``m``, and the external force on the piston (N).
SIG = layout("PlantSignals", ("u", "dps", "dpt", "dm", "fext"))
#: Slots of the outcome of one open-loop run (a row of an ``int64`` array in the batch
#: kernels): status (0 ok, 1 non-finite, 2 pressure), failing sample (-1 when ok), RK4
#: sub-steps taken, samples at an end stop.
RUN = layout("RunOutcome", ("status", "k_fail", "substeps", "stops"))

_C0 = OPT.contact_x_c
_NC = len(fields(ContactModel))
_NO_CONTACT = (0.0,) * (1 + _NC)
_CONTACT_VALUES = operator.attrgetter(*_names(ContactModel))
_SUBSTEP_VALUES = operator.attrgetter(*_names(SubstepSettings))


def pack_options(opts, contact=None, substep_factor=1.0, max_substeps=2000) -> np.ndarray:
    """Pack model options, an optional contact model and the sub-step settings into ``O``
    (layout :data:`OPT`).

    ``contact`` is ``None``, a :class:`ContactModel` or a tuple ``(x_c, k, n, lam)`` of one.
    """
    if contact is None:
        c = _NO_CONTACT
    else:
        c = contact if isinstance(contact, ContactModel) else ContactModel(*contact)
        c = (1.0, *_CONTACT_VALUES(c))
    s = _SUBSTEP_VALUES(SubstepSettings(substep_factor, max_substeps))
    return np.array([*opts.codes(), *c, *s], dtype=np.float64)


def unpack_contact(O) -> tuple | None:
    """The contact tuple ``(x_c, k, n, lam)`` packed in ``O``, or None without a contact."""
    if O[OPT.contact] == 0.0:
        return None
    return tuple(float(v) for v in O[_C0:_C0 + _NC])


def signals(u, dps, dpt, dm, fext) -> np.ndarray:
    """The per-sample signal array (rows :data:`SIG`, one column per sample) of the open-loop
    kernels: command ``u`` (V), offsets ``dps``, ``dpt`` (Pa) and ``dm`` (kg), force ``fext``
    (N), each an array of one value per sample."""
    sig = np.empty((SIG.size, len(u)))
    sig[SIG.u] = u
    sig[SIG.dps] = dps
    sig[SIG.dpt] = dpt
    sig[SIG.dm] = dm
    sig[SIG.fext] = fext
    return sig
