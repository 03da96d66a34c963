"""Calibration-session CSV (DESIGN.md data contract): round trip and rejection with line/column."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.errors import DataError
from hydrolab.io.calsession import CalibrationSession, parse_session, read_session, write_session

HEAD = "# sensor: Omega160\n# serial: S1\n# units: N, N-m\nFx,Fy,Fz,Tx,Ty,Tz,g0,g1,g2,g3,g4,g5\n"
ROW0 = "0,0,0,0,0,0,0.01,0.02,0.03,0.04,0.05,0.06\n"
ROW1 = "100,0,0,0,0,5,1.0,-1.0,0.5,0.25,0.125,0.0625\n"


def test_round_trip_exact(tmp_path):
    rng = np.random.default_rng(0)
    s = CalibrationSession(rng.normal(size=(5, 6)) * 100, rng.uniform(-9, 9, (5, 6)),
                           {"sensor": "X", "serial": "1"}, run_ids=[f"r{i}" for i in range(5)])
    p = tmp_path / "s.csv"
    write_session(p, s)
    b = read_session(p)
    np.testing.assert_array_equal(b.loads, s.loads)
    np.testing.assert_array_equal(b.voltages, s.voltages)
    assert b.run_ids == s.run_ids and b.metadata["sensor"] == "X"


def test_units_converted_to_si_and_tare_rows():
    s = parse_session(HEAD.replace("N, N-m", "N, N-mm") + ROW0 + ROW1)
    assert s.loads[1, 5] == pytest.approx(5e-3)
    assert s.n_loadings == 1 and s.tare_mask.tolist() == [True, False]
    np.testing.assert_allclose(s.bias(), [0.01, 0.02, 0.03, 0.04, 0.05, 0.06])


@pytest.mark.parametrize("text, line, column, match", [
    (HEAD + ROW0 + "1,2,x,4,5,6,0,0,0,0,0,0\n", 6, "Fz", "non-numeric"),
    (HEAD + ROW0 + "1,2,3,4,5,6,0,0,nan,0,0,0\n", 6, "g2", "non-finite"),
    (HEAD + ROW0 + "1,2,3,4,5,6,0,0,0,0,0,11\n", 6, "g5", "outside"),
    (HEAD + ROW0 + "1,2,3,4,5,6,0,0,0,0,0\n", 6, None, "cells"),
    (HEAD.replace(",g5", "") + "0,0,0,0,0,0,0,0,0,0,0\n", 4, None, "missing required"),
    (HEAD.replace(",g5", ",g4") + ROW0, 4, 12, "twice"),
    (HEAD.replace("N, N-m", "kg, m") + ROW0, None, None, "units"),
    (HEAD, None, None, "no data rows"),
])
def test_malformed_session_rejected_with_line_and_column(text, line, column, match):
    with pytest.raises(DataError, match=match) as ei:
        parse_session(text, path="s.csv")
    assert ei.value.line == line
    assert ei.value.column == column
    assert "s.csv" in str(ei.value)
