"""The live bridge to Foxglove: a lockstep run's telemetry, read by a WebSocket client that
speaks the Foxglove protocol, equals the run's samples.csv and the MCAP export's bytes (its
ROS 2 messages decoded with rosbags, from the definitions the channels carry)."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest
import websockets
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tests.pipes import first_line
from tests.test_run_telemetry import config, start_run
from tests.test_telemetry import free_port
from vfc_hil.cli.main import main
from vfc_hil.config import Config, ConfigError, load_config
from vfc_hil.rundir import mcap as mx
from vfc_hil.rundir import rosmsgs as rm
from vfc_hil.rundir.samples import read_samples
from vfc_hil.telemetry.schema import (
    STATUS_SCHEMA,
    decode_batch,
    decode_json,
    encode_batch,
    encode_json,
    event_message,
)
from vfc_hil.telemetry.session import Keys, close_quietly, open_session
from vfc_hil.view import foxglove as fl

SUBPROTOCOL = "foxglove.sdk.v1"  # foxglove-sdk 0.30's name of the Foxglove WebSocket protocol
OLD_SUBPROTOCOL = "foxglove.websocket.v1"
MESSAGE_DATA = 0x01  # server binary opcode: subscription id u32, log time u64, payload
WAIT_S = 30.0  # the most any wait below may take
QUIET_S = 0.5  # after the run's end, this long without a message: everything has arrived
LISTEN, TIME_WAIT = "0A", "06"  # TCP states in /proc/net/tcp
STORE = rm.RosMessages().store  # the distribution's types and ours
TOPICS = (mx.JOINT_STATES_TOPIC, mx.SAMPLE_TOPIC, mx.DIAGNOSTICS_TOPIC, fl.STATUS_TOPIC,
          fl.EVENTS_TOPIC)  # fmt: skip


class Bridge:
    """`serve` in a thread on its own session, connected to the service's endpoint."""

    def __init__(self, zenoh_port: int, keys: Keys, cfg: Config, port: int) -> None:
        self.session = open_session([], [f"tcp/127.0.0.1:{zenoh_port}"])
        self.stop = threading.Event()
        self.address: list[str] = []
        self.ready = threading.Event()
        self.rc: list[int] = []

        def on_ready(address: str) -> None:
            self.address.append(address)
            self.ready.set()

        def target() -> None:
            self.rc.append(
                fl.serve(self.session, keys, cfg, port=port, stop=self.stop, ready=on_ready)
            )

        self.thread = threading.Thread(target=target, name="foxglove bridge")
        self.thread.start()
        assert self.ready.wait(WAIT_S), "the bridge did not start"

    def close(self) -> int:
        self.stop.set()
        self.thread.join(WAIT_S)
        assert not self.thread.is_alive()
        close_quietly(self.session)
        return self.rc[0]


@pytest.fixture
def bridges() -> Iterator[Callable[..., Bridge]]:
    made: list[Bridge] = []

    def make(*args: Any) -> Bridge:
        made.append(Bridge(*args))
        return made[-1]

    yield make
    for b in made:
        if b.thread.is_alive():
            b.close()


def sockets(port: int) -> list[tuple[str, str]]:
    """(state, local address) of each TCP socket whose local port is `port` (/proc/net)."""
    found = []
    for name in ("tcp", "tcp6"):
        for line in Path(f"/proc/net/{name}").read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            host, hex_port = local.split(":")
            if int(hex_port, 16) == port:
                raw = bytes.fromhex(host)
                # The kernel writes each 32-bit word in host order (little-endian here).
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
                family = socket.AF_INET if name == "tcp" else socket.AF_INET6
                found.append((state, socket.inet_ntop(family, words)))
    return found


def listening(port: int) -> list[str]:
    return [address for state, address in sockets(port) if state == LISTEN]


def port_is_free(port: int) -> bool:
    """Nothing on `port` but closed connections' TIME_WAIT, and a server may listen there again
    (as servers do, the SDK's too: with SO_REUSEADDR, which TIME_WAIT does not block)."""
    if any(state != TIME_WAIT for state, _ in sockets(port)):
        return False
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
            s.listen()
        except OSError:
            return False
    return True


class Received:
    """What a client heard: serverInfo, the channels by topic, the messages by topic."""

    def __init__(self) -> None:
        self.server_info: dict[str, Any] = {}
        self.channels: dict[str, dict[str, Any]] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = {t: [] for t in TOPICS}
        self.order: list[str] = []  # the topic of each message, in the order they came


async def _client(
    address: str, start: Callable[[], None], done: Callable[[Received], bool]
) -> Received:
    """Connect, subscribe to every topic, call `start`, and read until `done` and quiet."""
    got = Received()
    deadline = time.monotonic() + WAIT_S

    def left() -> float:
        remaining = deadline - time.monotonic()
        assert remaining > 0, "timed out"
        return remaining

    async with websockets.connect(
        address, subprotocols=[cast(Any, SUBPROTOCOL)], open_timeout=WAIT_S, max_size=None
    ) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        while not (got.server_info and set(TOPICS) <= set(got.channels)):
            msg = json.loads(await asyncio.wait_for(ws.recv(), left()))
            if msg["op"] == "serverInfo":
                got.server_info = msg
            elif msg["op"] == "advertise":
                got.channels.update({c["topic"]: c for c in msg["channels"]})
        by_sub = dict(enumerate(TOPICS, start=1))
        subs = [{"id": i, "channelId": got.channels[t]["id"]} for i, t in by_sub.items()]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        start()
        quiet_since: float | None = None
        while True:
            try:
                data = await asyncio.wait_for(ws.recv(), min(QUIET_S, left()))
            except TimeoutError:
                if quiet_since is not None:
                    break
                continue
            if isinstance(data, bytes) and data[0] == MESSAGE_DATA:
                sub_id, log_time = struct.unpack_from("<IQ", data, 1)
                got.messages[by_sub[sub_id]].append((log_time, data[13:]))
                got.order.append(by_sub[sub_id])
            if quiet_since is None and done(got):
                quiet_since = time.monotonic()
    return got


def completed(got: Received) -> bool:
    events = [STORE.deserialize_cdr(m, rm.EVENT_TYPE) for _, m in got.messages[fl.EVENTS_TOPIC]]
    return any(ev.message == "completed" for ev in events)


def _alive_threads() -> set[threading.Thread]:
    """The threads running: one an earlier test stopped may still be listed, ending."""
    return {t for t in threading.enumerate() if t.is_alive()}


def test_a_client_receives_the_runs_samples_as_the_mcap_export_encodes_them(
    tmp_path: Path, bridges: Callable[..., Bridge]
) -> None:
    zport, wsport = free_port(), free_port()
    cfg = config(zport, "run.duration_s=3", "zenoh.status_interval_s=0.02")
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    wall_before = time.time_ns()
    threads_before = _alive_threads()
    bridge = bridges(zport, keys, cfg, wsport)
    assert bridge.address == [f"ws://127.0.0.1:{wsport}"]
    assert listening(wsport) == ["127.0.0.1"]  # loopback only, no wildcard address
    run: list[Any] = []
    got = asyncio.run(
        _client(bridge.address[0], lambda: run.append(start_run(cfg, tmp_path, True)), completed)
    )
    thread, result = run[0]
    thread.join(WAIT_S)
    assert not thread.is_alive()
    assert result[0].result.outcome == "completed"
    wall_after = time.time_ns()
    assert bridge.close() == 0
    assert listening(wsport) == []
    assert port_is_free(wsport)
    assert _alive_threads() == threads_before

    # The channels are the MCAP file's: names, schemas and encodings.
    ros = rm.RosMessages()
    described = {
        topic: (c["encoding"], c["schemaName"], c["schemaEncoding"])
        for topic, c in got.channels.items()
    }
    assert described == {
        mx.JOINT_STATES_TOPIC: ("cdr", "sensor_msgs/msg/JointState", "ros2msg"),
        mx.SAMPLE_TOPIC: ("cdr", "vfc_hil_msgs/msg/Sample", "ros2msg"),
        mx.DIAGNOSTICS_TOPIC: ("cdr", "diagnostic_msgs/msg/DiagnosticArray", "ros2msg"),
        fl.STATUS_TOPIC: ("json", "vfc_hil.Status", "jsonschema"),
        fl.EVENTS_TOPIC: ("cdr", "vfc_hil_msgs/msg/Event", "ros2msg"),
    }
    schema = {topic: c["schema"] for topic, c in got.channels.items()}
    for topic, (_, typename, encoding) in described.items():
        if encoding == "ros2msg":
            assert schema[topic] == ros.msgdef(typename).decode(), topic
    # A client that knows none of our types decodes them from the channels' definitions.
    own = get_typestore(Stores.EMPTY)
    own.register(get_types_from_msg(schema[mx.SAMPLE_TOPIC], rm.SAMPLE_TYPE))
    assert got.server_info["name"] == f"vfc-hil {keys.base}"

    # Every JointState equals a sample of the run, value for value and byte for byte.
    log = read_samples(tmp_path / "samples.csv")
    index = {int(c): i for i, c in enumerate(log["cycle"].tolist())}
    rows = list(mx.sample_rows(log))
    samples = {t: m for t, m in got.messages[mx.SAMPLE_TOPIC]}
    joints = got.messages[mx.JOINT_STATES_TOPIC]
    # A live view may drop (the bridge's ring, the SDK's backlog of 1024 messages a client):
    # most of the run, not all of it, must have arrived; what did is exact.
    assert len(joints) >= len(rows) // 2
    assert len(samples) >= len(rows) // 2
    offsets = set()
    for log_time, data in joints:
        sample: Any = own.deserialize_cdr(samples[log_time], rm.SAMPLE_TYPE)  # one time: same
        row = rows[index[sample.cycle]]
        assert {c: getattr(sample, c) for c in row} == row
        assert samples[log_time] == ros.sample(row)
        js: Any = STORE.deserialize_cdr(data, rm.JOINT_STATE_TYPE)
        assert js.name == ["joint1", "joint2"]
        assert js.position.tolist() == [row["q1"], row["q2"]]
        assert js.velocity.tolist() == [row["qd1"], row["qd2"]]
        assert js.effort.tolist() == [row["tau1"], row["tau2"]]
        assert js.header.stamp.sec * rm.NS_PER_S + js.header.stamp.nanosec == log_time
        assert data == mx.joint_state(ros, log_time, row)
        offsets.add(log_time - mx.time_ns(row["t"]))
    # One time base: the run laid on the wall clock where the bridge heard its first sample.
    (offset,) = offsets
    assert wall_before <= offset <= wall_after
    cycles = [
        STORE.deserialize_cdr(m, rm.SAMPLE_TYPE).cycle for _, m in got.messages[mx.SAMPLE_TOPIC]
    ]
    assert cycles == sorted(set(cycles))

    # Statuses as the service sent them, and their drives as diagnostics at the same time.
    statuses = [(t, decode_json(m, STATUS_SCHEMA)) for t, m in got.messages[fl.STATUS_TOPIC]]
    assert any(s["state"] == "running" for _, s in statuses)
    # Before the first sample there is no time base yet: the wall clock; after, their t on it.
    early = got.order[: got.order.index(mx.JOINT_STATES_TOPIC)].count(fl.STATUS_TOPIC)
    by_time: dict[int, list[dict[str, Any]]] = {}
    for i, (t, s) in enumerate(statuses):
        by_time.setdefault(t, []).append(s)
        if i < early:
            assert wall_before <= t <= wall_after
        elif s["t"] is not None:
            assert t == offset + mx.time_ns(s["t"])
    diagnostics = got.messages[mx.DIAGNOSTICS_TOPIC]
    assert diagnostics
    running_seen = False
    drives_ok = {"starting", "running", "completed"}  # the service's states whose drives are OK
    for t, data in diagnostics:
        diag: Any = STORE.deserialize_cdr(data, rm.DIAGNOSTIC_ARRAY_TYPE)
        assert diag.header.stamp.sec * rm.NS_PER_S + diag.header.stamp.nanosec == t
        decoded = [(int(s.level), s.name, s.message, s.hardware_id,
                    [(v.key, v.value) for v in s.values]) for s in diag.status]  # fmt: skip
        options = [
            [(0 if s["state"] in drives_ok else 2, f"drive {d['node']}",
              d["state"] or "unknown", str(d["node"]), [("word", json.dumps(d["word"]))])
             for d in s["drives"]]
            for s in by_time[t] if s["drives"]
        ]  # fmt: skip
        assert decoded in options
        running_seen |= decoded[0][:3] == (0, "drive 1", "operation enabled")
    assert running_seen
    events = [STORE.deserialize_cdr(m, rm.EVENT_TYPE) for _, m in got.messages[fl.EVENTS_TOPIC]]
    assert (events[-1].kind, events[-1].message) == ("state", "completed")


def test_a_client_of_the_old_subprotocol_name_is_refused(
    tmp_path: Path, bridges: Callable[..., Bridge]
) -> None:
    """foxglove-sdk 0.30 accepts only foxglove.sdk.v1 (docs/foxglove.md says so)."""
    zport = free_port()
    cfg = config(zport)
    bridge = bridges(zport, Keys("vfc", cfg.arm.name), cfg, 0)

    async def connect(protocol: str) -> str | None:
        async with websockets.connect(
            bridge.address[0], subprotocols=[cast(Any, protocol)], open_timeout=WAIT_S
        ) as ws:
            return ws.subprotocol

    with pytest.raises(websockets.InvalidStatus) as info:
        asyncio.run(connect(OLD_SUBPROTOCOL))
    assert info.value.response.status_code == 400
    assert asyncio.run(connect(SUBPROTOCOL)) == SUBPROTOCOL
    port = int(bridge.address[0].rsplit(":", 1)[1])
    assert bridge.close() == 0
    assert port_is_free(port)


def test_ctrl_c_stops_the_server_and_releases_its_port() -> None:
    """A KeyboardInterrupt (Ctrl-C, or SIGTERM as the CLI raises it) goes through serve's
    cleanup: here it comes from `ready`, once the server listens and the subscribers exist."""
    cfg = load_config(None)
    session = open_session([], [f"tcp/127.0.0.1:{free_port()}"])
    seen: list[int] = []

    def interrupt(address: str) -> None:
        seen.append(int(address.rsplit(":", 1)[1]))
        assert listening(seen[0]) == ["127.0.0.1"]
        raise KeyboardInterrupt

    try:
        with pytest.raises(KeyboardInterrupt):
            fl.serve(
                session, Keys("vfc", "a"), cfg, port=0, stop=threading.Event(), ready=interrupt
            )
    finally:
        close_quietly(session)
    assert listening(seen[0]) == []
    assert port_is_free(seen[0])


def test_a_port_in_use_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    cfg = load_config(None)
    session = open_session([], [f"tcp/127.0.0.1:{free_port()}"])
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
            taken.bind(("127.0.0.1", 0))
            taken.listen()
            port = taken.getsockname()[1]
            stop = threading.Event()
            rc = fl.serve(session, Keys("vfc", "a"), cfg, port=port, stop=stop)
    finally:
        close_quietly(session)
    assert rc == 2
    assert capsys.readouterr().err == (
        f"vfc-hil: error: cannot serve Foxglove on 127.0.0.1:{port}: Failed to bind port: "
        "Address already in use (os error 98)\n"
    )


def test_without_foxglove_sdk_one_line_names_the_extra(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove raises ImportError
    line = "--foxglove needs foxglove-sdk, an optional extra: pip install 'vfc-hil[foxglove]'"
    assert fl.missing() == line
    stop = threading.Event()
    session = cast(Any, None)  # not touched: the check comes first
    assert fl.serve(session, Keys("vfc", "a"), load_config(None), stop=stop) == 2
    assert capsys.readouterr().err == f"vfc-hil: error: {line}\n"


# --- the pure parts ---------------------------------------------------------------------------
class FakeWall:
    def __init__(self, ns: int) -> None:
        self.ns = ns

    def __call__(self) -> int:
        return self.ns


def test_the_clock_lays_each_run_on_the_wall_clock_at_its_first_sample() -> None:
    wall = FakeWall(1_000 * rm.NS_PER_S)
    clock = fl.LiveClock(wall)
    assert clock.other(None) == wall.ns  # before any sample: the wall clock
    assert clock.sample(0.5, 200) == 1_000 * rm.NS_PER_S
    wall.ns += 7 * rm.NS_PER_S  # the clock does not follow the wall within a run
    assert clock.sample(0.5025, 201) == 1_000 * rm.NS_PER_S + 2_500_000
    assert clock.other(0.25) == 999_750_000_000  # a status's t, on the same base
    assert clock.other(None) == 1_000 * rm.NS_PER_S + 2_500_000  # the latest time given
    assert clock.sample(0.0, 0) == 1_007 * rm.NS_PER_S  # a lower cycle: a new run, anchored


def _status(state: str, drives: Any) -> bytes:
    return encode_json({"schema": STATUS_SCHEMA, "state": state, "t": 1.0, "drives": drives})


@pytest.mark.parametrize(("state", "level"), [("running", 0), ("completed", 0), ("stopped", 2)])
def test_a_status_and_its_drives_as_diagnostics(state: str, level: int) -> None:
    clock = fl.LiveClock(FakeWall(5 * rm.NS_PER_S))
    clock.sample(0.5, 200)  # the run's time base: t = 1 s is 5.5 s
    tr = fl.Translator(clock)
    drives = [{"node": 1, "state": "operation enabled", "word": 1591},
              {"node": 2, "state": None, "word": 592}]  # fmt: skip
    data = _status(state, drives)
    status, diag = tr.status(data, lambda topic: True)
    assert (status.topic, status.data, status.log_time) == (fl.STATUS_TOPIC, data, 5_500_000_000)
    assert (diag.topic, diag.log_time) == (mx.DIAGNOSTICS_TOPIC, 5_500_000_000)
    arr: Any = STORE.deserialize_cdr(diag.data, rm.DIAGNOSTIC_ARRAY_TYPE)
    assert [(s.level, s.name, s.message, s.hardware_id, [(v.key, v.value) for v in s.values])
            for s in arr.status] == [
        (level, "drive 1", "operation enabled", "1", [("word", "1591")]),
        (level, "drive 2", "unknown", "2", [("word", "592")]),
    ]  # fmt: skip
    # No drives yet: the status alone; not a status, or a topic nobody wants: nothing.
    assert [m.topic for m in tr.status(_status("starting", None), lambda t: True)] == [
        fl.STATUS_TOPIC
    ]
    assert tr.status(b"{}", lambda t: True) == []
    assert tr.status(data, lambda t: False) == []


def test_events_and_samples_only_for_the_topics_wanted() -> None:
    tr = fl.Translator(fl.LiveClock(FakeWall(0)))
    row = (1.5, 7, *[float(i) for i in range(14)], 2.0**-10, 0x637, 0x637)
    batch = decode_batch(encode_batch([row]))
    only_joints = tr.batch(batch, lambda t: t == mx.JOINT_STATES_TOPIC)
    assert [m.topic for m in only_joints] == [mx.JOINT_STATES_TOPIC]
    both = tr.batch(batch, lambda t: True)
    assert [m.topic for m in both] == [mx.JOINT_STATES_TOPIC, mx.SAMPLE_TOPIC]
    sample: Any = STORE.deserialize_cdr(both[1].data, rm.SAMPLE_TYPE)
    assert (sample.t, sample.cycle, sample.q1, sample.tau2) == (1.5, 7, 0.0, 13.0)
    ev = encode_json(event_message("fault", "drive 2: EMCY", cycle=3))
    (m,) = tr.event(ev, lambda t: True)
    got: Any = STORE.deserialize_cdr(m.data, rm.EVENT_TYPE)
    assert m.topic == fl.EVENTS_TOPIC
    assert (got.kind, got.cycle, got.message, got.seq) == ("fault", 3, "drive 2: EMCY", -1)
    assert np.isnan(got.t)
    assert tr.event(ev, lambda t: False) == []
    assert tr.event(b"not json", lambda t: True) == []


def test_the_port_is_checked() -> None:
    assert load_config(None).foxglove.port == 8765
    with pytest.raises(ConfigError) as info:
        load_config(None, ["foxglove.port=65536"])
    assert str(info.value) == ("--set: foxglove.port: must be 0 (any free port) .. 65535")


# --- vfc-hil view --foxglove ----------------------------------------------------------------
REPO = Path(__file__).resolve().parents[1]


def test_view_foxglove_serves_until_sigterm_then_exits_130_and_frees_the_port(
    tmp_path: Path,
) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"  # nobody there: the bridge waits for a service
    argv = [sys.executable, "-m", "vfc_hil", "view", "--foxglove", "--foxglove-port", "0",
            "--zenoh-connect", ep]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert proc.stdout is not None
        line = first_line(proc.stdout, WAIT_S)
        assert line.startswith("vfc-hil view: ws://127.0.0.1:"), line
        assert line.endswith(f"(Foxglove, live vfc/cicese via {ep})\n"), line
        port = int(line.split("ws://127.0.0.1:")[1].split(" ")[0])
        assert listening(port) == ["127.0.0.1"]
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(15) == 130
        assert port_is_free(port)
        assert proc.stderr is not None
        assert "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--foxglove-port", "0"], "--foxglove-port: only with --foxglove"),
        (["--foxglove", "--port", "8047"], "--port: for the page, not with --foxglove"),
        (["--foxglove", "--open"], "--open: for the page, not with --foxglove"),
        (["--foxglove", "runs/x"], "--foxglove serves a running service; open a finished run"),
        (["--foxglove", "--foxglove-port", "70000"], "--foxglove-port: foxglove.port: must be 0"),
    ],
)
def test_view_foxglove_usage_errors_are_one_line_and_exit_2(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["view", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vfc-hil: error: {message}"), err
    assert err.count("\n") == 1
