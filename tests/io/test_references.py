"""Reference files: t,xref CSV and logs with an xref column; malformed files name the line."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.control.reference import Reference
from hydrolab.errors import DataError
from hydrolab.io.references import read_reference


def test_two_column_csv(tmp_path):
    p = tmp_path / "ref.csv"
    p.write_text("t,xref\n0,0.5\n0.5,0.55\n1.0,0.6\n")
    t, x = read_reference(p)
    np.testing.assert_array_equal(t, [0, 0.5, 1.0])
    ref = Reference.from_file(p)
    assert ref.sample(0.25) == pytest.approx(0.525)


@pytest.mark.parametrize("text, line", [
    ("time,x\n0,0.5\n1,0.5\n", 1), ("t,xref\n0,0.5\n1,abc\n", 3), ("t,xref\n0,0.5,3\n", 2),
])
def test_malformed(tmp_path, text, line):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(DataError) as exc:
        read_reference(p)
    assert exc.value.line == line and "bad.csv" in str(exc.value)
