"""The run's Foxglove channels and the encoding of its per-row messages.

:class:`RunChannels` creates, in one ``foxglove.Context``, every channel of a run log (the
topics and schemas are listed in :mod:`veloce_mj.outputs.mcap.writer`; :data:`SCHEMAS` maps them)
and encodes the per-row messages of many rows at once (:meth:`RunChannels.prepare`, with
:mod:`~veloce_mj.outputs.mcap.encode` and :mod:`~veloce_mj.outputs.mcap.numeric_message`). The same
class feeds an MCAP file (:func:`veloce_mj.outputs.mcap.writer.write_mcap`) and the live server
(:class:`veloce_mj.outputs.mcap.live.LiveServer`), so both carry the same messages.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.outputs.mcap import encode as enc
from veloce_mj.outputs.mcap import record as rec
from veloce_mj.outputs.mcap.numeric_message import NumericMessage, numeric_message
from veloce_mj.robot import names

if TYPE_CHECKING:
    from foxglove import Channel, Context, Schema
    from foxglove.channels import SceneUpdateChannel
    from foxglove.messages import SceneUpdate

    from veloce_mj.control.controller import Controller

#: Prefix of the controller signals that are torque terms (``/torques``), e.g. ``tau_pd``.
TORQUE_PREFIX = "tau_"
#: Components of a pose X: x, y, z (m) and the screw coordinate s (m).
AXES = ("x", "y", "z", "s")

#: Topic -> schema name of every channel of a run log.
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
#: The result's arrays the per-row messages are made of.
_ROW_COLUMNS = (
    "X",
    "X_d",
    "q",
    "q_dot",
    "q_d",
    "q_dot_d",
    "q_meas",
    "torque",
    "torque_cmd",
    "loop_gap",
    "payload",
)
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


def as_2d(a: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``a`` as a float array (n, k): 1-D becomes one column, extra axes are flattened."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        return arr[:, None]
    return arr.reshape(arr.shape[0], int(np.prod(arr.shape[1:])))


def declared_signal_widths(
    controller: str | type[Controller] | Controller,
) -> dict[str, int] | None:
    """The signals a controller declares, name -> number of values per row (in order).

    They lay out ``/torques`` and ``/controller`` before a run (the live server creates
    every channel before it starts: :class:`~veloce_mj.outputs.mcap.live.LiveServer`).

    Parameters
    ----------
    controller : str, Controller subclass or instance
        A registered controller name (``[controller] name`` of a scenario), or its class.

    Returns
    -------
    dict of str to int, or None
        None when the sizes are known only once the run starts: an unknown name, a signal
        whose size is a size name (fixed by ``setup``), or a plain-Python controller whose
        own ``signals()`` replaces the declared ones.
    """
    from veloce_mj.control import controller as ctl

    if isinstance(controller, str):
        ctl.load_plugins()
        cls = ctl.REGISTRY.get(controller)
        if cls is None:
            return None
    else:
        cls = controller if isinstance(controller, type) else type(controller)
    if cls.signals is not ctl.Controller.signals:  # its own signals(): any names and sizes
        return None
    widths: dict[str, int] = {}
    for f in cls.layout.signals:
        if f.size is None:
            return None
        widths[f.name] = f.size
    return widths


def _bytes_log(channel: Channel) -> Callable[..., None]:
    """``channel``'s method that logs serialized bytes: the SDK's ``BaseChannel.log``
    under the ``Channel`` wrapper (which checks the encoding and the type of every message,
    a large part of the cost of a message), or the wrapper's own ``log``."""
    base = getattr(channel, "base", None)
    log: Callable[..., None] = getattr(base, "log", None) or channel.log
    return log


def _fjson(v: float) -> float | None:
    """``v`` as a float, or None (JSON ``null``) when it is NaN or infinite."""
    return float(v) if math.isfinite(v) else None


@dataclass
class Prepared:
    """The encoded messages of m logged rows.

    Attributes
    ----------
    t_ns : list of int, length m
        Log times of the rows, ns.
    payloads : dict of str to list of bytes
        Topic -> the m serialized messages of that per-row topic.
    """

    t_ns: list[int]
    payloads: dict[str, list[bytes]]

    def __len__(self) -> int:
        return len(self.t_ns)


class RunChannels:
    """The run's Foxglove channels in one ``foxglove.Context`` (an MCAP file or a server).

    Parameters
    ----------
    context : foxglove.Context
        The context the channels log to.
    frames : sequence of str
        Child frame ids of ``/tf`` (body names), in order.
    joint_names : sequence of str
        Names of the actuated joints.
    signal_widths : dict of str to int, or None
        Controller signal name -> width; ``tau_*`` signals as wide as the joints go to
        ``/torques``, the others to ``/controller``. None: not known before the run (see
        :func:`declared_signal_widths`): those two channels are created by
        :meth:`set_signals`, to be called before logging rows.
    root : str
        The parent frame of every transform.
    screw_ratio : float
        alpha / s (rad/m), for the orientation of the poses.
    record : bool
        Also create the ``/record`` channel (files only).
    """

    torque_terms: list[str]
    other_signals: dict[str, int]
    torques: NumericMessage
    controller: NumericMessage
    _rows: list[tuple[str, Channel]]
    _row_logs: list[tuple[str, Callable[..., None]]]

    def __init__(
        self,
        context: Context,
        frames: Sequence[str],
        joint_names: Sequence[str],
        signal_widths: Mapping[str, int] | None,
        root: str = names.BASE,
        screw_ratio: float = 0.0,
        record: bool = False,
    ) -> None:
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

        def typed(topic: str, schema: Schema) -> Channel:
            # SDK schema; messages encoded by veloce_mj.outputs.mcap.encode
            return foxglove.Channel(
                topic, schema=schema, message_encoding="protobuf", context=context
            )

        self.ch_tf = typed("/tf", fm.FrameTransforms.get_schema())
        self.ch_scene: SceneUpdateChannel = fc.SceneUpdateChannel("/scene", context=context)
        self.ch_joints = typed("/joint_states", fm.JointStates.get_schema())
        self.ch_joints_d = typed("/joint_states/desired", fm.JointStates.get_schema())
        self.ch_pose = typed("/pose/actual", fm.PoseInFrame.get_schema())
        self.ch_pose_d = typed("/pose/desired", fm.PoseInFrame.get_schema())
        self._tf_layout = enc.frame_transforms(root, self.frames)
        self._js_layout = enc.joint_states(self.joint_names, (2, 3, 5))
        self._jsd_layout = enc.joint_states(self.joint_names, (2, 3))
        self._pose_layout = enc.pose_in_frame(root)
        self.ch_cart = self._numeric_channel("/cartesian", self.cartesian)
        self.ch_health = self._numeric_channel("/health", self.health)
        self.ch_payload = foxglove.Channel("/payload", schema=payload_schema, context=context)
        self.ch_torques: Channel | None = None
        self.ch_ctrl: Channel | None = None
        self.signal_widths: dict[str, int] | None = None
        if signal_widths is not None:  # else known only once the run starts
            self.set_signals(signal_widths)
        self.ch_record: Channel | None = None
        if record:
            self.ch_record = foxglove.Channel(
                "/record",
                message_encoding="protobuf",
                context=context,
                schema=foxglove.Schema(
                    name=rec.SCHEMA_NAME, encoding="protobuf", data=rec.schema_data()
                ),
            )

    def _numeric_channel(self, topic: str, message: NumericMessage) -> Channel:
        import foxglove

        return foxglove.Channel(
            topic, schema=message.schema(), message_encoding="protobuf", context=self.context
        )

    def set_signals(self, signal_widths: Mapping[str, int]) -> None:
        """Lay out ``/torques`` and ``/controller`` for these controller signals (their
        channels are created here, and created anew when the signals change).

        Parameters
        ----------
        signal_widths : mapping of str to int
            Controller signal name -> number of values per row.
        """
        widths = {k: int(w) for k, w in signal_widths.items()}
        if widths == self.signal_widths:
            return
        jn = self.joint_names
        self.torque_terms = [
            k for k, w in widths.items() if k.startswith(TORQUE_PREFIX) and w == len(jn)
        ]
        self.other_signals = {k: w for k, w in widths.items() if k not in self.torque_terms}
        tspec: dict[str, Any] = {"applied": jn, "commanded": jn}
        tspec.update({k: jn for k in self.torque_terms})
        self.torques = numeric_message("veloce.Torques", tspec)
        cspec: dict[str, Any] = {k: (w if w > 1 else None) for k, w in self.other_signals.items()}
        cspec["q_meas"] = jn
        self.controller = numeric_message("veloce.Controller", cspec)
        for ch in (self.ch_torques, self.ch_ctrl):
            if ch is not None:
                ch.close()
        ch_torques = self._numeric_channel("/torques", self.torques)
        ch_ctrl = self._numeric_channel("/controller", self.controller)
        self.ch_torques, self.ch_ctrl = ch_torques, ch_ctrl
        self.signal_widths = widths
        self._rows = self._row_channels(ch_torques, ch_ctrl)
        self._row_logs = [(topic, _bytes_log(ch)) for topic, ch in self._rows]

    def units(self) -> dict[str, str]:
        """Unit of each per-row field whose name does not carry it (message path -> unit)."""
        out = {f"/cartesian.{g}": "m" for g in ("desired", "actual")}
        out["/cartesian.error_mm.norm"] = "mm, Euclidean norm of the 4 components"
        out.update({f"/torques.{f}": "N m" for f in self.torques.fields})
        out["/controller.q_meas"] = "rad, joint angles the controller saw"
        return out

    def channels(self) -> list[Channel | SceneUpdateChannel]:
        """Every channel, for closing."""
        out: list[Channel | SceneUpdateChannel | None] = [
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
        t_ns: npt.ArrayLike,
        cols: Mapping[str, npt.ArrayLike],
        signals: Mapping[str, npt.ArrayLike],
        pos: npt.ArrayLike,
        quat: npt.ArrayLike,
    ) -> Prepared:
        """Encode the per-row messages of m rows, vectorized.

        Parameters
        ----------
        t_ns : array_like of int, shape (m,)
            Log times, ns.
        cols : mapping of str to array_like, each shape (m,) or (m, 4)
            The result's arrays for these rows (``q``, ``X``, ``loop_gap``, ...; SI units).
        signals : mapping of str to array_like, each shape (m,) or (m, k)
            Controller signals for these rows, by name.
        pos, quat : array_like, shapes (m, k, 3) and (m, k, 4)
            Body positions (m) and orientations (x, y, z, w) of the k frames, from
            :class:`~veloce_mj.outputs.mcap.scene.BodyPoses`.
        """
        t = np.asarray(t_ns, dtype=np.int64)
        m = len(t)
        if m == 0:
            return Prepared(t_ns=[], payloads={topic: [] for topic, _ in self._rows})
        c = {k: np.asarray(cols[k], dtype=float) for k in _ROW_COLUMNS}
        X, Xd = c["X"], c["X_d"]
        err = (Xd - X) * 1e3
        norm = np.sqrt(np.sum(err * err, axis=1, keepdims=True))
        sig = {k: as_2d(v) for k, v in signals.items()}
        torques = np.hstack([c["torque"], c["torque_cmd"], *(sig[k] for k in self.torque_terms)])
        ctrl = np.hstack([*(sig[k] for k in self.other_signals), c["q_meas"]])
        health = np.column_stack([c["loop_gap"], c["payload"]])
        tf = np.concatenate([np.asarray(pos, float), np.asarray(quat, float)], axis=2)
        js = np.stack([c["q"], c["q_dot"], c["torque"]], axis=2).reshape(m, -1)
        jsd = np.stack([c["q_d"], c["q_dot_d"]], axis=2).reshape(m, -1)
        st = enc.stamps(t) if m > 4 else None  # the rows' encoded times, for every topic
        payloads = {
            "/tf": enc.encode_rows(self._tf_layout, tf.reshape(m, -1), t, st),
            "/joint_states": enc.encode_rows(self._js_layout, js, t, st),
            "/joint_states/desired": enc.encode_rows(self._jsd_layout, jsd, t, st),
            "/pose/actual": enc.encode_rows(self._pose_layout, self._pose_values(X), t, st),
            "/pose/desired": enc.encode_rows(self._pose_layout, self._pose_values(Xd), t, st),
            "/cartesian": self.cartesian.encode_rows(np.hstack([Xd, X, err, norm])),
            "/torques": self.torques.encode_rows(torques),
            "/controller": self.controller.encode_rows(ctrl),
            "/health": self.health.encode_rows(health),
        }
        return Prepared(t_ns=t.tolist(), payloads=payloads)

    def _pose_values(self, X: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """``PoseInFrame`` values (m, 7) of poses X (m, 4): position, then the orientation
        quaternion (x, y, z, w) of the screw angle about z."""
        half = 0.5 * self.screw_ratio * X[:, 3]
        z = np.zeros(len(X))
        return np.column_stack([X[:, :3], z, z, np.sin(half), np.cos(half)])

    # ------------------------------------------------------------------ logging

    def _row_channels(self, ch_torques: Channel, ch_ctrl: Channel) -> list[tuple[str, Channel]]:
        return [
            ("/tf", self.ch_tf),
            ("/joint_states", self.ch_joints),
            ("/joint_states/desired", self.ch_joints_d),
            ("/pose/actual", self.ch_pose),
            ("/pose/desired", self.ch_pose_d),
            ("/cartesian", self.ch_cart),
            ("/torques", ch_torques),
            ("/controller", ch_ctrl),
            ("/health", self.ch_health),
        ]

    def log_row(self, p: Prepared, j: int) -> None:
        """Log row j of ``p`` on every per-row topic."""
        t = p.t_ns[j]
        payloads = p.payloads
        for topic, log in self._row_logs:
            log(payloads[topic][j], log_time=t)

    def log_scene(self, update: SceneUpdate, t_ns: int) -> None:
        """Log a ``SceneUpdate`` at ``t_ns`` (ns)."""
        self.ch_scene.log(update, log_time=int(t_ns))

    def log_payload(self, mass: float, t: float, t_ns: int) -> None:
        """Log a payload change: ``mass`` (kg) from simulation time t (s), log time t_ns."""
        self.ch_payload.log(
            json.dumps({"mass_kg": _fjson(mass), "t_s": _fjson(t)}),
            log_time=int(t_ns),
        )

    def log_record(self, block: bytes, t_ns: int) -> None:
        """Log one encoded ``/record`` block at ``t_ns`` (ns)."""
        if self.ch_record is None:
            raise AttributeError("no /record channel: RunChannels(record=True) creates it")
        self.ch_record.log(block, log_time=int(t_ns))
