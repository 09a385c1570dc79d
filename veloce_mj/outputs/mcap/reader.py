"""Reading a run's MCAP back as numpy arrays, independently of the writer.

Uses only the ``mcap`` reader and the schemas stored in the file: JSON channels are parsed
with :mod:`json`, protobuf channels (Foxglove's typed schemas, the numeric ``veloce.*``
topics and ``/record``; earlier logs carried the numeric topics as JSON, still read) with the
``protobuf`` runtime through ``mcap-protobuf-support``'s decoder factory, which builds the
message classes from each channel's ``FileDescriptorSet``. Nothing here imports foxglove.

:func:`read` returns ``{topic: {field: array}}`` plus ``"metadata"`` (record name ->
string map), ``"schemas"`` (topic -> schema name) and ``"message_counts"`` (topic -> int).
Every topic has ``log_time_ns`` (int64, one per message) and ``t`` (s, from
:data:`~.timeline.EPOCH_NS`); ``/record`` is per recorded row (its ``t`` is the engine's time
column), ``log_time_ns`` there is per block.
:func:`result_from_log` rebuilds a :class:`~veloce_mj.engine.simulation.SimulationResult` from
``/record`` (every recorded row), or from the decimated topics of a log without it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import CorruptLogError, LogError, VeloceError
from veloce_mj.outputs.mcap import digest
from veloce_mj.outputs.mcap import record as rec

if TYPE_CHECKING:
    from mcap.records import Channel, Message, Schema
    from mcap.summary import Summary

    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult

    #: One message read back: its schema (None: schemaless channel), channel and record.
    Entry = tuple[Schema | None, Channel, Message]
    #: One metadata record read back: its name, its map and its byte offset (-1: unknown).
    Meta = tuple[str, dict[str, str], int]

EPOCH_NS = 0  # the writer's epoch (veloce_mj.outputs.mcap.timeline.EPOCH_NS), restated: no import
#: The 8 bytes an MCAP file starts and ends with.
MAGIC = b"\x89MCAP0\r\n"
# LogError and CorruptLogError live in veloce_mj.errors (imported above, so that
# `from veloce_mj.outputs.mcap.reader import LogError` keeps working; not re-documented here).

#: Status of a result rebuilt from a log cut short (the run went further than its log).
TRUNCATED = "truncated"

__all__ = [
    "MAGIC",
    "TRUNCATED",
    "read",
    "read_metadata",
    "result_from_log",
]


def _nan(v: Any) -> float:
    """``v`` as a float, JSON ``null`` (None) as NaN."""
    return float("nan") if v is None else float(v)


def _flatten(obj: Any, prefix: str, out: dict[str, Any]) -> None:
    """Store the leaves of nested dicts ``obj`` in ``out`` under dotted keys."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(v, f"{prefix}{k}.", out)
    else:
        out[prefix[:-1]] = obj


def _stack_json(msgs: Sequence[Mapping[str, Any]]) -> dict[str, npt.NDArray[Any]]:
    """Per-field arrays of JSON messages: nested keys dotted, lists as (m, k)."""
    rows = []
    for msg in msgs:
        flat: dict[str, Any] = {}
        _flatten(msg, "", flat)
        rows.append(flat)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    out = {}
    for k in keys:
        vals = [r.get(k) for r in rows]
        if all(isinstance(v, list) for v in vals if v is not None):
            width = max((len(v) for v in vals if v is not None), default=0)
            out[k] = np.array(
                [[_nan(x) for x in v] if v is not None else [math.nan] * width for v in vals],
                dtype=float,
            ).reshape(len(vals), width)
        elif all(v is None or isinstance(v, int | float) for v in vals):
            out[k] = np.array([_nan(v) for v in vals], dtype=float)
        else:
            out[k] = np.array(vals, dtype=object)
    return out


def _ts(msg: Any) -> int:
    """Nanoseconds of a protobuf ``Timestamp`` (protobuf messages are untyped: Any)."""
    return int(msg.seconds) * 1_000_000_000 + int(msg.nanos)


def _frame_transforms(msgs: Sequence[Any]) -> dict[str, npt.NDArray[Any]]:
    frames = list(dict.fromkeys(tr.child_frame_id for m in msgs for tr in m.transforms))
    col = {f: i for i, f in enumerate(frames)}
    m, k = len(msgs), len(frames)
    trans, rot = np.full((m, k, 3), np.nan), np.full((m, k, 4), np.nan)
    stamp = np.zeros((m, k), dtype=np.int64)
    parent = [""] * k
    for i, msg in enumerate(msgs):
        for tr in msg.transforms:
            j = col[tr.child_frame_id]
            v, q = tr.translation, tr.rotation
            trans[i, j] = (v.x, v.y, v.z)
            rot[i, j] = (q.x, q.y, q.z, q.w)
            stamp[i, j] = _ts(tr.timestamp)
            parent[j] = tr.parent_frame_id
    return {
        "child_frame_id": np.array(frames),
        "parent_frame_id": np.array(parent),
        "translation": trans,
        "rotation": rot,
        "timestamp_ns": stamp,
    }


def _joint_states(msgs: Sequence[Any]) -> dict[str, npt.NDArray[Any]]:
    joints = list(dict.fromkeys(j.name for m in msgs for j in m.joints))
    col = {n: i for i, n in enumerate(joints)}
    shape = (len(msgs), len(joints))
    out = {f: np.full(shape, np.nan) for f in ("position", "velocity", "acceleration", "effort")}
    for i, msg in enumerate(msgs):
        for js in msg.joints:
            j = col[js.name]
            for f in out:
                if js.HasField(f):
                    out[f][i, j] = getattr(js, f)
    out = {k: v for k, v in out.items() if not np.isnan(v).all() or k == "position"}
    out["name"] = np.array(joints)
    out["timestamp_ns"] = np.array([_ts(m.timestamp) for m in msgs], dtype=np.int64)
    return out


def _pose_in_frame(msgs: Sequence[Any]) -> dict[str, npt.NDArray[Any]]:
    return {
        "frame_id": np.array([m.frame_id for m in msgs]),
        "position": np.array(
            [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in msgs], dtype=float
        ).reshape(-1, 3),
        "orientation": np.array(
            [
                (
                    m.pose.orientation.x,
                    m.pose.orientation.y,
                    m.pose.orientation.z,
                    m.pose.orientation.w,
                )
                for m in msgs
            ],
            dtype=float,
        ).reshape(-1, 4),
        "timestamp_ns": np.array([_ts(m.timestamp) for m in msgs], dtype=np.int64),
    }


def _scene_updates(msgs: Sequence[Any]) -> dict[str, Any]:
    from google.protobuf.json_format import MessageToDict

    ids, payload, dicts = [], [], []
    for m in msgs:
        ids.append([e.id for e in m.entities])
        mass = math.nan
        for e in m.entities:
            for kv in e.metadata:
                if kv.key == "mass_kg":
                    mass = float(kv.value)
        if any(d.id == "payload" for d in m.deletions):
            mass = 0.0 if math.isnan(mass) else mass
        payload.append(mass)
        dicts.append(MessageToDict(m, preserving_proto_field_name=True))
    return {
        "entity_ids": np.array(ids, dtype=object),
        "payload_kg": np.array(payload),
        "messages": np.array(dicts, dtype=object),
    }


def _protobuf(schema_name: str, msgs: Sequence[Any]) -> dict[str, Any]:
    """Per-field arrays of decoded protobuf messages of one topic, by schema."""
    if schema_name == "foxglove.FrameTransforms":
        return _frame_transforms(msgs)
    if schema_name == "foxglove.JointStates":
        return _joint_states(msgs)
    if schema_name == "foxglove.PoseInFrame":
        return _pose_in_frame(msgs)
    if schema_name == "foxglove.SceneUpdate":
        return _scene_updates(msgs)
    if schema_name == rec.SCHEMA_NAME:
        return rec.decode_blocks(msgs)
    out: dict[str, Any] = {}
    _stack_fields(msgs, msgs[0].DESCRIPTOR, lambda m: m, "", out)
    return out


def _is_repeated(field: Any) -> bool:
    """Whether a protobuf ``FieldDescriptor`` is a repeated field."""
    flag = getattr(field, "is_repeated", None)  # protobuf >= 6; older ones have .label
    return bool(flag) if flag is not None else field.label == field.LABEL_REPEATED


def _stack_fields(
    msgs: Sequence[Any],
    desc: Any,
    get: Callable[[Any], Any],
    prefix: str,
    out: dict[str, Any],
) -> None:
    """Per-field arrays of protobuf messages (the numeric ``veloce.*`` topics): nested
    messages dotted (``error_mm.norm``), numbers as floats (m,), repeated numbers (m, k)
    (NaN-padded when rows differ in length), anything else as an object array."""
    from google.protobuf.descriptor import FieldDescriptor

    numeric = {FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT}
    for f in desc.fields:
        name = prefix + f.name

        def value(m: Any, f: Any = f, get: Callable[[Any], Any] = get) -> Any:
            return getattr(get(m), f.name)

        if f.message_type is not None and not _is_repeated(f):
            _stack_fields(msgs, f.message_type, value, name + ".", out)
        elif f.type in numeric and _is_repeated(f):
            rows = [list(value(m)) for m in msgs]
            width = max((len(r) for r in rows), default=0)
            out[name] = np.array(
                [r + [math.nan] * (width - len(r)) for r in rows], dtype=float
            ).reshape(len(rows), width)
        elif f.type in numeric:
            out[name] = np.array([value(m) for m in msgs], dtype=float)
        else:
            out[name] = np.array([value(m) for m in msgs], dtype=object)


def read(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, Any]:
    """Read a run's MCAP into numpy arrays per topic and field.

    A finalized file is read through its summary and chunk indexes, checking each chunk's
    CRC; a file without a usable summary (the writer was killed) is read record by record up
    to where it was cut (:func:`_scan`), which also tells a cut from a damaged record.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file.
    topics : iterable, optional
        Only these topics (default: all).

    Returns
    -------
    dict
        ``{topic: {field: array}}`` with, per topic, ``log_time_ns`` and ``t`` (s), plus
        the keys ``"metadata"`` ({record name: {key: str}}), ``"schemas"`` ({topic: schema
        name}), ``"message_counts"`` ({topic: n}, from the summary), ``"finalized"``
        (whether the file has a summary section) and ``"truncated"`` (the file was cut
        short, e.g. the process was killed: what precedes the cut is returned).

    Raises
    ------
    LogError
        The file is missing, unreadable or is not an MCAP file.
    CorruptLogError
        A record inside the file is damaged (a chunk failing its CRC or
        its decompression, a record that does not parse, a length running past the end
        of a finalized file); the message names the file and the record's byte offset.
    """
    from mcap_protobuf.decoder import DecoderFactory

    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: MCAP file not found")
    wanted = None if topics is None else list(topics)
    try:
        try:
            summary, metadata, messages = _indexed(path, wanted)
            truncated = False
        except OSError:
            raise
        except Exception as exc:  # no valid summary, or a bad chunk: read record by record
            summary, metadata, messages, truncated = _scan(path, wanted, exc)
    except OSError as exc:
        raise LogError(f"{path}: cannot read the MCAP file: {exc.strerror or exc}") from None
    broken = digest.verify([(name, record) for name, record, _ in metadata])
    if broken is not None:
        raise CorruptLogError(str(path), metadata[broken[0]][2], "metadata", broken[1])
    factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    raw: dict[str, list[Any]] = {}
    times: dict[str, list[int]] = {}
    schema_of: dict[str, str] = {}
    for schema, channel, message in messages:
        topic = channel.topic
        try:
            if channel.id not in decoders:
                if channel.message_encoding == "json":
                    decoders[channel.id] = json.loads
                else:
                    decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                schema_of[topic] = schema.name if schema is not None else ""
            dec = decoders[channel.id]
            raw.setdefault(topic, []).append(dec(message.data) if dec else message.data)
        except Exception as exc:  # a message its schema cannot decode
            raise LogError(
                f"{path}: message on {topic} at log time {message.log_time} ns cannot be "
                f"decoded ({type(exc).__name__}: {exc})"
            ) from None
        times.setdefault(topic, []).append(message.log_time)
    out: dict[str, Any] = {}
    for topic, msgs in raw.items():
        name = schema_of.get(topic, "")
        if msgs and isinstance(msgs[0], dict):
            fields = _stack_json(msgs)
        elif msgs and isinstance(msgs[0], bytes | bytearray | memoryview):
            fields = {"data": np.array(msgs, dtype=object)}
        else:
            fields = _protobuf(name, msgs)
        lt = np.array(times[topic], dtype=np.int64)
        fields["log_time_ns"] = lt
        if "t" not in fields:  # /record has its own per-row "t" column
            fields["t"] = (lt - EPOCH_NS) / 1e9
        out[topic] = fields
    counts: dict[str, int] = {}
    if summary is not None:
        if summary.statistics is not None:
            by_id = summary.statistics.channel_message_counts
            counts = {ch.topic: int(by_id.get(cid, 0)) for cid, ch in summary.channels.items()}
        for ch in summary.channels.values():
            if ch.topic not in schema_of and ch.schema_id in summary.schemas:
                schema_of[ch.topic] = summary.schemas[ch.schema_id].name
    out["metadata"] = {name: record for name, record, _ in metadata if not digest.is_digest(name)}
    out["schemas"] = schema_of
    out["message_counts"] = counts or {k: len(v) for k, v in raw.items()}
    out["finalized"] = summary is not None
    out["truncated"] = truncated
    return out


def _indexed(
    path: Path, wanted: list[str] | None
) -> tuple[Summary | None, list[Meta], list[Entry]]:
    """Read through the summary and chunk indexes (a finalized file), checking chunk CRCs;
    the metadata records in file order, each with its byte offset."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        records = list(reader.iter_metadata())
        offsets = [ix.offset for ix in summary.metadata_indexes] if summary else [-1] * len(records)
        metadata = [(m.name, dict(m.metadata), o) for m, o in zip(records, offsets, strict=True)]
        messages = (
            [] if wanted == [] else list(reader.iter_messages(topics=wanted, log_time_order=True))
        )
    return summary, metadata, messages


def _scan(
    path: Path, wanted: list[str] | None, first_error: BaseException
) -> tuple[None, list[Meta], list[Entry], bool]:
    """Read a file without a usable summary record by record, up to where it was cut.

    A record whose length runs past the end of the file is where the writer was cut off
    (killed while writing: everything before it is kept); in a file that still ends with
    the MCAP magic (finalized) such a record is damage instead. A complete record that does
    not parse, or a chunk that fails its decompression or CRC, is damage.

    Returns
    -------
    summary : None
        No summary (the place of the summary in a finalized file's answer).
    metadata : list
        (record name, {key: value}, byte offset), in file order.
    messages : list
        The messages, in log-time order.
    cut : bool
        Whether the file was cut short.

    Raises
    ------
    LogError
        Not even the header is readable (not an MCAP file).
    CorruptLogError
        A damaged record (its byte offset from the start of the file).
    """
    import struct

    from mcap.opcode import Opcode
    from mcap.records import Channel, Message, Metadata, Schema

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: list[Meta] = []
    messages: list[Entry] = []
    size = path.stat().st_size
    n_records, ended = 0, False
    with open(path, "rb") as f:
        finalized = size >= 2 * len(MAGIC) and _tail(f) == MAGIC
        f.seek(0)
        if f.read(len(MAGIC)) != MAGIC:
            raise LogError(
                f"{path}: not a readable MCAP file ({type(first_error).__name__}: {first_error})"
            )
        offset = len(MAGIC)
        while True:
            head = f.read(9)
            if len(head) < 9:  # the end, or cut inside a record's opcode and length
                break
            opcode, length = struct.unpack("<BQ", head)
            if length > size - offset - 9:
                if finalized:
                    raise CorruptLogError(
                        str(path),
                        offset,
                        _record_kind(opcode),
                        f"its length ({length} bytes) runs past the end of the file",
                    )
                break  # the cut: keep what came before it
            try:
                records = _parse(opcode, f.read(length))
            except Exception as exc:
                raise CorruptLogError(
                    str(path), offset, _record_kind(opcode), f"{type(exc).__name__}: {exc}"
                ) from None
            n_records += 1
            for record in records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    metadata.append((record.name, dict(record.metadata), offset))
                elif isinstance(record, Message):
                    ch = channels.get(record.channel_id)
                    if ch is not None and (wanted is None or ch.topic in wanted):
                        messages.append((schemas.get(ch.schema_id), ch, record))
            offset += 9 + length
            if opcode == Opcode.FOOTER:
                ended = True
                break
    if n_records == 0:
        raise LogError(
            f"{path}: not a readable MCAP file ({type(first_error).__name__}: {first_error})"
        )
    messages.sort(key=lambda m: m[2].log_time)
    return None, metadata, messages, not ended


def _tail(f: Any) -> bytes:
    """The last bytes (as many as the magic) of an open binary file."""
    import os

    f.seek(-len(MAGIC), os.SEEK_END)
    data: bytes = f.read(len(MAGIC))
    return data


def _record_kind(opcode: int) -> str:
    """A record's kind by its MCAP opcode, in words ("chunk", "metadata", ...)."""
    from mcap.opcode import Opcode

    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"record (unknown opcode 0x{opcode:02x})"


def _parse(opcode: int, body: bytes) -> list[Any]:
    """The records of one complete MCAP record body: a chunk's records (decompressed and
    CRC-checked), or the record itself for the kinds the reader uses; [] for the others.

    Raises
    ------
    Exception
        Whatever the ``mcap`` parsers raise on damaged bytes.
    """
    import io

    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
    from mcap.stream_reader import breakup_chunk

    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.CHUNK:
        chunk = Chunk.read(stream)
        return list(breakup_chunk(chunk, validate_crc=True))
    if opcode == Opcode.MESSAGE:
        return [Message.read(stream, len(body))]
    kinds: dict[int, Any] = {
        Opcode.HEADER: Header,
        Opcode.SCHEMA: Schema,
        Opcode.CHANNEL: Channel,
        Opcode.METADATA: Metadata,
        Opcode.FOOTER: Footer,
    }
    kind = kinds.get(opcode)
    return [] if kind is None else [kind.read(stream)]


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Only the metadata records of a log ({record name: {key: str}}).

    Raises
    ------
    LogError
        The file is missing or is not a readable MCAP.
    """
    metadata: dict[str, dict[str, str]] = read(path, topics=[])["metadata"]
    return metadata


# --------------------------------------------------------------------------- replay


def _json_field(record: Mapping[str, str], key: str, default: Any = None) -> Any:
    """The JSON value of ``record[key]`` (``default`` when absent or not JSON)."""
    try:
        return json.loads(record[key])
    except (KeyError, ValueError, TypeError):
        return default


def _scenario_from(meta: dict[str, dict[str, str]]) -> Scenario:
    """The logged scenario, validated again when it still is valid (else taken as is)."""
    from veloce_mj.engine import scenario as sc

    params = meta.get("parameters", {})
    info = meta.get("scenario", {})
    raw = _json_field(params, "scenario_json", {}) or {}
    path = info.get("path") or None

    def strip(d: Any) -> Any:
        return {k: strip(v) for k, v in d.items() if v is not None} if isinstance(d, dict) else d

    try:
        s = sc.validate(strip(raw), path or "<log>")
    except VeloceError:
        s = sc.Scenario(data=raw)
    return sc.Scenario(
        data=s.data,
        path=Path(path) if path else None,
        text=info.get("text", ""),
        overrides=_json_field(info, "overrides", {}) or {},
    )


def result_from_log(path: str | Path) -> SimulationResult:
    """Rebuild what metrics and plots need from a run's MCAP alone.

    Uses ``/record`` (every recorded row, exact) when present and complete, else the
    decimated per-row topics (``/joint_states``, ``/cartesian``, ...).

    A log that holds less than its run (cut short: the process was killed; or its writing
    stopped early, ``log_end`` says ``complete: false``) gives the rows it holds with status
    :data:`TRUNCATED`, ``stop_time`` the time of its last row, and a message saying where
    and why it ends and how the run itself ended when the log says so. A log written as the
    run went (``log_start`` record) and cut before its end has no ``run`` record: its run
    facts come from ``log_start``, its payload changes from ``/payload``.

    Returns
    -------
    SimulationResult
        A :class:`~veloce_mj.engine.simulation.SimulationResult` with the logged scenario, status,
        message, stop time and run facts; ``.metrics()`` gives the live run's metrics.

    Raises
    ------
    LogError
        Unreadable file, a log without the run's signals, or a log cut before
        its first recorded rows (nothing to replay).
    CorruptLogError
        A damaged record in the file.
    """
    from veloce_mj.engine.simulation import SimulationResult

    data = read(path, topics=["/record"])
    meta = data["metadata"]
    run, start = meta.get("run"), meta.get("log_start")
    if run is None and start is None:
        raise LogError(f"{path}: not a veloce-mj run log (no 'run' metadata record)")
    cut = _cut(data, meta)
    cols = _columns_from_record(data.get("/record"))
    if cols is None and run is not None and cut is None and not _json_field(run, "rows", 1):
        cols = _empty_columns(_json_field(run, "signals", {}) or {})
    if cols is None:
        try:
            cols = _columns_from_topics(read(path))
        except (LogError, ValueError, KeyError):
            if cut is None:
                raise
            cols = None
    if cols is None or (cut is not None and not len(cols["t"])):
        raise LogError(
            f"{path}: the log ends before its first recorded rows ({cut}): nothing to replay"
        )
    arrays: dict[str, Any] = {k: cols[k] for k in SimulationResult.ARRAYS}  # keyword args
    signals = {
        k[len(rec.SIGNAL_PREFIX) :]: (v[:, None] if v.ndim == 1 else v)
        for k, v in cols.items()
        if k.startswith(rec.SIGNAL_PREFIX)
    }
    facts = _result_facts(meta) if run is not None else _start_facts(start or {}, path)
    facts["payload_events"] = [tuple(e) for e in facts.get("payload_events", [])]
    facts["joint_names"] = tuple(facts.get("joint_names", ()))
    if cut is not None:
        end = float(arrays["t"][-1])
        was = f"; the run itself: {facts['status']}" if run is not None else ""
        if run is not None and facts.get("message"):
            was += f" ({facts['message']})"
        facts.update(
            status=TRUNCATED, message=f"log truncated at t = {end:.4f} s: {cut}{was}", stop_time=end
        )
    return SimulationResult(scenario=_scenario_from(meta), **arrays, signals=signals, **facts)


def _cut(data: Mapping[str, Any], meta: Mapping[str, Mapping[str, str]]) -> str | None:
    """Why the log holds less than its run, or None when it is complete."""
    end = meta.get("log_end")
    if end is not None and end.get("complete") == "true":
        return None  # written after every message: a cut after it loses only the summary
    if end is not None and end.get("complete") == "false":
        return f"writing the log stopped early ({end.get('reason') or 'no reason given'})"
    if data["truncated"]:
        return "the file was cut short (the writer was killed before it finished the file)"
    if end is None and "log_start" in meta:
        return "the writer did not finish the log (the process ended before the run did)"
    return None


def _start_facts(start: Mapping[str, str], path: str | Path) -> dict[str, Any]:
    """The result's scalar fields of a streamed log cut short: from its ``log_start`` record
    (time steps, torque limit, joints) and its ``/payload`` topic (the payload changes)."""
    mapping = {
        "timestep": "timestep_s",
        "control_period": "control_period_s",
        "torque_limit": "torque_limit_nm",
        "joint_names": "joint_names",
    }
    out: dict[str, Any] = {k: _json_field(start, v) for k, v in mapping.items() if v in start}
    out = {k: v for k, v in out.items() if v is not None}
    payload = read(path, topics=["/payload"]).get("/payload", {})
    events = []
    for t, mass in zip(payload.get("t_s", []), payload.get("mass_kg", []), strict=False):
        if t > 0 or mass != 0:  # the message at t = 0 says the payload the run starts with
            events.append((float(t), float(mass)))
    out.update(status=TRUNCATED, message="", payload_events=events)
    return out


def _result_facts(meta: dict[str, dict[str, str]]) -> dict[str, Any]:
    """The result's scalar fields from the ``result`` record (or the older ``run`` one)."""
    import dataclasses

    from veloce_mj.engine.simulation import SimulationResult

    names_ = (
        {f.name for f in dataclasses.fields(SimulationResult)}
        - set(SimulationResult.ARRAYS)
        - {"scenario", "signals"}
    )
    record = meta.get("result")
    if record:
        return {k: _json_field(record, k) for k in record if k in names_}
    run = meta.get("run", {})
    mapping = {
        "stop_time": "stop_time_s",
        "wall_time_s": "wall_time_s",
        "physics_steps": "physics_steps",
        "timestep": "timestep_s",
        "control_period": "control_period_s",
        "torque_limit": "torque_limit_nm",
        "payload_events": "payload_events",
        "joint_names": "joint_names",
    }
    out: dict[str, Any] = {
        "status": run.get("status", "completed"),
        "message": run.get("message", ""),
    }
    out.update({k: _json_field(run, v) for k, v in mapping.items() if v in run})
    return out


_VECTOR_ARRAYS = ("q", "q_dot", "q_meas", "q_d", "q_dot_d", "X", "X_d", "torque", "torque_cmd")


def _columns_from_record(
    block: Mapping[str, npt.NDArray[Any]] | None,
) -> dict[str, npt.NDArray[Any]] | None:
    """The result's columns from ``/record`` (vector arrays 2-D), None without it."""
    if not block or "t" not in block:
        return None
    out = {k: v for k, v in block.items() if k != "log_time_ns"}
    for k in _VECTOR_ARRAYS:
        if k in out and out[k].ndim == 1:
            out[k] = out[k][:, None]
    return out


def _empty_columns(signal_widths: Mapping[str, int]) -> dict[str, npt.NDArray[np.float64]]:
    """Zero-row columns of a log of a run that recorded no row."""
    out: dict[str, npt.NDArray[np.float64]] = {k: np.zeros((0, 4)) for k in _VECTOR_ARRAYS}
    out.update({k: np.zeros(0) for k in ("t", "loop_gap", "payload")})
    out.update({rec.SIGNAL_PREFIX + k: np.zeros((0, int(w))) for k, w in signal_widths.items()})
    return out


def _columns_from_topics(data: dict[str, Any]) -> dict[str, npt.NDArray[Any]]:
    """The result's columns from the decimated per-row topics (a log without ``/record``)."""
    try:
        js, jd = data["/joint_states"], data["/joint_states/desired"]
        cart, tq, ctrl, health = (
            data["/cartesian"],
            data["/torques"],
            data["/controller"],
            data["/health"],
        )
    except KeyError as exc:
        raise LogError(f"log has neither /record nor the per-row topic {exc}") from None
    axes = ("x", "y", "z", "s")
    names = list(js["name"])

    def by_joint(fields: Mapping[str, npt.NDArray[Any]], group: str) -> npt.NDArray[Any]:
        return np.column_stack([fields[f"{group}.{n}"] for n in names])

    out = {
        "t": js["t"],
        "q": js["position"],
        "q_dot": js["velocity"],
        "torque": js["effort"],
        "q_d": jd["position"],
        "q_dot_d": jd["velocity"],
        "X": np.column_stack([cart[f"actual.{a}"] for a in axes]),
        "X_d": np.column_stack([cart[f"desired.{a}"] for a in axes]),
        "torque_cmd": by_joint(tq, "commanded"),
        "q_meas": by_joint(ctrl, "q_meas"),
        "loop_gap": health["loop_gap_m"],
        "payload": health["payload_kg"],
    }
    groups = {k.split(".")[0] for k in tq if k.startswith("tau_")}
    for g in sorted(groups):
        out[rec.SIGNAL_PREFIX + g] = by_joint(tq, g)
    for k, v in ctrl.items():
        if k in ("log_time_ns", "t") or k.startswith("q_meas."):
            continue
        out[rec.SIGNAL_PREFIX + k] = np.asarray(v, dtype=float)
    return out
