"""Steps of ``make reproduce`` keyed by the hash of their inputs: a step whose inputs did not
change since its last run (and whose outputs are all still there) is not recomputed.

The key of a step is the SHA-256 of its command line, of the content of every input file (a
folder stands for every file under it) and of hydrolab's own source (the code is an input of
every step). The ledger ``steps.json`` in the report folder records, per step, the key, the
input hashes, the outputs, the wall time of the last real run and whether this run reused it;
the report's manifest shows it.

Command line (used by the Makefile)::

    python -m hydrolab.report.steps LEDGER NAME --in FILE... --out FILE... -- COMMAND ARGS...
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

from hydrolab.io.atomic import write_text_atomic

__all__ = ["file_hash", "tree_hash", "source_hash", "step_key", "run_step", "read_ledger"]

_SOURCE = Path(__file__).resolve().parents[1]


def file_hash(path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _files(path: Path):
    if path.is_dir():
        return sorted(p for p in path.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                      and p.suffix not in {".nbi", ".nbc", ".pyc"})
    return [path]


def tree_hash(paths) -> dict:
    """``{file: sha256}`` for every file of ``paths`` (folders expanded, caches skipped);
    a missing path maps to ``"missing"``."""
    out = {}
    for p in map(Path, paths):
        if not p.exists():
            out[str(p)] = "missing"
            continue
        for f in _files(p):
            out[str(f)] = file_hash(f)
    return out


def source_hash() -> str:
    """One hash of hydrolab's ``*.py`` source (a code change recomputes every step)."""
    h = hashlib.sha256()
    for f in sorted(_SOURCE.rglob("*.py")):
        h.update(str(f.relative_to(_SOURCE)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def step_key(command, input_hashes: dict, extra: str = "") -> str:
    """The key of a step: command line, input hashes, hydrolab source and ``extra``."""
    h = hashlib.sha256()
    h.update(json.dumps([list(map(str, command)), sorted(input_hashes.items()), source_hash(),
                         extra]).encode())
    return h.hexdigest()


def read_ledger(path) -> dict:
    """The ledger (``{}`` when absent or unreadable: then every step runs)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def run_step(ledger_path, name, command, *, inputs=(), outputs=(), force=False,
             progress=print) -> dict:
    """Run ``command`` unless its key and outputs match the ledger's last run.

    Returns
    -------
    dict
        The ledger entry: ``key``, ``inputs`` (file -> sha256), ``outputs``, ``seconds`` (of
        the last real run), ``skipped`` (True when reused), ``ran_at``.

    Raises
    ------
    subprocess.CalledProcessError
        If the command fails (the ledger entry is removed, so the step runs next time).
    """
    ledger = read_ledger(ledger_path)
    ins = tree_hash(inputs)
    key = step_key(command, ins)
    old = ledger.get(name)
    if (not force and old and old.get("key") == key
            and all(Path(o).exists() for o in outputs)):
        entry = {**old, "skipped": True}
        progress(f"step {name}: inputs unchanged (key {key[:12]}), reusing its outputs "
                 f"({old.get('seconds')} s last run)")
    else:
        progress(f"step {name}: running")
        t0 = time.perf_counter()
        try:
            subprocess.run(list(map(str, command)), check=True)
        except BaseException:
            ledger.pop(name, None)
            write_text_atomic(ledger_path, json.dumps(ledger, indent=2) + "\n")
            raise
        entry = {"key": key, "command": list(map(str, command)), "inputs": ins,
                 "outputs": list(map(str, outputs)),
                 "seconds": round(time.perf_counter() - t0, 2),
                 "ran_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "skipped": False}
    ledger = read_ledger(ledger_path)   # re-read: another step may have written meanwhile
    ledger[name] = entry
    Path(ledger_path).parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(ledger_path, json.dumps(ledger, indent=2) + "\n")
    return entry


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--" not in argv:
        print("steps: expected '-- COMMAND ...' after the options", file=sys.stderr)
        return 2
    cut = argv.index("--")
    ap = argparse.ArgumentParser(prog="python -m hydrolab.report.steps")
    ap.add_argument("ledger", help="the ledger file (reports/steps.json)")
    ap.add_argument("name", help="step name")
    ap.add_argument("--in", dest="inputs", nargs="*", default=[], help="input files/folders")
    ap.add_argument("--out", dest="outputs", nargs="*", default=[], help="output files")
    ap.add_argument("--force", action="store_true", help="run even if the inputs are unchanged")
    args = ap.parse_args(argv[:cut])
    command = argv[cut + 1:]
    if not command:
        print("steps: no command after '--'", file=sys.stderr)
        return 2
    try:
        run_step(args.ledger, args.name, command, inputs=args.inputs, outputs=args.outputs,
                 force=args.force)
    except subprocess.CalledProcessError as exc:
        return exc.returncode or 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
