"""The controller laws, compiled (numba): one step of P, PI, PD, PID or lead–lag (docs/model.md
§4.2).

Every law reads the tracking error ``e = r − y`` (and ``y`` itself for a derivative on the
measurement), returns the raw command ``v`` and the valve-saturated command
``u = clip(v, −u_max, u_max)`` (docs/model.md §4.3), and updates its state array ``c`` in place.
The same functions run inside the closed-loop kernels of :mod:`hydrolab.control.loop` and,
through :func:`law_step`, in the real loop of the co-simulation, so the laws the optimizer
tests on the simulator are exactly the laws applied to the real system.

Discrete forms at the sample period ``h`` (1 ms) [INFERRED: the thesis gives no discretisation]:

* P/PI/PD/PID, parallel form ``u = Kp e + I + D``:

  - ``D_k = (Tf D_{k−1} + Kd (s_k − s_{k−1})) / (Tf + h)`` — backward Euler of
    ``Kd s / (Tf s + 1)`` on ``s = e`` (default) or ``s = −y`` (no derivative kick);
  - ``I_{k+1} = I_k + h Ki e_k`` (forward Euler). The state is the integral *term* (``Ki``
    inside the integral), so a change of ``Ki`` never makes ``u`` jump (bumpless transfer).
  - anti-windup: ``clamp`` (conditional integration: ``I`` is frozen while ``v`` is beyond
    ``±u_max`` and the increment would push it further, and ``|I| ≤ u_max``), ``backcalc``
    (back-calculation ``I_{k+1} = I_k + h (Ki e_k + (u_k − v_k)/Tt)``) or ``none``.

* lead–lag ``C(s) = K (τ1 s + 1)/(τ2 s + 1)`` by Tustin's rule, ``a = 2τ1/h``, ``b = 2τ2/h``:
  ``v_k = (K (a + 1) e_k + K (1 − a) e_{k−1} − (1 − b) w_{k−1}) / (b + 1)``, with
  ``w = u`` (saturated output fed back: the anti-windup of a lag network) or ``w = v``
  (``antiwindup="none"``). It starts at its DC steady state ``w = K e``.

References
----------
.. [1] K. J. Åström, T. Hägglund, *Advanced PID Control*, ISA, 2006 (ch. 3: filtered
       derivative, anti-windup by conditional integration and back-calculation, bumpless
       parameter changes).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from hydrolab._layout import layout

#: controller kinds (integer codes used by the kernels)
P, PI, PD, PID, LEADLAG = 0, 1, 2, 3, 4
#: the most gains a law takes (PID, lead–lag: 3); gain slots of the kernels' packs
MAX_GAINS = 3
#: Slots of the settings array ``cs`` (:meth:`~hydrolab.control.controllers.ControllerSpec.pack`),
#: named as the ControllerSpec fields: u_max (V), derivative filter Tf (s), anti-windup code,
#: tracking time Tt (s), derivative on the measurement (1) or the error (0).
CS = layout("ControllerSettings", ("u_max", "derivative_filter", "antiwindup", "tracking_time",
                                   "derivative_on"))
N_SETTINGS = CS.size
CS_UMAX, CS_TF, CS_AW, CS_TT = CS.u_max, CS.derivative_filter, CS.antiwindup, CS.tracking_time
CS_DON = CS.derivative_on
#: Slots of the controller state ``c``: integral term, filtered derivative, previous error (or
#: lead–lag input), lead–lag output memory, initialised flag.
CST = layout("ControllerState", ("integral", "derivative", "previous", "output", "init"))
N_STATE = CST.size
C_I, C_D, C_PREV, C_W, C_INIT = CST.integral, CST.derivative, CST.previous, CST.output, CST.init
#: anti-windup codes
AW_NONE, AW_CLAMP, AW_BACKCALC = 0, 1, 2

_jit_inline = nb.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")


@_jit_inline
def pid_gains(kind, g):
    """(Kp, Ki, Kd) of a PID-family kind from its parameter vector ``g``."""
    kp = g[0]
    ki = 0.0
    kd = 0.0
    if kind == PI:
        ki = g[1]
    elif kind == PD:
        kd = g[1]
    elif kind == PID:
        ki = g[1]
        kd = g[2]
    return kp, ki, kd


@_jit_inline
def ctrl_step(kind, g, c, e, y, h, cs):
    """One sample of the law ``kind`` with gains ``g``: returns ``(v, u)``; updates ``c``."""
    umax = cs[CS_UMAX]
    if kind == LEADLAG:
        k = g[0]
        if c[C_INIT] == 0.0:
            c[C_PREV] = e
            c[C_W] = k * e
            c[C_INIT] = 1.0
        a = 2.0 * g[1] / h
        b = 2.0 * g[2] / h
        v = (k * (a + 1.0) * e + k * (1.0 - a) * c[C_PREV] - (1.0 - b) * c[C_W]) / (b + 1.0)
        u = min(max(v, -umax), umax)
        c[C_PREV] = e
        c[C_W] = u if cs[CS_AW] != AW_NONE else v
        return v, u
    kp, ki, kd = pid_gains(kind, g)
    s = e if cs[CS_DON] == 0.0 else -y
    if c[C_INIT] == 0.0:
        c[C_PREV] = s
        c[C_INIT] = 1.0
    tf = cs[CS_TF]
    d = (tf * c[C_D] + kd * (s - c[C_PREV])) / (tf + h)
    c[C_D] = d
    c[C_PREV] = s
    v = kp * e + c[C_I] + d
    u = min(max(v, -umax), umax)
    aw = cs[CS_AW]
    if ki != 0.0:
        if aw == AW_CLAMP:
            di = ki * h * e
            if (v > umax and di > 0.0) or (v < -umax and di < 0.0):
                di = 0.0
            c[C_I] = min(max(c[C_I] + di, -umax), umax)
        elif aw == AW_BACKCALC:
            c[C_I] += h * (ki * e + (u - v) / cs[CS_TT])
        else:
            c[C_I] += ki * h * e
    return v, u


@_jit_inline
def blend_weight(k, n_blend):
    """Cosine ramp ``s_k = (1 − cos(π (k + 1)/n_blend))/2`` for ``k < n_blend``, else 1.

    The gains applied at sample ``k`` after a hand-over are ``θ_old + (θ_new − θ_old) s_k``
    (docs/model.md §8.2 step 5).
    """
    if k >= n_blend:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * (k + 1.0) / n_blend))


@_jit
def law_step(kind, g, c, e, y, h, cs, out):
    """Callable-from-Python form of :func:`ctrl_step`: writes ``(v, u)`` into ``out[:2]``."""
    v, u = ctrl_step(kind, g, c, e, y, h, cs)
    out[0] = v
    out[1] = u


def blend_weight_py(k: int, n_blend: int) -> float:
    """Pure-Python :func:`blend_weight` (same formula)."""
    if k >= n_blend:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * (k + 1.0) / n_blend))


def new_state() -> np.ndarray:
    """A fresh controller state (uninitialised: the first sample sets the memories)."""
    return np.zeros(N_STATE)
