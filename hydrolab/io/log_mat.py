"""The MATLAB ``.mat`` format of experiment logs: :func:`read_mat_log` (format, defaults and
derived metadata in :mod:`hydrolab.io.logs`)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from hydrolab._files import read_bytes
from hydrolab.errors import DataError
from hydrolab.io.experiment_log import ExperimentLog, number_text
from hydrolab.io.log_checks import as_column, check_columns, validate
from hydrolab.io.log_contract import (
    LOG_FORMAT_VERSION,
    META_KEY_MAT,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    REQUIRED_META,
)
from hydrolab.io.log_csv import meta_line
from hydrolab.io.log_where import Where


def _derived_text(value: float) -> str:
    """Text of a derived metadata number (10 significant digits, integers plainly)."""
    return f"{float(value):.10g}"


def _mat_vector(name: str, value, path) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype.kind not in "biuf" or array.ndim > 1 and sum(d > 1 for d in array.shape) > 1:
        shape = "x".join(str(d) for d in array.shape) or "scalar"
        raise DataError(
            f"variable {name!r} must be a numeric row or column vector, got "
            f"{'a ' + str(array.dtype) if array.dtype.kind not in 'biuf' else 'shape'} {shape}",
            path=path, column=name,
        )
    return array.reshape(-1)


def _mat_meta_value(label: str, value, path) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, int, float, np.generic)) and not isinstance(value, np.str_):
        value = np.asarray(value)
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "U":
            if value.size == 0:
                return ""
            if value.size == 1:
                return str(value.reshape(-1)[0])
        elif value.dtype.kind in "biuf" and value.size == 1:
            number = value.reshape(-1)[0]
            if value.dtype.kind == "f" and math.isfinite(number) and float(number).is_integer():
                return str(int(number))
            return number_text(number.item())
        shape = "x".join(str(d) for d in value.shape)
        raise DataError(
            f"metadata {label} must be a scalar or a string, got an array of shape {shape}",
            path=path,
        )
    raise DataError(
        f"metadata {label} must be a scalar or a string, got {type(value).__name__}", path=path
    )


def _mat_meta_lines(text_lines, path):
    pairs = []
    for line in text_lines:
        stripped = line.strip()
        if not stripped:
            continue
        pair = meta_line("#" + stripped.removeprefix("#"))
        if pair is not None and pair[0]:
            pairs.append(pair)
    return pairs


def read_mat_log(path) -> ExperimentLog:
    """Read an experiment log from a MATLAB ``.mat`` file (v4, v5 or v7).

    Column variables are row or column vectors named like the columns; metadata come from
    scalar/char variables named like the keys (``hydrolab_log`` for ``hydrolab-log``) and from a
    struct or char variable ``meta``. ``hydrolab-log``, ``source``, ``sample_rate_hz``,
    ``supply_pressure_pa`` and ``tank_pressure_pa`` may be absent and are then defaulted or
    derived (see :mod:`hydrolab.io.logs`); ``mass_kg`` is required.

    Steps: :func:`_load_mat` (the variables), :func:`_mat_columns`, :func:`_mat_meta`, then
    the defaults and derived metadata (:func:`_complete_meta`) and the data contract.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    ExperimentLog
        With :attr:`ExperimentLog.path` set to ``str(path)``.

    Raises
    ------
    DataError
        If the file is missing, not a readable MAT file, a v7.3 (HDF5) file (re-save it with
        ``save(..., '-v7')``), or violates the data contract; messages name the variable and the
        0-based sample index.
    """
    variables = _load_mat(path)
    columns = _mat_columns(variables, path)
    where = Where(path, kind="mat")
    meta = _mat_meta(variables, path)
    check_columns(columns, where)  # derived metadata needs sound columns
    ordered = _complete_meta(meta, columns, path)
    validate(columns, ordered, where)
    return ExperimentLog(data=columns, meta=ordered, path=str(path))


def _load_mat(path) -> dict:
    """The variables of a MAT file (scipy's ``__header__`` etc. dropped)."""
    import scipy.io

    raw = read_bytes(path, "log file")
    try:
        contents = scipy.io.loadmat(io.BytesIO(raw), simplify_cells=True)
    except NotImplementedError:
        raise DataError(
            "this is a MATLAB v7.3 (HDF5) file, which hydrolab does not read; re-save it in MATLAB"
            " with save(FILE, '-v7')",
            path=path,
        ) from None
    except Exception as exc:  # scipy raises many types on a corrupt file
        raise DataError(f"not a readable MATLAB .mat file ({exc})", path=path) from None
    return {k: v for k, v in contents.items() if not k.startswith("__")}


def _mat_columns(variables: dict, path) -> dict:
    """The known columns, plus any other numeric vector as long as ``t``; the required ones
    must all be there."""
    meta_vars = set(META_KEY_MAT.values()) | {"meta"}
    columns = {}
    for name in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
        if name in variables:
            columns[name] = _mat_vector(name, variables[name], path)
    if "t" in columns:
        n = columns["t"].shape[0]
        for name, value in variables.items():
            if name in columns or name in meta_vars:
                continue
            array = np.asarray(value) if isinstance(value, np.ndarray) else None
            if array is not None and array.dtype.kind in "biuf" and array.ndim == 1 \
                    and array.shape[0] == n:
                columns[name] = array
    columns = {name: as_column(name, values) for name, values in columns.items()}
    missing = [name for name in REQUIRED_COLUMNS if name not in columns]
    if missing:
        raise DataError(
            f"missing required variable {missing[0]!r}"
            + (f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else "")
            + f"; variables found: {', '.join(variables) or 'none'}",
            path=path, column=missing[0],
        )
    return columns


class _Meta(dict):
    """Metadata collected from several variables; a key given twice must agree."""

    def __init__(self, path):
        super().__init__()
        self.path = path
        self.origin = {}

    def put(self, key, value, source):
        if key in self and self[key] != value:
            raise DataError(
                f"metadata {key!r} given twice with different values: {self[key]!r} in "
                f"{self.origin[key]} and {value!r} in {source}",
                path=self.path,
            )
        self.setdefault(key, value)
        self.origin.setdefault(key, source)


def _mat_meta(variables: dict, path) -> _Meta:
    """Metadata from the key variables (``mass_kg``, ``hydrolab_log``, ...) and from ``meta``
    (a struct, or a char array of ``key: value`` lines)."""
    meta = _Meta(path)
    for key, var in META_KEY_MAT.items():
        if var in variables:
            meta.put(key, _mat_meta_value(f"variable {var!r}", variables[var], path).strip(),
                     f"variable {var!r}")
    if "meta" not in variables:
        return meta
    block = variables["meta"]
    if isinstance(block, dict):
        for field, value in block.items():
            key = "hydrolab-log" if field == "hydrolab_log" else field
            meta.put(key, _mat_meta_value(f"field meta.{field}", value, path).strip(),
                     f"field meta.{field}")
    elif isinstance(block, str) or (isinstance(block, np.ndarray) and block.dtype.kind == "U"):
        text_lines = [block] if isinstance(block, str) else [str(s) for s in block.ravel()]
        text_lines = [part for text in text_lines for part in text.splitlines()]
        for key, value in _mat_meta_lines(text_lines, path):
            key = "hydrolab-log" if key == "hydrolab_log" else key
            meta.put(key, value, "variable 'meta'")
    else:
        raise DataError(
            f"variable 'meta' must be a struct or a char array of 'key: value' lines, got "
            f"{type(block).__name__}",
            path=path,
        )
    return meta


def _complete_meta(meta: _Meta, columns: dict, path) -> dict:
    """Defaults (``hydrolab-log``, ``source``) and metadata derived from the columns
    (``sample_rate_hz`` from the median step, nominal pressures from the medians of ``ps`` and
    ``pt``, listed in ``derived_meta``); required keys first."""
    derived = []
    defaults = {"hydrolab-log": str(LOG_FORMAT_VERSION), "source": f"MATLAB file {Path(path).name}"}
    for key, value in defaults.items():
        if key not in meta:
            meta[key] = value
    if "sample_rate_hz" not in meta:
        meta["sample_rate_hz"] = _derived_text(1.0 / float(np.median(np.diff(columns["t"]))))
        derived.append("sample_rate_hz")
    for key, name in (("supply_pressure_pa", "ps"), ("tank_pressure_pa", "pt")):
        if key not in meta:
            meta[key] = _derived_text(float(np.median(columns[name])))
            derived.append(key)
    if derived:
        meta.put("derived_meta", ", ".join(derived), "hydrolab")
    ordered = {key: meta[key] for key in REQUIRED_META if key in meta}
    ordered.update((key, value) for key, value in meta.items() if key not in ordered)
    return ordered
