"""ATI .cal read/write (docs/model.md §9.3): FT24092 transform algebra, round trip, hostile XML."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydrolab.errors import DataError, SecurityError
from hydrolab.io.atical import CalFile, parse_cal, read_cal, tool_transform_matrix, write_cal

#: UserAxis rows of the public Nano43 FT24092 (SI-36-0.5; N and N·mm), printed in docs/model.md
#: §9.3.
FT24092_USER = np.array([
    [-0.00628, -0.03499, -0.15230, 4.52008, 0.14031, -4.48990],
    [0.11145, -4.97963, -0.05986, 2.62152, -0.13104, 2.67607],
    [3.05336, -0.03574, 3.03422, 0.05280, 3.02281, 0.09324],
    [0.50787, -22.06434, 43.27346, 12.55121, -44.09145, 10.28566],
    [-51.38410, 0.68954, 25.49851, -19.58734, 24.28273, 20.79651],
    [0.91952, -32.71250, 0.91962, -34.69470, 1.38615, -34.24722],
])
FT24092_MAX = np.array([36.0, 36.0, 36.0, 500.0, 500.0, 500.0])
#: The FT24092 file's own Axis rows and BasicTransform were not available offline; this tool
#: offset (mm) stands in for it. Any offset exercises the same algebra.
DZ_MM = 12.5


def _ft24092(tmp_path):
    """Build an FT24092-like file from its UserAxis rows with our writer: Axis = scale·T⁻¹·User."""
    base = CalFile(serial="FT24092", body_style="Nano43", part_number="SI-36-0.5",
                   force_units="N", torque_units="N-mm", dist_units="mm",
                   user_axis=FT24092_USER, user_max=FT24092_MAX,
                   transform=(0.0, 0.0, DZ_MM, 0.0, 0.0, 0.0))
    B = np.linalg.solve(base.transform_matrix(), FT24092_USER)
    scale = np.array([7.3, 7.3, 2.1, 300.0, 300.0, 280.0])  # arbitrary non-unit scales
    cal = dataclasses.replace(base, axis=B * scale[:, None], scale=scale, axis_max=FT24092_MAX)
    path = tmp_path / "FT24092.cal"
    write_cal(path, cal)
    return path, cal


def test_ft24092_axis_scale_transform_reproduce_user_axis(tmp_path):
    path, _ = _ft24092(tmp_path)
    cal = read_cal(path)
    # the file's Axis rows, divided by their scale and passed through the tool transform, give
    # back the UserAxis rows users apply (to round-off)
    np.testing.assert_allclose(cal.user_axis_from_axis(), FT24092_USER, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(cal.user_axis, FT24092_USER)


def test_transform_algebra_is_moment_about_the_tool_point():
    # UserAxis·v = (F, M − D × F) with (F, M) = B·v: the p = −D of docs/model.md §9.3 (CHECKED
    # there)
    D = np.array([1.5, -2.0, DZ_MM])
    T = tool_transform_matrix((*D, 0, 0, 0))
    B = np.linalg.solve(T, FT24092_USER)
    v = np.random.default_rng(0).normal(size=6)
    F, M = (B @ v)[:3], (B @ v)[3:]
    np.testing.assert_allclose(T @ B @ v, np.concatenate([F, M - np.cross(D, F)]), rtol=1e-12)
    # the opposite sign (p = +D) does not reproduce UserAxis
    T_wrong = tool_transform_matrix((*(-D), 0, 0, 0))
    assert np.max(np.abs(T_wrong @ B - FT24092_USER)) > 1.0


def test_pure_rotation_keeps_norms():
    T = tool_transform_matrix((0, 0, 0, 0.1, -0.2, 0.3))
    v = np.arange(1.0, 7.0)
    w = T @ v
    assert np.isclose(np.linalg.norm(w[:3]), np.linalg.norm(v[:3]))
    assert np.isclose(np.linalg.norm(w[3:]), np.linalg.norm(v[3:]))


def test_round_trip_is_exact_and_units_convert(tmp_path):
    path, cal = _ft24092(tmp_path)
    back = read_cal(path)
    for f in ("user_axis", "user_max", "axis", "scale"):
        np.testing.assert_array_equal(getattr(back, f), getattr(cal, f))
    assert back.transform == cal.transform
    assert (back.force_units, back.torque_units) == ("N", "N-mm")
    # SI: torque rows N·mm -> N·m
    np.testing.assert_allclose(back.matrix_si[3:], FT24092_USER[3:] * 1e-3)
    np.testing.assert_allclose(back.full_scale_si, [36, 36, 36, 0.5, 0.5, 0.5])
    # a new SI matrix is written back in the prior file's units, with consistent Axis rows
    new = back.with_matrix_si(back.matrix_si * 1.01)
    np.testing.assert_allclose(new.user_axis, FT24092_USER * 1.01, rtol=1e-14)
    np.testing.assert_allclose(new.user_axis_from_axis(), new.user_axis, rtol=1e-10, atol=1e-12)


def test_version_1_0_file_without_user_axis_is_derived(tmp_path):
    text = """<?xml version="1.0"?>
<FTSensor Serial="X1" BodyStyle="Gamma" NumGages="6" CalFileVersion="1.0">
 <Calibration PartNumber="SI-1" ForceUnits="N" TorqueUnits="N-m" DistUnits="m">
  <Axis Name="Fx" values="1 0 0 0 0 0" max="10" scale="2"/>
  <Axis Name="Fy" values="0 1 0 0 0 0" max="10" scale="2"/>
  <Axis Name="Fz" values="0 0 1 0 0 0" max="10" scale="2"/>
  <Axis Name="Tx" values="0 0 0 1 0 0" max="1" scale="4"/>
  <Axis Name="Ty" values="0 0 0 0 1 0" max="1" scale="4"/>
  <Axis Name="Tz" values="0 0 0 0 0 1" max="1" scale="4"/>
  <BasicTransform Dx="0" Dy="0" Dz="0.1" Rx="0" Ry="0" Rz="0"/>
 </Calibration>
</FTSensor>"""
    cal = parse_cal(text)
    B = np.diag([0.5, 0.5, 0.5, 0.25, 0.25, 0.25])
    T = np.eye(6)
    T[3, 1], T[4, 0] = 0.1, -0.1   # M − D×F with D = (0, 0, 0.1): Mx += 0.1·Fy, My −= 0.1·Fx
    np.testing.assert_allclose(cal.user_axis, T @ B, atol=1e-15)


BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
]>
<FTSensor Serial="&lol3;" NumGages="6"><Calibration/></FTSensor>"""

EXTERNAL_ENTITY = """<?xml version="1.0"?>
<!DOCTYPE foo [ <!ENTITY xxe SYSTEM "file:///etc/passwd"> ]>
<FTSensor Serial="&xxe;" NumGages="6"><Calibration/></FTSensor>"""


@pytest.mark.parametrize("text", [BILLION_LAUGHS, EXTERNAL_ENTITY], ids=["laughs", "xxe"])
def test_hostile_xml_is_refused(tmp_path, text):
    p = tmp_path / "evil.cal"
    p.write_text(text)
    with pytest.raises(SecurityError, match="refused unsafe XML"):
        read_cal(p)


@pytest.mark.parametrize("body, match", [
    ("<FTSensor NumGages='6'><Calibration><UserAxis Name='Fx' values='1 2' max='1'/>"
     "</Calibration></FTSensor>", "needs 6 numbers"),
    ("<FTSensor NumGages='6'><Calibration><UserAxis Name='Fx' values='1 2 3 4 5 x' max='1'/>"
     "</Calibration></FTSensor>", "non-numeric"),
    ("<FTSensor NumGages='6'><Calibration><UserAxis Name='Fx' values='1 2 3 4 5 6' max='1'/>"
     "</Calibration></FTSensor>", "rows missing"),
    ("<FTSensor NumGages='6'><Calibration ForceUnits='furlong'><UserAxis Name='Fx' "
     "values='1 2 3 4 5 6' max='1'/></Calibration></FTSensor>", "not a known unit"),
    ("<Sensor/>", "expected <FTSensor>"),
    ("<FTSensor NumGages='6'><Calibration>", "not well-formed"),
])
def test_malformed_cal_rejected(body, match):
    with pytest.raises(DataError, match=match):
        parse_cal(body, path="x.cal")


def test_parse_error_names_line_and_column():
    with pytest.raises(DataError) as ei:
        parse_cal("<FTSensor>\n  <Calibration>\n  </Oops>\n</FTSensor>", path="x.cal")
    assert ei.value.line == 3 and ei.value.column is not None
