"""The ``/record`` topic: every recorded row of the run, at full resolution, in blocks.

The Foxglove topics are decimated (``log_every``); ``/record`` keeps the engine's arrays
exactly, so that ``veloce replay`` recomputes the live run's metrics from the log alone.
Each message is one ``veloce.RecordBlock`` (protobuf, schema stored in the file as a
``FileDescriptorSet`` like any protobuf channel, so any MCAP/protobuf reader decodes it)::

    syntax = "proto3";
    package veloce;
    message Column { string name = 1; uint32 width = 2; repeated double values = 3; }
    message RecordBlock { uint64 first_row = 1; uint32 rows = 2; repeated Column columns = 3; }

``values`` holds ``rows x width`` doubles, row-major; column names are the
:class:`~veloce_mj.engine.simulation.SimulationResult` array names and ``signals/<name>`` for the
controller's signals. The schema is built with protobuf's ``descriptor_pb2``; the blocks are
encoded here by hand (a packed repeated double is its raw little-endian bytes, copied
without a per-value step); decoding uses the ``protobuf`` runtime through
``mcap-protobuf-support`` (:mod:`veloce_mj.outputs.mcap.reader`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.outputs.mcap.encode import key, varint

SCHEMA_NAME = "veloce.RecordBlock"
SIGNAL_PREFIX = "signals/"


_VARINT, _LEN = 0, 2  # protobuf wire types of the hand-encoded blocks


def _len_field(number: int, payload: bytes) -> bytes:
    """A length-delimited field (string, bytes, nested message or packed values)."""
    return key(number, _LEN) + varint(len(payload)) + payload


def _int_field(number: int, value: int) -> bytes:
    """A varint field (non-negative integer)."""
    return key(number, _VARINT) + varint(value)


def schema_data() -> bytes:
    """The serialized ``FileDescriptorSet`` of ``veloce/record.proto`` (``descriptor_pb2``)."""
    from google.protobuf import descriptor_pb2 as dp

    F = dp.FieldDescriptorProto
    fdp = dp.FileDescriptorProto(name="veloce/record.proto", package="veloce", syntax="proto3")
    messages = {
        "Column": [
            ("name", 1, F.LABEL_OPTIONAL, F.TYPE_STRING, ""),
            ("width", 2, F.LABEL_OPTIONAL, F.TYPE_UINT32, ""),
            ("values", 3, F.LABEL_REPEATED, F.TYPE_DOUBLE, ""),
        ],
        "RecordBlock": [
            ("first_row", 1, F.LABEL_OPTIONAL, F.TYPE_UINT64, ""),
            ("rows", 2, F.LABEL_OPTIONAL, F.TYPE_UINT32, ""),
            ("columns", 3, F.LABEL_REPEATED, F.TYPE_MESSAGE, ".veloce.Column"),
        ],
    }
    for name, fields in messages.items():
        message = fdp.message_type.add(name=name)
        for fname, number, label, ftype, type_name in fields:
            field = message.field.add(
                name=fname, number=number, label=label, type=ftype, json_name=fname
            )
            if type_name:
                field.type_name = type_name
    data: bytes = dp.FileDescriptorSet(file=[fdp]).SerializeToString()  # protobuf: untyped
    return data


def record_columns(
    arrays: Mapping[str, npt.ArrayLike],
    signals: Mapping[str, npt.ArrayLike],
    n: int | None = None,
) -> dict[str, npt.NDArray[np.float64]]:
    """Engine arrays then controller signals as 2-D float64 columns (rows, width), by record
    column name (``signals/<name>`` for a signal), in that order.

    Parameters
    ----------
    arrays : mapping of str to array_like, each (rows,) or (rows, k)
        The result's arrays, by name (:attr:`SimulationResult.ARRAYS` order).
    signals : mapping of str to array_like, each (rows,) or (rows, k)
        The controller's signals, by name.
    n : int, optional
        Only the first n rows (default: all). Views, not copies, of float64 arrays.
    """
    cols: dict[str, npt.NDArray[np.float64]] = {}
    for name, value in arrays.items():
        cols[name] = np.asarray(value, dtype=float)[:n]
    for name, value in signals.items():
        cols[SIGNAL_PREFIX + name] = np.asarray(value, dtype=float)[:n]
    return {
        k: v[:, None] if v.ndim == 1 else v.reshape(v.shape[0], int(np.prod(v.shape[1:])))
        for k, v in cols.items()
    }


class BlockEncoder:
    """Encodes ``RecordBlock`` messages of fixed columns (headers computed once).

    Parameters
    ----------
    columns : mapping
        Column name -> (n, width) float64 array (all rows of the run).
    """

    def __init__(self, columns: Mapping[str, npt.ArrayLike]) -> None:
        # no copy here: each block's rows are copied once, by tobytes (C order)
        self.columns = {k: np.asarray(v, dtype="<f8") for k, v in columns.items()}
        self._heads = {
            k: _len_field(1, k.encode()) + _int_field(2, v.shape[1])
            for k, v in self.columns.items()
        }

    def encode(self, start: int, stop: int) -> bytes:
        """One ``RecordBlock`` with rows [start, stop) of every column."""
        parts = [_int_field(1, start), _int_field(2, stop - start)]
        for name, arr in self.columns.items():
            raw = arr[start:stop].tobytes()
            head = self._heads[name]
            body_len = len(head) + 1 + len(varint(len(raw))) + len(raw)
            parts += [b"\x1a", varint(body_len), head, b"\x1a", varint(len(raw)), raw]
        return b"".join(parts)


def decode_blocks(blocks: Sequence[Any]) -> dict[str, npt.NDArray[np.float64]]:
    """Concatenate decoded ``RecordBlock`` messages (protobuf objects) into arrays.

    Columns of width 1 come back 1-D (n,), the others (n, width); blocks are ordered by
    ``first_row`` and must be contiguous (a gap raises ``ValueError``).
    """
    blocks = sorted(blocks, key=lambda b: b.first_row)
    parts: dict[str, list[np.ndarray]] = {}
    widths: dict[str, int] = {}
    expected = 0
    for b in blocks:
        if b.first_row != expected:
            raise ValueError(f"/record: rows {expected}..{b.first_row} missing")
        expected = b.first_row + b.rows
        for c in b.columns:
            w = max(int(c.width), 1)
            widths[c.name] = w
            parts.setdefault(c.name, []).append(
                np.asarray(c.values, dtype=float).reshape(b.rows, w)
            )
    out = {}
    for name, chunks in parts.items():
        arr = np.concatenate(chunks) if chunks else np.zeros((0, widths[name]))
        out[name] = arr[:, 0] if widths[name] == 1 else arr
    return out
