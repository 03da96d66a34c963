"""StudyResult: summary, save and load (JSON) round-trip; a damaged file is named."""

from __future__ import annotations

from pathlib import Path

import pytest

from hydrolab.errors import DataError
from hydrolab.ident.study import StudyResult


def _result(tmp_path):
    return StudyResult(out_dir=tmp_path, paths={"case1": tmp_path / "case1.nc",
                                                "joint": tmp_path / "joint.nc"},
                       ran=("joint",), skipped=("case1",), failed={})


def test_save_load_round_trip(tmp_path):
    res = _result(tmp_path)
    path = tmp_path / "study.json"
    res.save(path)
    back = StudyResult.load(path)
    assert back == res and isinstance(back.paths["joint"], Path)
    assert back.summary() == res.summary() and "1 ran, 1 reused, 0 failed" in back.summary()
    back.save(tmp_path / "again.json")
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()


def test_failed_task_survives_the_round_trip(tmp_path):
    res = StudyResult(out_dir=tmp_path, paths={"a": tmp_path / "a.nc"}, ran=("a",),
                      skipped=(), failed={"a": "diverged"})
    res.save(tmp_path / "s.json")
    back = StudyResult.load(tmp_path / "s.json")
    assert not back.success and back.failed == {"a": "diverged"}


@pytest.mark.parametrize(("text", "match"), [
    ("{", r"s\.json.*invalid JSON"),
    ('{"format": 2}', r"s\.json.*not a hydrolab study result"),
    ('{"format": 1, "out_dir": "."}', r"s\.json.*not a hydrolab study result"),
])
def test_bad_file_is_named(tmp_path, text, match):
    (tmp_path / "s.json").write_text(text)
    with pytest.raises(DataError, match=match):
        StudyResult.load(tmp_path / "s.json")
