"""Writing a run to MCAP with foxglove-sdk's writer and its typed Foxglove schemas.

Topics (schema: content), poses in the ``base`` frame, SI units unless a field says otherwise:

- ``/tf`` (``foxglove.FrameTransforms``): every body but the base, parent ``base``
  (reconstructed from the recorded X, :class:`~veloce_mj.logging.scene.BodyPoses`);
- ``/scene`` (``foxglove.SceneUpdate``): the robot's geoms, one frame-locked entity per body,
  written at t = 0 and again at each payload change (payload sphere);
- ``/joint_states`` (``foxglove.JointStates``): q (rad), q_dot (rad/s), applied torque (N m);
- ``/joint_states/desired`` (``foxglove.JointStates``): q_d, q_dot_d;
- ``/pose/actual``, ``/pose/desired`` (``foxglove.PoseInFrame``): X and X_d (orientation: the
  screw angle about z);
- ``/cartesian`` (protobuf ``veloce.Cartesian``): ``desired``/``actual`` x, y, z, s (m),
  ``error_mm`` x, y, z, s, norm (X_d - X, mm);
- ``/torques`` (protobuf ``veloce.Torques``): ``applied``, ``commanded`` and each ``tau_*``
  signal of the controller (tau_pd, tau_ff, tau_adaptive, ...), N m by joint name;
- ``/controller`` (protobuf ``veloce.Controller``): every other controller signal (a double,
  or a repeated double for a vector) and ``q_meas`` (what the controller saw, rad);
- ``/health`` (protobuf ``veloce.Health``): ``loop_gap_m``, ``payload_kg``;
- ``/payload`` (JSON ``veloce.PayloadEvent``): the payload at t = 0 and at each change;
- ``/record`` (protobuf ``veloce.RecordBlock``, :mod:`~veloce_mj.logging.record`): every
  recorded row of every array, full resolution.

The per-row messages are encoded for all rows at once (:mod:`~veloce_mj.logging.encode`)
against the SDK's schemas and the numeric ``veloce.*`` schemas
(:mod:`~veloce_mj.logging.numeric_message`, exact doubles: about 1.5 us a message where the
same numbers as JSON text took 20-30 us); the scene uses the SDK's message classes. Channels,
schemas and the MCAP writer are foxglove-sdk's. The ``log`` metadata record's ``units`` maps
the message paths whose names do not carry their unit to it.

Time: log time (and every message timestamp) is simulation time in nanoseconds from
:data:`EPOCH_NS` = 0, i.e. ``log_time = round(t * 1e9)``: a run always starts at
1970-01-01T00:00:00 in Foxglove's clock, and the timeline reads as seconds of simulation.
The wall-clock date of the run is in the ``run`` metadata record. Messages are written in
log-time order.

Rate: the per-row topics carry every ``log_every``-th recorded row (default: about
:data:`DEFAULT_LOG_RATE_HZ` of simulated time, from ``output.log_every`` when set); ``/record``
carries every row, in blocks of :data:`RECORD_BLOCK_S` of simulated time, so replayed
metrics equal the live ones whatever the decimation.

Robustness: the file is always finalized (summary written) when writing ends, also on an
exception or Ctrl-C in the middle of writing (the exception is re-raised afterwards, and the
``log_end`` metadata record says ``complete: false``); a truncated result (a run that
diverged, failed or was interrupted) is written as far as it goes, its ``run`` metadata
carries the status.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import platform
import signal
import threading
import time as _time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj import names
from veloce_mj.errors import OutputError, ParameterError
from veloce_mj.logging import encode as enc
from veloce_mj.logging import record as rec
from veloce_mj.logging.numeric_message import NumericMessage, numeric_message

#: Log time of simulation time t = 0, ns (log_time = EPOCH_NS + round(t * 1e9)).
EPOCH_NS = 0
#: Default rate of the per-row topics, Hz of simulated time.
DEFAULT_LOG_RATE_HZ = 50.0
#: Simulated time covered by one ``/record`` message, s.
RECORD_BLOCK_S = 0.1
#: Default chunk compression (scenario key ``output.mcap_compression``): "lz4" (10 s PD-FF
#: run at 1 kHz: 3.2 MB in 23 ms; "none": 5.4 MB in 17 ms; "zstd": 2.4 MB in 39 ms, it
#: compresses inside the log calls).
COMPRESSION = "lz4"
#: Free space asked of the output location beyond the expected log size, bytes.
SPACE_MARGIN = 8 * 2**20

TORQUE_PREFIX = "tau_"
AXES = ("x", "y", "z", "s")

SCHEMAS = {
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/joint_states": "foxglove.JointStates",
    "/joint_states/desired": "foxglove.JointStates",
    "/pose/actual": "foxglove.PoseInFrame",
    "/pose/desired": "foxglove.PoseInFrame",
    "/cartesian": "veloce.Cartesian",
    "/torques": "veloce.Torques",
    "/controller": "veloce.Controller",
    "/health": "veloce.Health",
    "/payload": "veloce.PayloadEvent",
    "/record": rec.SCHEMA_NAME,
}
#: Topics with one message per logged row.
ROW_TOPICS = (
    "/tf",
    "/joint_states",
    "/joint_states/desired",
    "/pose/actual",
    "/pose/desired",
    "/cartesian",
    "/torques",
    "/controller",
    "/health",
)


def log_times_ns(t: np.ndarray) -> np.ndarray:
    """Log times (int64 ns) of simulation times t (s)."""
    return EPOCH_NS + np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def auto_log_every(record_period: float, rate_hz: float = DEFAULT_LOG_RATE_HZ) -> int:
    """Decimation giving about ``rate_hz`` logged rows per simulated second."""
    if not record_period > 0:
        return 1
    return max(1, int(round(1.0 / (rate_hz * record_period))))


def record_period(result) -> float:
    """Simulated time between two recorded rows, s."""
    try:
        every = int(result.scenario["simulation"]["record_every"])
    except (KeyError, TypeError):
        every = 1
    if result.control_period > 0:
        return result.control_period * every
    t = np.asarray(result.t)
    return float(t[1] - t[0]) if len(t) > 1 else 0.0


def resolve_log_every(result, log_every: int | None) -> int:
    """The decimation to use: ``log_every`` if given (> 0), else the scenario's
    ``output.log_every`` if > 0, else :func:`auto_log_every`."""
    if log_every is None:
        try:
            log_every = int(result.scenario["output"]["log_every"]) or None
        except (KeyError, TypeError):
            log_every = None
    if log_every is None or log_every == 0:
        return auto_log_every(record_period(result))
    if int(log_every) != log_every or log_every < 0:
        raise ParameterError(f"log_every must be a positive integer, got {log_every!r}")
    return int(log_every)


def as_2d(a) -> np.ndarray:
    """``a`` as a float array (n, k): 1-D becomes one column, extra axes are flattened."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return a[:, None]
    return a.reshape(a.shape[0], int(np.prod(a.shape[1:])))


def _fjson(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


# --------------------------------------------------------------------------- channels


@dataclass
class Prepared:
    """The encoded messages of m logged rows: topic -> m payloads, and their log times."""

    t_ns: list[int]
    payloads: dict[str, list]

    def __len__(self) -> int:
        return len(self.t_ns)


class RunChannels:
    """The run's Foxglove channels in one ``foxglove.Context`` (an MCAP file or a server).

    Args:
        context: the foxglove context the channels log to.
        frames: child frame ids of ``/tf`` (body names), in order.
        joint_names: names of the actuated joints.
        signal_widths: controller signal name -> width; ``tau_*`` signals as wide as the
            joints go to ``/torques``, the others to ``/controller``. None: not known yet
            (live): those two channels are created by :meth:`set_signals`, to be called
            before logging rows.
        root: the parent frame of every transform.
        screw_ratio: alpha / s (rad/m), for the orientation of the poses.
        record: also create the ``/record`` channel (files only).
    """

    def __init__(
        self,
        context,
        frames: Sequence[str],
        joint_names: Sequence[str],
        signal_widths: dict[str, int] | None,
        root: str = names.BASE,
        screw_ratio: float = 0.0,
        record: bool = False,
    ):
        import foxglove
        from foxglove import channels as fc
        from foxglove import messages as fm

        self.context = context
        self.frames, self.root = list(frames), root
        self.joint_names = list(joint_names)
        self.screw_ratio = float(screw_ratio)
        self.cartesian = numeric_message(
            "veloce.Cartesian",
            {"desired": list(AXES), "actual": list(AXES), "error_mm": [*AXES, "norm"]},
        )
        self.health = numeric_message("veloce.Health", {"loop_gap_m": None, "payload_kg": None})
        payload_schema = {
            "title": "veloce.PayloadEvent",
            "type": "object",
            "properties": {
                "mass_kg": {"type": "number", "description": "payload from now on, kg"},
                "t_s": {"type": "number", "description": "simulation time, s"},
            },
        }

        def typed(topic, cls):  # SDK schema; messages encoded by veloce_mj.logging.encode
            return foxglove.Channel(
                topic, schema=cls.get_schema(), message_encoding="protobuf", context=context
            )

        self.ch_tf = typed("/tf", fm.FrameTransforms)
        self.ch_scene = fc.SceneUpdateChannel("/scene", context=context)
        self.ch_joints = typed("/joint_states", fm.JointStates)
        self.ch_joints_d = typed("/joint_states/desired", fm.JointStates)
        self.ch_pose = typed("/pose/actual", fm.PoseInFrame)
        self.ch_pose_d = typed("/pose/desired", fm.PoseInFrame)
        self._tf_layout = enc.frame_transforms(root, self.frames)
        self._js_layout = enc.joint_states(self.joint_names, (2, 3, 5))
        self._jsd_layout = enc.joint_states(self.joint_names, (2, 3))
        self._pose_layout = enc.pose_in_frame(root)
        self.ch_cart = self._numeric_channel("/cartesian", self.cartesian)
        self.ch_health = self._numeric_channel("/health", self.health)
        self.ch_payload = foxglove.Channel("/payload", schema=payload_schema, context=context)
        self.ch_torques = self.ch_ctrl = None
        self.signal_widths: dict[str, int] | None = None
        if signal_widths is not None:  # live: signals known only once the run starts
            self.set_signals(signal_widths)
        self.ch_record = None
        if record:
            self.ch_record = foxglove.Channel(
                "/record",
                message_encoding="protobuf",
                context=context,
                schema=foxglove.Schema(
                    name=rec.SCHEMA_NAME, encoding="protobuf", data=rec.schema_data()
                ),
            )

    def _numeric_channel(self, topic: str, message: NumericMessage):
        import foxglove

        return foxglove.Channel(
            topic, schema=message.schema(), message_encoding="protobuf", context=self.context
        )

    def set_signals(self, signal_widths: dict[str, int]) -> None:
        """Lay out ``/torques`` and ``/controller`` for these controller signals (their
        channels are created here, and created anew when the signals change)."""
        signal_widths = {k: int(w) for k, w in signal_widths.items()}
        if signal_widths == self.signal_widths:
            return
        jn = self.joint_names
        self.torque_terms = [
            k for k, w in signal_widths.items() if k.startswith(TORQUE_PREFIX) and w == len(jn)
        ]
        self.other_signals = {k: w for k, w in signal_widths.items() if k not in self.torque_terms}
        tspec: dict[str, Any] = {"applied": jn, "commanded": jn}
        tspec.update({k: jn for k in self.torque_terms})
        self.torques = numeric_message("veloce.Torques", tspec)
        cspec: dict[str, Any] = {k: (w if w > 1 else None) for k, w in self.other_signals.items()}
        cspec["q_meas"] = jn
        self.controller = numeric_message("veloce.Controller", cspec)
        for ch in (self.ch_torques, self.ch_ctrl):
            if ch is not None:
                ch.close()
        self.ch_torques = self._numeric_channel("/torques", self.torques)
        self.ch_ctrl = self._numeric_channel("/controller", self.controller)
        self.signal_widths = signal_widths
        self._rows = self._row_channels()

    def units(self) -> dict[str, str]:
        """Unit of each per-row field whose name does not carry it (message path -> unit)."""
        out = {f"/cartesian.{g}": "m" for g in ("desired", "actual")}
        out["/cartesian.error_mm.norm"] = "mm, Euclidean norm of the 4 components"
        out.update({f"/torques.{f}": "N m" for f in self.torques.fields})
        out["/controller.q_meas"] = "rad, joint angles the controller saw"
        return out

    def channels(self) -> list:
        """Every channel, for closing."""
        out = [
            self.ch_tf,
            self.ch_scene,
            self.ch_joints,
            self.ch_joints_d,
            self.ch_pose,
            self.ch_pose_d,
            self.ch_cart,
            self.ch_torques,
            self.ch_ctrl,
            self.ch_health,
            self.ch_payload,
            self.ch_record,
        ]
        return [ch for ch in out if ch is not None]

    def close(self) -> None:
        """Close every channel (unadvertises them from a live server)."""
        for ch in self.channels():
            ch.close()

    # ------------------------------------------------------------------ preparing rows

    def prepare(
        self,
        t_ns: np.ndarray,
        cols: dict[str, np.ndarray],
        signals: dict[str, np.ndarray],
        pos: np.ndarray,
        quat: np.ndarray,
    ) -> Prepared:
        """Encode the per-row messages of m rows, vectorized.

        Args:
            t_ns: (m,) log times, ns.
            cols: the result's arrays for these rows (``q``, ``X``, ``loop_gap``, ...).
            signals: controller signals for these rows, name -> (m, k).
            pos, quat: body poses (m, k, 3) and (m, k, 4) x, y, z, w from
                :class:`~.scene.BodyPoses`.
        """
        t_ns = np.asarray(t_ns, dtype=np.int64)
        m = len(t_ns)
        if m == 0:
            return Prepared(t_ns=[], payloads={topic: [] for topic, _ in self._rows})
        X, Xd = np.asarray(cols["X"], float), np.asarray(cols["X_d"], float)
        err = (Xd - X) * 1e3
        norm = np.sqrt(np.sum(err * err, axis=1, keepdims=True))
        sig = {k: as_2d(v) for k, v in signals.items()}
        torques = np.hstack(
            [cols["torque"], cols["torque_cmd"]] + [sig[k] for k in self.torque_terms]
        )
        ctrl = np.hstack([sig[k] for k in self.other_signals] + [cols["q_meas"]])
        health = np.column_stack([cols["loop_gap"], cols["payload"]])
        tf = np.concatenate([pos, quat], axis=2).reshape(m, -1)
        js = np.stack([cols["q"], cols["q_dot"], cols["torque"]], axis=2).reshape(m, -1)
        jsd = np.stack([cols["q_d"], cols["q_dot_d"]], axis=2).reshape(m, -1)

        def pose(Xa):
            half = 0.5 * self.screw_ratio * Xa[:, 3]  # orientation: the screw angle about z
            z = np.zeros(m)
            return np.column_stack([Xa[:, :3], z, z, np.sin(half), np.cos(half)])

        payloads = {
            "/tf": enc.encode_rows(self._tf_layout, tf, t_ns),
            "/joint_states": enc.encode_rows(self._js_layout, js, t_ns),
            "/joint_states/desired": enc.encode_rows(self._jsd_layout, jsd, t_ns),
            "/pose/actual": enc.encode_rows(self._pose_layout, pose(X), t_ns),
            "/pose/desired": enc.encode_rows(self._pose_layout, pose(Xd), t_ns),
            "/cartesian": self.cartesian.encode_rows(np.hstack([Xd, X, err, norm])),
            "/torques": self.torques.encode_rows(torques),
            "/controller": self.controller.encode_rows(ctrl),
            "/health": self.health.encode_rows(health),
        }
        return Prepared(t_ns=t_ns.tolist(), payloads=payloads)

    # ------------------------------------------------------------------ logging

    def _row_channels(self) -> list[tuple[str, Any]]:
        return [
            ("/tf", self.ch_tf),
            ("/joint_states", self.ch_joints),
            ("/joint_states/desired", self.ch_joints_d),
            ("/pose/actual", self.ch_pose),
            ("/pose/desired", self.ch_pose_d),
            ("/cartesian", self.ch_cart),
            ("/torques", self.ch_torques),
            ("/controller", self.ch_ctrl),
            ("/health", self.ch_health),
        ]

    def log_row(self, p: Prepared, j: int) -> None:
        """Log row j of ``p`` on every per-row topic."""
        t = p.t_ns[j]
        for topic, ch in self._rows:
            ch.log(p.payloads[topic][j], log_time=t)

    def log_scene(self, update, t_ns: int) -> None:
        """Log a ``SceneUpdate`` at ``t_ns``."""
        self.ch_scene.log(update, log_time=int(t_ns))

    def log_payload(self, mass: float, t: float, t_ns: int) -> None:
        """Log a payload change (kg) at simulation time t (s)."""
        self.ch_payload.log(
            json.dumps({"mass_kg": _fjson(mass), "t_s": _fjson(t)}), log_time=int(t_ns)
        )

    def log_record(self, block: bytes, t_ns: int) -> None:
        """Log one encoded ``/record`` block."""
        self.ch_record.log(block, log_time=int(t_ns))


# --------------------------------------------------------------------------- metadata


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for key, dist in (
        ("veloce-mj", "veloce-mj"),
        ("mujoco", "mujoco"),
        ("pinocchio", "pin"),
        ("foxglove-sdk", "foxglove-sdk"),
        ("mcap", "mcap"),
        ("numpy", "numpy"),
        ("scipy", "scipy"),
    ):
        try:
            out[key] = version(dist)
        except PackageNotFoundError:
            out[key] = "not installed"
    out["python"] = platform.python_version()
    out["platform"] = platform.platform()
    return tuple(out.items())


def versions() -> dict[str, str]:
    """Versions of the packages and engines that made the log (looked up once)."""
    return dict(_versions())


def _flatten(data: Any, prefix: str = "") -> dict[str, str]:
    out: dict[str, str] = {}
    if isinstance(data, dict):
        for k, v in data.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    out[prefix.rstrip(".")] = json.dumps(_jsonable(data))
    return out


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, Path):
        return str(v)
    return v


def _metrics_of(result) -> dict[str, Any]:
    try:
        window = result.scenario["output"]["metrics_window"]
    except (KeyError, TypeError):
        window = None
    try:
        out = result.metrics(window)
    except Exception as exc:  # an empty or degenerate result has no metrics
        return {"error": f"{type(exc).__name__}: {exc}", "status": result.status}
    out["message"] = result.message
    out["wall_time_s"] = result.wall_time_s
    return out


def _result_fields(result) -> dict[str, str]:
    """Every scalar field of the result (status, times, counts...), JSON-encoded by name, so a
    reader can rebuild the result; arrays travel on ``/record``."""
    import dataclasses

    out = {}
    if dataclasses.is_dataclass(result):
        for f in dataclasses.fields(result):
            v = getattr(result, f.name)
            if f.name in ("payload_events", "joint_names"):
                out[f.name] = json.dumps(_jsonable(list(v)))
            elif v is None or isinstance(v, bool | int | float | str | np.generic):
                out[f.name] = json.dumps(_jsonable(v))
    return out


def metadata_records(
    result,
    n: int,
    log_every: int,
    block_rows: int,
    frames: Sequence[str],
    metrics: dict | None = None,
) -> dict[str, dict[str, str]]:
    """The metadata records written before the messages (name -> string map); ``metrics``
    are the run's final metrics when the caller already has them (else computed here)."""
    sc = result.scenario
    data = _jsonable(dict(sc.data))
    widths = {k: as_2d(v).shape[1] for k, v in result.signals.items()}
    rp = record_period(result)
    metrics = _metrics_of(result) if metrics is None else metrics
    return {
        "scenario": {
            "name": str(sc.data.get("name") or ""),
            "path": str(sc.path or ""),
            "text": sc.text or "",
            "description": str(sc.data.get("description", "")),
            "overrides": json.dumps(_jsonable(dict(sc.overrides))),
        },
        "parameters": {"scenario_json": json.dumps(data), **_flatten(data)},
        "run": {
            "status": result.status,
            "message": result.message,
            "interrupted": json.dumps(result.status == "interrupted"),
            "stop_time_s": json.dumps(_jsonable(result.stop_time)),
            "seed": json.dumps(_jsonable(sc.data.get("seed"))),
            "wall_time_s": json.dumps(_jsonable(result.wall_time_s)),
            "physics_steps": json.dumps(int(result.physics_steps)),
            "timestep_s": json.dumps(_jsonable(result.timestep)),
            "control_period_s": json.dumps(_jsonable(result.control_period)),
            "record_period_s": json.dumps(_jsonable(rp)),
            "torque_limit_nm": json.dumps(_jsonable(result.torque_limit)),
            "joint_names": json.dumps(list(result.joint_names)),
            "payload_events": json.dumps(_jsonable([list(e) for e in result.payload_events])),
            "signals": json.dumps(widths),
            "rows": json.dumps(n),
            "written_at": _time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        },
        "result": _result_fields(result),
        "versions": versions(),
        "metrics": {
            "json": json.dumps(_jsonable(metrics)),
            **{k: json.dumps(_jsonable(v)) for k, v in metrics.items()},
        },
        "log": {
            "epoch_ns": str(EPOCH_NS),
            "time": "log_time = epoch_ns + round(simulation time [s] * 1e9)",
            "log_every": str(log_every),
            "log_rate_hz": json.dumps(_jsonable(1.0 / (rp * log_every)) if rp > 0 else None),
            "record_block_rows": str(block_rows),
            "root_frame": names.BASE,
            "frames": json.dumps(list(frames)),
            "topics": json.dumps(SCHEMAS),
        },
    }


# --------------------------------------------------------------------------- checks


def estimated_size(
    scenario=None, duration: float | None = None, record_period_s: float = 1e-3, columns: int = 64
) -> int:
    """A generous estimate of a run's log size, bytes (for the free-space check).

    ``/record`` takes 8 bytes per column per recorded row, the per-row topics about 4 kB per
    logged row at the default rate; compression is ignored (the estimate is an upper bound:
    a 10 s run at 1 kHz estimates 8 MB and writes 3.3 MB).

    Args:
        scenario: the run's scenario (duration, control period, record_every), if known.
        duration: simulated time, s (default: the scenario's, else 20 s).
        record_period_s: time between recorded rows, s (overridden by the scenario).
        columns: recorded values per row.
    """
    if scenario is not None:
        sim = scenario["simulation"]
        record_period_s = sim["control_period"] * sim["record_every"]
        if duration is None:
            duration = scenario["duration"]
    duration = 20.0 if duration is None else max(float(duration), 0.1)
    rows = duration / record_period_s
    logged = duration * min(DEFAULT_LOG_RATE_HZ, 1.0 / record_period_s)
    return int(rows * columns * 8 + logged * 4096 + 2**20)


def check_writable(path: str | Path, expected_bytes: int | None = None, scenario=None) -> Path:
    """Check, before a simulation starts, that the MCAP can be written at ``path``.

    Creates the parent folder if needed, writes, syncs and removes a probe file next to
    ``path``, and checks the free space: ``expected_bytes`` (default:
    :func:`estimated_size` of ``scenario``, or of a 20 s run) plus :data:`SPACE_MARGIN`.

    Raises:
        OutputError: the location is not a writable folder, ``path`` is a folder, or the
            disk is (nearly) full; the message names the path and the cause.
    """
    import shutil

    path = Path(path)
    parent = path.parent
    if path.is_dir():
        raise OutputError(f"cannot write the MCAP log to {path}: it is a folder")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"cannot create the folder {parent} for the MCAP log: {exc.strerror or exc}"
        ) from None
    probe = parent / f".{path.name}.{os.getpid()}.probe"
    try:
        with open(probe, "wb") as f:
            f.write(b"\0" * 65536)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise OutputError(f"cannot write the MCAP log to {path}: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(OSError):
            probe.unlink()
    if expected_bytes is None:
        expected_bytes = estimated_size(scenario)
    need = expected_bytes + SPACE_MARGIN
    try:
        free = shutil.disk_usage(parent).free
    except OSError:
        free = None
    if free is not None and free < need:
        raise OutputError(
            f"not enough free space for the MCAP log in {parent}: "
            f"{free / 2**20:.1f} MiB free, {need / 2**20:.1f} MiB needed"
        )
    return path


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold Ctrl-C while the file is finalized (main thread only); re-raise it after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda s, f: got.append(s))
    except ValueError:  # not the main interpreter
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if got:
            raise KeyboardInterrupt


# --------------------------------------------------------------------------- writing


def _write_options(compression: str):
    """MCAP writer options: chunked, indexed, with summary, compressed with ``compression``."""
    from foxglove.mcap import MCAPCompression, MCAPWriteOptions

    codecs = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}
    if compression not in codecs:
        raise ParameterError(
            f"MCAP compression must be one of {', '.join(codecs)}, got {compression!r}"
        )
    return MCAPWriteOptions(compression=codecs[compression])


def _array_len(result) -> int:
    lens = [len(getattr(result, k)) for k in result.ARRAYS]
    lens += [len(v) for v in result.signals.values()]
    return min(lens) if lens else 0


def write_mcap(
    result,
    path: str | Path,
    log_every: int | None = None,
    *,
    model_path: str | Path | None = None,
    compression: str | None = None,
    metrics: dict | None = None,
) -> Path:
    """Write a (possibly partial) simulation result to an MCAP file.

    Args:
        result: a :class:`~veloce_mj.simulation.SimulationResult` (any status, any length:
            a truncated result is written as far as it goes).
        path: the ``.mcap`` file to write (replaced if it exists).
        log_every: log every n-th recorded row on the per-row topics (None: the scenario's
            ``output.log_every``, or about :data:`DEFAULT_LOG_RATE_HZ`).
        model_path: the MJCF the run used (default: the shipped model).
        compression: chunk compression, "lz4", "zstd" or "none" (None: the scenario's
            ``output.mcap_compression``, else :data:`COMPRESSION`).
        metrics: the run's final metrics if already computed (``veloce run`` writes them to
            metrics.json too), so they are not computed twice.

    Returns:
        The path written.

    Raises:
        OutputError: the file cannot be created or finalized.
        ParameterError: an invalid ``log_every`` or ``compression``.
        KeyboardInterrupt: re-raised after the file is finalized, if it came mid-write.
    """
    import foxglove

    path = Path(path)
    every = resolve_log_every(result, log_every)
    n = _array_len(result)
    vm, poses, geometry = _robot(model_path)
    idx = np.arange(0, n, every)
    t = np.asarray(result.t, dtype=float)[:n]
    t_ns = log_times_ns(t)
    cols = {k: np.asarray(getattr(result, k))[:n] for k in result.ARRAYS}
    signals = {k: as_2d(v)[:n] for k, v in result.signals.items()}
    rp = record_period(result)
    block_rows = max(1, int(round(RECORD_BLOCK_S / rp))) if rp > 0 else 100
    meta = metadata_records(result, n, every, block_rows, poses.frames, metrics)

    if compression is None:
        try:
            compression = result.scenario["output"]["mcap_compression"]
        except (KeyError, TypeError):
            compression = COMPRESSION
    options = _write_options(compression)
    ctx = foxglove.Context()
    try:
        writer = foxglove.open_mcap(path, allow_overwrite=True, context=ctx, writer_options=options)
    except Exception as exc:
        raise OutputError(f"cannot create the MCAP log {path}: {exc}") from None
    written, complete, reason, chans = 0, False, "", None
    try:
        chans = RunChannels(
            ctx,
            poses.frames,
            result.joint_names or names.ACTUATED_JOINTS,
            {k: v.shape[1] for k, v in signals.items()},
            screw_ratio=vm.params.screw_ratio,
            record=True,
        )
        meta["log"]["units"] = json.dumps(chans.units())
        for name, record in meta.items():
            writer.write_metadata(name, record)
        pos, quat = poses.poses(cols["X"][idx], cols["q"][idx])
        prep = chans.prepare(
            t_ns[idx],
            {k: v[idx] for k, v in cols.items()},
            {k: v[idx] for k, v in signals.items()},
            pos,
            quat,
        )
        blocks = rec.BlockEncoder(rec.columns_of(result, n))
        for kind, arg in _schedule(result, t, t_ns, idx, block_rows):
            if kind == "row":
                chans.log_row(prep, arg)
            elif kind == "scene":
                mass, tns = arg
                chans.log_scene(geometry.scene_update(mass, tns), tns)
            elif kind == "payload":
                te, mass, tns = arg
                chans.log_payload(mass, te, tns)
            else:
                start, stop = arg
                chans.log_record(blocks.encode(start, stop), t_ns[stop - 1])
            written += 1
        complete = True
    except BaseException as exc:
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise
    finally:
        try:
            with _sigint_deferred():
                writer.write_metadata(
                    "log_end",
                    {"complete": json.dumps(complete), "reason": reason, "messages": str(written)},
                )
                if chans is not None:
                    chans.close()
                writer.close()
        except KeyboardInterrupt:
            raise
        except Exception as exc:
            raise OutputError(f"cannot finalize the MCAP log {path}: {exc}") from None
    return path


def _robot(model_path):
    """(VeloceModel, BodyPoses, RobotGeometry) of a model file, memoized per process (keyed
    by path and modification time): the geometry and the pose solver depend only on the file.
    """
    from veloce_mj import MODEL_PATH

    p = Path(model_path) if model_path is not None else MODEL_PATH
    return _robot_cached(str(p.resolve()), p.stat().st_mtime_ns if p.exists() else 0)


@functools.lru_cache(maxsize=4)
def _robot_cached(path: str, mtime_ns: int):
    from veloce_mj.logging.scene import BodyPoses, RobotGeometry
    from veloce_mj.model import VeloceModel

    vm = VeloceModel(path)
    return vm, BodyPoses(vm), RobotGeometry(vm.mj)


def _schedule(
    result, t: np.ndarray, t_ns: np.ndarray, idx: np.ndarray, block_rows: int
) -> list[tuple[str, Any]]:
    """Every message to write, in log-time order (scene, payload, rows, record blocks)."""
    n = len(t)
    end = float(t[-1]) if n else 0.0
    events = [(float(te), float(mass)) for te, mass in result.payload_events if te <= end + 1e-12]
    mass0 = 0.0
    later = []
    for te, mass in events:
        if te <= 1e-12:
            mass0 = mass
        else:
            later.append((te, mass))
    items: list[tuple[int, int, str, Any]] = [
        (EPOCH_NS, 0, "scene", (mass0, EPOCH_NS)),
        (EPOCH_NS, 1, "payload", (0.0, mass0, EPOCH_NS)),
    ]
    for te, mass in later:
        tns = int(log_times_ns(te))
        items.append((tns, 0, "scene", (mass, tns)))
        items.append((tns, 1, "payload", (te, mass, tns)))
    items.extend((int(t_ns[i]), 2, "row", j) for j, i in enumerate(idx))
    for start in range(0, n, block_rows):
        stop = min(start + block_rows, n)
        items.append((int(t_ns[stop - 1]), 3, "record", (start, stop)))
    items.sort(key=lambda it: (it[0], it[1]))
    return [(kind, arg) for _, _, kind, arg in items]
