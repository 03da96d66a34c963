"""Posterior tables of an identification: mean, sd, HDI, R-hat, ESS, ESS per 1000 evaluations
and the thesis value beside each parameter; posterior correlations."""

from __future__ import annotations

import json
import math

import numpy as np

from hydrolab._imports import arviz
from hydrolab.errors import DataError
from hydrolab.ident.checks import format_check
from hydrolab.plant.params import PARAM_INFO, THESIS_VALUES


def _attrs(idata):
    attrs = idata.posterior.attrs
    try:
        names = json.loads(attrs["names"])
    except KeyError:
        raise DataError("not a hydrolab posterior: no 'names' attribute") from None
    prov = json.loads(attrs.get("ident", "{}"))
    return attrs, names, prov


def provenance(idata) -> dict:
    """The provenance dict stored by :func:`~hydrolab.ident.identify.identify`."""
    return _attrs(idata)[2]


def parameter_names(idata) -> list:
    """Sampled parameter names (free parameters, then any initial-state parameters)."""
    return _attrs(idata)[1]


def free_names(idata) -> list:
    """The free physical parameters (canonical names)."""
    return [n for n in parameter_names(idata) if n in PARAM_INFO]


def total_evals(idata) -> int:
    """Every likelihood evaluation of the run (chains, fit, starts)."""
    return int(idata.posterior.attrs["total_evals"])


def summary_rows(idata, hdi_prob: float = 0.94, *, include_x0: bool = False) -> list:
    """One dict per parameter (and per error variance): ``name, thesis, mean, sd, hdi_low,
    hdi_high, r_hat, ess_bulk, ess_tail, ess_per_1k_evals, truth`` (``truth`` from the
    synthetic logs' metadata when all agree, else None).

    R-hat is the rank-normalised split R-hat, ESS bulk/tail as in arviz (Vehtari et al. 2021).
    """
    az = arviz()
    attrs, names, prov = _attrs(idata)
    post = idata.posterior
    tot = max(int(attrs.get("total_evals", 1)), 1)
    truths = [t for t in prov.get("truth", []) if t]
    truth = {}
    if truths and len(truths) == len(prov.get("truth", [])):
        # a parameter's truth is shown when every synthetic log agrees on it (mass and supply
        # pressure differ between experiments, the identified parameters do not)
        truth = {n: truths[0][n] for n in truths[0]
                 if all(t.get(n) == truths[0][n] for t in truths)}
    shown = [n for n in names if include_x0 or n in PARAM_INFO]
    ds = post[shown]
    rhat = az.rhat(ds, method="rank")
    bulk = az.ess(ds, method="bulk")
    tail = az.ess(ds, method="tail")
    rows = []
    for n in shown:
        x = np.asarray(post[n].values)
        lo, hi = az.hdi(x.ravel(), hdi_prob=hdi_prob)
        rows.append({
            "name": n, "thesis": THESIS_VALUES.get(n), "mean": float(x.mean()),
            "sd": float(x.std(ddof=1)), "hdi_low": float(lo), "hdi_high": float(hi),
            "r_hat": float(rhat[n]), "ess_bulk": float(bulk[n]), "ess_tail": float(tail[n]),
            "ess_per_1k_evals": 1000.0 * float(bulk[n]) / tot,
            "truth": float(truth[n]) if n in truth else None,
        })
    if "sigma2" in post:
        s2 = post["sigma2"]
        for c in s2.coords["channel"].values:
            x = np.asarray(s2.sel(channel=c).values)
            lo, hi = az.hdi(x.ravel(), hdi_prob=hdi_prob)
            rows.append({
                "name": f"sigma2[{c}]", "thesis": None, "mean": float(x.mean()),
                "sd": float(x.std(ddof=1)), "hdi_low": float(lo), "hdi_high": float(hi),
                "r_hat": float(az.rhat(x, method="rank")), "ess_bulk": float(az.ess(x)),
                "ess_tail": float(az.ess(x, method="tail")),
                "ess_per_1k_evals": 1000.0 * float(az.ess(x)) / tot, "truth": None,
            })
    return rows


def _g(v, width, prec=5):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return f"{'-':>{width}}"
    return f"{v:>{width}.{prec}g}"


def summary(idata, hdi_prob: float = 0.94, *, include_x0: bool = False) -> str:
    """Text summary of an identification: header lines, then the table of
    :func:`summary_rows` (the ``truth`` column only for synthetic logs)."""
    attrs, names, prov = _attrs(idata)
    rows = summary_rows(idata, hdi_prob, include_x0=include_x0)
    post = idata.posterior
    n_chains, n_draws = post.sizes["chain"], post.sizes["draw"]
    cfg = prov.get("config", {})
    exps = prov.get("experiments", [])
    lines = [
        f"identification: {len(exps)} experiment(s) "
        f"[{', '.join(e['label'] for e in exps)}], channels {', '.join(cfg.get('channels', []))},"
        f" initial state {cfg.get('initial_state', '?')}",
        f"sampler {attrs.get('sampler')}: {n_chains} chains x {n_draws} draws "
        f"(+{attrs.get('n_tune')} tuning), {attrs.get('total_evals')} likelihood evaluations "
        f"({attrs.get('init_evals')} for the LS fit and starts), "
        f"{prov.get('n_diverged', '?')} diverged, "
        f"{max(json.loads(attrs.get('elapsed_s', '[0]'))):.1f} s per chain",
    ]
    ss = idata.sample_stats
    if "dr_stage" in ss:
        st = np.asarray(ss["dr_stage"].values)
        n_try = int(max(st.max(), 1))
        lines.append(("acceptance: " if attrs.get("sampler") == "imh" else
                      "acceptance per DR stage: ") + ", ".join(
            f"{np.mean(st == k + 1):.3f}" for k in range(n_try)))
    if not int(attrs.get("chains_independent", 1)):
        lines.append("note: emcee walkers are not independent chains; R-hat/ESS are indicative")
    conv = prov.get("convergence")
    if conv:
        lines.append(("" if conv["converged"] else "WARNING: ") + conv["message"])
    lines += format_check(prov.get("predictive_check"))
    lo_name = f"hdi_{(1 - hdi_prob) / 2 * 100:g}%"
    hi_name = f"hdi_{(1 + hdi_prob) / 2 * 100:g}%"
    has_truth = any(r["truth"] is not None for r in rows)
    head = (f"{'name':>10} {'thesis':>11} {'mean':>12} {'sd':>10} {lo_name:>12} {hi_name:>12} "
            f"{'r_hat':>6} {'ess_bulk':>8} {'ess_tail':>8} {'ess/1k_ev':>9}")
    if has_truth:
        head += f" {'truth':>11}"
    lines.append(head)
    for r in rows:
        line = (f"{r['name']:>10} {_g(r['thesis'], 11, 4)} {_g(r['mean'], 12)} "
                f"{_g(r['sd'], 10, 3)} {_g(r['hdi_low'], 12)} {_g(r['hdi_high'], 12)} "
                f"{r['r_hat']:6.3f} {r['ess_bulk']:8.0f} {r['ess_tail']:8.0f} "
                f"{r['ess_per_1k_evals']:9.3f}")
        if has_truth:
            line += f" {_g(r['truth'], 11, 5)}"
        lines.append(line)
    return "\n".join(lines)


def correlations(idata, names=None):
    """Posterior correlation matrix of ``names`` (default the free parameters).

    Returns
    -------
    names : list of str
    corr : ndarray (d, d)
    """
    post = idata.posterior
    names = free_names(idata) if names is None else list(names)
    X = np.column_stack([np.asarray(post[n].values).ravel() for n in names])
    return names, np.corrcoef(X.T)


def weakly_determined(idata, threshold: float = 0.9) -> list:
    """Pairs ``(a, b, r)`` of free parameters with ``|corr| >= threshold``, strongest first:
    combinations the data pin down while the parameters separately are not."""
    names, c = correlations(idata)
    pairs = [(names[i], names[j], float(c[i, j])) for i in range(len(names))
             for j in range(i) if abs(c[i, j]) >= threshold]
    return sorted(pairs, key=lambda p: -abs(p[2]))


def interval_contains(idata, name, value, prob=0.99) -> bool:
    """Whether the central ``prob`` interval of ``name``'s draws contains ``value``."""
    x = np.asarray(idata.posterior[name].values).ravel()
    lo, hi = np.quantile(x, [(1 - prob) / 2, (1 + prob) / 2])
    return bool(lo <= value <= hi)


def markdown_table(idata, hdi_prob: float = 0.94) -> str:
    """Table 2 as a posterior table: Markdown, thesis value beside each parameter (and the
    truth of synthetic logs when recorded)."""
    rows = summary_rows(idata, hdi_prob)
    has_truth = any(r["truth"] is not None for r in rows)
    pct = f"{hdi_prob:.0%}"
    head = f"| symbol | thesis (Table 2) | posterior mean | sd | {pct} HDI | R-hat | ESS |"
    sep = "|---|---|---|---|---|---|---|"
    if has_truth:
        head += " truth |"
        sep += "---|"
    out = [head, sep]
    for r in rows:
        th = "" if r["thesis"] is None else f"{r['thesis']:.4g}"
        line = (f"| {r['name']} | {th} | {r['mean']:.5g} | {r['sd']:.3g} | "
                f"[{r['hdi_low']:.5g}, {r['hdi_high']:.5g}] | {r['r_hat']:.3f} | "
                f"{r['ess_bulk']:.0f} |")
        if has_truth:
            line += "" if r["truth"] is None else f" {r['truth']:.5g} |"
            if r["truth"] is None:
                line += " |"
        out.append(line)
    return "\n".join(out)
