"""ATI ``.cal`` calibration files: read and write (docs/model.md §9.3).

An ATI ``.cal`` file is XML::

    <FTSensor Serial=".." BodyStyle=".." NumGages="6" CalFileVersion="1.1">
      <Calibration PartNumber=".." ForceUnits="N" TorqueUnits="N-mm" DistUnits="mm"
                   AngleUnits="degrees" OutputRange="20" ...>
        <Axis Name="Fx" values="6 numbers" max=".." scale=".."/>   (x6, internal, scaled)
        <BasicTransform Dx=".." Dy=".." Dz=".." Rx=".." Ry=".." Rz=".."/>
        <UserAxis Name="Fx" values="6 numbers" max=".."/>          (x6, what users apply)
      </Calibration>
    </FTSensor>

The user applies ``FT = UserAxis · (v − v_bias)`` (rows Fx, Fy, Fz, Tx, Ty, Tz, in the file's force
and torque units). The Axis rows are the same matrix before the tool transform and multiplied row
by row by ``scale``: with ``B_r = Axis_r / scale_r`` and the wrench transform ``T`` of
:func:`tool_transform_matrix`, ``UserAxis = T · B`` [FOUND: S9; CHECKED on FT24092 for a pure
translation, p = −D]. Older ``CalFileVersion`` 1.0 files carry no UserAxis rows; they are computed
from Axis, scale and BasicTransform when read.

The files are untrusted input: they are parsed only through :mod:`defusedxml`, and any DTD entity
declaration or external reference is refused with :class:`~hydrolab.errors.SecurityError` before
anything is expanded ("billion laughs", XXE).

References
----------
ATI Industrial Automation, *F/T Transducer Installation and Operation Manual* and the ATIDAQ C
library ``ftconfig.c`` (tool transforms); public file ``amirhadi3/forcesensor-Calib``
``calibration/FT24092.cal`` (docs/model.md §0.2, source S9).
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as _stdlib_et  # only for the ParseError class and for building output
from pathlib import Path

import defusedxml
import defusedxml.ElementTree as safe_et
import numpy as np

from hydrolab._files import read_bytes
from hydrolab.errors import DataError, ParameterError, SecurityError
from hydrolab.io.atomic import write_text_atomic

__all__ = [
    "AXES",
    "FORCE_UNITS",
    "TORQUE_UNITS",
    "DIST_UNITS",
    "CalFile",
    "read_cal",
    "parse_cal",
    "write_cal",
    "format_cal",
    "tool_transform_matrix",
    "si_row_factors",
]

#: Axis order of every matrix row and load vector.
AXES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")

#: Force units ATI files use -> newtons per unit.
FORCE_UNITS = {"N": 1.0, "kN": 1000.0, "lbf": 4.4482216152605, "kgf": 9.80665, "g": 9.80665e-3}
#: Torque units ATI files use -> N·m per unit (ATI writes them with a hyphen).
TORQUE_UNITS = {
    "N-m": 1.0, "Nm": 1.0, "N-mm": 1e-3, "Nmm": 1e-3, "kN-m": 1000.0,
    "lbf-in": 0.1129848290276167, "lbf-ft": 1.3558179483314004, "kgf-cm": 0.0980665,
}
#: Distance units of BasicTransform -> metres per unit.
DIST_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "ft": 0.3048}
#: Angle units of BasicTransform -> radians per unit.
ANGLE_UNITS = {"degrees": math.pi / 180.0, "deg": math.pi / 180.0, "radians": 1.0, "rad": 1.0}

_TRANSFORM_KEYS = ("Dx", "Dy", "Dz", "Rx", "Ry", "Rz")


def _unit_factor(table: dict, name: str, what: str, path=None) -> float:
    try:
        return table[name]
    except KeyError:
        raise DataError(
            f"{what} {name!r} is not a known unit; expected one of {sorted(table)}", path=path
        ) from None


def si_row_factors(force_units: str = "N", torque_units: str = "N-m") -> np.ndarray:
    """Per-row factors that turn a matrix in ``force_units``/``torque_units`` into SI (N, N·m).

    Parameters
    ----------
    force_units, torque_units : str
        Unit names as ATI files spell them (keys of :data:`FORCE_UNITS`, :data:`TORQUE_UNITS`).

    Returns
    -------
    numpy.ndarray, shape (6,)
        ``C_si = factors[:, None] * C_file``; a load vector in file units times ``factors`` is SI.
    """
    f = _unit_factor(FORCE_UNITS, force_units, "ForceUnits")
    t = _unit_factor(TORQUE_UNITS, torque_units, "TorqueUnits")
    return np.array([f, f, f, t, t, t])


def _rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    """Rotation ``R = Rz·Ry·Rx`` (radians), the order of ATI's ``ftconfig.c`` [INFERRED]."""
    cx, sx = math.cos(rx), math.sin(rx)
    cy, sy = math.cos(ry), math.sin(ry)
    cz, sz = math.cos(rz), math.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _skew(p) -> np.ndarray:
    x, y, z = p
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def tool_transform_matrix(transform, *, dist_to_torque_length: float = 1.0) -> np.ndarray:
    """The 6×6 wrench transform ``T`` of a BasicTransform: ``UserAxis = T · B`` (docs/model.md
    §9.3).

    For a translation ``D = (Dx, Dy, Dz)`` of the reference point, the wrench about the new point is
    ``F' = F``, ``M' = M + p × F`` with ``p = −D``, i.e. ``T = [[I, 0], [[p]×, I]]`` [FOUND: S9,
    CHECKED on FT24092]. A rotation ``R`` (Rx, Ry, Rz) is applied after the translation, to both
    force and moment: ``T = blkdiag(R, R)ᵀ · [[I, 0], [[p]×, I]]`` — the rotation convention is
    INFERRED (ATI ``ftconfig.c`` style, Rz·Ry·Rx) and is not checked against a real file with a
    rotation.

    Parameters
    ----------
    transform : mapping or sequence
        ``{"Dx", "Dy", "Dz", "Rx", "Ry", "Rz"}`` or six numbers in that order; distances in the
        file's DistUnits, angles in radians (callers convert degrees).
    dist_to_torque_length : float
        Factor converting a distance in DistUnits into the length unit of the torque unit
        (1.0 for mm with N-mm; 1e-3 for mm with N-m).

    Returns
    -------
    numpy.ndarray, shape (6, 6)
    """
    if isinstance(transform, dict):
        vals = [float(transform.get(k, 0.0)) for k in _TRANSFORM_KEYS]
    else:
        vals = [float(v) for v in transform]
        if len(vals) != 6:
            raise ParameterError(f"transform needs 6 numbers (Dx..Rz), got {len(vals)}")
    d = np.array(vals[:3]) * dist_to_torque_length
    R = _rotation(*vals[3:])
    T = np.eye(6)
    T[3:, :3] = _skew(-d)
    if any(vals[3:]):
        Rb = np.zeros((6, 6))
        Rb[:3, :3] = R.T
        Rb[3:, 3:] = R.T
        T = Rb @ T
    return T


@dataclasses.dataclass(frozen=True)
class CalFile:
    """Contents of an ATI ``.cal`` file, in the file's own units.

    Attributes
    ----------
    serial, body_style, part_number : str
        ``FTSensor/@Serial``, ``FTSensor/@BodyStyle``, ``Calibration/@PartNumber``.
    force_units, torque_units, dist_units, angle_units : str
        Units of the matrix rows and of BasicTransform (e.g. ``"N"``, ``"N-mm"``, ``"mm"``,
        ``"degrees"``).
    output_range : float
        Gauge output range in volts (20 = ±10 V bipolar).
    user_axis : numpy.ndarray, shape (6, 6)
        UserAxis rows: load [force/torque units] per gauge volt, rows Fx..Tz.
    user_max : numpy.ndarray, shape (6,)
        UserAxis ``max`` (full scale of each axis, file units).
    axis : numpy.ndarray, shape (6, 6) or None
        Axis rows (scaled internal matrix), if present.
    scale : numpy.ndarray, shape (6,) or None
        Axis ``scale`` attributes.
    axis_max : numpy.ndarray, shape (6,) or None
        Axis ``max`` attributes.
    transform : tuple of 6 float
        BasicTransform Dx, Dy, Dz (DistUnits), Rx, Ry, Rz (AngleUnits).
    attributes : dict
        Every other attribute of ``FTSensor`` and ``Calibration`` (kept for writing back), as
        ``{"FTSensor": {...}, "Calibration": {...}}``.
    """

    serial: str
    body_style: str
    part_number: str
    force_units: str
    torque_units: str
    user_axis: np.ndarray
    user_max: np.ndarray
    dist_units: str = "mm"
    angle_units: str = "degrees"
    output_range: float = 20.0
    axis: np.ndarray | None = None
    scale: np.ndarray | None = None
    axis_max: np.ndarray | None = None
    transform: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    attributes: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        def arr(name, shape, optional=False):
            v = getattr(self, name)
            if v is None:
                if optional:
                    return
                raise ParameterError(f"CalFile.{name} is required")
            a = np.array(v, dtype=float)
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ParameterError(f"CalFile.{name} must be a finite array of shape {shape}, "
                                     f"got shape {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)

        arr("user_axis", (6, 6))
        arr("user_max", (6,))
        arr("axis", (6, 6), optional=True)
        arr("scale", (6,), optional=True)
        arr("axis_max", (6,), optional=True)
        if (self.axis is None) != (self.scale is None):
            raise ParameterError("CalFile.axis and CalFile.scale must be given together")
        t = tuple(float(x) for x in self.transform)
        if len(t) != 6 or not all(math.isfinite(x) for x in t):
            raise ParameterError(
                f"CalFile.transform must be 6 finite numbers, got {self.transform}")
        object.__setattr__(self, "transform", t)
        if self.scale is not None and np.any(self.scale == 0):
            raise ParameterError("CalFile.scale must be non-zero on every axis")
        if not (self.output_range > 0):
            raise ParameterError(f"CalFile.output_range must be > 0, got {self.output_range}")
        for what, table, name in (("force_units", FORCE_UNITS, self.force_units),
                                  ("torque_units", TORQUE_UNITS, self.torque_units),
                                  ("dist_units", DIST_UNITS, self.dist_units),
                                  ("angle_units", ANGLE_UNITS, self.angle_units)):
            if name not in table:
                raise ParameterError(f"CalFile.{what} {name!r} unknown; expected one of "
                                     f"{sorted(table)}")

    # --- unit handling ------------------------------------------------------------------------
    @property
    def row_factors(self) -> np.ndarray:
        """Factors turning file-unit rows into SI rows (see :func:`si_row_factors`)."""
        return si_row_factors(self.force_units, self.torque_units)

    @property
    def matrix_si(self) -> np.ndarray:
        """UserAxis matrix in SI: N and N·m per gauge volt, shape (6, 6)."""
        return self.row_factors[:, None] * self.user_axis

    @property
    def full_scale_si(self) -> np.ndarray:
        """UserAxis ``max`` in SI (N, N·m), shape (6,)."""
        return self.row_factors * self.user_max

    def transform_matrix(self) -> np.ndarray:
        """The wrench transform ``T`` in the file's units (``UserAxis = T · Axis/scale``)."""
        d_len = DIST_UNITS[self.dist_units] / (TORQUE_UNITS[self.torque_units]
                                               / FORCE_UNITS[self.force_units])
        ang = ANGLE_UNITS[self.angle_units]
        vals = list(self.transform[:3]) + [a * ang for a in self.transform[3:]]
        return tool_transform_matrix(vals, dist_to_torque_length=d_len)

    def user_axis_from_axis(self) -> np.ndarray:
        """UserAxis recomputed from the Axis rows, their scale and BasicTransform (docs/model.md
        §9.3).

        Raises
        ------
        DataError
            If the file has no Axis rows.
        """
        if self.axis is None:
            raise DataError("the calibration has no Axis rows to derive UserAxis from")
        return self.transform_matrix() @ (self.axis / self.scale[:, None])

    def with_matrix_si(self, matrix_si, *, full_scale_si=None, **changes) -> CalFile:
        """A copy carrying a new SI matrix, written back in this file's units.

        The UserAxis rows become ``matrix_si`` converted to the file's force/torque units; the
        Axis rows (if the file has them) are recomputed as ``scale · T⁻¹ · UserAxis`` with the
        existing scale and BasicTransform, so the file stays self-consistent.

        Parameters
        ----------
        matrix_si : array_like, shape (6, 6)
            N and N·m per volt.
        full_scale_si : array_like, shape (6,), optional
            New full scale (SI); default keeps ``user_max``.
        **changes
            Other fields to replace (e.g. ``serial``).
        """
        m = np.asarray(matrix_si, dtype=float)
        if m.shape != (6, 6):
            raise ParameterError(f"matrix_si must have shape (6, 6), got {m.shape}")
        user = m / self.row_factors[:, None]
        upd = dict(user_axis=user)
        if full_scale_si is not None:
            upd["user_max"] = np.asarray(full_scale_si, float) / self.row_factors
        if self.axis is not None:
            tmp = dataclasses.replace(self, **upd)
            upd["axis"] = self.scale[:, None] * np.linalg.solve(tmp.transform_matrix(), user)
        upd.update(changes)
        return dataclasses.replace(self, **upd)

    @classmethod
    def from_matrix_si(cls, matrix_si, full_scale_si, *, serial="SYNTHETIC", body_style="",
                       part_number="", force_units="N", torque_units="N-m", dist_units="mm",
                       transform=(0.0,) * 6, output_range=20.0, with_axis=True,
                       attributes=None) -> CalFile:
        """Build a file from an SI matrix (UserAxis) and full scale.

        With ``with_axis`` the Axis rows are derived as ``scale · T⁻¹ · UserAxis`` with each
        row's ``scale`` chosen so that its largest |Axis| entry is 1 — ATI's actual choice of
        scale is not documented publicly [INFERRED]; any non-zero scale gives the same UserAxis.
        """
        factors = si_row_factors(force_units, torque_units)
        user = np.asarray(matrix_si, float) / factors[:, None]
        fs = np.asarray(full_scale_si, float) / factors
        kw = dict(serial=serial, body_style=body_style, part_number=part_number,
                  force_units=force_units, torque_units=torque_units, dist_units=dist_units,
                  user_axis=user, user_max=fs, transform=tuple(transform),
                  output_range=output_range, attributes=dict(attributes or {}))
        base = cls(**kw)
        if not with_axis:
            return base
        b = np.linalg.solve(base.transform_matrix(), user)
        scale = 1.0 / np.max(np.abs(b), axis=1)
        return dataclasses.replace(base, axis=b * scale[:, None], scale=scale, axis_max=fs)

    def summary(self) -> str:
        """Human-readable listing of the UserAxis matrix and metadata."""
        lines = [f"ATI calibration {self.serial} ({self.body_style} {self.part_number}), "
                 f"units {self.force_units}, {self.torque_units}; "
                 f"BasicTransform {self.transform} [{self.dist_units}, {self.angle_units}]"]
        for name, row, mx in zip(AXES, self.user_axis, self.user_max, strict=True):
            lines.append(f"  {name}: " + " ".join(f"{x:11.5f}" for x in row) + f"   max {mx:g}")
        return "\n".join(lines)


# ------------------------------------------------------------------------------------------------
# reading

def _floats(text: str, n: int, what: str, path, line):
    parts = (text or "").split()
    if len(parts) != n:
        raise DataError(f"{what} needs {n} numbers, got {len(parts)}", path=path, line=line)
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise DataError(f"{what} has a non-numeric value in {text!r}", path=path,
                        line=line) from None
    if not all(math.isfinite(v) for v in vals):
        raise DataError(f"{what} has a non-finite value in {text!r}", path=path, line=line)
    return vals


def _attr_float(el, name, path, default=None):
    v = el.get(name)
    if v is None:
        if default is not None:
            return default
        raise DataError(f"<{el.tag}> lacks attribute {name!r}", path=path)
    try:
        x = float(v)
    except ValueError:
        raise DataError(f"<{el.tag}> attribute {name}={v!r} is not a number", path=path) from None
    if not math.isfinite(x):
        raise DataError(f"<{el.tag}> attribute {name}={v!r} is not finite", path=path)
    return x


def _rows(cal, tag, path, with_scale):
    found = {}
    for el in cal.findall(tag):
        name = el.get("Name")
        if name not in AXES:
            raise DataError(f"<{tag}> has Name={name!r}; expected one of {AXES}", path=path)
        if name in found:
            raise DataError(f"<{tag} Name={name!r}> appears twice", path=path)
        vals = _floats(el.get("values"), 6, f"<{tag} Name={name!r}> values", path, None)
        mx = _attr_float(el, "max", path, default=float("nan"))
        sc = _attr_float(el, "scale", path) if with_scale else None
        found[name] = (vals, mx, sc)
    if not found:
        return None
    missing = [a for a in AXES if a not in found]
    if missing:
        raise DataError(f"<{tag}> rows missing for {missing}", path=path)
    mat = np.array([found[a][0] for a in AXES])
    mx = np.array([found[a][1] for a in AXES])
    sc = np.array([found[a][2] for a in AXES]) if with_scale else None
    return mat, mx, sc


def parse_cal(text, *, path=None) -> CalFile:
    """Parse the text (str or bytes) of an ATI ``.cal`` file; see :func:`read_cal`."""
    try:
        root = safe_et.fromstring(text, forbid_dtd=False, forbid_entities=True,
                                  forbid_external=True)
    except defusedxml.DefusedXmlException as exc:
        raise SecurityError(
            f"{path or '<cal text>'}: refused unsafe XML ({type(exc).__name__}: {exc}); "
            "calibration files may not declare entities or reference external resources"
        ) from None
    except _stdlib_et.ParseError as exc:
        line, col = getattr(exc, "position", (None, None))
        raise DataError(f"not well-formed XML ({exc}); expected an ATI .cal XML file",
                        path=path, line=line,
                        column=None if col is None else col + 1) from None
    if root.tag != "FTSensor":
        raise DataError(f"root element is <{root.tag}>, expected <FTSensor> (an ATI .cal file)",
                        path=path)
    cals = root.findall("Calibration")
    if not cals:
        raise DataError("no <Calibration> element", path=path)
    cal = cals[0]  # ATI files hold one calibration; multi-calibration files use the first
    ngauges = root.get("NumGages", "6")
    if ngauges.strip() != "6":
        raise DataError(f"NumGages={ngauges!r}; only 6-gauge sensors are supported", path=path)
    force_units = cal.get("ForceUnits", "N")
    torque_units = cal.get("TorqueUnits", "N-m")
    dist_units = cal.get("DistUnits", "mm")
    angle_units = cal.get("AngleUnits", "degrees")
    for what, table, name in (("ForceUnits", FORCE_UNITS, force_units),
                              ("TorqueUnits", TORQUE_UNITS, torque_units),
                              ("DistUnits", DIST_UNITS, dist_units),
                              ("AngleUnits", ANGLE_UNITS, angle_units)):
        _unit_factor(table, name, what, path)
    user = _rows(cal, "UserAxis", path, with_scale=False)
    axis = _rows(cal, "Axis", path, with_scale=True)
    if user is None and axis is None:
        raise DataError("neither <UserAxis> nor <Axis> rows found", path=path)
    bt = cal.find("BasicTransform")
    transform = tuple(_attr_float(bt, k, path, default=0.0) for k in _TRANSFORM_KEYS) \
        if bt is not None else (0.0,) * 6
    skip_s = {"Serial", "BodyStyle", "NumGages"}
    skip_c = {"PartNumber", "ForceUnits", "TorqueUnits", "DistUnits", "AngleUnits",
              "OutputRange"}
    attributes = {"FTSensor": {k: v for k, v in root.attrib.items() if k not in skip_s},
                  "Calibration": {k: v for k, v in cal.attrib.items() if k not in skip_c}}
    kw = dict(serial=root.get("Serial", ""), body_style=root.get("BodyStyle", ""),
              part_number=cal.get("PartNumber", ""), force_units=force_units,
              torque_units=torque_units, dist_units=dist_units, angle_units=angle_units,
              output_range=_attr_float(cal, "OutputRange", path, default=20.0),
              transform=transform, attributes=attributes)
    if axis is not None:
        kw.update(axis=axis[0], axis_max=axis[1], scale=axis[2])
        if np.any(axis[2] == 0):
            raise DataError("an <Axis> row has scale 0", path=path)
    if user is not None:
        kw.update(user_axis=user[0], user_max=user[1])
        if np.any(~np.isfinite(user[1])) and axis is not None:
            kw["user_max"] = np.where(np.isfinite(user[1]), user[1], axis[1])
    else:  # CalFileVersion 1.0: derive UserAxis from Axis/scale/BasicTransform
        tmp = CalFile(user_axis=np.eye(6), user_max=axis[1], **kw)
        kw.update(user_axis=tmp.user_axis_from_axis(), user_max=axis[1])
    if np.any(~np.isfinite(kw["user_max"])):
        raise DataError("UserAxis rows lack the 'max' (full scale) attribute", path=path)
    try:
        return CalFile(**kw)
    except ParameterError as exc:
        raise DataError(str(exc), path=path) from None


def read_cal(path) -> CalFile:
    """Read an ATI ``.cal`` file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    CalFile

    Raises
    ------
    SecurityError
        If the XML declares entities (entity expansion, "billion laughs") or references external
        resources (XXE); nothing is expanded or fetched.
    DataError
        If the XML is malformed (line and column named), rows are missing, duplicated or not six
        finite numbers, or units are unknown; or the file is missing or a directory.
    """
    path = Path(path)
    data = read_bytes(path, "ATI .cal file")
    return parse_cal(data, path=str(path))


# ------------------------------------------------------------------------------------------------
# writing

def _fmt(x: float) -> str:
    return repr(float(x)) if x != 0 else "0"


def format_cal(cal: CalFile) -> str:
    """The XML text of ``cal`` (CalFileVersion 1.1, with Axis rows if present and UserAxis)."""
    s_attr = {"Serial": cal.serial, "BodyStyle": cal.body_style, "NumGages": "6"}
    s_attr.update(cal.attributes.get("FTSensor", {}))
    s_attr.setdefault("CalFileVersion", "1.1")
    root = _stdlib_et.Element("FTSensor", s_attr)
    c_attr = {"PartNumber": cal.part_number, "ForceUnits": cal.force_units,
              "TorqueUnits": cal.torque_units, "DistUnits": cal.dist_units,
              "AngleUnits": cal.angle_units, "OutputRange": _fmt(cal.output_range)}
    c_attr.update(cal.attributes.get("Calibration", {}))
    c = _stdlib_et.SubElement(root, "Calibration", c_attr)
    if cal.axis is not None:
        amax = cal.axis_max if cal.axis_max is not None else cal.user_max
        for name, row, mx, sc in zip(AXES, cal.axis, amax, cal.scale, strict=True):
            _stdlib_et.SubElement(c, "Axis", {"Name": name,
                                              "values": " ".join(_fmt(v) for v in row),
                                              "max": _fmt(mx), "scale": _fmt(sc)})
    _stdlib_et.SubElement(c, "BasicTransform",
                          {k: _fmt(v) for k, v in zip(_TRANSFORM_KEYS, cal.transform,
                                                      strict=True)})
    for name, row, mx in zip(AXES, cal.user_axis, cal.user_max, strict=True):
        _stdlib_et.SubElement(c, "UserAxis", {"Name": name,
                                              "values": " ".join(_fmt(v) for v in row),
                                              "max": _fmt(mx)})
    _stdlib_et.indent(root, space="   ")
    body = _stdlib_et.tostring(root, encoding="unicode")
    note = ("<!-- Use the UserAxis rows to build the calibration matrix: "
            "FT = UserAxis . (v - v_bias). Written by hydrolab. -->")
    return f'<?xml version="1.0" encoding="utf-8"?>\n{note}\n{body}\n'


def write_cal(path, cal: CalFile) -> None:
    """Write ``cal`` to ``path`` atomically (no partial file on failure).

    Numbers are written with ``repr`` precision, so a read–write–read round trip is exact.
    """
    write_text_atomic(path, format_cal(cal))
