"""Delayed-rejection acceptance probabilities (Tierney & Mira 1999; mcmcstat ``alphafun``).

All proposals of every stage are centred at the *current* point ``x`` (mcmcstat's DR
strategy), stage ``k`` with the Cholesky factor ``R_k``. The stage-``k`` proposal is then
symmetric and its own ratio drops out; the earlier stages' Gaussian ratios ``q_i`` remain.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_triangular


def alpha1(lp_from: float, lp_to: float) -> float:
    """First-stage Metropolis probability ``min(1, pi(to)/pi(from))`` from log-densities."""
    diff = lp_to - lp_from
    if diff >= 0.0:
        return 1.0
    if diff != diff:  # NaN
        return 0.0
    return math.exp(diff)


def alpha2(lp_x: float, lp_y1: float, lp_z: float, log_q_ratio: float) -> float:
    """Two-stage DR acceptance probability (closed form).

    ``alpha2(x, y1, z) = min{1, pi(z) q1(z, y1) (1 - alpha1(z, y1)) /
    [pi(x) q1(x, y1) (1 - alpha1(x, y1))]}``

    Parameters
    ----------
    lp_x, lp_y1, lp_z : float
        Log-densities of the current point, the rejected first-stage proposal and the
        second-stage proposal (``-inf`` where out of bounds).
    log_q_ratio : float
        ``log q1(z, y1) - log q1(x, y1)``; for a Gaussian first stage with factor ``R1``,
        ``-0.5 (|(y1 - z) R1^-1|^2 - |(y1 - x) R1^-1|^2)``.

    Returns
    -------
    float
        The probability in [0, 1].

    References
    ----------
    A. Mira, "On Metropolis-Hastings algorithms with delayed rejection", Metron 59, 2001.
    H. Haario, M. Laine, A. Mira, E. Saksman, "DRAM: Efficient adaptive MCMC", Statistics and
    Computing 16, 339-354, 2006, eq. (3).
    M. Laine, mcmcstat ``mcmcrun.m``, ``alphafun``.
    """
    if lp_z == -math.inf:
        return 0.0
    a_back = 1.0 - alpha1(lp_z, lp_y1)
    if a_back <= 0.0:
        return 0.0
    a_fwd = 1.0 - alpha1(lp_x, lp_y1)
    log_r = lp_z - lp_x + log_q_ratio
    if log_r > 700.0:
        return 1.0
    return min(1.0, math.exp(log_r) * a_back / a_fwd)


def alpha_recursive(points, lps, factors) -> float:
    """``n``-stage DR acceptance probability, the recursion of mcmcstat's ``alphafun``.

    Parameters
    ----------
    points : sequence of ndarray
        The path ``x, y1, ..., yn`` (internal coordinates).
    lps : sequence of float
        Their log-densities.
    factors : sequence of ndarray
        Upper-triangular Cholesky factors ``R_1, ..., R_n`` of the stage proposals (row-vector
        convention ``y = x + z R``).

    Returns
    -------
    float
        ``alpha_n(x, y1, ..., yn)``.

    References
    ----------
    A. Mira (2001); Haario et al. (2006); M. Laine, mcmcstat ``alphafun``/``qfun``/``lfun``.
    """
    stage = len(points) - 1
    if stage < 1:
        raise ValueError("the path needs at least two points")
    if stage == 1:
        return alpha1(lps[0], lps[1])
    a1 = 1.0
    a2 = 1.0
    for k in range(1, stage):
        a1 *= 1.0 - alpha_recursive(points[: k + 1], lps[: k + 1], factors)
        rev = list(range(stage, stage - k - 1, -1))
        a2 *= 1.0 - alpha_recursive(
            [points[j] for j in rev], [lps[j] for j in rev], factors
        )
        if a2 == 0.0:
            return 0.0
    y = lps[-1] - lps[0]
    if y == -math.inf or y != y:
        return 0.0
    for iq in range(1, stage):
        y += _log_q(iq, points, factors)
    if a1 <= 0.0:
        return 1.0
    return min(1.0, math.exp(min(y, 700.0)) * a2 / a1)


def _log_q(iq, points, factors):
    """mcmcstat ``qfun``: ``log q_iq(y_n, ..., y_{n-iq}) - log q_iq(x, ..., y_iq)``."""
    stage = len(points) - 1
    r = factors[iq - 1]
    y1, y2, y3, y4 = points[0], points[iq], points[stage], points[stage - iq]
    # row vector v times R^-1  ==  solve(R^T, v^T)
    a = solve_triangular(r, np.asarray(y4 - y3), trans="T", lower=False)
    b = solve_triangular(r, np.asarray(y2 - y1), trans="T", lower=False)
    return -0.5 * (float(a @ a) - float(b @ b))
