"""make reproduce's step ledger: a step whose inputs did not change is not recomputed."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hydrolab.report.steps import main, read_ledger, run_step


def _cmd(out):
    # appends one line per real run, so the number of lines counts the runs
    return [sys.executable, "-c", f"open({str(out)!r}, 'a').write('run\\n')"]


def test_skips_unchanged_reruns_changed(tmp_path):
    ledger, src, out = tmp_path / "steps.json", tmp_path / "in.csv", tmp_path / "out.txt"
    src.write_text("a\n")
    e1 = run_step(ledger, "s", _cmd(out), inputs=[src], outputs=[out], progress=lambda s: None)
    e2 = run_step(ledger, "s", _cmd(out), inputs=[src], outputs=[out], progress=lambda s: None)
    assert not e1["skipped"] and e2["skipped"] and e2["key"] == e1["key"]
    assert out.read_text().count("run") == 1
    src.write_text("b\n")                                   # changed input -> runs
    e3 = run_step(ledger, "s", _cmd(out), inputs=[src], outputs=[out], progress=lambda s: None)
    assert not e3["skipped"] and e3["key"] != e1["key"] and out.read_text().count("run") == 2
    out.unlink()                                            # missing output -> runs
    assert not run_step(ledger, "s", _cmd(out), inputs=[src], outputs=[out],
                        progress=lambda s: None)["skipped"]
    led = read_ledger(ledger)
    assert led["s"]["inputs"][str(src)] and led["s"]["seconds"] >= 0


def test_failed_step_is_forgotten(tmp_path):
    ledger = tmp_path / "steps.json"
    ledger.write_text(json.dumps({"s": {"key": "x"}}))
    with pytest.raises(subprocess.CalledProcessError):
        run_step(ledger, "s", [sys.executable, "-c", "raise SystemExit(3)"],
                 progress=lambda s: None)
    assert "s" not in read_ledger(ledger)


def test_command_line(tmp_path, capsys):
    out = tmp_path / "o.txt"
    args = [str(tmp_path / "steps.json"), "s", "--out", str(out), "--", *_cmd(out)]
    assert main(args) == 0 and main(args) == 0
    assert out.read_text().count("run") == 1
    assert "inputs unchanged" in capsys.readouterr().out
    assert main([str(tmp_path / "steps.json"), "s"]) == 2
