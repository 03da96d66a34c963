"""Posterior studies: N datasets x M chains on any executor, one netCDF per task, merged.

A study is a list of :class:`StudyTask` (a dataset — one or more logs — with its settings,
priors and seed), e.g. the three Fig. 2 experiments separately and jointly
(:func:`separate_and_joint`) or a prior-sensitivity sweep (:func:`prior_sweep`).
:func:`run_study` runs every task's M chains on one :class:`concurrent.futures.Executor` — a
local process pool by default, or a Dask cluster (``scheduler="tcp://HOST:PORT"`` or a
``dask.distributed.Client``) — so N x M chains run at once. The per-task orchestration
(least-squares fit, chain starts, assembling the posterior) runs in threads of the calling
process. Each task writes ``<out_dir>/<name>.nc`` atomically, self-describing (its task
description is in the posterior attributes); a task whose file exists with the same
description is not rerun (idempotent), and an interrupted task resumes from its checkpoints
in ``<out_dir>/checkpoints/<name>``. :func:`merge_study` joins the task posteriors along a
``task`` dimension.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrolab._atomic import write_text_atomic
from hydrolab._files import read_json
from hydrolab._imports import arviz
from hydrolab.errors import DataError, ParameterError
from hydrolab.ident.executors import RunOptions, dask_executor, process_executor
from hydrolab.ident.identify import IdentConfig, identify, load, save
from hydrolab.ident.priors import PriorSet
from hydrolab.plant.params import PARAM_INFO

_NAME = re.compile(r"^[A-Za-z0-9_.+-]+$")


@dataclass(frozen=True)
class StudyTask:
    """One dataset of a study.

    Parameters
    ----------
    name : str
        Unique, file-name safe (letters, digits, ``_ . + -``); the output is ``<name>.nc``.
    logs : tuple of str
        Log files of the dataset.
    config : IdentConfig
    seed : int
        Seed of the task's identification (non-negative).
    priors : PriorSet or str or None
        Priors (a :class:`PriorSet`, a TOML path, or None for the default bounds).
    """

    name: str
    logs: tuple
    config: IdentConfig = dataclasses.field(default_factory=IdentConfig)
    seed: int = 0
    priors: object = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ParameterError(f"task name must be letters, digits, '_', '.', '+' or '-', "
                                 f"got {self.name!r}")
        logs = (self.logs,) if isinstance(self.logs, (str, Path)) else tuple(self.logs)
        if not logs:
            raise ParameterError(f"task {self.name!r} has no logs")
        object.__setattr__(self, "logs", tuple(str(p) for p in logs))
        if not isinstance(self.config, IdentConfig):
            raise ParameterError("config must be an IdentConfig")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed must be a non-negative int, got {self.seed!r}")
        if not (self.priors is None or isinstance(self.priors, (PriorSet, str, Path))):
            raise ParameterError("priors must be a PriorSet, a TOML path or None")
        if isinstance(self.priors, Path):
            object.__setattr__(self, "priors", str(self.priors))

    def describe(self) -> dict:
        """JSON-ready description: what makes a finished task's file valid for reuse."""
        from hydrolab.ident.experiment import file_sha256

        pri = self.priors
        if isinstance(pri, PriorSet):
            pri = pri.to_dict()
        elif isinstance(pri, str):
            pri = {"file": pri, "sha256": file_sha256(pri) if Path(pri).is_file() else None}
        return json.loads(json.dumps({
            "name": self.name, "seed": self.seed, "config": self.config.to_dict(),
            "priors": pri,
            "logs": [{"file": p, "sha256": file_sha256(p) if Path(p).is_file() else None}
                     for p in self.logs]}))


#: Version of the JSON document :meth:`StudyResult.save` writes.
STUDY_FORMAT = 1


@dataclass(frozen=True)
class StudyResult:
    """Outcome of :func:`run_study`.

    Attributes
    ----------
    out_dir : Path
    paths : dict name -> Path
        The netCDF of every task.
    ran, skipped : tuple of str
        Tasks computed now, and tasks whose existing file was reused.
    failed : dict name -> str
        Tasks that raised, with the message (their files are absent).
    """

    out_dir: Path
    paths: dict
    ran: tuple
    skipped: tuple
    failed: dict

    @property
    def success(self) -> bool:
        """True when no task failed."""
        return not self.failed

    def to_dict(self) -> dict:
        """JSON-ready dict (paths as strings)."""
        return {"format": STUDY_FORMAT, "out_dir": str(self.out_dir),
                "paths": {n: str(p) for n, p in self.paths.items()}, "ran": list(self.ran),
                "skipped": list(self.skipped), "failed": dict(self.failed)}

    @classmethod
    def from_dict(cls, d: dict) -> StudyResult:
        """Inverse of :meth:`to_dict`.

        Raises
        ------
        DataError
            If ``d`` is not a study-result document.
        """
        try:
            if d["format"] != STUDY_FORMAT:
                raise ValueError(f"format {d['format']!r}, expected {STUDY_FORMAT}")
            return cls(out_dir=Path(d["out_dir"]),
                       paths={str(n): Path(p) for n, p in d["paths"].items()},
                       ran=tuple(str(n) for n in d["ran"]),
                       skipped=tuple(str(n) for n in d["skipped"]),
                       failed={str(n): str(m) for n, m in d["failed"].items()})
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise DataError(f"not a hydrolab study result ({exc})") from None

    def save(self, path) -> None:
        """Write the result as JSON to ``path`` (atomically)."""
        write_text_atomic(Path(path), json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path) -> StudyResult:
        """Read a result written by :meth:`save`.

        Raises
        ------
        DataError
            Naming the file: missing, not JSON, or not a study result.
        """
        return read_json(Path(path), "study result JSON", cls.from_dict)

    def summary(self) -> str:
        """One line per task."""
        lines = [f"study in {self.out_dir}: {len(self.ran)} ran, {len(self.skipped)} reused, "
                 f"{len(self.failed)} failed"]
        for n, p in self.paths.items():
            state = ("reused" if n in self.skipped else "failed: " + self.failed[n]
                     if n in self.failed else "done")
            lines.append(f"  {n:<24} {state:<8} {p}")
        return "\n".join(lines)


def separate_and_joint(logs, *, config: IdentConfig | None = None, seed: int = 0,
                       priors=None, names=None) -> list:
    """Tasks: each log on its own, then all jointly (``joint``).

    Seeds are ``seed + i`` (task ``i``), so tasks are independent and reproducible.
    """
    logs = [str(p) for p in logs]
    names = names or [Path(p).stem for p in logs]
    if len(names) != len(logs):
        raise ParameterError("names must have one entry per log")
    cfg = config or IdentConfig()
    tasks = [StudyTask(n, (p,), cfg, seed + i, priors) for i, (n, p) in
             enumerate(zip(names, logs, strict=True))]
    if len(logs) > 1:
        tasks.append(StudyTask("joint", tuple(logs), cfg, seed + len(logs), priors))
    return tasks


def prior_sweep(logs, priors_list, *, config: IdentConfig | None = None, seed: int = 0,
                names=None) -> list:
    """Tasks: the same data under each prior of ``priors_list`` (prior sensitivity)."""
    priors_list = list(priors_list)
    names = names or [Path(p).stem if isinstance(p, (str, Path)) else f"prior{i}"
                      for i, p in enumerate(priors_list)]
    cfg = config or IdentConfig()
    return [StudyTask(n, tuple(str(p) for p in logs), cfg, seed + i, pr)
            for i, (n, pr) in enumerate(zip(names, priors_list, strict=True))]


def _task_file_ok(path: Path, desc: dict) -> bool:
    if not path.is_file():
        return False
    try:
        idata = load(path)
        stored = json.loads(idata.posterior.attrs.get("study_task", "null"))
    except (DataError, ValueError, OSError):
        return False
    if stored != desc:
        raise ParameterError(f"{path} holds a task {stored.get('name') if stored else '?'} "
                             "with other settings or data; remove it or use another out_dir")
    return True


def _run_task(task: StudyTask, out_dir: Path, executor, desc: dict):
    ck = out_dir / "checkpoints" / task.name
    run = RunOptions(checkpoint_dir=ck, resume=True, executor=executor, progress=False)
    idata = identify(list(task.logs), task.config, priors=task.priors, seed=task.seed, run=run)
    idata.posterior.attrs["study_task"] = json.dumps(desc)
    path = out_dir / f"{task.name}.nc"
    save(idata, path)
    return path


def run_study(tasks, out_dir, *, executor=None, scheduler=None, workers=None,
              max_parallel_tasks: int | None = None, progress: bool = True) -> StudyResult:
    """Run a study: every task's chains on one executor, one netCDF per task.

    Parameters
    ----------
    tasks : sequence of StudyTask
        Unique names.
    out_dir : path
    executor : concurrent.futures.Executor, optional
        Where the chains run; not shut down here.
    scheduler : str or dask.distributed.Client, optional
        A Dask scheduler address ``tcp://HOST:PORT`` or a client (instead of ``executor``).
    workers : int, optional
        Size of the default local process pool (default ``os.cpu_count()``).
    max_parallel_tasks : int, optional
        Tasks orchestrated at once (threads here; each holds at most its chains in flight);
        default all.
    progress : bool
        A bar over tasks.

    Returns
    -------
    StudyResult
        A failing task does not stop the others; see ``failed``.

    Raises
    ------
    ParameterError
        For duplicate names or an existing task file of a different task.
    """
    tasks = list(tasks)
    if not tasks or not all(isinstance(t, StudyTask) for t in tasks):
        raise ParameterError("tasks must be a non-empty sequence of StudyTask")
    names = [t.name for t in tasks]
    if len(set(names)) != len(names):
        raise ParameterError(f"task names must be unique, got {names}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    descs = {t.name: t.describe() for t in tasks}
    paths = {t.name: out_dir / f"{t.name}.nc" for t in tasks}
    skipped = tuple(t.name for t in tasks if _task_file_ok(paths[t.name], descs[t.name]))
    todo = [t for t in tasks if t.name not in skipped]
    ran, failed = [], {}
    client = own = None
    try:
        if todo:
            if executor is None and scheduler is not None:
                executor, client = dask_executor(scheduler)
            if executor is None:
                import os

                executor = own = process_executor(workers or os.cpu_count() or 1)
            n_par = max_parallel_tasks or len(todo)
            bar = None
            if progress:
                from tqdm.auto import tqdm

                bar = tqdm(total=len(tasks), initial=len(skipped), desc="study tasks")
            with cf.ThreadPoolExecutor(max_workers=n_par) as pool:
                futs = {pool.submit(_run_task, t, out_dir, executor, descs[t.name]): t.name
                        for t in todo}
                for f in cf.as_completed(futs):
                    name = futs[f]
                    try:
                        f.result()
                        ran.append(name)
                    except Exception as exc:  # reported per task
                        failed[name] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
                    if bar is not None:
                        bar.update(1)
            if bar is not None:
                bar.close()
    finally:
        if own is not None:
            own.shutdown()
        if client is not None:
            client.close()
    order = [n for n in names if n in ran]
    return StudyResult(out_dir=out_dir, paths=paths, ran=tuple(order), skipped=skipped,
                       failed=failed)


def merge_study(paths, out=None):
    """Join task posteriors along a new ``task`` dimension.

    Parameters
    ----------
    paths : sequence of path, a StudyResult, or a directory (every ``*.nc`` but
        ``study.nc``)
    out : path, optional
        Write the merged InferenceData there (atomically).

    Returns
    -------
    arviz.InferenceData
        ``posterior`` with dims ``(task, chain, draw)`` holding the free physical parameters
        and ``sigma2`` present in the tasks (NaN where a task lacks one or has fewer draws);
        ``posterior.attrs["tasks"]`` the tasks' names and descriptions (JSON), and
        ``posterior.attrs["names"]`` the union of parameter names.
    """
    import xarray as xr

    az = arviz()
    if isinstance(paths, StudyResult):
        paths = [p for n, p in paths.paths.items() if n not in paths.failed]
    elif isinstance(paths, (str, Path)) and Path(paths).is_dir():
        paths = sorted(p for p in Path(paths).glob("*.nc") if p.name != "study.nc")
    paths = [Path(p) for p in paths]
    if not paths:
        raise ParameterError("nothing to merge: no task files")
    parts, tasks, all_names = [], [], []
    for p in paths:
        idata = load(p)
        attrs = idata.posterior.attrs
        desc = json.loads(attrs.get("study_task", "null")) or {"name": p.stem}
        names = [n for n in json.loads(attrs["names"]) if n in PARAM_INFO]
        for n in names:
            if n not in all_names:
                all_names.append(n)
        keep = names + (["sigma2"] if "sigma2" in idata.posterior else [])
        ds = idata.posterior[keep].drop_attrs() if hasattr(idata.posterior, "drop_attrs") else \
            idata.posterior[keep]
        ds.attrs = {}
        parts.append(ds)
        tasks.append({"name": desc["name"], "file": str(p), "task": desc,
                      "total_evals": int(attrs.get("total_evals", 0)),
                      "ident": attrs.get("ident", "{}")})
    merged = xr.concat(parts, dim="task", join="outer", coords="minimal", compat="override",
                       combine_attrs="drop")
    merged = merged.assign_coords(task=[t["name"] for t in tasks])
    merged.attrs = {"tasks": json.dumps(tasks), "names": json.dumps(all_names),
                    "hydrolab_study": 1}
    idata = az.InferenceData(posterior=merged)
    if out is not None:
        save(idata, out)
    return idata


def study_table(merged, hdi_prob: float = 0.94) -> str:
    """Text table: per parameter, the mean, sd and HDI of each task side by side."""
    az = arviz()
    post = merged.posterior
    names = json.loads(post.attrs["names"])
    tasks = [str(t) for t in post.coords["task"].values]
    lines = [f"{'name':>8} {'task':>16} {'mean':>12} {'sd':>10} {'hdi_low':>12} "
             f"{'hdi_high':>12} {'r_hat':>6}"]
    for n in names:
        for t in tasks:
            x = np.asarray(post[n].sel(task=t).values)
            x = x[np.isfinite(x).all(axis=1)] if x.ndim == 2 else x
            if x.size == 0:
                continue
            lo, hi = az.hdi(x.ravel(), hdi_prob=hdi_prob)
            rh = float(az.rhat(x, method="rank")) if x.ndim == 2 and x.shape[0] > 1 else \
                float("nan")
            lines.append(f"{n:>8} {t:>16} {x.mean():12.5g} {x.std(ddof=1):10.3g} {lo:12.5g} "
                         f"{hi:12.5g} {rh:6.3f}")
    return "\n".join(lines)
