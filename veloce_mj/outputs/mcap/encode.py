"""Vectorized protobuf encoding of the Foxglove messages logged at every row.

Building one foxglove-sdk message object per field per row is slow (a ``FrameTransforms``
has 15 frames); logging must stay a small part of a run's time, so the per-row topics are
encoded here for all rows at once, with numpy, against the very schemas the SDK ships
(``foxglove.messages.FrameTransforms.get_schema()`` etc., which the channels carry). A
protobuf message of doubles and constant strings has a fixed layout once the length of the
row's timestamp is fixed: rows are grouped by that length and each group is one
``(m, length)`` byte array filled column by column (the encoded timestamps and their
groups, :func:`stamps`, are computed once for all the topics of the same rows). Every field
is written explicitly (zeros too, which protobuf readers accept). ``tests/test_logging.py``
checks the bytes decode to the same messages as the SDK's own encoding.

Field numbers (foxglove schemas, proto3): ``Timestamp{seconds=1 int64, nanos=2 int32}``,
``Vector3{x=1, y=2, z=3}``, ``Quaternion{x=1, y=2, z=3, w=4}``,
``FrameTransform{timestamp=1, parent_frame_id=2, child_frame_id=3, translation=4,
rotation=5}``, ``FrameTransforms{transforms=1}``, ``JointState{name=1, position=2,
velocity=3, acceleration=4, effort=5}``, ``JointStates{timestamp=1, joints=2}``,
``Pose{position=1, orientation=2}``, ``PoseInFrame{timestamp=1, frame_id=2, pose=3}``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
import numpy.typing as npt

_VARINT, _I64, _LEN = 0, 1, 2


def varint(value: int) -> bytes:
    """Protobuf base-128 varint of a non-negative integer."""
    out = bytearray()
    while value >= 0x80:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def key(number: int, wire: int) -> bytes:
    """A field key (tag)."""
    return varint((number << 3) | wire)


def varints(values: npt.ArrayLike) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    """Varints of non-negative integers (m,): bytes (m, 10) left-aligned and lengths (m,)."""
    v = np.asarray(values, dtype=np.uint64).copy()
    m = len(v)
    out = np.zeros((m, 10), dtype=np.uint8)
    lengths = np.ones(m, dtype=np.int64)
    for i in range(10):
        low = (v & np.uint64(0x7F)).astype(np.uint8)
        v >>= np.uint64(7)
        more = v > 0
        out[:, i] = low | (more.astype(np.uint8) << 7)
        lengths += more
        if not more.any():
            break
    return out, lengths


@dataclass(frozen=True)
class Double:
    """A per-row double: column ``col`` of the value matrix."""

    col: int


class Stamp:
    """The row's encoded ``Timestamp`` message body (variable length)."""


STAMP = Stamp()
#: A flat piece of a message layout: constant bytes, a per-row double or the row's timestamp.
Part: TypeAlias = bytes | Double | Stamp
#: An item of a :class:`Message`: a flat part, or a nested message ``(field number, Message)``.
Item: TypeAlias = "bytes | Double | Stamp | tuple[int, Message]"


def _length(parts: Sequence[Part], stamp_len: int) -> int:
    """Bytes of ``parts`` once each timestamp takes ``stamp_len`` bytes."""
    return sum(
        len(p) if isinstance(p, bytes) else 8 if isinstance(p, Double) else stamp_len for p in parts
    )


class Message:
    """A protobuf message layout: constant bytes, per-row doubles and the row's timestamp.

    Built from field helpers; :meth:`parts` resolves the length prefixes for a timestamp
    length. Nested messages are ``(field number, Message)`` items.
    """

    def __init__(self, *items: Item) -> None:
        self.items = list(items)
        self._plans: dict[int, Plan] = {}

    def plan(self, stamp_len: int) -> Plan:
        """The byte template of this layout for a timestamp length (cached)."""
        if stamp_len not in self._plans:
            self._plans[stamp_len] = Plan.of(self.parts(stamp_len), stamp_len)
        return self._plans[stamp_len]

    def parts(self, stamp_len: int) -> list[Part]:
        """Flat parts with every length prefix resolved."""
        out: list[Part] = []
        for item in self.items:
            if isinstance(item, tuple):
                number, sub = item
                inner = sub.parts(stamp_len)
                out.append(key(number, _LEN) + varint(_length(inner, stamp_len)))
                out.extend(inner)
            else:
                out.append(item)
        return out


def double(number: int, col: int) -> list[Part]:
    """Items of a ``double`` field taking value column ``col``."""
    return [key(number, _I64), Double(col)]


def packed_doubles(number: int, col: int, count: int) -> list[Part]:
    """Items of a packed ``repeated double`` field of ``count`` values from column ``col``."""
    return [key(number, _LEN) + varint(8 * count), *(Double(col + i) for i in range(count))]


def string(number: int, text: str) -> bytes:
    """A constant ``string`` field."""
    raw = text.encode()
    return key(number, _LEN) + varint(len(raw)) + raw


def timestamp(number: int) -> tuple[int, Message]:
    """A ``google.protobuf.Timestamp`` field holding the row's time."""
    return (number, Message(STAMP))


def vector3(number: int, col: int) -> tuple[int, Message]:
    """A ``foxglove.Vector3`` field from columns col..col+2."""
    return (number, Message(*double(1, col), *double(2, col + 1), *double(3, col + 2)))


def quaternion(number: int, col: int) -> tuple[int, Message]:
    """A ``foxglove.Quaternion`` field from columns col..col+3 (x, y, z, w)."""
    return (
        number,
        Message(*double(1, col), *double(2, col + 1), *double(3, col + 2), *double(4, col + 3)),
    )


@dataclass(frozen=True)
class Plan:
    """A message as a byte template with holes: ``dst`` bytes come from the row's value
    bytes at ``src`` (8 per double), timestamps go at ``stamps`` offsets."""

    template: npt.NDArray[np.uint8]  # (length,)
    dst: npt.NDArray[np.intp]  # (8 * n_doubles,) positions in the message
    src: npt.NDArray[np.intp]  # (8 * n_doubles,) positions in the row's value bytes
    stamps: tuple[int, ...]
    stamp_len: int

    @classmethod
    def of(cls, parts: Sequence[Part], stamp_len: int) -> Plan:
        """The plan of flat ``parts`` (:meth:`Message.parts`) for a timestamp length."""
        template = bytearray()
        dst: list[int] = []
        src: list[int] = []
        stamps: list[int] = []
        for p in parts:
            if isinstance(p, bytes):
                template += p
            elif isinstance(p, Double):
                dst.extend(range(len(template), len(template) + 8))
                src.extend(range(8 * p.col, 8 * p.col + 8))
                template += bytes(8)
            else:
                stamps.append(len(template))
                template += bytes(stamp_len)
        return cls(
            np.frombuffer(bytes(template), dtype=np.uint8),
            np.array(dst, dtype=np.intp),
            np.array(src, dtype=np.intp),
            tuple(stamps),
            stamp_len,
        )


@dataclass(frozen=True)
class Stamps:
    """The encoded ``Timestamp`` bodies of m rows, grouped by their length (the varint
    lengths of seconds and nanoseconds): computed once for all the messages of the rows.

    Attributes
    ----------
    m : int
        The number of rows.
    groups : tuple
        (stamp length, row indices, stamp bytes (rows, stamp length)) per length.
    """

    m: int
    groups: tuple[tuple[int, npt.NDArray[np.intp], npt.NDArray[np.uint8]], ...]


def stamps(t_ns: npt.ArrayLike) -> Stamps:
    """The encoded timestamps of rows at log times ``t_ns`` (m,), ns (see :class:`Stamps`)."""
    t = np.asarray(t_ns, dtype=np.int64)
    sec_b, sec_n = varints(t // 1_000_000_000)
    ns_b, ns_n = varints(t % 1_000_000_000)
    pairs = sec_n * 16 + ns_n  # rows with the same (seconds, nanos) varint lengths
    groups = []
    for pair in np.unique(pairs).tolist():
        rows = np.flatnonzero(pairs == pair)
        a, b = pair // 16, pair % 16
        slen = 2 + a + b
        stamp = np.empty((len(rows), slen), dtype=np.uint8)
        stamp[:, 0] = 0x08
        stamp[:, 1 : 1 + a] = sec_b[rows, :a]
        stamp[:, 1 + a] = 0x10
        stamp[:, 2 + a :] = ns_b[rows, :b]
        groups.append((slen, rows, stamp))
    return Stamps(len(t), tuple(groups))


def encode_rows(
    layout: Message,
    values: npt.ArrayLike,
    t_ns: npt.ArrayLike,
    stamped: Stamps | None = None,
) -> list[bytes]:
    """Encode one message per row.

    Parameters
    ----------
    layout : Message
        The message layout.
    values : array_like
        (m, k) float64 value matrix the layout's :class:`Double` parts index.
    t_ns : array_like
        (m,) int64 row times, ns (for the :data:`STAMP` parts).
    stamped : Stamps, optional
        The rows' encoded times, :func:`stamps` of ``t_ns``, when already computed
        (several messages of the same rows).

    Returns
    -------
    list
        m serialized messages.
    """
    vals = np.ascontiguousarray(values, dtype="<f8")
    t = np.asarray(t_ns, dtype=np.int64)
    m = len(t)
    if m <= 4:  # the live server's rows: less numpy overhead
        return [encode_row(layout, vals[i], int(t[i])) for i in range(m)]
    raw = vals.view(np.uint8).reshape(m, -1) if m else np.zeros((0, 0), np.uint8)
    if not layout.plan(0).stamps:  # no timestamp: one byte plan for every row
        return _fill(layout.plan(0), raw)
    groups = (stamped if stamped is not None else stamps(t)).groups
    if len(groups) == 1:  # every row's stamp has the same length
        slen, _, stamp = groups[0]
        return _fill(layout.plan(slen), raw, stamp)
    out: list[bytes] = [b""] * m
    for slen, rows, stamp in groups:
        for i, payload in zip(
            rows.tolist(), _fill(layout.plan(slen), raw[rows], stamp), strict=True
        ):
            out[i] = payload
    return out


def _fill(
    plan: Plan, raw: npt.NDArray[np.uint8], stamp: npt.NDArray[np.uint8] | None = None
) -> list[bytes]:
    """The messages of rows of value bytes ``raw`` (m, 8k) on one byte plan, with the
    encoded timestamps ``stamp`` (m, stamp_len) when the plan has any."""
    if plan.stamps and stamp is None:
        raise ValueError("this message has timestamps: their bytes (stamp) are required")
    buf = np.repeat(plan.template[None], len(raw), axis=0)
    buf[:, plan.dst] = raw[:, plan.src]
    if stamp is not None:
        for off in plan.stamps:
            buf[:, off : off + plan.stamp_len] = stamp
    data = buf.tobytes()
    size = buf.shape[1]
    return [data[i : i + size] for i in range(0, len(data), size)] if size else [b""] * len(raw)


def encode_row(layout: Message, values: npt.ArrayLike, t_ns: int) -> bytes:
    """Encode one message (see :func:`encode_rows`): values (k,), time t_ns (ns)."""
    raw = np.ascontiguousarray(values, dtype="<f8").view(np.uint8)
    stamp = b"\x08" + varint(t_ns // 1_000_000_000) + b"\x10" + varint(t_ns % 1_000_000_000)
    plan = layout.plan(len(stamp))
    buf = plan.template.copy()
    buf[plan.dst] = raw[plan.src]
    st = np.frombuffer(stamp, dtype=np.uint8)
    for off in plan.stamps:
        buf[off : off + len(stamp)] = st
    return buf.tobytes()


# --------------------------------------------------------------------------- layouts


@functools.lru_cache(maxsize=16)
def _frame_transforms(parent: str, children: tuple[str, ...]) -> Message:
    """``foxglove.FrameTransforms``; values per row: for child j, columns 7j..7j+6 =
    translation x, y, z and rotation x, y, z, w."""
    items: list[Item] = []
    for j, child in enumerate(children):
        c = 7 * j
        items.append(
            (
                1,
                Message(
                    timestamp(1),
                    string(2, parent),
                    string(3, child),
                    vector3(4, c),
                    quaternion(5, c + 3),
                ),
            )
        )
    return Message(*items)


@functools.lru_cache(maxsize=16)
def _joint_states(names: tuple[str, ...], fields: tuple[int, ...]) -> Message:
    """``foxglove.JointStates``; ``fields`` are JointState field numbers (2 position,
    3 velocity, 4 acceleration, 5 effort); values per row: joint j, field f at column
    ``len(fields) * j + f_index``."""
    items: list[Item] = [timestamp(1)]
    nf = len(fields)
    for j, name in enumerate(names):
        inner: list[Item] = [string(1, name)]
        for fi, number in enumerate(fields):
            inner += double(number, nf * j + fi)
        items.append((2, Message(*inner)))
    return Message(*items)


@functools.lru_cache(maxsize=16)
def pose_in_frame(frame_id: str) -> Message:
    """``foxglove.PoseInFrame``; values per row: position x, y, z, orientation x, y, z, w."""
    return Message(timestamp(1), string(2, frame_id), (3, Message(vector3(1, 0), quaternion(2, 3))))


def frame_transforms(parent: str, children: Sequence[str]) -> Message:
    """Layout of a ``foxglove.FrameTransforms`` (memoized with its byte plans per process)."""
    return _frame_transforms(parent, tuple(children))


def joint_states(names: Sequence[str], fields: Sequence[int]) -> Message:
    """Layout of a ``foxglove.JointStates`` (memoized with its byte plans per process)."""
    return _joint_states(tuple(names), tuple(fields))
