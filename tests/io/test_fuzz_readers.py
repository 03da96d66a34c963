"""Every reader, fed files that are not what they claim: truncated, random binary, bit-flipped,
UTF-16, empty, a directory, and files of another kind (a ``.cal`` as a log, a PNG or a zip as
TOML, a netCDF that is not a posterior, ...).

Each must either read the file (where the damage left a valid file, e.g. a CSV cut at a row
end) or raise the project's error (:class:`hydrolab.errors.HydrolabError`) naming the file; no
other exception type may escape. Through the command line, the same files give exactly one
line on stderr, exit status 2 and no output file. Seeded: the same damaged bytes every run.
"""

from __future__ import annotations

import io
import json
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

from hydrolab.cli import main
from hydrolab.errors import HydrolabError

#: A reader that fails half-way must not leave objects whose finalisers print tracebacks later.
pytestmark = pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")

SEED = 20251216
#: Fractions of the file length at which truncated copies are cut (mid-token on purpose:
#: odd fractions of files whose lines are of varying length).
CUTS = (0.0007, 0.031, 0.29, 0.5, 0.77, 0.97)


# ------------------------------------------------------------------------- valid files
def _png() -> bytes:
    """A real 1x1 PNG."""
    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00\xff\x00\x00")) + chunk(b"IEND", b""))


def _zip() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("params.toml", "[params]\ncs = 1e-8\n")
    return buf.getvalue()


def _npz() -> bytes:
    buf = io.BytesIO()
    np.savez(buf, a=np.arange(5.0), meta=np.array("not a checkpoint"))
    return buf.getvalue()


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """Valid bytes of every kind of file hydrolab reads."""
    import arviz as az
    import scipy.io
    import xarray as xr

    from hydrolab.io.atical import read_cal
    from hydrolab.io.calsession import format_session, read_session
    from hydrolab.io.logs import write_log
    from hydrolab.mcmc import LogDensityModel, ParameterSpace, RunOptions, sample
    from hydrolab.mcmc.toy import correlated_gaussian
    from hydrolab.plant.params import ServoParams
    from hydrolab.plant.testbed import get_experiment

    d = tmp_path_factory.mktemp("valid")
    root = Path(__file__).resolve().parents[2]
    out = {}
    log = get_experiment("fig2-case1").run(ServoParams(), seed=3).slice(0, 300)
    write_log(log, d / "log.csv")
    out["log"] = (d / "log.csv").read_bytes()
    mat = {name: log[name] for name in log.columns}
    mat["mass_kg"] = float(log.meta["mass_kg"])
    buf = io.BytesIO()
    scipy.io.savemat(buf, mat)
    out["mat"] = buf.getvalue()
    ServoParams().replace(cs=3e-8).save(d / "params.toml")
    out["params"] = (d / "params.toml").read_bytes()
    out["priors"] = (b'free = ["cs", "Fc"]\n[bounds]\ncs = [1e-9, 1e-7]\nFc = [1.0, 500.0]\n'
                     b'[gaussian]\nFc = [75.0, 20.0]\n[start]\ncs = 2e-8\n')
    out["session"] = format_session(read_session(root / "data/calibration/session_ccd.csv")
                                    ).encode()
    out["cal"] = (root / "data/calibration/omega160_synthetic.cal").read_bytes()
    read_cal(root / "data/calibration/omega160_synthetic.cal")
    t = np.arange(200) * 1e-3
    out["reference"] = ("t,xref\n" + "\n".join(f"{a:.6g},{0.5 + 0.01 * np.sin(30 * a):.9g}"
                                               for a in t) + "\n").encode()
    out["input"] = ("t,u\n" + "\n".join(f"{a:.6g},{np.sin(20 * a):.6g}" for a in t)
                    + "\n").encode()
    # a (toy) chain checkpoint and its run description
    space = ParameterSpace(names=("a", "b"), x0=[0.1, 0.2])
    sample(LogDensityModel(correlated_gaussian(2, 0.5)), space, n_draws=300, n_tune=0,
           n_chains=1, seed=1, run=RunOptions(workers=1, checkpoint_dir=d / "ck",
                                              checkpoint_interval=0.0, progress=False))
    res = sample(LogDensityModel(correlated_gaussian(2, 0.5)), space, n_draws=60, n_tune=20,
                 n_chains=2, seed=2, run=RunOptions(workers=1, progress=False))
    res.save(d / "mcmc.nc")
    out["mcmc_result"] = (d / "mcmc.nc").read_bytes()
    from hydrolab.optim import minimize

    minimize(lambda x: np.sum(x**2, axis=1), [(-1.0, 1.0), (-1.0, 1.0)], method="pso",
             max_evals=60, seed=1).save(d / "opt.json")
    out["optimize"] = (d / "opt.json").read_bytes()
    out["chain"] = (d / "ck" / "chain_000.npz").read_bytes()
    out["run"] = (d / "ck" / "run.npz").read_bytes()
    # a posterior shaped like hydrolab's, and netCDF files that are not one
    rng = np.random.default_rng(SEED)
    idata = az.from_dict(posterior={"cs": rng.normal(size=(2, 50))},
                         sample_stats={"lp": rng.normal(size=(2, 50))})
    idata.posterior.attrs["names"] = json.dumps(["cs"])
    idata.to_netcdf(str(d / "post.nc"))
    out["posterior"] = (d / "post.nc").read_bytes()
    broken = {}
    for label, change in (
            ("posterior without sample_stats", None),
            ("names not JSON", lambda i: i.posterior.attrs.update(names="cs, Fc")),
            ("names of a missing variable", lambda i: i.posterior.attrs.update(
                names=json.dumps(["cs", "Fc"]))),
            ("ident attribute not JSON", lambda i: i.posterior.attrs.update(ident="{oops")),
    ):
        if change is None:
            bad = az.InferenceData(posterior=idata.posterior)
        else:
            bad = idata.copy()
            change(bad)
        bad.to_netcdf(str(d / "broken.nc"))
        broken[label] = (d / "broken.nc").read_bytes()
    out["broken_posteriors"] = broken
    xr.Dataset({"x": ("t", np.arange(10.0))}).to_netcdf(d / "plain.nc")
    out["plain_netcdf"] = (d / "plain.nc").read_bytes()
    other = az.from_dict(posterior={"mu": rng.normal(size=(2, 30))})
    other.to_netcdf(str(d / "other.nc"))
    out["foreign_posterior"] = (d / "other.nc").read_bytes()
    smallest = min((root / "notebooks").glob("*.ipynb"), key=lambda p: p.stat().st_size)
    out["notebook"] = smallest.read_bytes()
    out["png"] = _png()
    out["zip"] = _zip()
    out["npz"] = _npz()
    return out


# ------------------------------------------------------------------------------- readers
def _read_chain(path):
    from hydrolab.mcmc import checkpoint as ckpt

    fp = json.loads(str(np.load(Path(path).parent / "fp.npy", allow_pickle=False)[()]))
    return ckpt.load_chain(path, fp, 2, 0)


def _read_run(path):
    from hydrolab.mcmc import checkpoint as ckpt

    fp = json.loads(str(np.load(Path(path).parent / "fp.npy", allow_pickle=False)[()]))
    return ckpt.load_run(Path(path).parent, fp)


def _reader(kind):
    if kind in ("log", "mat"):
        from hydrolab.io.logs import read_log
        return read_log
    if kind == "params":
        from hydrolab.plant.params import ServoParams
        return ServoParams.load
    if kind == "priors":
        from hydrolab.ident.priors import load_priors
        return load_priors
    if kind == "session":
        from hydrolab.io.calsession import read_session
        return read_session
    if kind == "cal":
        from hydrolab.io.atical import read_cal
        return read_cal
    if kind == "reference":
        from hydrolab.io.references import read_reference
        return read_reference
    if kind == "input":
        from hydrolab.io.inputs import read_input
        return read_input
    if kind == "chain":
        return _read_chain
    if kind == "run":
        return _read_run
    if kind == "posterior":
        from hydrolab.ident.identify import load
        return load
    if kind == "mcmc_result":
        from hydrolab.mcmc import MCMCResult
        return MCMCResult.load
    if kind == "notebook":
        from hydrolab.report.notebooks import read_notebook
        return read_notebook
    if kind == "optimize":
        from hydrolab.optim import OptimizeResult
        return OptimizeResult.load
    raise AssertionError(kind)


SUFFIX = {"log": ".csv", "mat": ".mat", "params": ".toml", "priors": ".toml",
          "session": ".csv", "cal": ".cal", "reference": ".csv", "input": ".csv",
          "chain": ".npz", "run": ".npz", "posterior": ".nc", "mcmc_result": ".nc",
          "optimize": ".json", "notebook": ".ipynb"}
TEXT = {"log", "params", "priors", "session", "cal", "reference", "input", "optimize",
        "notebook"}
#: Other kinds of file a reader may legitimately accept (an experiment log is a valid input
#: program; a UTF-16 XML file with its byte-order mark is valid XML).
ACCEPTS = {"input": {"log"}, "cal": {"utf16"}}


def variants(kind, valid):
    """``(label, bytes or None for a directory, must_raise)`` damaged versions of ``kind``."""
    rng = np.random.default_rng([SEED, sorted(SUFFIX).index(kind)])
    good = valid[kind]
    binary = kind not in TEXT
    out = [("empty", b"", True), ("directory", None, True),
           ("random", rng.bytes(3000), True),
           ("random-after-magic", good[:8] + rng.bytes(600), True)]
    for frac in CUTS:
        cut = max(1, int(len(good) * frac))
        out.append((f"truncated@{cut}", good[:cut], binary))
    for k in range(3):
        flipped = bytearray(good)
        for pos in rng.integers(0, len(good), size=4):
            flipped[pos] ^= 1 << int(rng.integers(0, 8))
        out.append((f"bitflip{k}", bytes(flipped), False))
    if not binary:
        out.append(("utf16", good.decode("utf-8").encode("utf-16"),
                    "utf16" not in ACCEPTS.get(kind, ())))
        out.append(("nul-bytes", good[:len(good) // 2] + b"\x00" * 8 + good[len(good) // 2:],
                    False))
        out.append(("latin1", good[:len(good) // 3] + b"\xe9\xff" + good[len(good) // 3:],
                    True))
    wrong = ["png", "zip", "npz", "plain_netcdf", "cal", "log", "params", "session", "mat",
             "chain", "posterior", "foreign_posterior"]
    for other in wrong:
        if other == kind or (kind == "run" and other == "chain") or (
                kind in ("params", "priors") and other in ("params", "priors")):
            continue
        if other in ACCEPTS.get(kind, ()):
            continue
        out.append((f"a {other} file", valid[other], True))
    if kind == "posterior":
        out += [(label, data, True) for label, data in valid["broken_posteriors"].items()]
    if kind == "params":
        out.append(("a priors file", valid["priors"], True))
    if kind == "priors":
        out.append(("a params file", valid["params"], True))
    return out


KINDS = sorted(SUFFIX)


def _place(tmp_path, kind, data, valid):
    path = tmp_path / ("run.npz" if kind == "run" else f"damaged{SUFFIX[kind]}")
    if data is None:
        path.mkdir()
    else:
        path.write_bytes(data)
    if kind in ("chain", "run"):
        from hydrolab.mcmc import checkpoint as ckpt

        fp = ckpt.read_npz(_write(tmp_path / "good_run.npz", valid["run"]))
        meta = json.loads(str(fp["meta"][()]))
        np.save(tmp_path / "fp.npy", np.array(json.dumps(meta["fingerprint"])))
    return path


def _write(path, data):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("kind", KINDS)
def test_valid_file_reads(tmp_path, valid, kind):
    """The undamaged file is read (so a failure below is the damage, not the fixture)."""
    path = _place(tmp_path, kind, valid[kind], valid)
    assert _reader(kind)(path) is not None


@pytest.mark.parametrize("kind", KINDS)
def test_damaged_files_raise_the_projects_error_naming_the_file(tmp_path, valid, kind):
    read = _reader(kind)
    failures = []
    for n, (label, data, must_raise) in enumerate(variants(kind, valid)):
        sub = tmp_path / f"v{n}"
        sub.mkdir()
        path = _place(sub, kind, data, valid)
        try:
            read(path)
        except HydrolabError as exc:
            if str(path) not in str(exc):
                failures.append(f"{label}: message does not name the file: {exc}")
            elif "\n" in str(exc):
                failures.append(f"{label}: message is not one line: {exc!r}")
        except Exception as exc:  # the point of the test
            failures.append(f"{label}: {type(exc).__name__}: {exc}")
        else:
            if must_raise:
                failures.append(f"{label}: accepted")
    assert not failures, f"{kind}:\n  " + "\n  ".join(failures)


# --------------------------------------------------------------------------- the CLI
def _cli_args(kind, bad, tmp_path, good):
    """argv that makes the CLI read ``bad`` as a ``kind`` file, and the output it must not
    write."""
    out = tmp_path / "out"
    log = good["log_path"]
    if kind in ("log", "mat"):
        return ["validate", str(bad)], None
    if kind == "params":
        return ["validate", str(log), "--params", str(bad)], None
    if kind == "priors":
        out = out.with_suffix(".nc")
        return ["identify", str(log), "--priors", str(bad), "--out", str(out), "--chains", "1",
                "--draws", "10", "--tune", "0", "--no-progress", "--workers", "1"], out
    if kind == "session":
        out = out.with_suffix(".cal")
        return ["calibrate", str(bad), "--out", str(out)], out
    if kind == "cal":
        out = out.with_suffix(".csv")
        return ["sensor", "simulate", "--matrix", str(bad), "--out", str(out)], out
    if kind == "reference":
        out = out.with_suffix(".json")
        return ["tune", "--reference", str(bad), "--max-evals", "4", "--out", str(out)], out
    if kind == "input":
        out = out.with_suffix(".csv")
        return ["simulate", "--input", str(bad), "--out", str(out)], out
    if kind == "posterior":
        return ["posterior", str(bad)], None
    if kind == "notebook":
        return ["report", "--notebooks", str(bad.parent), "--out", str(out)], out
    raise AssertionError(kind)


CLI_KINDS = ["log", "mat", "params", "priors", "session", "cal", "reference", "input",
             "posterior", "notebook"]


@pytest.mark.parametrize("kind", CLI_KINDS)
def test_cli_prints_one_line_and_exits_2(tmp_path, valid, kind, capsys):
    good = {"log_path": _write(tmp_path / "good.csv", valid["log"])}
    failures = []
    for n, (label, data, must_raise) in enumerate(variants(kind, valid)):
        if not must_raise:
            continue
        sub = tmp_path / f"v{n}"
        sub.mkdir()
        bad = _place(sub, kind, data, valid)
        argv, out = _cli_args(kind, bad, sub, good)
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse --help/--version only
            rc = exc.code
        except BaseException as exc:
            failures.append(f"{label}: {type(exc).__name__} escaped main(): {exc}")
            continue
        captured = capsys.readouterr()
        lines = captured.err.strip("\n").split("\n")
        if rc != 2:
            failures.append(f"{label}: exit {rc}, stderr {captured.err[-300:]!r}")
        elif len(lines) != 1 or str(bad) not in lines[0]:
            failures.append(f"{label}: stderr is not one line naming the file: "
                            f"{captured.err[-300:]!r}")
        if out is not None and out.exists():
            failures.append(f"{label}: wrote {out}")
    assert not failures, f"{kind}:\n  " + "\n  ".join(failures)


def test_binary_params_through_the_installed_command(tmp_path, valid):
    """The reported case, end to end in a fresh interpreter: no traceback, one line, 2."""
    import subprocess
    import sys

    bad = _write(tmp_path / "p.toml", valid["png"])
    log = _write(tmp_path / "log.csv", valid["log"])
    code = "import sys; from hydrolab.cli import main; sys.exit(main())"
    proc = subprocess.run([sys.executable, "-c", code, "validate", str(log), "--params",
                           str(bad)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and str(bad) in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("kind", ["params", "priors"])
def test_toml_syntax_error_names_line_and_column(tmp_path, capsys, valid, kind):
    path = _write(tmp_path / "bad.toml", b"# a comment\n[bounds]\ncs = [1e-9, 1e-7\nFc = 3\n"
                  if kind == "priors" else b"[params]\ncs = 3e-8\nFc = = 5\n")
    with pytest.raises(HydrolabError) as info:
        _reader(kind)(path)
    exc = info.value
    assert exc.line == (4 if kind == "priors" else 3) and exc.column is not None
    assert f"{path}, line {exc.line}, column {exc.column}: not valid TOML" in str(exc)
    log = _write(tmp_path / "log.csv", valid["log"])
    argv = (["validate", str(log), "--params", str(path)] if kind == "params" else
            ["identify", str(log), "--priors", str(path), "--out", str(tmp_path / "p.nc")])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"line {exc.line}, column {exc.column}" in err


@pytest.mark.parametrize("which", ["prior-sweep", "log"])
def test_study_reads_every_input_before_any_task(tmp_path, capsys, valid, which):
    """A damaged prior or log stops ``hydrolab study`` with one line, before a task runs."""
    good = _write(tmp_path / "good.csv", valid["log"])
    if which == "log":
        bad = _write(tmp_path / "cut.csv", valid["log"][: len(valid["log"]) // 2] + b"x,")
        argv = ["study", str(good), str(bad)]
    else:
        bad = _write(tmp_path / "p.toml", valid["zip"])
        argv = ["study", str(good), "--prior-sweep", str(bad)]
    out = tmp_path / "study"
    assert main([*argv, "--out-dir", str(out), "--no-progress", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err
    assert not out.exists()
