"""Posterior-predictive check of an identification: do the model's residuals look like the
error model says they should?

The error model (thesis §2.2, ``docs/model.md`` §3.2) says the residuals ``y - yhat(theta)``
of channel ``c`` are independent ``N(0, sigma2_c)``. At the posterior median of the parameters
and the posterior mean of the error variances, the *standardised* residuals
``z = (y - yhat) / sqrt(sigma2_c)`` should then have mean ~0, standard deviation ~1, about
0.27 % of values beyond ±3 and no autocorrelation. Their replicated distribution under the
model is known in closed form (a white Gaussian sequence), so the check needs no extra
simulation: the lag-k autocorrelations of a white sequence of length N are ~N(0, 1/N) and the
Ljung-Box statistic over K lags is ~chi²(K).

A model that does not explain the data (a wrong fixed parameter, a wrong friction or orifice
law, an initial state taken from one noisy row) leaves a *systematic* misfit: a smooth residual
component that shows as strong positive autocorrelation. The check flags a channel when the
autocorrelation is both significant (Ljung-Box p < :data:`P_THRESHOLD`) and material (lag-1
autocorrelation >= :data:`ACF_THRESHOLD`: at least ~5 % of the residual variance is a smooth
component) [INFERRED: thresholds chosen so that the bundled synthetic logs, whose sensor noise
is white, pass and a model with one fixed parameter 30 % off fails; measured values in the
tests].

References
----------
G. M. Ljung, G. E. P. Box, "On a measure of lack of fit in time series models", Biometrika 65,
297-303, 1978.
A. Gelman et al., *Bayesian Data Analysis*, 3rd ed., ch. 6 (posterior predictive checking).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import chi2

#: Lags of the Ljung-Box statistic.
N_LAGS = 20
#: Significance level below which residual autocorrelation counts as real.
P_THRESHOLD = 1e-3
#: Lag-1 autocorrelation above which a misfit counts as material.
ACF_THRESHOLD = 0.05


def _acf(segments, n_lags):
    """Autocorrelations at lags 1..n_lags pooled over segments (no product across a segment
    boundary), normalised by the pooled sum of squares about the pooled mean."""
    mean = np.concatenate(segments).mean()
    segs = [s - mean for s in segments]
    denom = sum(float(s @ s) for s in segs)
    out = np.zeros(n_lags)
    if denom <= 0:
        return out
    for k in range(1, n_lags + 1):
        out[k - 1] = sum(float(s[:-k] @ s[k:]) for s in segs if s.size > k) / denom
    return out


def residual_check(segments_by_channel, sigma2, channels, *, n_lags: int = N_LAGS) -> dict:
    """Statistics of the standardised residuals and the verdict.

    Parameters
    ----------
    segments_by_channel : list of list of ndarray
        Per channel, the residual vectors ``y - yhat`` of each experiment.
    sigma2 : sequence of float
        Error variance of each channel.
    channels : sequence of str
    n_lags : int

    Returns
    -------
    dict
        ``channels``: per channel ``n, mean, sd, frac_beyond_3, acf (lags 1..n_lags),
        ljung_box, p_value, flagged``; ``flagged``: names of flagged channels; ``ok``;
        ``message``; the thresholds.
    """
    rows = {}
    for ch, segs, s2 in zip(channels, segments_by_channel, sigma2, strict=True):
        z_segs = [np.asarray(s, dtype=float) / math.sqrt(float(s2)) for s in segs]
        z = np.concatenate(z_segs)
        n = z.size
        acf = _acf(z_segs, n_lags)
        ks = np.arange(1, n_lags + 1)
        q = float(n * (n + 2) * np.sum(acf ** 2 / np.maximum(n - ks, 1)))
        p = float(chi2.sf(q, n_lags))
        flagged = bool(p < P_THRESHOLD and acf[0] >= ACF_THRESHOLD)
        rows[ch] = {"n": int(n), "mean": float(z.mean()), "sd": float(z.std()),
                    "frac_beyond_3": float(np.mean(np.abs(z) > 3.0)),
                    "acf": [float(a) for a in acf], "ljung_box": q, "p_value": p,
                    "flagged": flagged}
    bad = [c for c, r in rows.items() if r["flagged"]]
    msg = ("residuals are consistent with the error model (white, unit variance)" if not bad
           else "the model does not explain the data: systematic residuals (autocorrelated) in "
           + ", ".join(f"{c} (lag-1 acf {rows[c]['acf'][0]:.2f})" for c in bad)
           + "; the posterior is conditional on a misspecified model and may be biased")
    return {"channels": rows, "flagged": bad, "ok": not bad, "message": msg,
            "n_lags": int(n_lags), "p_threshold": P_THRESHOLD, "acf_threshold": ACF_THRESHOLD}


def predictive_check(lik, theta, sigma2) -> dict:
    """:func:`residual_check` of ``lik``'s residuals at ``theta`` (one simulation, counted).

    Parameters
    ----------
    lik : HydraulicLikelihood
    theta : array_like
        Natural-scale parameter vector (e.g. the posterior median).
    sigma2 : sequence of float
        Per-channel error variances (e.g. their posterior mean).

    Returns
    -------
    dict
        As :func:`residual_check`, plus ``theta`` and ``sigma2``; ``ok`` False with a message
        when the simulation fails at ``theta``.
    """
    segs = lik.residual_segments(theta)
    if segs is None:
        return {"channels": {}, "flagged": list(lik.channels), "ok": False,
                "message": "the simulation diverges at the posterior median",
                "theta": [float(v) for v in theta], "sigma2": [float(v) for v in sigma2]}
    out = residual_check(segs, sigma2, lik.channels)
    out["theta"] = [float(v) for v in theta]
    out["sigma2"] = [float(v) for v in sigma2]
    return out


def format_check(check: dict) -> list:
    """Lines of the summary: one per channel and a verdict (``WARNING: ...`` when flagged)."""
    if not check:
        return []
    lines = ["posterior-predictive check (standardised residuals at the posterior median; "
             f"white N(0,1) expected): Ljung-Box over {check.get('n_lags', N_LAGS)} lags"]
    for ch, r in check.get("channels", {}).items():
        lines.append(f"  {ch:>3}: mean {r['mean']:+.3f}  sd {r['sd']:.3f}  |z|>3 "
                     f"{100 * r['frac_beyond_3']:.2f} %  acf lag1 {r['acf'][0]:+.3f} lag2 "
                     f"{r['acf'][1]:+.3f}  Q {r['ljung_box']:.0f}  p {r['p_value']:.2g}"
                     + ("  <- systematic" if r["flagged"] else ""))
    lines.append(("WARNING: " if not check.get("ok", True) else "") + check.get("message", ""))
    return lines
