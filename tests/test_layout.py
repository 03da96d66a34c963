"""hydrolab._layout: the slots of a packed array named once, used by name on both sides."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest

from hydrolab._layout import layout

DS = layout("DeviceState", (("x", 3), ("v", 3), "q", "lim", ("f", 3)))


def test_offsets_widths_and_size():
    assert tuple(DS) == (0, 3, 6, 7, 8) and DS.size == 11
    assert DS.widths == {"x": 3, "v": 3, "q": 1, "lim": 1, "f": 3}


def test_pack_and_unpack_by_name():
    a = DS.pack(x=[1, 2, 3], v=[4, 5, 6], q=7, lim=8, f=[9, 10, 11])
    assert np.array_equal(a, np.arange(1.0, 12.0))
    back = DS.unpack(a)
    assert back["q"] == 7.0 and np.array_equal(back["f"], [9.0, 10.0, 11.0])
    assert np.array_equal(DS.zeros(), np.zeros(11))


def test_a_scalar_slot_takes_every_scalar_type_and_one_element_arrays_alike():
    # scalars take the item-assignment path of pack, arrays the slice path: same bytes
    ref = DS.pack(x=[1, 2, 3], v=[4, 5, 6], q=-0.0, lim=0.1, f=[9, 10, 11])
    for q, lim in ((np.float64(-0.0), 0.1), (np.array([-0.0]), np.float64(0.1)),
                   (np.array(-0.0), [0.1])):
        a = DS.pack(x=[1, 2, 3], v=[4, 5, 6], q=q, lim=lim, f=[9, 10, 11])
        assert a.tobytes() == ref.tobytes()
    assert DS.pack(x=[0] * 3, v=[0] * 3, q=True, lim=np.int64(3), f=[0] * 3)[6:8].tolist() \
        == [1.0, 3.0]


@pytest.mark.parametrize("kw", [dict(x=[0, 0, 0], v=[0, 0, 0], q=0, lim=0),
                                dict(x=[0, 0, 0], v=[0, 0, 0], q=0, lim=0, f=[0] * 3, g=1)])
def test_pack_refuses_a_missing_or_unknown_field(kw):
    with pytest.raises(TypeError, match="DeviceState.pack"):
        DS.pack(**kw)


def test_compiled_kernels_read_the_same_slots():
    @nb.njit(cache=False)
    def read(a):
        return a[DS.q], a[DS.f + 2], a[DS.v]

    assert read(np.arange(11.0)) == (6.0, 10.0, 3.0)


def test_teleop_record_columns_are_the_named_list():
    from hydrolab.haptics import teleop

    assert tuple(teleop.COL) == tuple(range(len(teleop.COLUMNS)))
    assert teleop.COL._fields == teleop.COLUMNS and teleop.COL.size == len(teleop.COLUMNS)
