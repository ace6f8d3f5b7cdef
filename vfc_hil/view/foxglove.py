"""The live telemetry of a running service, served to Foxglove over its WebSocket protocol.

A bridge: it subscribes to the arm's Zenoh keys (telemetry, status, events) and serves on a
loopback port, with foxglove-sdk (an optional extra, `pip install 'vfc-hil[foxglove]'`, imported
here only), the channels of the MCAP export (vfc_hil.rundir.mcap) with the same schemas and the
same message bytes (/can/frames and /vfc/summary aside: a subscriber hears no CAN, and a live
run has not ended), and the status, which only a live service has:

    /joint_states  sensor_msgs/msg/JointState (ros2msg, CDR)    one per sample
    /vfc/sample    vfc_hil_msgs/msg/Sample (ros2msg, CDR)       one per sample
    /diagnostics   diagnostic_msgs/msg/DiagnosticArray (CDR)    one per status: a status per
                   drive, OK while the service starts, runs or has completed, ERROR otherwise,
                   its message the state's name, its value the drive's word
    /vfc/status    vfc_hil.Status (JSON)                        each status, as the service sent it
    /vfc/events    vfc_hil_msgs/msg/Event (ros2msg, CDR)        each event the service sent

Times. The file is run-relative (t = 0 at the Unix epoch) so that a run gives the same file; a
live viewer wants the wall clock, which its own clock and the other sources it shows keep. Here
a message's log time, and a JointState's header.stamp, is the run laid on the wall clock: the
bridge's wall-clock time at the first sample it receives of a run, minus that sample's t, plus
the sample's t (ns). The samples keep their own spacing (a batch arrives at once) and every
channel of a run one time base; /vfc/sample still carries t itself. A sample whose cycle is
lower than the one before starts a new run (the service restarted): a new anchor. A status or
an event carries t when it has one, else the latest time given; before any sample, the wall
clock. A lockstep run publishes faster than real time, so its times run ahead of the clock.

The SDK's server speaks the subprotocol foxglove.sdk.v1 (the protocol foxglove.websocket.v1
renamed): a client that offers only the old name is refused (HTTP 400).
"""

from __future__ import annotations

import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import zenoh

from ..exitcodes import EXIT_OK, EXIT_USAGE
from ..rundir import mcap as mx
from ..rundir import rosmsgs as rm
from ..telemetry.ros2 import status_diagnostics
from ..telemetry.schema import (
    EVENT_SCHEMA,
    STATUS_SCHEMA,
    Batch,
    SchemaError,
    decode_batch,
    decode_json,
)
from ..telemetry.session import Keys, undeclare_quietly

if TYPE_CHECKING:
    from ..config import Config

DEFAULT_HOST = "127.0.0.1"  # the rules of the machine: servers on loopback unless told
INSTALL = "pip install 'vfc-hil[foxglove]'"
STATUS_TOPIC = "/vfc/status"
STATUS_SCHEMA_NAME = "vfc_hil.Status"
JSONSCHEMA, JSON = "jsonschema", "json"  # /vfc/status's schema and message encodings
EVENTS_TOPIC = mx.EVENTS_TOPIC  # the MCAP file's channel, schema and bytes
POLL_S = 0.01  # how often the Zenoh channels are looked at while nothing arrives
TELEMETRY_QUEUE = 256  # messages zenoh keeps for the bridge; beyond, the oldest go (live view)
JSON_QUEUE = 64  # statuses, events
# The SDK's stop() returns before its listener has closed: serve waits for the port this long.
RELEASE_WAIT_S = 2.0


def _say(message: str) -> None:
    print(f"vfc-hil: {message}", file=sys.stderr)


def missing() -> str | None:
    """Why the bridge cannot run here (foxglove-sdk not installed), or None."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        return f"--foxglove needs foxglove-sdk, an optional extra: {INSTALL}"
    return None


def status_schema() -> dict[str, Any]:
    """/vfc/status's JSON Schema: the status object of docs/telemetry.md, as it is."""
    return {
        "title": STATUS_SCHEMA_NAME,
        "description": f"The service's status ({STATUS_SCHEMA}), a few times a second (SI units)",
        "type": "object",
        "properties": {
            "schema": {"type": "string", "const": STATUS_SCHEMA},
            "state": {"type": "string", "description": "starting, running, or the outcome"},
            "controller": {"type": ["string", "null"]},
            "cycle": {"type": ["integer", "null"]},
            "t": {"type": ["number", "null"], "description": "the latest cycle's time [s]"},
            "e_c": {"type": ["number", "null"], "description": "contouring error [m]"},
            "speed": {"type": ["number", "null"], "description": "tip speed [m/s]"},
            "tau": {"type": ["array", "null"], "items": {"type": "number"}, "description": "[N m]"},
            "lateness_us": {"type": ["object", "null"], "description": "p50, p99, max [us]"},
            "deadline_misses": {"type": ["integer", "null"]},
            "drives": {"type": ["array", "null"], "description": "node, state, word per drive"},
            "published": {"type": "integer"},
            "dropped": {"type": "integer"},
            "events_dropped": {"type": "integer"},
        },
        "required": ["schema", "state"],
    }


class LiveClock:
    """A run's t (s) as a log time (ns since the Unix epoch): see the module's docstring."""

    def __init__(self, wall_ns: Callable[[], int] = time.time_ns) -> None:
        self._wall_ns = wall_ns
        self._offset: int | None = None  # log time - t in ns, for the current run
        self._last_cycle: int | None = None
        self.latest: int | None = None  # the latest log time given

    def sample(self, t: float, cycle: int) -> int:
        """A sample's log time; the first of a run (its cycle lower than the last) anchors."""
        if self._offset is None or (self._last_cycle is not None and cycle < self._last_cycle):
            self._offset = self._wall_ns() - mx.time_ns(t)
        self._last_cycle = cycle
        return self._give(self._offset + mx.time_ns(t))

    def other(self, t: Any) -> int:
        """A status's or an event's log time: its t (a number or None) on the run's time base."""
        if isinstance(t, int | float) and not isinstance(t, bool) and self._offset is not None:
            return self._give(self._offset + mx.time_ns(float(t)))
        if self.latest is not None:
            return self.latest
        return self._wall_ns()

    def _give(self, ns: int) -> int:
        self.latest = ns if self.latest is None else max(self.latest, ns)
        return ns


@dataclass(frozen=True)
class Message:
    """One message for a channel: its topic, bytes and log time."""

    topic: str
    data: bytes
    log_time: int


class Translator:
    """What arrives on Zenoh as the channels' messages (pure: no server, no session)."""

    def __init__(self, clock: LiveClock | None = None) -> None:
        self.clock = clock if clock is not None else LiveClock()
        self.ros = rm.RosMessages()

    def batch(self, batch: Batch, wanted: Callable[[str], bool]) -> list[Message]:
        """A telemetry batch's samples, for the topics `wanted` (the clock sees every one)."""
        joint, sample = wanted(mx.JOINT_STATES_TOPIC), wanted(mx.SAMPLE_TOPIC)
        out = []
        for row in mx.sample_rows(batch.rows):
            ns = self.clock.sample(row["t"], row["cycle"])
            if joint:
                out.append(Message(mx.JOINT_STATES_TOPIC, mx.joint_state(self.ros, ns, row), ns))
            if sample:
                out.append(Message(mx.SAMPLE_TOPIC, self.ros.sample(row), ns))
        return out

    def status(self, data: bytes, wanted: Callable[[str], bool]) -> list[Message]:
        """A status as it came, and its drives as diagnostics; none for bytes that are not one."""
        try:
            status = decode_json(data, STATUS_SCHEMA)
        except SchemaError:
            return []
        ns = self.clock.other(status.get("t"))
        out = [Message(STATUS_TOPIC, bytes(data), ns)] if wanted(STATUS_TOPIC) else []
        diag = status_diagnostics(self.ros, ns, status) if wanted(mx.DIAGNOSTICS_TOPIC) else None
        if diag is not None:
            out.append(Message(mx.DIAGNOSTICS_TOPIC, diag, ns))
        return out

    def event(self, data: bytes, wanted: Callable[[str], bool]) -> list[Message]:
        """An event, as the MCAP file has it; none for bytes that are not one."""
        try:
            event = decode_json(data, EVENT_SCHEMA)
        except SchemaError:
            return []
        if not wanted(EVENTS_TOPIC):
            return []
        return [Message(EVENTS_TOPIC, self.ros.event(event), self.clock.other(event.get("t")))]


def _channels(foxglove: Any, context: Any, ros: rm.RosMessages) -> dict[str, Any]:
    """The five channels on `context`, by topic: the MCAP file's schemas and encodings."""
    schema = foxglove.Schema

    def ros_channel(topic: str, typename: str) -> Any:
        s = schema(name=typename, encoding=rm.ROS2MSG, data=ros.msgdef(typename))
        return foxglove.Channel(topic, schema=s, message_encoding=rm.CDR, context=context)

    def json_channel(topic: str, name: str, doc: dict[str, Any]) -> Any:
        s = schema(name=name, encoding=JSONSCHEMA, data=mx.json_bytes(doc))
        return foxglove.Channel(topic, schema=s, message_encoding=JSON, context=context)

    return {
        mx.JOINT_STATES_TOPIC: ros_channel(mx.JOINT_STATES_TOPIC, rm.JOINT_STATE_TYPE),
        mx.SAMPLE_TOPIC: ros_channel(mx.SAMPLE_TOPIC, rm.SAMPLE_TYPE),
        mx.DIAGNOSTICS_TOPIC: ros_channel(mx.DIAGNOSTICS_TOPIC, rm.DIAGNOSTIC_ARRAY_TYPE),
        STATUS_TOPIC: json_channel(STATUS_TOPIC, STATUS_SCHEMA_NAME, status_schema()),
        EVENTS_TOPIC: ros_channel(EVENTS_TOPIC, rm.EVENT_TYPE),
    }


def url(host: str, port: int) -> str:
    """The address a client connects to."""
    return f"ws://[{host}]:{port}" if ":" in host else f"ws://{host}:{port}"


def _released(host: str, port: int) -> bool:
    """Whether a server could listen on host:port again (nobody listens there; SO_REUSEADDR,
    as servers bind, so that closed connections' TIME_WAIT does not count)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError:
        return True
    for family, kind, proto, _, address in infos:
        with socket.socket(family, kind, proto) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind(address)
                s.listen()
            except OSError:
                return False
    return True


def _stop_server(server: Any, host: str, port: int) -> None:
    """Stop the server and wait, bounded, for its port to be released."""
    server.stop()
    deadline = time.monotonic() + RELEASE_WAIT_S
    while not _released(host, port):
        if time.monotonic() >= deadline:
            _say(f"warning: {host}:{port} still held {RELEASE_WAIT_S:g} s after the stop")
            return
        time.sleep(POLL_S)


def _drain(sub: Any) -> list[zenoh.Sample]:
    got = []
    while (sample := sub.try_recv()) is not None:
        got.append(sample)
    return got


def serve(
    session: zenoh.Session,
    keys: Keys,
    cfg: Config,
    *,
    host: str = DEFAULT_HOST,
    port: int | None = None,
    stop: threading.Event,
    ready: Callable[[str], None] | None = None,
) -> int:
    """Serve the arm's telemetry on ws://host:port (port None: `foxglove.port`) until `stop`.

    `ready` is called with the address once the server listens and the subscribers are
    declared. Exit 0 once `stop` is set; 2, one line on stderr, without foxglove-sdk or when the
    port cannot be bound. The server is stopped, its port released and the subscribers
    undeclared on every way out (KeyboardInterrupt propagates after that). The session stays
    open: the caller's.
    """
    problem = missing()
    if problem is not None:
        _say(f"error: {problem}")
        return EXIT_USAGE
    import foxglove

    port = cfg.foxglove.port if port is None else port
    context = foxglove.Context()
    translator = Translator()
    channels = _channels(foxglove, context, translator.ros)
    try:
        server = foxglove.start_server(
            name=f"vfc-hil {keys.base}", host=host, port=port, context=context
        )
    except RuntimeError as exc:  # the SDK's FoxgloveError: bind refused, unknown host
        for channel in channels.values():
            channel.close()
        why = str(exc).removeprefix("FoxgloveError: ")
        _say(f"error: cannot serve Foxglove on {host}:{port}: {why}")
        return EXIT_USAGE
    bound = int(server.port)  # the one the system chose, for port 0
    entities: list[Any] = []
    try:
        fifo = zenoh.handlers.FifoChannel
        entities.append(ev_sub := session.declare_subscriber(keys.events, fifo(JSON_QUEUE)))
        entities.append(st_sub := session.declare_subscriber(keys.status, fifo(JSON_QUEUE)))
        # Ring: a bridge behind the service shows the latest samples, not a backlog.
        ring: zenoh.handlers.RingChannel[zenoh.Sample] = zenoh.handlers.RingChannel(TELEMETRY_QUEUE)
        entities.append(tel := session.declare_subscriber(keys.telemetry, ring))
        if ready is not None:
            ready(url(host, bound))

        def wanted(topic: str) -> bool:
            return bool(channels[topic].has_sinks())

        while not stop.is_set():
            # The samples first: a status or an event without t takes the latest sample's time.
            messages: list[Message] = []
            for sample in _drain(tel):
                try:
                    batch = decode_batch(sample.payload.to_bytes())
                except SchemaError:
                    continue
                messages += translator.batch(batch, wanted)
            for sample in _drain(st_sub):
                messages += translator.status(sample.payload.to_bytes(), wanted)
            for sample in _drain(ev_sub):
                messages += translator.event(sample.payload.to_bytes(), wanted)
            for m in messages:
                channels[m.topic].log(m.data, log_time=m.log_time)
            if not messages:
                stop.wait(POLL_S)
    finally:
        for entity in reversed(entities):
            undeclare_quietly(entity)
        _stop_server(server, host, bound)
        for channel in channels.values():
            channel.close()
    return EXIT_OK
