"""ServoParams: thesis values, validation, vectors, TOML files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydrolab.errors import DataError, ParameterError
from hydrolab.plant.params import PARAM_NAMES, ServoParams, check_names, default_bounds


def test_thesis_values_and_canonical_names():
    p = ServoParams()
    assert PARAM_NAMES == tuple(
        "A1 A2 L m ps pt v01 v02 a1 a2 a3 Emax pmax cs Fc Fs k kv l1 l2 l3 l4 Li us1 us2 us3 "
        "us4 vs zeta sigma0 sigma1 wn".split())
    assert (p.A1, p.m, p.ps, p.cs, p.sigma0, p.wn, p.us2) == (8.04e-4, 210, 14e6, 3.021e-8,
                                                               1521, 481.3, -0.6993)
    # docs/model.md §2.2 item 8 [CHECKED]: β(14 MPa) ≈ 7.9e8 Pa, β(0) ≈ 1.5e8 Pa with log10
    assert p.bulk_modulus(14e6) == pytest.approx(7.9e8, rel=0.01)
    assert p.bulk_modulus(0.0) == pytest.approx(1.48e8, rel=0.01)


@pytest.mark.parametrize("change, needle", [
    ({"A1": -1.0}, "A1 must be > 0"), ({"zeta": 0.0}, "zeta must be > 0"),
    ({"Li": -1e-12}, "Li must be >= 0"), ({"ps": 1e5}, "must exceed tank"),
    ({"a3": 0.9}, "a3 must be > 1"), ({"cs": float("nan")}, "finite"), ({"m": "heavy"}, "number"),
])
def test_validation(change, needle):
    with pytest.raises(ParameterError, match=needle):
        dataclasses.replace(ServoParams(), **change)


def test_vectors_and_names():
    p = ServoParams()
    v = p.to_vector(["cs", "k"])
    np.testing.assert_array_equal(v, [p.cs, p.k])
    q = ServoParams.from_vector([1e-8, 0.9], ["cs", "k"])
    assert q.cs == 1e-8 and q.k == 0.9 and q.m == p.m
    assert ServoParams.from_vector(p.to_vector()) == p
    with pytest.raises(ParameterError, match="unknown parameter"):
        check_names("cs,bogus")
    with pytest.raises(ParameterError, match="repeat"):
        check_names(["cs", "cs"])
    with pytest.raises(ParameterError, match="unknown parameter"):
        p.replace(bogus=1)
    b = default_bounds(["cs", "us2", "zeta"])
    assert b["cs"][0] < p.cs < b["cs"][1] and b["us2"] == (-10.0, 10.0)


def test_toml_round_trip(tmp_path):
    p = ServoParams(cs=2.5e-8, m=238.0)
    p.save(tmp_path / "p.toml", header="test")
    assert ServoParams.load(tmp_path / "p.toml") == p
    (tmp_path / "partial.toml").write_text("[params]\ncs = 1e-8\n")
    assert ServoParams.load(tmp_path / "partial.toml") == ServoParams(cs=1e-8)


@pytest.mark.parametrize("text, needle", [
    ("cs = 1e-8\n", "expected a [params] table"),
    ("[params]\ncs = 'big'\n", "must be a number"),
    ("[params]\ncs = \n", "not valid TOML"),
    ("[params]\nzeta = -1\n", "zeta must be > 0"),
])
def test_bad_toml(tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(DataError, match=needle.replace("[", r"\[")):
        ServoParams.load(path)
    with pytest.raises(DataError, match="not found"):
        ServoParams.load(tmp_path / "none.toml")
