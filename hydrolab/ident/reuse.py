"""Reuse a stored posterior when it is exactly the identification one would run again.

``make reproduce`` identifies the Fig. 2 logs once (its ``identify`` step, ``hydrolab
identify ... --out reports/posterior_fig2.nc``); notebook 02 then shows that posterior instead
of sampling the same chains a second time. :func:`reusable_posterior` returns the stored
posterior only when its provenance (written by :func:`~hydrolab.ident.identify.identify`)
records the very same data files (by SHA-256, in order) and the same settings; otherwise None,
and the caller runs :func:`~hydrolab.ident.identify.identify` itself.
"""

from __future__ import annotations

from pathlib import Path

from hydrolab.errors import DataError
from hydrolab.ident.experiment import file_sha256
from hydrolab.ident.identify import load
from hydrolab.ident.summary import provenance

__all__ = ["reusable_posterior", "posterior_mismatch"]

#: identify() keywords compared with the stored config (the seed is compared separately)
_CONFIG_KEYS = ("free", "channels", "initial_state", "sampler", "n_chains", "n_draws", "n_tune",
                "n_predictive", "supply")


def _normalise(key, value):
    if key in ("free", "channels"):
        if isinstance(value, str):
            value = [v.strip() for v in value.split(",") if v.strip()]
        return list(value)
    return value


def posterior_mismatch(idata, files, settings: dict) -> str | None:
    """Why ``idata`` is not the identification of ``files`` with ``settings``, or None.

    Parameters
    ----------
    idata : arviz.InferenceData
        A posterior written by :func:`~hydrolab.ident.identify.identify`.
    files : sequence of path
        The log files, in the order they were given to ``identify``.
    settings : dict
        ``identify`` keywords (``free``, ``channels``, ``sampler``, ``n_chains``, ``n_draws``,
        ``n_tune``, ``n_predictive``, ``initial_state``, ``supply``, ``seed``); a key left out
        is not compared. ``n_tune=None`` means the sampler's default.
    """
    prov = provenance(idata)
    stored = [e.get("sha256") for e in prov.get("experiments", [])]
    wanted = [file_sha256(f) for f in files]
    if stored != wanted:
        return "made from other data (sha256 of the logs differ)"
    cfg = prov.get("config", {})
    for key in _CONFIG_KEYS:
        if key not in settings:
            continue
        want = _normalise(key, settings[key])
        if key == "n_tune" and want is None:
            continue   # the sampler's default; the stored sampler is compared already
        if _normalise(key, cfg.get(key)) != want:
            return f"other {key} ({cfg.get(key)!r}, wanted {want!r})"
    if "seed" in settings and prov.get("seed") != (None if settings["seed"] is None
                                                   else str(settings["seed"])):
        return f"other seed ({prov.get('seed')!r}, wanted {settings['seed']!r})"
    if settings.get("n_predictive") and not hasattr(idata, "posterior_predictive"):
        return "no posterior_predictive group"
    return None


def reusable_posterior(path, files, settings: dict):
    """The posterior stored at ``path`` if it is the identification of ``files`` with
    ``settings`` (:func:`posterior_mismatch`), else None (also when the file is missing or
    not a hydrolab posterior)."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        idata = load(path)
    except DataError:
        return None
    return None if posterior_mismatch(idata, files, settings) else idata
