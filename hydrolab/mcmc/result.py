"""The result of a sampler run: draws, per-iteration statistics, diagnostics, netCDF I/O."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from hydrolab._atomic import atomic_path
from hydrolab._files import read_with
from hydrolab._imports import arviz


def _version() -> str:
    try:
        return metadata.version("hydrolab")
    except metadata.PackageNotFoundError:  # pragma: no cover - source checkout
        return "unknown"


@dataclass(frozen=True, eq=False)
class MCMCResult:
    """Draws and statistics of a multi-chain run (natural scale).

    Attributes
    ----------
    names : tuple of str
        Parameter names.
    draws : ndarray (n_chains, n_total, d)
        Every row of every chain, the ``n_tune`` tuning rows first (row 0 is the start).
    n_tune : int
        Rows treated as warm-up (excluded from the posterior and the diagnostics).
    lp : ndarray (n_chains, n_total)
        Log-posterior (internal coordinates, given the current error variances, up to a
        constant) at each row.
    dr_stage : ndarray (n_chains, n_total) of int8
        DR stage that accepted the move (1 = first proposal, 2 = first delayed stage, ...),
        0 = rejected. For emcee: 1 accepted, 0 rejected.
    evals : ndarray (n_chains, n_total) of int16
        Model calls in that iteration.
    sigma2, ss : ndarray (n_chains, n_total, n_channels) or None
        Error variances and sums of squares (sum-of-squares models only).
    n_accept : ndarray (n_chains, n_try)
        Accepted moves per DR stage (tuning rows included).
    n_evals : ndarray (n_chains,)
        Model calls per chain, including the start.
    init_evals : int
        Model calls spent on the initial proposal covariance (Laplace fits).
    proposal_cov : ndarray (n_chains, d, d)
        Final stage-1 proposal covariance per chain (internal coordinates).
    elapsed : ndarray (n_chains,)
        Wall time per chain, seconds.
    sampler : str
        ``"dram"``, ``"am"``, ``"dr"``, ``"mh"`` or ``"emcee"``.
    chains_independent : bool
        False for emcee, whose "chains" are the walkers of one ensemble (their R-hat/ESS are
        then not diagnostics from independent chains).
    info : dict
        JSON-ready provenance: settings, seed entropy, space, model description.
    channel_names : tuple of str
    success : bool
    message : str
    """

    names: tuple
    draws: np.ndarray
    n_tune: int
    lp: np.ndarray
    dr_stage: np.ndarray
    evals: np.ndarray
    sigma2: np.ndarray | None
    ss: np.ndarray | None
    n_accept: np.ndarray
    n_evals: np.ndarray
    init_evals: int
    proposal_cov: np.ndarray
    elapsed: np.ndarray
    sampler: str
    chains_independent: bool
    info: dict = field(default_factory=dict)
    channel_names: tuple = ()
    success: bool = True
    message: str = ""

    # ------------------------------------------------------------------ views
    @property
    def n_chains(self) -> int:
        """Number of chains (walkers for emcee)."""
        return self.draws.shape[0]

    @property
    def n_draws(self) -> int:
        """Kept rows per chain."""
        return self.draws.shape[1] - self.n_tune

    @property
    def posterior(self) -> np.ndarray:
        """Kept draws ``(n_chains, n_draws, d)``."""
        return self.draws[:, self.n_tune:]

    @property
    def total_evals(self) -> int:
        """Every model call of the run (all chains, tuning, start and initialisation)."""
        return int(np.sum(self.n_evals)) + int(self.init_evals)

    def acceptance(self) -> np.ndarray:
        """Fraction of iterations accepted at each DR stage (kept rows, all chains)."""
        st = self.dr_stage[:, self.n_tune:]
        n_try = self.n_accept.shape[1]
        return np.array([np.mean(st == k + 1) for k in range(n_try)])

    # ------------------------------------------------------------ diagnostics
    def _dataset(self):
        az = arviz()
        return az.convert_to_dataset({n: self.posterior[..., i] for i, n in enumerate(self.names)})

    def rhat(self) -> dict:
        """Rank-normalised split R-hat per parameter (Vehtari et al. 2021, via arviz)."""
        az = arviz()
        ds = az.rhat(self._dataset(), method="rank")
        return {n: float(ds[n]) for n in self.names}

    def ess(self, method: str = "bulk") -> dict:
        """Effective sample size per parameter: ``method`` ``"bulk"`` or ``"tail"`` (arviz)."""
        az = arviz()
        ds = az.ess(self._dataset(), method=method)
        return {n: float(ds[n]) for n in self.names}

    def ess_per_1000_evals(self, method: str = "bulk") -> dict:
        """ESS per 1000 model calls, counting every call of the run (:attr:`total_evals`)."""
        tot = max(self.total_evals, 1)
        return {n: 1000.0 * v / tot for n, v in self.ess(method).items()}

    def summary(self, hdi_prob: float = 0.94) -> str:
        """Text table: mean, sd, HDI, R-hat, bulk/tail ESS and ESS per 1000 evaluations."""
        az = arviz()
        post = self.posterior
        rhat, bulk, tail = self.rhat(), self.ess("bulk"), self.ess("tail")
        per = self.ess_per_1000_evals()
        lines = [
            f"sampler {self.sampler}: {self.n_chains} chains x {self.n_draws} draws "
            f"(+{self.n_tune} tuning), {self.total_evals} model evaluations "
            f"({self.init_evals} for initialisation), {float(np.max(self.elapsed)):.1f} s",
            "acceptance per stage: "
            + ", ".join(f"{a:.3f}" for a in self.acceptance()),
        ]
        if not self.chains_independent:
            lines.append("note: emcee walkers are not independent chains; R-hat/ESS are indicative")
        if not self.success:
            lines.append(f"WARNING: {self.message}")
        lo_name = f"hdi_{(1 - hdi_prob) / 2 * 100:g}%"
        hi_name = f"hdi_{(1 + hdi_prob) / 2 * 100:g}%"
        head = (f"{'name':>12} {'mean':>12} {'sd':>11} {lo_name:>12} {hi_name:>12} {'r_hat':>6} "
                f"{'ess_bulk':>9} {'ess_tail':>9} {'ess/1k_ev':>9}")
        lines.append(head)
        rows = [(n, post[..., i]) for i, n in enumerate(self.names)]
        if self.sigma2 is not None:
            for c, ch in enumerate(self.channel_names):
                rows.append((f"sigma2[{ch}]", self.sigma2[:, self.n_tune:, c]))
        for name, x in rows:
            h = az.hdi(np.ravel(x), hdi_prob=hdi_prob)
            if name in rhat:
                diag = (f"{rhat[name]:6.3f} {bulk[name]:9.0f} {tail[name]:9.0f} "
                        f"{per[name]:9.2f}")
            else:
                diag = ""
            lines.append(f"{name:>12} {np.mean(x):12.5g} {np.std(x, ddof=1):11.4g} "
                         f"{h[0]:12.5g} {h[1]:12.5g} {diag}")
        return "\n".join(lines)

    # ---------------------------------------------------------------- arviz
    def to_inference_data(self, warmup: bool = True):
        """Convert to :class:`arviz.InferenceData`.

        Groups: ``posterior`` (one variable per parameter name, plus ``sigma2`` with dimension
        ``channel`` for sum-of-squares models), ``sample_stats`` (``lp``, ``accepted``,
        ``dr_stage``, ``n_evals`` = model calls of the iteration) and, with ``warmup``, the
        ``warmup_posterior``/``warmup_sample_stats`` of the tuning rows. The posterior group's
        ``attrs`` hold the provenance (:attr:`info`, totals, sampler, hydrolab version) as
        JSON strings and numbers (netCDF attributes).
        """
        az = arviz()

        def groups(sl):
            post = {n: self.draws[:, sl, i] for i, n in enumerate(self.names)}
            if self.sigma2 is not None:
                post["sigma2"] = self.sigma2[:, sl]
            stats = {
                "lp": self.lp[:, sl], "accepted": self.dr_stage[:, sl] > 0,
                "dr_stage": self.dr_stage[:, sl], "n_evals": self.evals[:, sl],
            }
            if self.ss is not None:
                stats["ss"] = self.ss[:, sl]
            return post, stats

        post, stats = groups(slice(self.n_tune, None))
        kwargs = {}
        if warmup:
            wpost, wstats = groups(slice(0, self.n_tune))
            kwargs = {"warmup_posterior": wpost, "warmup_sample_stats": wstats,
                      "save_warmup": True}
        coords = {"channel": list(self.channel_names)} if self.sigma2 is not None else None
        dims = {"sigma2": ["channel"], "ss": ["channel"]} if self.sigma2 is not None else None
        attrs = {
            "hydrolab_version": _version(), "sampler": self.sampler,
            "names": json.dumps(list(self.names)),
            "channel_names": json.dumps(list(self.channel_names)),
            "n_tune": int(self.n_tune), "init_evals": int(self.init_evals),
            "total_evals": self.total_evals,
            "n_evals_per_chain": json.dumps([int(v) for v in self.n_evals]),
            "n_accept": json.dumps(np.asarray(self.n_accept).tolist()),
            "elapsed_s": json.dumps([float(v) for v in self.elapsed]),
            "proposal_cov": json.dumps(np.asarray(self.proposal_cov).tolist()),
            "chains_independent": int(self.chains_independent),
            "success": int(self.success), "message": self.message,
            "info": json.dumps(self.info),
        }
        idata = az.from_dict(posterior=post, sample_stats=stats, coords=coords, dims=dims,
                             **kwargs)
        idata.posterior.attrs.update(attrs)
        return idata

    def save(self, path) -> None:
        """Write the run (warm-up included) as a netCDF file (atomically)."""
        with atomic_path(path, ".nc") as tmp:
            self.to_inference_data(warmup=True).to_netcdf(str(tmp))

    @classmethod
    def load(cls, path) -> MCMCResult:
        """Read a file written by :meth:`save`.

        Raises
        ------
        DataError
            If the file is not a hydrolab MCMC netCDF.
        """
        az = arviz()
        return read_with(lambda: cls.from_inference_data(az.from_netcdf(str(path))), path,
                         "hydrolab MCMC result (netCDF)")

    @classmethod
    def from_inference_data(cls, idata) -> MCMCResult:
        """Rebuild a result from :meth:`to_inference_data` output (warm-up group needed)."""
        attrs = idata.posterior.attrs
        names = tuple(json.loads(attrs["names"]))
        channels = tuple(json.loads(attrs["channel_names"]))
        n_tune = int(attrs["n_tune"])

        def cat(var, group, wgroup):
            a = np.asarray(getattr(idata, group)[var].values)
            if n_tune and hasattr(idata, wgroup):
                a = np.concatenate([np.asarray(getattr(idata, wgroup)[var].values), a], axis=1)
            return a

        draws = np.stack([cat(n, "posterior", "warmup_posterior") for n in names], axis=-1)
        has_s2 = "sigma2" in idata.posterior
        return cls(
            names=names, draws=draws, n_tune=n_tune,
            lp=cat("lp", "sample_stats", "warmup_sample_stats"),
            dr_stage=cat("dr_stage", "sample_stats", "warmup_sample_stats").astype(np.int8),
            evals=cat("n_evals", "sample_stats", "warmup_sample_stats"),
            sigma2=cat("sigma2", "posterior", "warmup_posterior") if has_s2 else None,
            ss=cat("ss", "sample_stats", "warmup_sample_stats") if has_s2 else None,
            n_accept=np.asarray(json.loads(attrs["n_accept"])),
            n_evals=np.asarray(json.loads(attrs["n_evals_per_chain"])),
            init_evals=int(attrs["init_evals"]),
            proposal_cov=np.asarray(json.loads(attrs["proposal_cov"])),
            elapsed=np.asarray(json.loads(attrs["elapsed_s"])),
            sampler=str(attrs["sampler"]),
            chains_independent=bool(int(attrs["chains_independent"])),
            info=json.loads(attrs["info"]), channel_names=channels,
            success=bool(int(attrs["success"])), message=str(attrs["message"]),
        )
