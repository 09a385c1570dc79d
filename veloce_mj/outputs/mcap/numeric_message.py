"""Protobuf messages of doubles with a fixed shape: the plottable per-row topics.

``/cartesian`` (``veloce.Cartesian``), ``/torques`` (``veloce.Torques``), ``/controller``
(``veloce.Controller``) and ``/health`` (``veloce.Health``) carry numbers only, in a shape
fixed for the whole run. :class:`NumericMessage` describes one such message from a ``spec``
(top-level key -> list of sub-keys, an int k > 1 or None):

- a list of sub-keys is a nested message of ``double`` fields (``desired.x``,
  ``applied.q1``);
- an int k > 1 is a ``repeated double`` of k values (packed, as proto3 does by default);
- None (or 1) is one ``double``.

The schema is a ``FileDescriptorSet`` built with protobuf's own ``descriptor_pb2``, stored
in the file like every protobuf channel, so Foxglove and any protobuf reader decode the
messages; message paths read like the fields (``/cartesian.error_mm.norm``). Encoding goes
through the vectorized encoder (:mod:`~veloce_mj.outputs.mcap.encode`), for all rows at once,
much faster than the same numbers as JSON text. Doubles are kept exactly (NaN and
infinities too), where JSON needed ``null``.

Keys become protobuf field names: characters other than letters, digits and ``_`` become
``_`` (and a leading digit gets a ``_`` prefix); the reader returns those names.
"""

from __future__ import annotations

import functools
import re
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.outputs.mcap import encode as enc

if TYPE_CHECKING:
    from foxglove import Schema

PACKAGE = "veloce"


def field_name(key: Any) -> str:
    """``key`` as a protobuf field name (letters, digits, ``_``; not starting with a digit)."""
    name = re.sub(r"\W", "_", str(key), flags=re.ASCII) or "_"
    return "_" + name if name[0].isdigit() else name


def _type_name(name: str) -> str:
    """A nested message type name for field ``name`` (``error_mm`` -> ``ErrorMm``)."""
    return "".join(p[:1].upper() + p[1:] for p in name.split("_") if p) or "Group"


def _unique(names: list[str]) -> list[str]:
    """``names`` with repeats made distinct: ``a, a, a`` -> ``a, a_1, a_2``."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0)
        seen[n] = k + 1
        out.append(n if k == 0 else f"{n}_{k}")
    return out


class NumericMessage:
    """A protobuf message of doubles of fixed shape, encoded from a flat row of floats.

    Parameters
    ----------
    title : str
        Fully qualified message name, ``veloce.<Name>`` (e.g. ``veloce.Cartesian``).
    spec : dict
        The message layout, in value order (see the module docstring).

    Attributes
    ----------
    width : int
        Values per row.
    schema_data : bytes
        The serialized ``FileDescriptorSet`` of the message.
    fields : list of str
        The protobuf field names of the top-level keys, in spec order.
    """

    def __init__(self, title: str, spec: dict[str, Any]) -> None:
        from google.protobuf import descriptor_pb2 as dp

        package, _, name = title.rpartition(".")
        self.title = title
        fdp = dp.FileDescriptorProto(
            name=f"{package}/{name}.proto", package=package, syntax="proto3"
        )
        msg = fdp.message_type.add(name=name)
        fd = dp.FieldDescriptorProto
        items: list[enc.Item] = []
        col = 0
        self.fields = _unique([field_name(k) for k in spec])
        type_names = _unique([_type_name(f) for f in self.fields])
        for number, (fname, sub) in enumerate(zip(self.fields, spec.values(), strict=True), 1):
            # json_name = the field name: JSON views keep the names, and distinct names whose
            # camelCase forms would coincide (error_mm, errorMm) stay valid
            f = msg.field.add(name=fname, json_name=fname, number=number, label=fd.LABEL_OPTIONAL)
            if isinstance(sub, list | tuple):
                nested = msg.nested_type.add(name=type_names[number - 1])
                inner: list[enc.Item] = []
                for i, sname in enumerate(_unique([field_name(s) for s in sub]), 1):
                    nested.field.add(
                        name=sname,
                        json_name=sname,
                        number=i,
                        type=fd.TYPE_DOUBLE,
                        label=fd.LABEL_OPTIONAL,
                    )
                    inner += enc.double(i, col + i - 1)
                f.type = fd.TYPE_MESSAGE
                f.type_name = f".{title}.{nested.name}"
                items.append((number, enc.Message(*inner)))
                col += len(sub)
            elif isinstance(sub, int) and sub > 1:
                f.type = fd.TYPE_DOUBLE
                f.label = fd.LABEL_REPEATED
                items += enc.packed_doubles(number, col, sub)
                col += sub
            else:
                f.type = fd.TYPE_DOUBLE
                items += enc.double(number, col)
                col += 1
        self.width = col
        self.layout = enc.Message(*items)
        self.schema_data = dp.FileDescriptorSet(file=[fdp]).SerializeToString()

    def encode_rows(self, values: npt.ArrayLike) -> list[bytes]:
        """The serialized messages of every row of ``values`` (m, :attr:`width`)."""
        rows = np.asarray(values, dtype=float)
        rows = rows.reshape(len(rows), self.width)
        return enc.encode_rows(self.layout, rows, np.zeros(len(rows), dtype=np.int64))

    def schema(self) -> Schema:
        """The ``foxglove.Schema`` of the message (protobuf encoding)."""
        import foxglove

        return foxglove.Schema(name=self.title, encoding="protobuf", data=self.schema_data)


def numeric_message(title: str, spec: dict[str, Any]) -> NumericMessage:
    """A :class:`NumericMessage`, memoized per process (its descriptor is built once)."""
    frozen = tuple((k, tuple(v) if isinstance(v, list | tuple) else v) for k, v in spec.items())
    return _cached(title, frozen)


@functools.lru_cache(maxsize=64)
def _cached(title: str, frozen: tuple[tuple[str, Any], ...]) -> NumericMessage:
    return NumericMessage(title, {k: list(v) if isinstance(v, tuple) else v for k, v in frozen})
