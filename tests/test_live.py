"""What a Foxglove viewer sees (issue 18): the live server never refuses a subscription, tells
which WebSocket subprotocols it accepts, and the shipped layout's keys are foxglove-sdk's own.

The race test runs a client that subscribes to every channel as soon as it is advertised
(as Foxglove does), connecting while the server is being built, 20 times in a loop; every
channel must deliver and no subscription may be refused ("Unknown channel ID").
"""

from __future__ import annotations

import ast
import inspect
import json
import socket
import struct
import textwrap
import threading
import time
import types
import typing
from functools import cache
from pathlib import Path
from typing import Any, Literal

import pytest
from layout_paths import plot_paths
from live_wait import wait_for_subscribers

from veloce_mj.control.controller import REGISTRY, Controller, load_plugins
from veloce_mj.control.layout import Layout, vector
from veloce_mj.engine import scenario
from veloce_mj.engine.simulation import simulate
from veloce_mj.errors import ControllerDefinitionError, OutputError
from veloce_mj.outputs.mcap import LiveServer, read, write_mcap
from veloce_mj.outputs.mcap import foxglove_layout as layout_mod
from veloce_mj.outputs.mcap.channels import SCHEMAS, RunChannels, declared_signal_widths
from veloce_mj.outputs.mcap.live import SUBPROTOCOLS
from veloce_mj.robot import names

websockets_client = pytest.importorskip("websockets.sync.client")
from websockets.exceptions import ConnectionClosed, InvalidStatus  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
#: Every channel the live server publishes (all of a log's but /record).
LIVE_TOPICS = set(SCHEMAS) - {"/record"}
SHIPPED = ("pd_ff", "mrac_pd", "l1_ff", "slotine_li")


def _scenario(duration: float = 0.05) -> scenario.Scenario:
    return scenario.load(ROOT / "scenarios" / "pd_ff.toml").with_overrides({"duration": duration})


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class EagerClient(threading.Thread):
    """A Foxglove client that connects as soon as the port opens and subscribes to every
    channel the moment it is advertised; it counts messages per topic and keeps the
    server's error statuses."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.errors: list[str] = []
        self.topics: dict[int, str] = {}  # subscription id -> topic
        self.counts: dict[str, int] = {}
        self.stop = threading.Event()
        self.connected = threading.Event()

    def run(self) -> None:
        ws = None
        end = time.monotonic() + 120.0  # generous: left as soon as connected
        while ws is None and time.monotonic() < end and not self.stop.is_set():
            try:
                ws = websockets_client.connect(
                    f"ws://127.0.0.1:{self.port}", subprotocols=list(SUBPROTOCOLS), open_timeout=5
                )
            except OSError:  # not listening yet
                time.sleep(0.0005)
        if ws is None:
            return
        self.connected.set()
        with ws:
            while not self.stop.is_set():
                try:
                    m = ws.recv(timeout=0.02)
                except TimeoutError:
                    continue
                except ConnectionClosed:
                    return
                self._handle(ws, m)

    def _handle(self, ws: Any, m: str | bytes) -> None:
        if isinstance(m, bytes):
            if m[0] == 0x01:  # message data: opcode, subscription id, log time, payload
                (sub,) = struct.unpack_from("<I", m, 1)
                topic = self.topics[sub]
                self.counts[topic] = self.counts.get(topic, 0) + 1
            return
        msg = json.loads(m)
        if msg["op"] == "advertise":
            subs = []
            for ch in msg["channels"]:
                sid = len(self.topics) + 1
                self.topics[sid] = ch["topic"]
                subs.append({"id": sid, "channelId": ch["id"]})
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        elif msg["op"] == "status" and msg.get("level") == 2:
            self.errors.append(msg["message"])


def _watched_run(s: scenario.Scenario) -> EagerClient:
    """One live run of ``s`` watched by an :class:`EagerClient` that starts knocking before
    the server exists."""
    port = _free_port()
    client = EagerClient(port)
    client.start()
    try:
        server = LiveServer(port=port, max_wall_hz=None, controller="pd_ff")
    except OutputError:  # the free port was taken meanwhile: once more elsewhere
        client.stop.set()
        client.join()
        return _watched_run(s)
    try:
        assert client.connected.wait(120)  # generous deadlines: events end the waits
        # every channel, /torques and /controller included, is subscribed before the run
        assert wait_for_subscribers(server, LIVE_TOPICS, timeout=120), server.subscribed_topics()
        simulate(s, observer=server)
        assert server.error is None
        end = time.monotonic() + 120.0  # generous: left as soon as every topic came
        while set(client.counts) < LIVE_TOPICS and time.monotonic() < end:
            time.sleep(0.005)
    finally:
        client.stop.set()
        client.join(5)
        server.close()
    return client


# --------------------------------------------------------------------------- the race


def test_a_client_subscribing_on_the_first_advertisement_gets_every_channel_20_of_20():
    s = _scenario(0.05)
    simulate(s)  # compile and feed-forward cache warm: each run below takes ~20 ms
    failures = []
    for i in range(20):
        client = _watched_run(s)
        missing = LIVE_TOPICS - set(client.counts)
        if client.errors or missing:
            failures.append((i, client.errors, sorted(missing)))
    assert not failures, failures


def test_channels_exist_before_the_server_listens():
    with LiveServer(port=0, controller="pd_ff") as server:
        chans = server.channels
        assert chans.ch_torques is not None and chans.ch_ctrl is not None
        assert chans.torque_terms == ["tau_pd", "tau_ff"]
        assert {c.topic() for c in chans.channels()} == LIVE_TOPICS
        # the run's own signals are the declared ones: nothing is created anew
        torques = chans.ch_torques
        chans.set_signals({"tau_pd": 4, "tau_ff": 4})
        assert chans.ch_torques is torques


# --------------------------------------------------------------------------- subprotocols


def _handshake(port: int, protocol: str) -> int:
    """HTTP status of a WebSocket handshake offering only ``protocol`` (101: accepted)."""
    try:
        with websockets_client.connect(
            f"ws://127.0.0.1:{port}", subprotocols=[protocol], open_timeout=5
        ) as ws:
            assert ws.subprotocol == protocol
            return 101
    except InvalidStatus as exc:
        return int(exc.response.status_code)


def test_the_server_accepts_exactly_the_subprotocols_it_announces():
    candidates = (
        "foxglove.sdk.v1",
        "foxglove.sdk.v1.1",
        "foxglove.sdk.v1.2",
        "foxglove.sdk.v2",
        "foxglove.websocket.v1",
    )
    with LiveServer(port=0, controller="pd_ff") as server:
        status = {p: _handshake(server.port, p) for p in candidates}
        line = server.announcement()
    assert {p for p, code in status.items() if code == 101} == set(SUBPROTOCOLS), status
    assert status["foxglove.websocket.v1"] == 400  # older Foxglove Studio, Lichtblick
    assert server.url in line and all(p in line for p in SUBPROTOCOLS)
    assert "/torques" not in line  # every channel is there from the start


def test_announcement_says_when_torque_channels_wait_for_the_run():
    with LiveServer(port=0) as server:  # no controller: signal sizes unknown
        assert "/torques and /controller are advertised when the run starts" in (
            server.announcement()
        )


def test_veloce_run_live_prints_the_subprotocols(tmp_path, capsys):
    from veloce_mj.cli import main

    code = main(
        [
            "run",
            "pd_ff",
            "--live",
            "--port",
            "0",
            "--live-speed",
            "0",
            "--duration",
            "0.05",
            "--no-plots",
            "--no-mcap",
            "--quiet",
            "--out",
            str(tmp_path / "out"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 0
    line = next(x for x in err.splitlines() if x.startswith("live view:"))
    assert "ws://127.0.0.1:" in line and "foxglove.sdk.v1" in line and "HTTP 400" in line


# --------------------------------------------------------------------------- declared signals


class _NamedSize(Controller):
    layout = Layout(signals=(vector("tau_pd", "N m"), vector("modes", "", "n_modes")))


class _OwnSignals(Controller):
    def signals(self):  # any names and sizes, known only at run time
        return {}


def test_declared_signal_widths():
    load_plugins()
    assert declared_signal_widths("pd_ff") == {"tau_pd": 4, "tau_ff": 4}
    assert declared_signal_widths(REGISTRY["l1_ff"])["r_norm"] == 1
    mrac = declared_signal_widths("mrac_pd")
    assert list(mrac)[:3] == ["tau_pd", "tau_ff", "tau_adaptive"]
    assert declared_signal_widths("no_such_controller") is None
    assert declared_signal_widths(_NamedSize) is None
    assert declared_signal_widths(_OwnSignals()) is None


# --------------------------------------------------------------------------- layout keys


@cache
def _model_keys(cls: type) -> dict[str, tuple[str | None, Any]]:
    """JSON key -> (attribute of ``cls``, or None and the constant written) of every key
    that ``cls._to_dict`` (and its bases') writes: the key names of foxglove-sdk's layout
    model, read from its source."""
    out: dict[str, tuple[str | None, Any]] = {}
    for klass in reversed(cls.__mro__):
        method = vars(klass).get("_to_dict")
        if method is None:
            continue
        tree = ast.parse(textwrap.dedent(inspect.getsource(method)))
        for node in ast.walk(tree):
            if not isinstance(node, ast.Dict):
                continue
            for k, v in zip(node.keys, node.values, strict=True):
                if not (isinstance(k, ast.Constant) and isinstance(k.value, str)):
                    continue
                if (
                    isinstance(v, ast.Attribute)
                    and isinstance(v.value, ast.Name)
                    and v.value.id == "self"
                ):
                    out[k.value] = (v.attr, None)
                else:  # e.g. "panelType": "Plot", "layerId": "foxglove.Grid"
                    out[k.value] = (None, v.value if isinstance(v, ast.Constant) else None)
    return out


def _is_model(tp: Any) -> bool:
    from foxglove import layouts as fl

    return isinstance(tp, type) and issubclass(tp, fl._BaseModel)


def _concrete(cls: type) -> list[type]:
    """``cls`` and its subclasses that write keys (``BasePanel`` stands for every panel)."""
    out = [cls] if _model_keys(cls) else []
    for sub in cls.__subclasses__():
        out += [c for c in _concrete(sub) if c not in out]
    return out


def _check(value: Any, tp: Any, where: str) -> None:
    """Assert that ``value`` (parsed JSON) is a valid serialization of type ``tp`` of the
    layout model: every key one the model writes, recursively, Literal values allowed."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if _is_model(tp):
        assert isinstance(value, dict), f"{where}: expected an object for {tp.__name__}"
        keys, hints = _model_keys(tp), typing.get_type_hints(tp)
        for k, v in value.items():
            assert k in keys, f"{where}.{k}: not a key of foxglove.layouts.{tp.__name__}"
            attr, constant = keys[k]
            if attr is not None:
                _check(v, hints[attr], f"{where}.{k}")
            elif constant is not None:
                assert v == constant, f"{where}.{k}: {v!r}, {tp.__name__} writes {constant!r}"
    elif origin in (typing.Union, types.UnionType):
        members = [a for a in args if a is not type(None)]
        models = [c for a in members if _is_model(a) for c in _concrete(a)]
        if isinstance(value, dict) and models:
            errors = []
            for m in models:
                try:
                    _check(value, m, where)
                    return
                except AssertionError as exc:
                    errors.append(str(exc))
            if len(errors) == 1:
                raise AssertionError(errors[0])
            raise AssertionError(f"{where}: matches none of {[m.__name__ for m in models]}")
        others = [a for a in members if not _is_model(a)]
        assert others, f"{where}: {value!r} where an object was expected"
        if all(typing.get_origin(a) is Literal for a in others):
            assert any(value in typing.get_args(a) for a in others), f"{where}: {value!r}"
    elif origin is Literal:
        assert value in args, f"{where}: {value!r} is not one of {args}"
    elif origin is dict:
        for k, v in value.items():
            _check(v, args[1], f"{where}[{k}]")
    elif origin is list:
        for i, v in enumerate(value):
            _check(v, args[0], f"{where}[{i}]")


#: Keys of the exported-file container around the panel configurations (Foxglove's
#: "Import from file" format); the SDK's layout model describes the panels only.
_FILE_KEYS = {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
_SPLIT_KEYS = {"first", "second", "direction", "splitPercentage"}
_PANEL_CONFIGS = {"3D": "ThreeDeeConfig", "Plot": "PlotConfig"}


def _check_exported(layout: dict[str, Any]) -> None:
    from foxglove import layouts as fl

    assert set(layout) <= _FILE_KEYS
    assert set(layout["playbackConfig"]) <= {"speed"}
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!", 1)[0]
        model = getattr(fl, _PANEL_CONFIGS[kind])
        body = {k: v for k, v in config.items() if k != "foxglovePanelTitle"}
        _check(body, model, panel_id)

    def leaves(node: Any) -> list[str]:
        if isinstance(node, str):
            return [node]
        assert set(node) == _SPLIT_KEYS and node["direction"] in ("row", "column")
        return leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])


def test_every_key_of_the_shipped_layout_is_a_foxglove_layout_model_key():
    shipped = layout_mod.load_layout()
    assert shipped == layout_mod.build_layout()
    _check_exported(shipped)
    for name in SHIPPED:
        _check_exported(layout_mod.build_layout(name))


def test_the_key_check_rejects_what_foxglove_ignores():
    from foxglove import layouts as fl

    bad_3d = {"scene": {"transforms": {"showLabel": False, "axisScale": 0.25}}}
    with pytest.raises(AssertionError, match="axisScale"):
        _check(bad_3d, fl.ThreeDeeConfig, "3D!robot")
    _check({"scene": {"transforms": {"axisSize": 0.25}}}, fl.ThreeDeeConfig, "3D!robot")
    with pytest.raises(AssertionError, match="imageMode"):
        _check({"imageMode": {}}, fl.ThreeDeeConfig, "3D!robot")
    with pytest.raises(AssertionError, match="title"):
        _check({"title": "old-style plot title"}, fl.PlotConfig, "Plot!x")
    with pytest.raises(AssertionError, match="follow-everything"):
        _check({"followMode": "follow-everything"}, fl.ThreeDeeConfig, "3D!robot")


def test_the_sdk_layout_is_the_model_throughout():
    from foxglove import layouts as fl

    sdk = layout_mod.build_sdk_layout()
    _check(json.loads(sdk.to_json()), fl.Layout, "layout")
    column = sdk.content.items[1].content  # the right-hand column of plots
    titles = [json.loads(item.content.to_json())["title"] for item in column.items]
    shipped = layout_mod.build_layout()["configById"]
    assert titles == [c["foxglovePanelTitle"] for k, c in shipped.items() if k.startswith("Plot")]


def test_no_plot_of_the_layout_mixes_units():
    """The loop gap (m, ~1e-6) and the payload (kg, 0-2) each get their own axis (on one axis
    the gap showed as a flat zero)."""
    shipped = layout_mod.build_layout()["configById"]
    panels = {
        k: [p["value"] for p in c.get("paths", [])]
        for k, c in shipped.items()
        if k.startswith("Plot")
    }
    owner = {v: k for k, values in panels.items() for v in values}
    assert owner["/health.loop_gap_m"] != owner["/health.payload_kg"]
    assert panels[owner["/health.loop_gap_m"]] == ["/health.loop_gap_m"]


# --------------------------------------------------------------------------- layout panels


def test_a_pd_ff_log_fills_every_panel_of_the_shipped_layout(tmp_path):
    r = simulate(_scenario(0.05))
    write_mcap(r, tmp_path / "run.mcap")
    data = read(tmp_path / "run.mcap")
    shipped = layout_mod.load_layout()
    for panel_id, config in shipped["configById"].items():
        if panel_id.startswith("Plot!"):
            for p in config["paths"]:
                topic, field = p["value"].split(".", 1)
                assert field in data[topic], (panel_id, p["value"])
    assert not any("tau_adaptive" in p for p in plot_paths(shipped))
    assert {"/tf", "/scene"} <= set(shipped["configById"]["3D!robot"]["topics"])


def _leaf_paths(schema_data: bytes, type_name: str) -> list[str]:
    """Message paths of every number of a protobuf schema (``applied.q1``, ...), read from
    the ``FileDescriptorSet`` a viewer receives."""
    from google.protobuf import descriptor_pb2, descriptor_pool

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(schema_data).file:
        pool.Add(f)

    def walk(desc: Any, prefix: str) -> list[str]:
        out = []
        for f in desc.fields:
            if f.message_type is not None:
                out += walk(f.message_type, f"{prefix}{f.name}.")
            else:
                out.append(prefix + f.name)
        return out

    return walk(pool.FindMessageTypeByName(type_name), "")


def _log_fields(controller: str) -> set[str]:
    """Every plottable message path of a log of ``controller`` (from its declared signals)."""
    import foxglove

    widths = declared_signal_widths(controller)
    chans = RunChannels(foxglove.Context(), ["base"], names.ACTUATED_JOINTS, widths)
    out = set()
    for topic, msg in (
        ("/cartesian", chans.cartesian),
        ("/torques", chans.torques),
        ("/health", chans.health),
    ):
        out |= {f"{topic}.{p}" for p in _leaf_paths(msg.schema_data, msg.title)}
    return out


@pytest.mark.parametrize("controller", SHIPPED)
def test_each_controller_family_layout_reads_only_what_its_log_has(controller):
    fields = _log_fields(controller)
    paths = plot_paths(layout_mod.build_layout(controller))
    assert set(paths) <= fields, sorted(set(paths) - fields)
    # the shipped layout is filled by every shipped controller
    assert set(plot_paths(layout_mod.load_layout())) <= fields
    terms = layout_mod.torque_terms(controller)
    assert all(f"/torques.{t}.q1" in paths for t in terms)
    if "tau_adaptive" in terms:
        assert "Plot!tau_adaptive" in layout_mod.build_layout(controller)["configById"]


def test_a_layout_for_an_undeclared_controller_is_refused():
    with pytest.raises(ControllerDefinitionError, match="no_such_controller"):
        layout_mod.build_layout("no_such_controller")
