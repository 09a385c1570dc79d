"""The compiled loop's arguments as one descriptor (veloce_mj.engine.packing).

Every kind of field a descriptor holds is rebuilt inside compiled code as the object numba
unboxes from Python: the same values, bit for bit (a kernel compiled for the objects and
one compiled for their descriptor return the same numbers), the same numba types, and
views of the caller's memory (a write reaches the caller's array). The shipped laws' loops
get a descriptor (their objects are all packable); a descriptor is rebuilt only when an
object is another one; a loop compiled for one layout is never another layout's.
"""

from __future__ import annotations

import math
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest

from veloce_mj.engine import packing
from veloce_mj.jit import HAVE_NUMBA

needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")

Fields = namedtuple("Fields", "a b c d e f g h i j k m")
Same = namedtuple("Same", "x y")
Empty = namedtuple("Empty", [])


def _objects() -> tuple[object, ...]:
    read_only = np.arange(6.0).reshape(2, 3)
    read_only.flags.writeable = False
    grid = np.arange(24.0).reshape(4, 6)
    fields = Fields(
        a=np.zeros(4),
        b=read_only,
        c=-3,
        d=-0.0,
        e=True,
        f=grid[:, ::2],  # not contiguous: layout "A", strides (48, 16)
        g=np.arange(3, dtype=np.int32),
        h=np.array([False, True]),
        i=np.array([1 + 2j, 3 - 4j]),
        j=np.array(7.5),  # 0-d
        k=2**62 + 1,
        m=float("inf"),
    )
    record = np.zeros((5, 2))
    return fields, record, Same(np.ones(2), np.full(2, 2.0)), Empty(), 11, math.nan, False


def _read(fields, record, same, empty, n, x, flag):  # type: ignore[no-untyped-def]
    """Every field read (and two writes), as plain Python for numba to compile twice."""
    fields.a[1] = 2.0 * fields.c
    record[4, 1] = fields.f.strides[0] + fields.f.shape[1]
    return (
        fields.a[0] + fields.b[1, 2] + fields.c + fields.d + (10.0 if fields.e else 0.0),
        fields.f[3, 2] + fields.g[2] + (1.0 if fields.h[1] else 0.0),
        fields.i[1].imag + fields.j[()] + float(fields.k - 2**62) + fields.m,
        fields.b.shape[0] + fields.b.strides[0] + fields.f.strides[1],
        same.x[1] + same.y[0] + len(empty) + n + (1.0 if flag else 0.0),
        math.copysign(1.0, fields.d),
        x,
    )


@needs_numba
def test_a_descriptor_rebuilds_every_kind_of_field_as_numba_unboxes_it() -> None:
    """Returned numbers equal (NaN where NaN, -0.0's sign kept), writes reach the caller
    (exact: no arithmetic differs between the two compiled forms)."""
    import numba

    objects = _objects()
    assert all(packing.packable(o) for o in objects)
    direct = numba.njit(_read)(*objects)
    first_a, first_record = objects[0].a.copy(), objects[1].copy()
    objects[0].a[:] = 0.0
    objects[1][:] = 0.0

    unpack = packing.unpacker(tuple(numba.typeof(o) for o in objects))
    read = numba.njit(_read)

    @numba.njit
    def through(descriptor):  # type: ignore[no-untyped-def]
        return read(
            unpack(descriptor, 0),
            unpack(descriptor, 1),
            unpack(descriptor, 2),
            unpack(descriptor, 3),
            unpack(descriptor, 4),
            unpack(descriptor, 5),
            unpack(descriptor, 6),
        )

    packed = through(packing.describe(objects))
    np.testing.assert_array_equal(np.array(packed), np.array(direct))  # NaN == NaN here
    assert math.copysign(1.0, packed[5]) == -1.0
    np.testing.assert_array_equal(objects[0].a, first_a)
    np.testing.assert_array_equal(objects[1], first_record)
    assert first_a[1] == -6.0 and first_record[4, 1] == 48 + 3


def test_describe_lays_out_each_field_as_documented() -> None:
    """Array: address, shape, strides (bytes); float: its IEEE-754 bits; bool: 0 or 1."""
    a = np.zeros((2, 3))
    desc = packing.describe([(a, 1.5, True), np.arange(4, dtype=np.int32)])
    assert desc.dtype == np.int64
    assert desc[:5].tolist() == [a.__array_interface__["data"][0], 2, 3, 24, 8]
    assert desc[5] == np.float64(1.5).view(np.int64) and desc[6] == 1
    assert desc[8:].tolist() == [4, 4]


@pytest.mark.parametrize(
    "obj",
    [
        "text",
        None,
        (np.zeros(2), (1, 2)),
        np.array(["a"]),
        np.zeros(2, dtype=object),
        np.zeros(2, dtype=">f8"),
        2**63,
        np.float32(1.0),
    ],
    ids=["str", "None", "nested", "unicode", "object", "big-endian", "int>int64", "float32"],
)
def test_what_a_descriptor_cannot_hold_is_refused(obj: object) -> None:
    assert not packing.packable(obj)


def test_a_descriptor_is_rebuilt_only_when_an_object_is_another() -> None:
    rec, other = np.zeros((3, 2)), np.zeros((3, 2))
    held = packing.Packed(())
    first = held.descriptor((rec, 1.0))
    assert held.descriptor((rec, 1.0)) is first
    again = held.descriptor((other, 1.0))
    assert again is not first and again[0] == other.__array_interface__["data"][0]


@needs_numba
def test_a_tuple_of_objects_is_taken_apart_item_by_item() -> None:
    """The compiled ``unpack`` of loops whose objects are not packable; an array taken out
    is a reference of its own where numba counts them (the tuple's stays: once it was not,
    and numba's decref freed the array under the tuple)."""
    import sys

    import numba

    item = packing.tuple_item()

    @numba.njit
    def second(packed):  # type: ignore[no-untyped-def]
        return item(packed, 1)[0] + item(packed, 0)

    array = np.array([5.0])
    before = sys.getrefcount(array)
    assert all(second((2.0, array)) == 7.0 for _ in range(100))
    assert sys.getrefcount(array) == before


@needs_numba
def test_each_layout_names_its_own_compiled_loop() -> None:
    """The loop's signature no longer says the objects' types (one int64 array): the
    intrinsic's types are in the compiled loop's name, so that numba's cache never serves a
    loop compiled for one layout to another."""
    import numba

    from veloce_mj.engine.loop import loop_function
    from veloce_mj_controllers.pd_ff import PDFeedForward

    law = PDFeedForward.law
    one = (numba.typeof(np.zeros(4)),)
    two = (numba.typeof(np.zeros((4, 4))),)
    # the same name and types, the fields in another order (a type's text omits them)
    xy = (numba.typeof(namedtuple("P", "x y")(1.0, 2.0)),)
    yx = (numba.typeof(namedtuple("P", "y x")(1.0, 2.0)),)
    assert str(xy[0]) == str(yx[0])
    names = {
        loop_function(law, True, None, None, types).py_func.__qualname__
        for types in (one, two, xy, yx, None)
    }
    assert len(names) == 5
    assert loop_function(law, True, None, None, one) is loop_function(law, True, None, None, one)


@needs_numba
def test_every_shipped_law_gets_a_descriptor(monkeypatch: pytest.MonkeyPatch) -> None:
    """The objects of every shipped scenario's compiled loop are packable (a field of
    another kind would cost that law the shorter cold start, silently)."""
    from veloce_mj.engine import loop
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.resources import shipped_scenarios

    seen: dict[str, bool] = {}
    current = [""]

    def advance(self, k_start, k_stop):  # type: ignore[no-untyped-def]
        seen[current[0]] = self.compiled and self._packing is not None
        raise KeyboardInterrupt  # nothing to compile or run here

    monkeypatch.setattr(loop.ControlLoop, "advance", advance)
    for name, path in shipped_scenarios().items():
        if not name.endswith("_payload"):  # their twins' laws and layouts
            current[0] = name
            simulate(sc.load(Path(path)).with_overrides({"duration": 0.01}))
    assert len(seen) >= 12 and all(seen.values()), seen


@pytest.mark.slow  # a loop compiled for the tuple as well (a cold compile of its own)
@needs_numba
def test_a_loop_of_objects_that_are_not_packable_runs_the_same(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The compiled loop given its objects in a tuple (what a layout with a field of another
    kind gets) records the same arrays, bit for bit, as the loop given their descriptor."""
    from veloce_mj.engine import loop
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.resources import scenario_file

    kinds: list[bool] = []
    init = loop.ControlLoop.__init__

    def noted(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        init(self, *args, **kwargs)
        kinds.append(self._packing is not None)

    monkeypatch.setattr(loop.ControlLoop, "__init__", noted)
    s = sc.load(scenario_file("pd_ff")).with_overrides({"duration": 0.2})
    packed = simulate(s)
    first = len(kinds)
    monkeypatch.setattr(loop, "packable", lambda obj: False)
    plain = simulate(s)
    assert first and all(kinds[:first]) and len(kinds) > first and not any(kinds[first:])
    assert packed.compiled and plain.compiled and packed.status == plain.status == "completed"
    for name in ("q", "q_dot", "torque", "X"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(packed, name))
