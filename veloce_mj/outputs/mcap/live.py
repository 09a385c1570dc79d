"""``veloce run --live``: the run's channels served on a local Foxglove WebSocket server.

:class:`LiveServer` is an observer for :func:`veloce_mj.engine.simulation.simulate`: the
engine calls :meth:`LiveServer.on_record` after each recorded row, and every row due at
``rate_hz`` (of simulated time) is published on the same topics and schemas as the MCAP file
(:mod:`veloce_mj.outputs.mcap.writer`; not ``/record``) through foxglove-sdk's own server, bound to
127.0.0.1 by default, and at most ``max_wall_hz`` rows per wall-clock second. The server also
broadcasts simulation time (``Capability.Time``) so the
Foxglove timeline follows the run. ``speed`` paces the run to a multiple of real time (None:
as fast as the engine goes). The scene is sent when the run starts, on every payload change,
and again whenever a client subscribes to ``/scene`` (so a late client still sees the robot).

Every channel is created before the server starts listening, ``/torques`` and ``/controller``
laid out from the controller's declared signals (:func:`declared_signal_widths`): a client
that subscribes as soon as it sees an advertisement is never refused. (foxglove-sdk sends an
advertisement before it records the channel for that client, so a channel created while a
client is connected can be refused as "Unknown channel ID"; the channels a client finds when
it connects are recorded before its messages are read.) Only a controller whose signal sizes
are fixed by its ``setup`` (or a plain-Python one with its own ``signals()``), or a run whose
signals differ from the declared ones, still has those two channels created when the run
starts.

The server accepts only the WebSocket subprotocols in :data:`SUBPROTOCOLS` (foxglove-sdk
0.30: ``foxglove.sdk.v1`` and ``foxglove.sdk.v1.1``, preferring the latter when both are
offered); a viewer that offers only ``foxglove.websocket.v1`` (older Foxglove Studio,
Lichtblick before it added ``foxglove.sdk.v1``) is answered HTTP 400 (``docs/foxglove.md``
lists the viewers that work).

An error inside the observer never stops the run: publishing stops, and the error is kept in
:attr:`LiveServer.error`.
"""

from __future__ import annotations

import threading
import time as _time
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, cast

import numpy as np
import numpy.typing as npt

from veloce_mj.engine.recorder import RECORD_LAYOUT
from veloce_mj.errors import OutputError
from veloce_mj.outputs.mcap.channels import RunChannels, declared_signal_widths
from veloce_mj.outputs.mcap.timeline import DEFAULT_LOG_RATE_HZ, EPOCH_NS
from veloce_mj.robot import names

if TYPE_CHECKING:
    from foxglove.websocket import ChannelView, Client, ServerListener

    from veloce_mj.control.controller import Controller

#: Every recorded engine array but the time (which the live server sends as the stamp).
_COLUMNS = tuple(name for name, _ in RECORD_LAYOUT if name != "t")
#: WebSocket subprotocols the server accepts in its handshake (foxglove-sdk 0.30; any other
#: offer, ``foxglove.websocket.v1`` included, gets HTTP 400; tests/test_live.py checks this
#: list against the installed SDK).
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.sdk.v1.1")


class _Listener:
    """foxglove ``ServerListener``: tracks subscriptions (called on server threads)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.subscriptions: set[tuple[int, str]] = set()
        self.scene_wanted = threading.Event()

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        with self.lock:
            self.subscriptions.add((client.id, channel.topic))
        if channel.topic == "/scene":
            self.scene_wanted.set()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        with self.lock:
            self.subscriptions.discard((client.id, channel.topic))

    def topics(self) -> set[str]:
        with self.lock:
            return {topic for _, topic in self.subscriptions}


class LiveServer:
    """A Foxglove WebSocket server fed live by ``simulate(..., observer=server)``.

    Parameters
    ----------
    host : str, optional
        Address to bind (default loopback only).
    port : int, optional
        TCP port (0: any free port; the bound one is :attr:`port`).
    rate_hz : float, optional
        Published rows per simulated second.
    speed : float, optional
        Pace the run at this multiple of real time (None: no pacing).
    max_wall_hz : float or None, optional
        At most this many published rows per wall-clock second (None: no cap),
        which bounds the cost of the live view when the run is much faster than real
        time.
    model_path : str or Path, optional
        The MJCF the run uses (default: the shipped model).
    name : str, optional
        The server name shown by Foxglove.
    controller : str, type or Controller, optional
        The run's controller (registered name, class or instance), whose
        declared signals lay out ``/torques`` and ``/controller`` before the server
        starts (:func:`declared_signal_widths`).
    signal_widths : mapping, optional
        Those signals given directly (name -> values per row); overrides
        ``controller``. With neither (or sizes not declared), the two channels are
        created when the run starts.

    Raises
    ------
    OutputError
        The server cannot bind (port in use, bad address).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8765,
        rate_hz: float = DEFAULT_LOG_RATE_HZ,
        speed: float | None = None,
        max_wall_hz: float | None = 60.0,
        model_path: str | Path | None = None,
        name: str = "veloce-mj",
        controller: str | type[Controller] | Controller | None = None,
        signal_widths: Mapping[str, int] | None = None,
    ) -> None:
        import foxglove
        from foxglove.websocket import Capability

        from veloce_mj.outputs.mcap.scene import BodyPoses, RobotGeometry
        from veloce_mj.robot.model import VeloceModel

        if not rate_hz > 0:
            raise OutputError(f"live rate must be > 0 Hz, got {rate_hz!r}")
        vm = VeloceModel(model_path)
        self.poses = BodyPoses(vm)
        self.geometry = RobotGeometry(vm.mj)
        if signal_widths is None and controller is not None:
            signal_widths = declared_signal_widths(controller)
        self.context = foxglove.Context()
        self.listener = _Listener()
        # every channel before the server listens: a client advertised channels at connect
        # time cannot subscribe to one the SDK has not recorded yet (module docstring)
        self.channels = RunChannels(
            self.context,
            self.poses.frames,
            names.ACTUATED_JOINTS,
            signal_widths,
            screw_ratio=vm.params.screw_ratio,
        )
        try:
            self.server = foxglove.start_server(
                name=name,
                host=host,
                port=port,
                context=self.context,
                # _Listener has only the two callbacks it needs (the SDK skips missing ones)
                server_listener=cast("ServerListener", self.listener),
                capabilities=[Capability.Time],
            )
        except Exception as exc:  # the SDK raises RuntimeError on bind failures
            self.channels.close()
            raise OutputError(
                f"cannot start the live Foxglove server on {host}:{port}: {exc}"
            ) from None
        self.host, self.port = host, int(self.server.port)
        self.period = 1.0 / rate_hz
        self.speed = speed
        self.min_wall_gap = 1.0 / max_wall_hz if max_wall_hz else 0.0
        self._last_wall = -np.inf
        self.error: BaseException | None = None
        self.published = 0
        self._next_t = -np.inf
        self._mass: float | None = None
        self._started = False
        self._wall0 = 0.0
        self._closed = False

    # ------------------------------------------------------------------ observer hook

    def on_record(
        self,
        columns: dict[str, npt.NDArray[np.float64]],
        signals: dict[str, npt.NDArray[np.float64]],
        i: int,
    ) -> None:
        """Publish row i if it is due (called by the engine after the row is filled)."""
        if self.error is not None or self._closed:
            return
        if (
            i
            and columns["t"][i] + 1e-12 < self._next_t  # the common case: nothing to do
            and columns["payload"][i] == self._mass
            and not self.listener.scene_wanted.is_set()
        ):
            return
        try:
            self._on_record(columns, signals, i)
        except Exception as exc:  # never stop the run for the live view
            self.error = exc

    def _on_record(
        self,
        columns: dict[str, npt.NDArray[np.float64]],
        signals: dict[str, npt.NDArray[np.float64]],
        i: int,
    ) -> None:
        t = float(columns["t"][i])
        t_ns = EPOCH_NS + int(round(t * 1e9))
        if i == 0:  # a new run (one server may watch several)
            self._started, self._next_t, self._mass = False, -np.inf, None
        if not self._started:
            self._started = True
            self._wall0 = _time.perf_counter() - (t / self.speed if self.speed else 0.0)
            self.channels.set_signals({k: int(np.size(v[i])) for k, v in signals.items()})
        mass = float(columns["payload"][i])
        if mass != self._mass or self.listener.scene_wanted.is_set():
            self.listener.scene_wanted.clear()
            if mass != self._mass:
                self.channels.log_payload(mass, t, t_ns)
            self._mass = mass
            self.channels.log_scene(self.geometry.scene_update(mass, t_ns), t_ns)
        if t + 1e-12 < self._next_t:
            return
        if self.speed:
            delay = self._wall0 + t / self.speed - _time.perf_counter()
            if delay > 0:
                _time.sleep(delay)
        self._next_t = t + self.period
        now = _time.perf_counter()
        if now - self._last_wall < self.min_wall_gap:
            return  # due, but the viewer had a row very recently: skip this one
        self._last_wall = now
        sl = slice(i, i + 1)
        cols = {k: columns[k][sl] for k in _COLUMNS}
        pos, quat = self.poses.poses(cols["X"], cols["q"])
        prep = self.channels.prepare(
            np.array([t_ns]), cols, {k: v[sl] for k, v in signals.items()}, pos, quat
        )
        self.server.broadcast_time(t_ns)
        self.channels.log_row(prep, 0)
        self.published += 1

    # ------------------------------------------------------------------ helpers

    @property
    def url(self) -> str:
        """The address a viewer connects to, e.g. ``ws://127.0.0.1:8765``."""
        return f"ws://{self.host}:{self.port}"

    def announcement(self) -> str:
        """The line ``veloce run --live`` prints when the server starts: its address and the
        WebSocket subprotocols it accepts."""
        line = (
            f"live view: connect Foxglove to {self.url} (WebSocket subprotocols accepted: "
            f"{', '.join(SUBPROTOCOLS)}; a viewer offering only foxglove.websocket.v1 gets "
            f"HTTP 400, see docs/foxglove.md)"
        )
        if self.channels.signal_widths is None:
            line += "; /torques and /controller are advertised when the run starts"
        return line

    def subscribed_topics(self) -> set[str]:
        """Topics at least one client is subscribed to."""
        return self.listener.topics()

    def close(self) -> None:
        """Unadvertise the channels and stop the server (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.channels.close()
        finally:
            self.server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
