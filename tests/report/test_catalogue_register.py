"""The thesis's figure/table index and the records a notebook declares to the report."""

from __future__ import annotations

import pytest

from hydrolab.errors import ParameterError
from hydrolab.report import catalogue, register

# docs/model.md §13, written out independently of catalogue.ITEMS
EXPECTED = ([f"Fig. {n}" for n in (2, *range(9, 15), 20, *range(26, 31), *range(32, 40),
                                   *range(41, 46))] + [f"Table {n}" for n in range(1, 12)])


def test_catalogue_is_the_thesis_index():
    assert catalogue.required_ids() == EXPECTED
    assert len(set(catalogue.required_ids())) == len(EXPECTED)


@pytest.mark.parametrize("raw, norm, anchor", [("fig 2", "Fig. 2", "fig-2"),
                                                ("Figure 45", "Fig. 45", "fig-45"),
                                                ("TABLE. 9", "Table 9", "table-9")])
def test_ids_normalise(raw, norm, anchor):
    assert catalogue.normalize_id(raw) == norm
    assert catalogue.anchor(raw) == anchor


@pytest.mark.parametrize("bad", ["Fig.", "Figure two", "Eq. 3", ""])
def test_bad_id(bad):
    with pytest.raises(ParameterError, match="expected 'Fig. N' or 'Table N'"):
        catalogue.normalize_id(bad)


@pytest.fixture
def published(monkeypatch):
    out = []
    monkeypatch.setattr(register, "_publish", lambda data, rec: out.append((data, rec)))
    return out


def test_figure_record_and_output(published):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 1))
    fig.add_subplot().plot([0, 1], [0, 1])
    register.figure("fig 2", fig, caption="three cases", data="data/x.csv",
                          synthetic=True, thesis="210 kg", ours="210 kg", seed=3)
    data, rec = published[0]
    assert rec["id"] == "Fig. 2" and rec["anchor"] == "fig-2"
    assert rec["title"].startswith("Verification of identified model")
    assert "id='fig-2'" in data["text/html"] and "(synthetic); seed 3" in data["text/html"]
    assert "Thesis: 210 kg · ours: 210 kg" in data["text/html"]
    assert data["image/png"] and data["image/png"] in data["text/html"]


def test_table_record(published):
    register.table("Table 1", [["A1", "8e-4"]] * 6, header=["symbol", "value"],
                   caption="specs", data="ServoParams()", synthetic=False)
    rec = published[0][1]
    assert rec["n_rows"] == 6 and len(rec["rows"]) == 4   # the thumbnail keeps 4 rows
    assert "(not synthetic)" in published[0][0]["text/html"]
    with pytest.raises(ParameterError, match="every row must have 2 cells"):
        register.table("Table 1", [["A1"]], header=["a", "b"], caption="c", data="d",
                       synthetic=False)


def test_claim_verdicts(published):
    register.claim("x", "exact tracking", measured="0.1 µm", verdict="confirmed",
                   where="fig 44")
    rec = published[0][1]
    assert rec["where"] == "Fig. 44" and rec["anchor"] == "claim-x"
    with pytest.raises(ParameterError, match="needs a reason"):
        register.claim("x", "s", measured="m", verdict="contradicted")
    with pytest.raises(ParameterError, match="verdict must be one of"):
        register.claim("x", "s", measured="m", verdict="plausible")
    with pytest.raises(ParameterError, match="synthetic must be True or False"):
        register.table("Table 1", [], header=["a"], caption="c", data="d", synthetic="yes")
