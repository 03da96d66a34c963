"""Priors: defaults, TOML files, and one clear error per bad input."""

from __future__ import annotations

import math

import pytest

from hydrolab.errors import DataError, ParameterError
from hydrolab.ident import load_priors, make_priors
from hydrolab.plant.params import ServoParams, default_bounds


def test_defaults_are_the_documented_bounds_around_base():
    base = ServoParams().replace(cs=4e-8)
    p = make_priors("cs,zeta,Li", base=base)
    assert p.names == ("cs", "zeta", "Li")
    assert p.start == (4e-8, base.zeta, base.Li)
    assert (p.lower[0], p.upper[0]) == default_bounds(["cs"], base=base)["cs"]
    assert all(math.isinf(s) for s in p.sd) and p.transform == ("auto",) * 3


@pytest.mark.parametrize("kwargs, match", [
    (dict(free="cs,foo"), r"unknown parameter name\(s\) \['foo'\]"),
    (dict(free="cs,m"), "m cannot be free"),
    (dict(free="cs", bounds={"cs": (1e-7, 1e-8)}), r"bounds of 'cs': lower \(1e-07\) must be"),
    (dict(free="cs", bounds={"cs": (1e-8, 1e-8)}), "must be < upper"),
    (dict(free="cs", gaussian={"cs": (1e-6, 1e-9)}), "mean 1e-06 lies outside its bounds"),
    (dict(free="cs", gaussian={"cs": (3e-8, 0.0)}), "sd must be > 0"),
    (dict(free="cs", start={"cs": 1.0}), "start of 'cs' = 1 is outside its bounds"),
    (dict(free="cs", bounds={"zeta": (0.1, 1.0)}), "zeta, which is not free"),
    (dict(free="us1", transform={"us1": "log"}), "needs lower >= 0"),
])
def test_bad_priors_give_one_clear_error(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        make_priors(**kwargs)


def test_toml_file(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('free = ["cs", "k"]\n[fixed]\nFc = 80.0\n[bounds]\ncs = [1e-8, 1e-7]\n'
                 '[gaussian]\nk = [1.0, 0.05]\n')
    p = load_priors(f)
    assert p.names == ("cs", "k") and p.base.Fc == 80.0
    assert (p.lower[0], p.upper[0]) == (1e-8, 1e-7)
    assert (p.mean[1], p.sd[1]) == (1.0, 0.05)
    # --free overrides the file's list
    assert load_priors(f, free=["cs"]).names == ("cs",)


@pytest.mark.parametrize("text, match", [
    ("[bounds]\ncs = [1e-7, 1e-8]\n", r"p.toml, line 2: bounds of 'cs'"),
    ("[bounds]\nfoo = [1, 2]\n", r"line 2: \[bounds\]: unknown parameter 'foo'"),
    ("[gaussian]\ncs = [1.0, 1.0]\n", "mean 1 lies outside its bounds"),
    ("[bonds]\ncs = 1\n", "unknown entry 'bonds'"),
    ("[bounds\n", "not valid TOML"),
])
def test_bad_toml_names_file_and_line(tmp_path, text, match):
    f = tmp_path / "p.toml"
    f.write_text(text)
    with pytest.raises(DataError, match=match):
        load_priors(f, free=["cs"])
