"""Index layouts of packed float arrays: the one definition of what each slot of a kernel's
argument array holds.

The compiled kernels take flat ``float64`` arrays (numba compiles them fastest); a
:func:`layout` names their slots once. It is a named tuple of the slots' offsets — a kernel
reads ``tp[TP.kx]`` (numba freezes a global named tuple of ints into compile-time constants, so
this costs nothing against a literal index) — with :meth:`Layout.pack` building the array from
the same names on the Python side.
"""

from __future__ import annotations

import collections

import numpy as np

_SCALARS = (float, int, np.floating, np.integer)


class _LayoutMethods:
    """The methods of every layout (mixed into the generated named tuple)."""

    __slots__ = ()

    def zeros(self) -> np.ndarray:
        """An all-zero array of the layout (a state vector before it is set)."""
        return np.zeros(self.size)

    def pack(self, **values) -> np.ndarray:
        """The array with every slot given by name (a slot of width ``k`` takes ``k`` values).

        Raises
        ------
        TypeError
            If a field is missing or unknown (a programming error, not a user's input).
        """
        if values.keys() != self.fieldset:
            missing = [f for f in self._fields if f not in values]
            unknown = [k for k in values if k not in self._fields]
            raise TypeError(f"{type(self).__name__}.pack: missing {missing}, unknown {unknown}")
        out = np.empty(self.size)
        for name, offset, width in self.slots:
            value = values[name]
            if width == 1 and isinstance(value, _SCALARS):
                out[offset] = value  # a scalar: item assignment, ~4x cheaper than a slice
            else:
                out[offset:offset + width] = value
        return out

    def unpack(self, array) -> dict:
        """``{name: value}`` of an array of the layout (arrays for slots wider than one)."""
        array = np.asarray(array)
        return {name: (float(array[offset]) if self.widths[name] == 1
                       else array[offset:offset + self.widths[name]].copy())
                for name, offset in zip(self._fields, self, strict=True)}


def layout(name: str, fields):
    """A named tuple of slot offsets for the fields ``fields`` of a packed array.

    Parameters
    ----------
    name : str
        Name of the layout (the array's role, e.g. ``"TeleopPack"``).
    fields : iterable of str or (str, int)
        The slots in order; ``(name, k)`` is a slot ``k`` values wide.

    Returns
    -------
    named tuple
        ``layout.field`` is the field's offset; ``layout.size`` the array's length,
        ``layout.widths`` each field's width; ``pack``, ``zeros`` and ``unpack`` build and read
        arrays.
    """
    names, offsets, widths = [], [], {}
    at = 0
    for f in fields:
        fname, width = (f, 1) if isinstance(f, str) else (f[0], int(f[1]))
        names.append(fname)
        offsets.append(at)
        widths[fname] = width
        at += width
    base = collections.namedtuple(name, names)
    slots = tuple((f, o, widths[f]) for f, o in zip(names, offsets, strict=True))
    cls = type(name, (_LayoutMethods, base), {"__slots__": (), "size": at, "widths": widths,
                                              "slots": slots, "fieldset": frozenset(names)})
    return cls(*offsets)
