"""ModelOptions as recorded in artefacts: one JSON form, read back, compared, loaded from the
[options] table of a parameter file (bad files as one DataError naming the file)."""

from __future__ import annotations

import json

import pytest

from hydrolab.errors import DataError, ParameterError
from hydrolab.plant.options import (
    DP_LAM_PRINTED,
    DP_LAM_WIDE,
    ModelOptions,
    load_options,
    recorded_mismatch,
)


def test_default_is_the_printed_law_band():
    assert ModelOptions().dp_lam == DP_LAM_PRINTED == 1.0e3 and DP_LAM_WIDE == 5.0e4


def test_json_round_trip_and_the_test_bed_form():
    o = ModelOptions(leakage="four-edge", dp_lam=DP_LAM_WIDE, p2_sign="printed")
    text = o.to_json()
    assert json.loads(text) == {"leakage": "four-edge", "leak_width": 10.0, "dp_lam": 50000.0,
                                "p2_sign": "printed"}
    assert ModelOptions.from_meta({"model_options": text}) == o
    assert ModelOptions.from_meta({}) is None


@pytest.mark.parametrize("text, match", [
    ("{not json", "not a valid set of model options"),
    ('{"dp_lam": -1}', "dp_lam must be a finite number > 0"),
    ('{"orifice": "x"}', "unknown model option 'orifice'"),
    ('[1, 2]', "must be a table"),
])
def test_bad_recorded_options(text, match):
    with pytest.raises(DataError, match=match) as exc:
        ModelOptions.from_meta({"model_options": text}, "run.csv")
    assert "run.csv" in str(exc.value)


def test_mismatch_warning_names_file_and_option():
    meta = {"model_options": ModelOptions(dp_lam=DP_LAM_WIDE).to_json()}
    msg = recorded_mismatch(meta, ModelOptions(), "data/x.csv")
    assert msg.startswith("warning: data/x.csv:") and "dp_lam = 50000.0 vs 1000.0" in msg
    assert "leakage" not in msg
    assert recorded_mismatch(meta, ModelOptions(dp_lam=DP_LAM_WIDE), "x") is None
    assert recorded_mismatch({}, ModelOptions(), "x") is None


def test_options_table_of_a_parameter_file(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('[params]\nm = 238.0\n\n[options]\ndp_lam = 50000.0\nleakage = "four-edge"\n')
    assert load_options(f) == ModelOptions(dp_lam=50000.0, leakage="four-edge")
    g = tmp_path / "q.toml"
    g.write_text("[params]\nm = 238.0\n")
    assert load_options(g) == ModelOptions()
    assert ModelOptions().replace(dp_lam=None, leakage="four-edge").leakage == "four-edge"


@pytest.mark.parametrize("body, match", [
    ('[options]\nwidth = 3.0\n', "unknown model option 'width'"),
    ('[options]\nleakage = "six-edge"\n', "leakage must be one of"),
    ("[options\n", "not valid TOML"),
])
def test_bad_options_table(tmp_path, body, match):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    with pytest.raises(DataError, match=match) as exc:
        load_options(f)
    assert str(f) in str(exc.value)


def test_binary_parameter_file(tmp_path):
    f = tmp_path / "bin.toml"
    f.write_bytes(b"\xff\xfe\x00\x81binary")
    with pytest.raises(DataError, match="expected a TOML parameter file"):
        load_options(f)


def test_from_dict_rejects_non_tables():
    with pytest.raises(ParameterError):
        ModelOptions.from_dict(3)
