"""Tests of hydrolab.io.logs: the experiment-log contract of DESIGN.md, known answers first."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hydrolab.errors import DataError, ParameterError
from hydrolab.io.logs import (
    LOG_FORMAT_VERSION,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    REQUIRED_META,
    ExperimentLog,
    read_csv_log,
    read_log,
    read_mat_log,
    write_log,
)

META = {
    "hydrolab-log": "1",
    "mass_kg": "210",
    "supply_pressure_pa": "11000000",
    "tank_pressure_pa": "100000",
    "sample_rate_hz": "1000",
    "source": "rig A, run 3",
}
HEADER = list(REQUIRED_COLUMNS)
#: In the canonical file below, line 1-6 are metadata, line 7 the header, sample k on line 8 + k.
HEADER_LINE = 7


def row_line(k: int) -> int:
    return HEADER_LINE + 1 + k


def sample_row(k: int) -> list[str]:
    """Row k of the canonical file, as text: exactly representable known values."""
    return [
        repr(k / 1000),           # t (s)
        repr(0.5 * (k % 3)),      # u (V)
        repr(0.25 * (k % 3)),     # us (V)
        repr(0.5 + k / 1024),     # xp (m)
        f"{3000000 + 100 * k}",   # p1
        f"{3500000 - 50 * k}",    # p2
        "11000000",               # ps
        "100000",                 # pt
    ]


def make_text(n: int = 10, meta=None, header=None, rows=None) -> str:
    meta = META if meta is None else meta
    lines = [f"# {key}: {value}" for key, value in meta.items()]
    lines.append(",".join(HEADER if header is None else header))
    rows = [sample_row(k) for k in range(n)] if rows is None else rows
    lines.extend(",".join(row) for row in rows)
    return "\n".join(lines) + "\n"


def write(tmp_path, text: str, name: str = "log.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def columns(n: int = 10) -> dict:
    k = np.arange(n)
    return {
        "t": k / 1000, "u": 0.5 * (k % 3), "us": 0.25 * (k % 3), "xp": 0.5 + k / 1024,
        "p1": 3e6 + 100.0 * k, "p2": 3.5e6 - 50.0 * k, "ps": np.full(n, 11e6),
        "pt": np.full(n, 1e5),
    }


NUMERIC_META = {"mass_kg": 210.0, "supply_pressure_pa": 11e6, "tank_pressure_pa": 1e5,
                "sample_rate_hz": 1000.0, "source": "synthetic: unit test"}


def rejection(tmp_path, text: str, *, line, column, contains=()):
    """Read ``text``; expect a DataError at ``line``/``column`` with an exact location prefix."""
    path = write(tmp_path, text)
    with pytest.raises(DataError) as info:
        read_log(path)
    err = info.value
    assert err.path == str(path)
    assert err.line == line
    assert err.column == column
    where = [str(path)] + ([f"line {line}"] if line is not None else []) + (
        [f"column {column}"] if column is not None else [])
    assert str(err).startswith(", ".join(where) + ": "), str(err)
    for fragment in contains:
        assert fragment in str(err), str(err)
    return err


# ---------------------------------------------------------------------------------------------
# Reading known files
# ---------------------------------------------------------------------------------------------


def test_constants():
    assert LOG_FORMAT_VERSION == 1
    assert REQUIRED_COLUMNS == ("t", "u", "us", "xp", "p1", "p2", "ps", "pt")
    assert OPTIONAL_COLUMNS == ("xref", "F", "vp")
    assert REQUIRED_META == ("hydrolab-log", "mass_kg", "supply_pressure_pa",
                             "tank_pressure_pa", "sample_rate_hz", "source")


def test_read_known_file(tmp_path):
    path = write(tmp_path, make_text(10))
    log = read_log(path)
    assert log.path == str(path)
    assert log.columns == REQUIRED_COLUMNS
    assert log.n == 10
    for name, expected in columns(10).items():
        np.testing.assert_array_equal(log[name], expected)
        assert log[name].dtype == np.float64
        assert not log[name].flags.writeable
    np.testing.assert_array_equal(log.t, np.arange(10) / 1000)
    np.testing.assert_array_equal(log.p1, 3e6 + 100.0 * np.arange(10))
    for prop in REQUIRED_COLUMNS:
        assert getattr(log, prop) is log[prop]
    assert dict(log.meta) == META
    assert list(log.meta) == list(META)
    assert log.mass == 210.0
    assert log.supply_pressure == 11e6
    assert log.tank_pressure == 1e5
    assert log.sample_rate == 1000.0
    assert log.dt == pytest.approx(1e-3, rel=1e-12)
    assert log.source == "rig A, run 3"
    assert not log.is_synthetic
    assert read_csv_log(path) == log


def test_read_tolerates_bom_crlf_comments_blank_lines_and_spaces(tmp_path):
    lines = make_text(5).splitlines()
    lines.insert(0, "# exported by the rig PC")       # comment: no ': '
    lines.insert(3, "")
    lines.insert(4, "#no colon here")
    header = lines.index(",".join(HEADER))
    lines[header] = " t , u,us ,xp,p1,p2,ps,pt "
    lines.insert(header + 2, "   ")
    lines.insert(header + 3, "# a comment between rows")
    lines.append("")
    text = "\ufeff" + "\r\n".join(lines) + "\r\n"
    path = tmp_path / "log.txt"
    path.write_bytes(text.encode("utf-8"))
    log = read_log(path)
    assert log.columns == REQUIRED_COLUMNS
    np.testing.assert_array_equal(log.t, np.arange(5) / 1000)
    assert dict(log.meta) == META


def test_meta_split_at_first_colon_space(tmp_path):
    meta = dict(META, source="bench: 2015-03-02 10:11: second run", note="a#b, c")
    log = read_log(write(tmp_path, make_text(4, meta=meta)))
    assert log.source == "bench: 2015-03-02 10:11: second run"
    assert log.meta["note"] == "a#b, c"


def test_extra_and_optional_columns_are_kept(tmp_path):
    header = HEADER + ["F", "my_signal"]
    rows = [sample_row(k) + [f"{-2.5 * k:g}", f"{k}e-3"] for k in range(6)]
    log = read_log(write(tmp_path, make_text(header=header, rows=rows)))
    assert log.columns == tuple(header)
    np.testing.assert_array_equal(log["F"], -2.5 * np.arange(6))
    np.testing.assert_array_equal(log.get("my_signal"), np.arange(6) * 1e-3)
    assert log.has("F") and "F" in log
    assert not log.has("vp") and log.get("vp") is None
    assert log.get("vp", 7) == 7


def test_is_synthetic(tmp_path):
    log = read_log(write(tmp_path, make_text(4, meta=dict(META, source="synthetic (seed 1)"))))
    assert log.is_synthetic


# ---------------------------------------------------------------------------------------------
# Rejections: file, line, column named exactly
# ---------------------------------------------------------------------------------------------


def corrupt(k: int, column: str, value: str, n: int = 10) -> str:
    rows = [sample_row(i) for i in range(n)]
    rows[k][HEADER.index(column)] = value
    return make_text(rows=rows)


def test_missing_column(tmp_path):
    header = [c for c in HEADER if c != "xp"]
    rows = [[v for c, v in zip(HEADER, sample_row(k), strict=True) if c != "xp"]
            for k in range(5)]
    rejection(tmp_path, make_text(header=header, rows=rows), line=HEADER_LINE, column="xp",
              contains=("missing required column 'xp'", "columns found: t, u, us, p1, p2, ps, pt"))


def test_duplicate_column(tmp_path):
    header = HEADER + ["p1"]
    rows = [sample_row(k) + ["1"] for k in range(5)]
    rejection(tmp_path, make_text(header=header, rows=rows), line=HEADER_LINE, column="p1",
              contains=("duplicate column 'p1' (positions 5 and 9)",))


def test_wrong_number_of_cells(tmp_path):
    rows = [sample_row(k) for k in range(10)]
    rows[3] = rows[3][:-1]
    rejection(tmp_path, make_text(rows=rows), line=row_line(3), column=None,
              contains=("row has 7 cells, expected 8", "header on line 7"))


def test_non_numeric_cell_is_quoted(tmp_path):
    rejection(tmp_path, corrupt(4, "u", "1.2V"), line=row_line(4), column="u",
              contains=("non-numeric cell '1.2V'",))


def test_empty_cell(tmp_path):
    rejection(tmp_path, corrupt(2, "p2", " "), line=row_line(2), column="p2",
              contains=("empty cell",))


def test_non_numeric_found_deep_in_a_large_file(tmp_path):
    n = 100_000
    k = np.arange(n)
    body = np.column_stack([k / 1000, np.zeros(n), np.zeros(n), np.full(n, 0.5),
                            np.full(n, 3e6), np.full(n, 3e6), np.full(n, 11e6), np.full(n, 1e5)])
    lines = make_text(0).splitlines() + [",".join(f"{v:.10g}" for v in row) for row in body]
    lines[row_line(87_654) - 1] = lines[row_line(87_654) - 1].replace(",3000000,", ",3e6x,", 1)
    rejection(tmp_path, "\n".join(lines) + "\n", line=row_line(87_654), column="p1",
              contains=("'3e6x'",))


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-inf"])
def test_non_finite(tmp_path, value):
    rejection(tmp_path, corrupt(5, "us", value), line=row_line(5), column="us",
              contains=("is not finite",))


def test_first_non_finite_in_file_order(tmp_path):
    rows = [sample_row(k) for k in range(10)]
    rows[6][HEADER.index("t")] = "nan"
    rows[5][HEADER.index("pt")] = "inf"
    rejection(tmp_path, make_text(rows=rows), line=row_line(5), column="pt")


def test_time_not_increasing(tmp_path):
    rejection(tmp_path, corrupt(6, "t", "0.005"), line=row_line(6), column="t",
              contains=("not strictly increasing", f"(line {row_line(5)})"))


def test_uneven_sampling(tmp_path):
    # t[4] = 0.00402: the step 3 -> 4 is 2 % long (the step 4 -> 5 too short).
    rejection(tmp_path, corrupt(4, "t", "0.00402"), line=row_line(4), column="t",
              contains=("uneven sampling", "median step is 0.001 s", "1 %"))


def test_jitter_within_one_percent_is_accepted(tmp_path):
    log = read_log(write(tmp_path, corrupt(4, "t", "0.004005")))
    assert log.t[4] == 0.004005


@pytest.mark.parametrize("column", ["p1", "p2", "ps", "pt"])
def test_negative_pressure(tmp_path, column):
    err = rejection(tmp_path, corrupt(3, column, "-5000"), line=row_line(3), column=column,
                    contains=(f"negative absolute pressure {column} = -5000 Pa",))
    if column != "ps":
        assert "gauge" in str(err)


@pytest.mark.parametrize("column", ["p1", "p2", "ps", "pt"])
def test_pressure_above_50_mpa(tmp_path, column):
    rejection(tmp_path, corrupt(7, column, "5.1e7"), line=row_line(7), column=column,
              contains=("above the 50 MPa limit",))


def test_supply_pressure_below_half_mpa(tmp_path):
    err = rejection(tmp_path, corrupt(2, "ps", "400000"), line=row_line(2), column="ps",
                    contains=("supply pressure ps = 400000 Pa is below the 0.5 MPa minimum",))
    assert "looks like" not in str(err)  # median ps is 11 MPa: the file is in Pa


@pytest.mark.parametrize(("scale", "unit"), [
    (1e-6, "MPa"), (1e-5, "bar"), (1 / 6894.757293168361, "psi"), (1e-3, "kPa"),
])
def test_unit_hint(tmp_path, scale, unit):
    rows = []
    for k in range(10):
        row = sample_row(k)
        for j in range(4, 8):
            row[j] = f"{float(row[j]) * scale:.6g}"
        rows.append(row)
    err = rejection(tmp_path, make_text(rows=rows), line=row_line(0), column="ps",
                    contains=("below the 0.5 MPa minimum", f"looks like it is in {unit}"))
    assert f"multiply {unit} by" in str(err)


def test_command_out_of_range(tmp_path):
    rejection(tmp_path, corrupt(8, "u", "-10.6"), line=row_line(8), column="u",
              contains=("valve command u = -10.6 V is outside +-10.5 V",))
    log = read_log(write(tmp_path, corrupt(8, "u", "-10.5")))
    assert log.u[8] == -10.5


def test_command_in_millivolts_hint(tmp_path):
    rows = [sample_row(k) for k in range(10)]
    for row in rows:
        row[1] = f"{float(row[1]) * 1000:g}"
    rejection(tmp_path, make_text(rows=rows), line=row_line(1), column="u",
              contains=("looks like millivolts",))


def test_earliest_range_violation_wins(tmp_path):
    rows = [sample_row(k) for k in range(10)]
    rows[6][HEADER.index("p1")] = "-1"
    rows[4][HEADER.index("u")] = "11"
    rejection(tmp_path, make_text(rows=rows), line=row_line(4), column="u")


def test_fewer_than_two_samples(tmp_path):
    rejection(tmp_path, make_text(1), line=HEADER_LINE, column=None,
              contains=("at least 2 samples, found 1",))
    rejection(tmp_path, make_text(0), line=HEADER_LINE, column=None,
              contains=("found 0",))


def test_missing_metadata(tmp_path):
    meta = {k: v for k, v in META.items() if k != "mass_kg"}
    rejection(tmp_path, make_text(meta=meta), line=None, column=None,
              contains=("missing required metadata key 'mass_kg'", "'# mass_kg: VALUE'"))


@pytest.mark.parametrize(("key", "value", "line"), [
    ("mass_kg", "heavy", 2), ("mass_kg", "-210", 2), ("mass_kg", "nan", 2),
    ("supply_pressure_pa", "0", 3), ("tank_pressure_pa", "inf", 4), ("sample_rate_hz", "", 5),
])
def test_bad_metadata_number(tmp_path, key, value, line):
    meta = dict(META, **{key: value})
    rejection(tmp_path, make_text(meta=meta), line=line, column=None,
              contains=(f"metadata {key} = {value!r} is not a positive finite number",))


def test_sample_rate_must_match_time(tmp_path):
    rejection(tmp_path, make_text(meta=dict(META, sample_rate_hz="1020")), line=5, column=None,
              contains=("disagrees with the time column", "1000 Hz"))
    log = read_log(write(tmp_path, make_text(meta=dict(META, sample_rate_hz="1009"))))
    assert log.sample_rate == 1009.0


def test_supply_metadata_in_bar(tmp_path):
    rejection(tmp_path, make_text(meta=dict(META, supply_pressure_pa="110")), line=3,
              column=None, contains=("outside 0.5..50 MPa", "looks like it is in bar"))


def test_tank_not_below_supply(tmp_path):
    rejection(tmp_path, make_text(meta=dict(META, tank_pressure_pa="2e7")), line=4, column=None,
              contains=("not below supply_pressure_pa",))


@pytest.mark.parametrize("version", ["2", "0", "one", "1.5"])
def test_unsupported_version(tmp_path, version):
    rejection(tmp_path, make_text(meta=dict(META, **{"hydrolab-log": version})), line=1,
              column=None, contains=(f"unsupported hydrolab-log version {version!r}",
                                     "reads version 1"))


def test_repeated_metadata_key(tmp_path):
    lines = make_text().splitlines()
    lines.insert(6, "# mass_kg: 238")
    rejection(tmp_path, "\n".join(lines), line=7, column=None,
              contains=("'mass_kg' repeated: first on line 2, again on line 7",))


def test_metadata_after_header(tmp_path):
    lines = make_text().splitlines()
    lines.insert(9, "# operator: me")
    rejection(tmp_path, "\n".join(lines), line=10, column=None,
              contains=("metadata line after the header row",))


def test_no_header(tmp_path):
    text = "".join(f"# {k}: {v}\n" for k, v in META.items())
    rejection(tmp_path, text, line=None, column=None, contains=("no header row",))
    rows = "\n".join(",".join(sample_row(k)) for k in range(3))
    rejection(tmp_path, text + rows, line=HEADER_LINE, column=None,
              contains=("the header row is missing",))


def test_empty_column_name(tmp_path):
    rows = [sample_row(k) + ["1"] for k in range(3)]
    rejection(tmp_path, make_text(header=HEADER + [""], rows=rows), line=HEADER_LINE, column=9,
              contains=("empty column name",))


def test_not_utf8(tmp_path):
    path = tmp_path / "log.csv"
    text = make_text().replace("rig A", "rig \u00c5").encode("latin-1")
    path.write_bytes(text)
    with pytest.raises(DataError) as info:
        read_log(path)
    assert info.value.line == 6
    assert "not valid UTF-8" in str(info.value)


def test_missing_file_and_unsupported_suffix(tmp_path):
    path = tmp_path / "nope.csv"
    with pytest.raises(DataError, match="file not found") as info:
        read_log(path)
    assert str(path) in str(info.value)
    with pytest.raises(DataError, match="file not found"):
        read_mat_log(tmp_path / "nope.mat")
    other = write(tmp_path, make_text(), name="log.xlsx")
    with pytest.raises(DataError, match=r"unsupported log file type '\.xlsx'"):
        read_log(other)
    with pytest.raises(DataError, match="is a directory"):
        read_csv_log(tmp_path)


def test_data_error_is_value_error(tmp_path):
    with pytest.raises(ValueError):
        read_log(tmp_path / "nope.csv")


# ---------------------------------------------------------------------------------------------
# Writing and round trips
# ---------------------------------------------------------------------------------------------


def rounded(array, float_format="%.10g"):
    return np.array([float(float_format % v) for v in array])


def test_write_format_and_round_trip(tmp_path):
    rng = np.random.default_rng(7)
    cols = columns(200)
    cols["u"] = rng.uniform(-10, 10, 200)
    cols["p1"] = rng.uniform(1e5, 2e7, 200)
    cols["xref"] = rng.normal(0.5, 0.1, 200)
    log = ExperimentLog.from_arrays(meta=dict(NUMERIC_META, note="a: b, # c", empty=""), **cols)
    path = tmp_path / "out" / "log.csv"
    write_log(log, path)
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[:8] == [
        "# hydrolab-log: 1", "# mass_kg: 210.0", "# supply_pressure_pa: 11000000.0",
        "# tank_pressure_pa: 100000.0", "# sample_rate_hz: 1000.0",
        "# source: synthetic: unit test", "# note: a: b, # c", "# empty: ",
    ]
    assert lines[8] == "t,u,us,xp,p1,p2,ps,pt,xref"
    assert len(lines) == 9 + 200
    back = read_log(path)
    assert back.columns == log.columns
    assert dict(back.meta) == dict(log.meta) and list(back.meta) == list(log.meta)
    for name in log.columns:
        np.testing.assert_array_equal(back[name], rounded(log[name]))
    np.testing.assert_allclose(back.u, log.u, rtol=1e-9)
    assert list(tmp_path.joinpath("out").iterdir()) == [path]  # no temporary left behind


def test_write_exact_values_round_trip_exactly(tmp_path):
    log = ExperimentLog.from_arrays(meta=NUMERIC_META, **columns(50))
    path = tmp_path / "log.csv"
    write_log(log, path, float_format="%.17g")
    assert read_log(path) == log


def test_write_rejects_too_coarse_format_and_writes_nothing(tmp_path):
    log = ExperimentLog.from_arrays(meta=NUMERIC_META, **columns(2000))
    path = tmp_path / "log.csv"
    with pytest.raises(ParameterError, match="after rounding, time is not strictly increasing"):
        write_log(log, path, float_format="%.2g")
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fmt", ["%d,", "no format", "%s%s", "%.3f s"])
def test_write_rejects_bad_float_format(tmp_path, fmt):
    log = ExperimentLog.from_arrays(meta=NUMERIC_META, **columns(5))
    with pytest.raises(ParameterError, match="float_format"):
        write_log(log, tmp_path / "log.csv", float_format=fmt)


def test_write_rejects_mat_suffix_and_non_logs(tmp_path):
    log = ExperimentLog.from_arrays(meta=NUMERIC_META, **columns(5))
    with pytest.raises(ParameterError, match=r"\.mat"):
        write_log(log, tmp_path / "log.mat")
    with pytest.raises(ParameterError, match="ExperimentLog"):
        write_log(columns(5), tmp_path / "log.csv")


def test_failed_write_keeps_existing_file(tmp_path):
    path = write(tmp_path, make_text())
    before = path.read_bytes()
    log = ExperimentLog.from_arrays(meta=NUMERIC_META, **columns(2000))
    with pytest.raises(ParameterError):
        write_log(log, path, float_format="%.2g")
    assert path.read_bytes() == before


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    n=st.integers(2, 30),
    seed=st.integers(0, 2**32 - 1),
    mass=st.floats(1e-3, 1e5),
    rate=st.floats(1.0, 1e5),
    start=st.integers(-10**6, 10**6),
    extra=st.booleans(),
    note=st.text(st.characters(blacklist_categories=("Cs", "Cc", "Zl", "Zp")), max_size=20),
)
def test_round_trip_property(tmp_path, n, seed, mass, rate, start, extra, note):
    rng = np.random.default_rng(seed)
    cols = {
        # |t| * rate <= 1e6 keeps the time steps even at 10 significant digits
        "t": (start + np.arange(n)) / rate,
        "u": rng.uniform(-10.5, 10.5, n),
        "us": rng.uniform(-10, 10, n),
        "xp": rng.uniform(-1, 2, n),
        "p1": rng.uniform(0, 5e7, n),
        "p2": rng.uniform(0, 5e7, n),
        "ps": rng.uniform(5e5, 5e7, n),
        "pt": rng.uniform(0, 1e6, n),
    }
    if extra:
        cols["F"] = rng.normal(0, 1e4, n)
        cols["weird_1"] = rng.normal(0, 1e-12, n)
    meta = {"mass_kg": mass, "supply_pressure_pa": 11e6, "tank_pressure_pa": 1e5,
            "sample_rate_hz": rate, "source": "synthetic hypothesis", "note": note}
    log = ExperimentLog.from_arrays(meta=meta, **cols)
    path = tmp_path / "rt.csv"
    write_log(log, path)
    back = read_log(path)
    assert back.columns == log.columns
    assert dict(back.meta) == dict(log.meta)
    assert back.mass == mass and back.sample_rate == rate
    for name in log.columns:
        np.testing.assert_array_equal(back[name], rounded(log[name]))


def test_large_file_round_trip(tmp_path):
    # the read time of 100k rows (~0.2 s) is a benchmark figure, not a pass/fail criterion
    n = 100_000
    k = np.arange(n)
    cols = {"t": k * 1e-3, "u": np.sin(k * 1e-3), "us": np.cos(k * 1e-3), "xp": 0.5 + 1e-6 * k,
            "p1": 3e6 + k, "p2": 3e6 - k, "ps": np.full(n, 11e6), "pt": np.full(n, 1e5)}
    log = ExperimentLog.from_arrays(meta=NUMERIC_META, **cols)
    path = tmp_path / "big.csv"
    write_log(log, path)
    back = read_log(path)
    assert back.n == n
    np.testing.assert_array_equal(back.p1, cols["p1"])


# ---------------------------------------------------------------------------------------------
# The in-memory object
# ---------------------------------------------------------------------------------------------


def test_from_arrays_converts_meta_and_copies():
    cols = columns(5)
    meta = {"mass_kg": np.float64(210.5), "supply_pressure_pa": 11_000_000,
            "tank_pressure_pa": np.int64(100000), "sample_rate_hz": 1e3, "source": " x ",
            "ok": True}
    log = ExperimentLog.from_arrays(meta=meta, **cols)
    assert dict(log.meta) == {"hydrolab-log": "1", "mass_kg": "210.5",
                              "supply_pressure_pa": "11000000", "tank_pressure_pa": "100000",
                              "sample_rate_hz": "1000.0", "source": "x", "ok": "true"}
    cols["u"][0] = 3.0
    assert log.u[0] == 0.0
    with pytest.raises(ValueError):
        log.u[0] = 1.0
    with pytest.raises(TypeError):
        log.data["u"] = np.zeros(5)
    with pytest.raises(TypeError):
        log.meta["mass_kg"] = "1"
    with pytest.raises(AttributeError):
        log.path = "x"
    assert log.mass == 210.5 and log.is_synthetic is False


def test_constructor_validates():
    meta = dict(META)
    cols = columns(6)
    log = ExperimentLog(data=cols, meta=meta, path="p.csv")
    assert log.path == "p.csv"
    with pytest.raises(DataError, match="missing required column 'us'") as info:
        ExperimentLog(data={k: v for k, v in cols.items() if k != "us"}, meta=meta)
    assert info.value.column == "us" and info.value.line is None
    bad = dict(cols, u=np.array([0, 0, 12.0, 0, 0, 0]))
    with pytest.raises(DataError, match=r"outside \+-10\.5 V \(sample 2\)") as info:
        ExperimentLog(data=bad, meta=meta)
    assert info.value.column == "u"
    with pytest.raises(DataError, match="has 5 samples, expected 6"):
        ExperimentLog(data=dict(cols, p2=cols["p2"][:5]), meta=meta)
    with pytest.raises(DataError, match="one-dimensional"):
        ExperimentLog(data=dict(cols, p2=cols["p2"].reshape(2, 3)), meta=meta)
    with pytest.raises(DataError, match="not numeric"):
        ExperimentLog(data=dict(cols, F=np.array(list("abcdef"))), meta=meta)
    with pytest.raises(DataError, match="must be a str"):
        ExperimentLog(data=cols, meta=dict(meta, mass_kg=210.0))
    with pytest.raises(DataError, match="single line"):
        ExperimentLog(data=cols, meta=dict(meta, source="a\nb"))
    with pytest.raises(DataError, match="invalid metadata key"):
        ExperimentLog(data=cols, meta=dict(meta, **{"a: b": "1"}))
    with pytest.raises(DataError, match="invalid column name"):
        ExperimentLog(data=dict(cols, **{"a,b": cols["t"]}), meta=meta)
    with pytest.raises(DataError, match="at least 2 samples"):
        ExperimentLog(data={k: v[:1] for k, v in cols.items()}, meta=meta)


def test_with_meta():
    log = ExperimentLog.from_arrays(meta=dict(NUMERIC_META, note="x"), **columns(5))
    changed = log.with_meta(mass_kg=238.0, operator="me", note=None)
    assert changed.mass == 238.0
    assert list(changed.meta) == ["hydrolab-log", "mass_kg", "supply_pressure_pa",
                                  "tank_pressure_pa", "sample_rate_hz", "source", "operator"]
    assert log.mass == 210.0 and log.meta["note"] == "x"
    with pytest.raises(DataError, match="missing required metadata key 'source'"):
        log.with_meta(source=None)
    with pytest.raises(DataError, match="version '2'"):
        log.with_meta(**{"hydrolab-log": 2})


def test_slice():
    log = ExperimentLog.from_arrays(meta=NUMERIC_META, path="a.csv", **columns(10))
    part = log.slice(2, 7)
    assert part.n == 5 and part.path == "a.csv"
    np.testing.assert_array_equal(part.t, np.arange(2, 7) / 1000)
    np.testing.assert_array_equal(log.slice(-3, 10).xp, log.xp[7:])
    assert dict(part.meta) == dict(log.meta)
    with pytest.raises(DataError, match="leaves 1 samples"):
        log.slice(4, 5)
    with pytest.raises(DataError, match="leaves 0 samples"):
        log.slice(8, 3)


def test_access_equality_and_repr():
    log = ExperimentLog.from_arrays(meta=NUMERIC_META, **columns(5))
    with pytest.raises(KeyError, match="no column 'vp'"):
        log["vp"]
    other = ExperimentLog.from_arrays(meta=NUMERIC_META, path="elsewhere", **columns(5))
    assert log == other
    assert log != log.with_meta(note="x")
    assert log != ExperimentLog.from_arrays(meta=NUMERIC_META, **dict(columns(5), F=np.ones(5)))
    with pytest.raises(TypeError):
        hash(log)
    assert "n=5" in repr(log) and "synthetic: unit test" in repr(log)


def test_meta_float():
    log = ExperimentLog.from_arrays(meta=dict(NUMERIC_META, gain="2.5e-3", label="abc"),
                                    **columns(5))
    assert log.meta_float("gain") == 2.5e-3
    assert log.meta_float("absent") is None
    assert log.meta_float("absent", 4.0) == 4.0
    with pytest.raises(DataError, match="metadata label = 'abc' is not a finite number"):
        log.meta_float("label")


# ---------------------------------------------------------------------------------------------
# MATLAB files
# ---------------------------------------------------------------------------------------------


def mat_columns(n=20):
    cols = columns(n)
    cols["u"] = cols["u"].reshape(1, -1)   # a row vector
    cols["p1"] = cols["p1"].reshape(-1, 1)  # a column vector
    return cols


def test_read_mat_with_variables_and_struct(tmp_path):
    path = tmp_path / "run.mat"
    scipy.io.savemat(path, {
        **mat_columns(), "vp": np.linspace(0, 1, 20), "unrelated": np.arange(3.0),
        "mass_kg": 238.0, "hydrolab_log": 1.0,
        "meta": {"supply_pressure_pa": 12e6, "tank_pressure_pa": 1e5, "sample_rate_hz": 1000,
                 "source": "dSPACE rig", "operator": "RR"},
    })
    log = read_log(path)
    assert log.path == str(path)
    assert log.columns[:8] == REQUIRED_COLUMNS and "vp" in log.columns
    assert "unrelated" not in log.columns
    for name, expected in columns(20).items():
        np.testing.assert_array_equal(log[name], expected)
    assert dict(log.meta) == {"hydrolab-log": "1", "mass_kg": "238",
                              "supply_pressure_pa": "12000000", "tank_pressure_pa": "100000",
                              "sample_rate_hz": "1000", "source": "dSPACE rig", "operator": "RR"}
    assert log.mass == 238.0 and log.supply_pressure == 12e6


def test_read_mat_derives_missing_metadata(tmp_path):
    path = tmp_path / "bare.mat"
    cols = columns(20)
    cols["ps"] = np.full(20, 11.5e6)
    cols["pt"] = np.full(20, 2e5)
    scipy.io.savemat(path, {**cols, "mass_kg": 210.0, "extra": np.arange(20.0)})
    log = read_mat_log(path)
    assert dict(log.meta) == {"hydrolab-log": "1", "mass_kg": "210",
                              "supply_pressure_pa": "11500000", "tank_pressure_pa": "200000",
                              "sample_rate_hz": "1000", "source": "MATLAB file bare.mat",
                              "derived_meta": "sample_rate_hz, supply_pressure_pa, "
                                              "tank_pressure_pa"}
    np.testing.assert_array_equal(log["extra"], np.arange(20.0))


def test_read_mat_char_meta_and_v4(tmp_path):
    path = tmp_path / "v4.mat"
    meta = np.array(["hydrolab_log: 1", "mass_kg: 210", "source: old rig", "sample_rate_hz: 1000"])
    scipy.io.savemat(path, {**columns(8), "meta": meta}, format="4")
    log = read_log(path)
    assert log.mass == 210.0 and log.source == "old rig"
    assert list(log.meta)[0] == "hydrolab-log" and log.meta["hydrolab-log"] == "1"
    assert log.meta["derived_meta"] == "supply_pressure_pa, tank_pressure_pa"


def test_mat_round_trip_to_csv(tmp_path):
    path = tmp_path / "a.mat"
    scipy.io.savemat(path, {**columns(10), "meta": {k.replace("-", "_"): v
                                                     for k, v in META.items()}})
    log = read_log(path)
    assert dict(log.meta) == META
    write_log(log, tmp_path / "a.csv")
    assert read_log(tmp_path / "a.csv") == log


def test_mat_rejections(tmp_path):
    path = tmp_path / "bad.mat"
    scipy.io.savemat(path, {k: v for k, v in columns(10).items() if k != "pt"} | {"mass_kg": 1})
    with pytest.raises(DataError, match="missing required variable 'pt'") as info:
        read_log(path)
    assert info.value.column == "pt"

    scipy.io.savemat(path, columns(10))
    with pytest.raises(DataError, match="missing required metadata key 'mass_kg'") as info:
        read_log(path)
    assert "variable mass_kg or a field meta.mass_kg" in str(info.value)

    cols = columns(10)
    cols["p2"] = cols["p2"].copy()
    cols["p2"][4] = -1.0
    scipy.io.savemat(path, {**cols, "mass_kg": 210.0})
    with pytest.raises(DataError) as info:
        read_log(path)
    assert str(info.value).startswith(f"{path}, column p2: negative absolute pressure p2")
    assert "(sample 4)" in str(info.value)

    scipy.io.savemat(path, {**columns(10), "mass_kg": 210.0, "meta": {"mass_kg": 238.0}})
    with pytest.raises(DataError, match="'mass_kg' given twice with different values"):
        read_log(path)

    scipy.io.savemat(path, {**columns(10), "mass_kg": np.array([1.0, 2.0])})
    with pytest.raises(DataError, match="must be a scalar or a string"):
        read_log(path)

    scipy.io.savemat(path, {**columns(10), "mass_kg": 1.0, "u": np.zeros((10, 2))})
    with pytest.raises(DataError, match="'u' must be a numeric row or column vector") as info:
        read_log(path)
    assert info.value.column == "u"

    cols = columns(10)
    cols["t"] = cols["t"].copy()
    cols["t"][3] = np.nan
    scipy.io.savemat(path, {**cols, "mass_kg": 210.0})
    with pytest.raises(DataError, match=r"not finite.*\(sample 3\)"):
        read_log(path)

    path.write_bytes(b"this is not a MAT file at all" * 10)
    with pytest.raises(DataError, match="not a readable MATLAB .mat file"):
        read_log(path)


def _fake_v73(path):
    """A file with the header MATLAB 7.3 writes: 128-byte MAT header, then HDF5 at byte 512."""
    text = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Mar  2 10:00:00 2015 HDF5 " \
           b"schema 1.00 ."
    header = text.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02" + b"IM"
    assert len(header) == 128
    path.write_bytes(header.ljust(512, b"\x00") + b"\x89HDF\r\n\x1a\n" + b"\x00" * 512)


def test_v73_file_is_a_clear_data_error(tmp_path):
    path = tmp_path / "big_run.mat"
    _fake_v73(path)
    with pytest.raises(NotImplementedError):
        scipy.io.loadmat(path)
    with pytest.raises(DataError, match=r"v7\.3 \(HDF5\).*'-v7'") as info:
        read_log(path)
    assert str(info.value).startswith(str(path))
