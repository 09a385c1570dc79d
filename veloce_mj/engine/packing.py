"""The compiled loop's arguments handed over as one descriptor array.

A compiled function called from Python has numba's wrapper unbox every argument from its
Python object; the stepping loop's named tuples hold about ninety arrays (the plumbing, the
scratch, the drive's state, the law's parameters, state, tables and signals), and the
wrapper that unboxes them was a large share of the code LLVM optimizes at a cold start
(each array one block of checks and conversions, in one function). Here the loop gets one
``int64`` array instead, its **descriptor**, and rebuilds the tuples inside the compiled
code (:func:`unpacker`): for every field of every object, in order,

* an array of ``ndim`` dimensions: its data address, its shape (``ndim`` entries) and its
  strides in bytes (``ndim`` entries), ``1 + 2 ndim`` entries;
* a number: one entry (an ``int``; a ``bool`` as 0 or 1; a ``float``'s IEEE-754 bits).

The arrays rebuilt are views of the caller's own memory (no copy; writes reach the
caller's arrays), typed exactly as numba types the objects themselves
(:func:`numba.typeof`: dtype, dimensions, layout, read-only), without numba's reference
count (the loop's kernels are compiled without it). The caller keeps the objects alive
while the descriptor is used (:class:`Packed` holds them), which is what it does with the
arrays it passes today.

Objects of other kinds (a field that is a tuple, a string, ``None``) are not packable
(:func:`packable`); the loop then gets the objects in a plain tuple and takes them out of it
(:func:`tuple_item`), as numba's wrapper would unbox them.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from functools import cache
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

__all__ = ["Packed", "describe", "packable", "tuple_item", "unpack", "unpacker"]

#: The number types a descriptor holds (one entry each): Python's (numba types them as
#: ``boolean``, ``int64`` and ``float64``; ``numpy.float64`` is a ``float``).
_NUMBERS = (bool, int, float)


def unpack(packed: Any, index: int) -> Any:
    """Argument ``index`` of the loop's packed arguments (interpreted: a tuple of them).

    The compiled loop binds this name to :func:`unpacker`'s intrinsic for a descriptor, or
    to :func:`tuple_item` for a tuple."""
    return packed[index]


def packable(obj: object) -> bool:
    """Whether ``obj`` can be described: an array of numbers, a number, or a named tuple
    whose fields all are arrays of numbers (real or complex) or numbers (int, bool,
    float)."""
    if isinstance(obj, tuple):
        return all(_field_packable(v) for v in obj)
    return _field_packable(obj)


def _field_packable(value: object) -> bool:
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "biufc" and value.dtype.isnative
    if isinstance(value, int) and not isinstance(value, bool):
        return -(2**63) <= value < 2**63  # numba's int64
    return isinstance(value, _NUMBERS)


def _numba(module: str) -> Any:
    """One of numba's modules, untyped (numba ships no type information)."""
    return importlib.import_module(f"numba.{module}")


def _fields(obj: object) -> tuple[object, ...]:
    return tuple(obj) if isinstance(obj, tuple) else (obj,)


def _entries(value: object) -> list[int]:
    """The descriptor's entries of one field (module docstring)."""
    if isinstance(value, np.ndarray):
        address = int(value.__array_interface__["data"][0])
        return [address, *map(int, value.shape), *map(int, value.strides)]
    if isinstance(value, float):
        return [int(np.float64(value).view(np.int64))]
    return [int(cast(int, value))]  # int, bool


def describe(objects: Sequence[object]) -> NDArray[np.int64]:
    """The descriptor of ``objects`` (module docstring; each :func:`packable`).

    Parameters
    ----------
    objects : sequence
        The objects, in the order the loop unpacks them.

    Returns
    -------
    ndarray
        (n,) int64: the entries of every field of every object.
    """
    entries = [e for obj in objects for value in _fields(obj) for e in _entries(value)]
    return np.array(entries, dtype=np.int64)


def _slots(numba_type: Any) -> int:
    """Descriptor entries of one object of ``numba_type`` (its fields, or itself)."""
    types = _numba("core.types")
    fields = numba_type.types if isinstance(numba_type, types.BaseTuple) else (numba_type,)
    return sum(1 + 2 * t.ndim if isinstance(t, types.Array) else 1 for t in fields)


@cache
def unpacker(numba_types: tuple[Any, ...]) -> Any:
    """The compiled ``unpack(descriptor, index)``: object ``index`` (a literal) of a
    descriptor of objects of ``numba_types`` (their :func:`numba.typeof`), rebuilt.

    Memoized per types, so that a process's loops of one layout share it; its
    ``__veloce_digest__`` (the types) names the loops compiled with it
    (:func:`veloce_mj.jit.compiled`).

    Parameters
    ----------
    numba_types : tuple
        The objects' numba types, in descriptor order.

    Returns
    -------
    numba intrinsic
        Callable from compiled code only.
    """
    types = _numba("core.types")
    intrinsic = _numba("extending").intrinsic
    starts = np.cumsum([0] + [_slots(t) for t in numba_types]).tolist()

    def unpack_descriptor_typer(typingctx: Any, descriptor: Any, index: Any) -> Any:
        if not isinstance(index, types.IntegerLiteral):
            return None  # numba retries with the index as a literal
        k = index.literal_value
        result = numba_types[k]

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            return _rebuild(context, builder, sig.args[0], args[0], result, starts[k])

        return result(descriptor, index), codegen

    unpack_descriptor = intrinsic(unpack_descriptor_typer)
    unpack_descriptor.__veloce_digest__ = "descriptor:" + ";".join(map(_named, numba_types))
    return unpack_descriptor


def _named(numba_type: Any) -> str:
    """A numba type with its field names (a named tuple type's own text omits them)."""
    fields = getattr(getattr(numba_type, "instance_class", None), "_fields", None)
    return f"{numba_type}{list(fields) if fields is not None else ''}"


def _rebuild(context: Any, builder: Any, desc_type: Any, desc: Any, result: Any, at: int) -> Any:
    """LLVM IR: the object of numba type ``result`` from the descriptor's entries from
    ``at`` on."""
    cgutils, types, arrayobj = _numba("core.cgutils"), _numba("core.types"), _numba("np.arrayobj")
    make_array, populate_array = arrayobj.make_array, arrayobj.populate_array
    entries = make_array(desc_type)(context, builder, desc).data
    intp = context.get_value_type(types.intp)

    def entry(j: int) -> Any:
        return builder.load(builder.gep(entries, [intp(j)]))

    def field(t: Any, j: int) -> tuple[Any, int]:
        if isinstance(t, types.Array):
            out = make_array(t)(context, builder)
            pointer = context.get_data_type(t.dtype).as_pointer()
            populate_array(
                out,
                data=builder.inttoptr(entry(j), pointer),
                shape=cgutils.pack_array(builder, [entry(j + 1 + d) for d in range(t.ndim)], intp),
                strides=cgutils.pack_array(
                    builder, [entry(j + 1 + t.ndim + d) for d in range(t.ndim)], intp
                ),
                itemsize=context.get_abi_sizeof(context.get_data_type(t.dtype)),
                meminfo=None,  # the caller's memory: no reference count (module docstring)
            )
            return out._getvalue(), j + 1 + 2 * t.ndim
        raw = entry(j)
        if isinstance(t, types.Boolean):
            return builder.icmp_unsigned("!=", raw, raw.type(0)), j + 1
        if isinstance(t, types.Float):
            return builder.bitcast(raw, context.get_value_type(types.float64)), j + 1
        return raw, j + 1  # int64

    if not isinstance(result, types.BaseTuple):
        return field(result, at)[0]
    values = []
    for t in result.types:
        value, at = field(t, at)
        values.append(value)
    return context.make_tuple(builder, result, values)


@cache
def tuple_item() -> Any:
    """The compiled ``unpack(packed, index)`` of a plain tuple of the objects (those not
    :func:`packable`): item ``index`` (a literal)."""
    types = _numba("core.types")
    impl_ret_borrowed = _numba("core.imputils").impl_ret_borrowed
    intrinsic = _numba("extending").intrinsic

    def tuple_item_typer(typingctx: Any, packed: Any, index: Any) -> Any:
        if not isinstance(index, types.IntegerLiteral):
            return None
        k = index.literal_value

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            item = builder.extract_value(args[0], k)
            # a new reference, where numba counts them (the tuple keeps its own)
            return impl_ret_borrowed(context, builder, sig.return_type, item)

        return packed.types[k](packed, index), codegen

    item = intrinsic(tuple_item_typer)
    item.__veloce_digest__ = "tuple"
    return item


class Packed:
    """The descriptor of a fixed list of objects, rebuilt only when one of them is another
    object than at the last call (their arrays' addresses do not change while they live).

    Parameters
    ----------
    numba_types : tuple
        The objects' numba types (:func:`unpacker`'s argument).
    """

    def __init__(self, numba_types: tuple[Any, ...]) -> None:
        self.numba_types = numba_types
        self._objects: tuple[object, ...] = ()
        self._descriptor: NDArray[np.int64] = np.zeros(0, dtype=np.int64)

    def descriptor(self, objects: tuple[object, ...]) -> NDArray[np.int64]:
        """The descriptor of ``objects``, kept with them (the addresses stay valid while
        this holds them)."""
        if len(objects) != len(self._objects) or any(
            a is not b for a, b in zip(objects, self._objects, strict=True)
        ):
            self._descriptor = describe(objects)
            self._objects = objects
        return self._descriptor
