"""Telemetry: the wire format, the endpoint rules, and publisher and subscribers over loopback.

Every session here is opened by `open_session` (peer mode, multicast scouting and gossip off,
explicit tcp/127.0.0.1 endpoints) with shared memory off; the listener starts first on a free
port and every wait has a time limit.
"""

from __future__ import annotations

import io
import json
import math
import re
import socket
import struct
import threading
import time
import types
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

from tests.test_telemetry_text import BEL, ESC_RED, RLO, assert_clean
from vfc_hil.cli import telemetry as commands
from vfc_hil.rundir.samples import COLUMNS, read_samples
from vfc_hil.runs.figures import write_figures
from vfc_hil.runtime.loop import LoopResult, Timing
from vfc_hil.telemetry.publisher import MAX_REASON_CHARS, TelemetryPublisher, drives_after_stop
from vfc_hil.telemetry.schema import (
    EVENT_SCHEMA,
    FIELD_OFFSETS,
    HEADER_SIZE,
    SAMPLE_FIELDS,
    SAMPLE_SIZE,
    STATUS_FIELDS,
    STATUS_SCHEMA,
    SchemaError,
    decode_batch,
    decode_json,
    encode_batch,
    encode_json,
    event_history_message,
    event_message,
)
from vfc_hil.telemetry.session import (
    Keys,
    TelemetryError,
    ZenohSettings,
    check_endpoint,
    close_quietly,
    is_matching,
    open_session,
    undeclare_quietly,
)

REPO = Path(__file__).resolve().parents[1]
WAIT_S = 5.0  # the most any single wait below may take
RATE_SLACK = 0.05  # of a rate measured by the test's own clock, which starts after the sender's
SHM = Path("/dev/shm")

Row = tuple[float | int, ...]


# --- helpers -----------------------------------------------------------------------------
def _shm_names() -> set[str]:
    # Python's multiprocessing (sem.*, psm_*) may be used by other tests running on the
    # machine at the same time; anything else new is ours.
    if not SHM.is_dir():
        return set()
    return {p.name for p in SHM.iterdir() if not p.name.startswith(("sem.", "psm_"))}


SHM_BEFORE = _shm_names()


def wait_for(pred: Callable[[], bool], timeout: float = WAIT_S, step: float = 0.005) -> bool:
    deadline = time.monotonic() + timeout
    while True:
        if pred():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(step)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def listen_session() -> tuple[zenoh.Session, str]:
    """A session listening on a free loopback port, retried if the port was taken meanwhile."""
    for _ in range(5):
        ep = f"tcp/127.0.0.1:{free_port()}"
        try:
            return open_session([ep], [], shared_memory=False), ep
        except TelemetryError as exc:
            if "in use" not in str(exc).lower():
                raise
    raise AssertionError("no free loopback port after 5 attempts")


@pytest.fixture(autouse=True)
def no_threads_left() -> Iterator[None]:
    before = set(threading.enumerate())
    yield
    assert wait_for(lambda: not (set(threading.enumerate()) - before), 2.0), (
        f"threads left behind: {set(threading.enumerate()) - before}"
    )


@pytest.fixture
def pair() -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    """(service side, subscriber side), connected."""
    a, ep = listen_session()
    try:
        b = open_session([], [ep], shared_memory=False)
    except BaseException:
        close_quietly(a)
        raise
    try:
        assert wait_for(lambda: bool(a.info.peers_zid()) and bool(b.info.peers_zid()))
        yield a, b
    finally:
        close_quietly(b)
        close_quietly(a)


KEYS = Keys("vfctest", "arm1")


def settings(
    batch_cycles: int = 5, queue_batches: int = 16, status_s: float = 0.1
) -> ZenohSettings:
    return ZenohSettings(
        enabled=True,
        listen=(),
        connect=(),
        key_prefix=KEYS.prefix,
        batch_cycles=batch_cycles,
        queue_batches=queue_batches,
        status_interval_s=status_s,
        shared_memory=False,
    )


def make_row(i: int) -> Row:
    """A sample whose values are all exact in their wire types; a point of a circle."""
    a = i * 2.0**-6
    x1, x2 = 0.4 + 0.1 * math.cos(a), 0.1 * math.sin(a)
    return (
        i * 0.0025, i,
        0.5 + i * 2.0**-10, -0.25 - i * 2.0**-11, 0.125, -0.125,
        x1, x2, -0.01 * math.sin(a), 0.01 * math.cos(a), 0.02, -0.03,
        (i % 9 - 4) * 2.0**-14, 0.01, 1.5 - i * 2.0**-8, -0.75,
        (i % 7) * 2.0**-16, 0x0637, 0x1237,
    )  # fmt: skip


def rows_of(batches: list[Any]) -> dict[str, np.ndarray[Any, Any]]:
    return {n: np.concatenate([b.rows[n] for b in batches]) for n in SAMPLE_FIELDS}


def receive(
    sub: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]], samples: int, timeout: float = WAIT_S
) -> list[Any]:
    """Decoded batches until `samples` samples have arrived (or the time is up)."""
    got: list[Any] = []

    def more() -> bool:
        while (s := sub.try_recv()) is not None:
            got.append(decode_batch(s.payload.to_bytes()))
        return sum(len(b) for b in got) >= samples

    wait_for(more, timeout)
    return got


def json_messages(sub: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]]) -> list[dict[str, Any]]:
    out = []
    while (s := sub.try_recv()) is not None:
        out.append(decode_json(s.payload.to_bytes()))
    return out


def collect(
    sub: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]], n: int, timeout: float = WAIT_S
) -> list[dict[str, Any]]:
    """JSON messages until `n` have arrived (or the time is up)."""
    got: list[dict[str, Any]] = []

    def enough() -> bool:
        got.extend(json_messages(sub))
        return len(got) >= n

    wait_for(enough, timeout)
    return got


# --- the encoding ------------------------------------------------------------------------
def test_sizes_and_offsets() -> None:
    assert HEADER_SIZE == 12
    assert SAMPLE_SIZE == 136
    assert len(SAMPLE_FIELDS) == 19
    assert SAMPLE_FIELDS[:16] == COLUMNS  # the samples.csv columns, in their order
    assert FIELD_OFFSETS["cycle"] == 8
    assert FIELD_OFFSETS["q1"] == 12
    assert FIELD_OFFSETS["lateness"] == 124
    assert FIELD_OFFSETS["drive_word2"] == 132


GOLDEN_BODY = (
    "000000000000f83f"  # t = 1.5
    "07000000"  # cycle = 7
    "0000000000000000" "000000000000f03f" "0000000000000040" "0000000000000840"  # q, qd
    "0000000000001040" "0000000000001440" "0000000000001840" "0000000000001c40"  # x, xd
    "0000000000002040" "0000000000002240"  # v1, v2 = 8, 9
    "0000000000002440" "0000000000002640"  # e_c, speed = 10, 11
    "0000000000002840" "0000000000002a40"  # tau1, tau2 = 12, 13
    "0000803a"  # lateness = 2**-10 s, float32
)  # fmt: skip


def test_golden_one_sample_batch() -> None:
    row = (1.5, 7, *[float(k) for k in range(14)], 2.0**-10, 0x0637, 0x80001237)
    expected = (
        "56464354" "0200" "0100" "03000000"  # b"VFCT", v2, 1 sample, 3 dropped before
        "000000000000f83f"  # t = 1.5
        "07000000"  # cycle = 7
        "0000000000000000" "000000000000f03f" "0000000000000040" "0000000000000840"  # q, qd
        "0000000000001040" "0000000000001440" "0000000000001840" "0000000000001c40"  # x, xd
        "0000000000002040" "0000000000002240"  # v1, v2 = 8, 9
        "0000000000002440" "0000000000002640"  # e_c, speed = 10, 11
        "0000000000002840" "0000000000002a40"  # tau1, tau2 = 12, 13
        "0000803a"  # lateness = 2**-10 s, float32
        "37060000" "37120080"  # drive words 0x0637, 0x80001237 (u32)
    )  # fmt: skip
    data = encode_batch([row], dropped_before=3)
    assert data.hex() == expected
    assert len(data) == HEADER_SIZE + SAMPLE_SIZE
    batch = decode_batch(data)
    assert (batch.version, batch.dropped_before, len(batch)) == (2, 3, 1)
    assert [batch.rows[n][0].item() for n in SAMPLE_FIELDS] == list(row)


def test_a_version_1_message_still_decodes_its_statuswords_as_drive_words() -> None:
    """Version 1 (CiA 402 drive_words, u16, 132-byte rows), as docs/telemetry.md gave it."""
    v1 = bytes.fromhex("564643540100010003000000" + GOLDEN_BODY + "37063712")
    batch = decode_batch(v1)
    assert (batch.version, batch.dropped_before, len(batch)) == (1, 3, 1)
    assert batch.rows["drive_word1"].dtype == np.uint32
    assert (batch.rows["drive_word1"][0], batch.rows["drive_word2"][0]) == (0x0637, 0x1237)
    assert batch.rows["tau2"][0] == 13.0
    with pytest.raises(SchemaError, match="expected 144"):
        decode_batch(v1 + b"\0")


def test_round_trip() -> None:
    rows = [make_row(i) for i in range(100, 164)]
    batch = decode_batch(encode_batch(rows, dropped_before=12))
    assert len(batch) == 64
    assert batch.dropped_before == 12
    assert batch.rows["cycle"].dtype == np.uint32
    assert batch.rows["drive_word1"].dtype == np.uint32
    assert batch.rows["lateness"].dtype == np.float32
    for k, name in enumerate(SAMPLE_FIELDS):
        np.testing.assert_array_equal(batch.rows[name], [r[k] for r in rows])
    empty = decode_batch(encode_batch([], dropped_before=5))
    assert (len(empty), empty.dropped_before) == (0, 5)
    assert decode_batch(encode_batch([], dropped_before=2**40)).dropped_before == 2**32 - 1


@pytest.mark.parametrize(
    ("data", "words"),
    [
        (b"VFC", "shorter than"),
        (b"XXXX" + encode_batch([make_row(1)])[4:], "magic"),
        (b"VFCT" + struct.pack("<HHI", 3, 0, 0), "version 3 is unknown"),
        (encode_batch([make_row(1)])[:-1], "expected 148"),
        (encode_batch([make_row(1)]) + b"\0", "expected 148"),
        (encode_batch([make_row(1), make_row(2)])[:HEADER_SIZE], "expected 284"),
    ],
)
def test_decode_rejects(data: bytes, words: str) -> None:
    with pytest.raises(SchemaError, match=words) as info:
        decode_batch(data)
    assert "\n" not in str(info.value)


def test_encode_rejects() -> None:
    with pytest.raises(SchemaError, match="sample 1"):
        encode_batch([make_row(0), make_row(1)[:-1]])
    with pytest.raises(SchemaError, match="sample 0"):
        encode_batch([(*make_row(0)[:-1], 2**32)])  # a drive word is a u32
    with pytest.raises(SchemaError, match="at most 65535"):
        encode_batch([make_row(0)] * 65536)
    with pytest.raises(SchemaError, match=">= 0"):
        encode_batch([], dropped_before=-1)


def test_json_messages() -> None:
    status = {"schema": STATUS_SCHEMA, "state": "running", "e_c": float("nan"), "tau": [1.0]}
    data = encode_json(status)
    assert b"NaN" not in data
    assert decode_json(data, STATUS_SCHEMA) == {**status, "e_c": None}
    with pytest.raises(SchemaError, match="unknown"):
        decode_json(data, EVENT_SCHEMA)
    with pytest.raises(SchemaError, match="object"):
        decode_json(b"[1, 2]")
    with pytest.raises(SchemaError, match="schema"):
        decode_json(b'{"state": "x"}')
    with pytest.raises(SchemaError, match="UTF-8 JSON"):
        decode_json(b"\xff{")


def test_the_docs_hex_example_is_the_encoders_message() -> None:
    """docs/telemetry.md's one-sample message, line by line, against encode_batch of its row;
    a line's `...` leaves out the middle of the row, whose last field it names in parentheses."""
    doc = (REPO / "docs" / "telemetry.md").read_text(encoding="utf-8")
    intro, _, rest = doc.partition("is, in hex (148 bytes):\n\n```\n")
    assert rest, "the example is not where the test looks for it"
    described = (
        "`dropped_before = 3` and the row `t = 1.5, cycle = 7, q1..tau2 = 0, 1, ..., 13, "
        "lateness = 2^-10, drive words 0x0637, 0x80001237`"
    )
    assert described in " ".join(intro.split())
    row = (1.5, 7, *[float(k) for k in range(14)], 2.0**-10, 0x0637, 0x80001237)
    message = encode_batch([row], dropped_before=3)
    assert len(message) == 148
    lines = rest.partition("```")[0].splitlines()
    words = [line.split("  ")[0].split() for line in lines]  # the hex, before the labels
    tau2 = HEADER_SIZE + FIELD_OFFSETS["tau2"]
    parts = [
        message[:HEADER_SIZE],
        message[HEADER_SIZE : HEADER_SIZE + FIELD_OFFSETS["q1"]],
        message[HEADER_SIZE + FIELD_OFFSETS["q1"] : HEADER_SIZE + FIELD_OFFSETS["qd1"]],
        message[HEADER_SIZE + FIELD_OFFSETS["lateness"] :],
    ]
    assert ["".join(w for w in line if w != "...") for line in words] == [p.hex() for p in parts]
    assert words[2][-1] == "..."
    assert lines[2].endswith(f"tau2 = 13 ({message[tau2 : tau2 + 8].hex()})")


def test_docs_describe_every_field() -> None:
    doc = (REPO / "docs" / "telemetry.md").read_text(encoding="utf-8")
    for name, offset in FIELD_OFFSETS.items():
        assert f"| {offset} | `{name}` |" in doc, name
    for text in (STATUS_SCHEMA, EVENT_SCHEMA, "scouting/multicast/enabled", "cmd/stop", "alive"):
        assert text in doc


# --- endpoints and sessions --------------------------------------------------------------
@pytest.mark.parametrize(
    ("endpoint", "ok"),
    [
        ("tcp/127.0.0.1:7447", True),
        ("tcp/localhost:7447", True),
        ("tcp/[::1]:7447", True),
        ("tcp/127.0.0.1:1", True),
        ("tcp/127.0.0.1:65535", True),
        ("tcp/127.0.0.1:0", False),
        ("tcp/127.0.0.1:65536", False),
        ("tcp/127.0.0.1", False),
        ("tcp/127.0.0.1:", False),
        ("tcp/0.0.0.0:7447", False),  # forbid: the guard must refuse every-interface binds
        ("tcp/[::]:7447", False),  # forbid
        ("tcp/127.0.0.2:7447", False),
        ("tcp/192.168.1.20:7447", False),
        ("udp/127.0.0.1:7447", False),
        ("udp/224.0.0.224:7446", False),  # forbid: the guard must refuse multicast
        ("tls/127.0.0.1:7447", False),
        ("tcp/127.0.0.1:7447#iface=lo", False),
        ("tcp/example.com:7447", False),
        ("", False),
        ("tcp/127.0.0.1:7447\n", False),
    ],
)
def test_check_endpoint(endpoint: str, ok: bool) -> None:
    reason = check_endpoint(endpoint)
    if ok:
        assert reason is None
    else:
        assert reason
        assert "\n" not in reason


def test_open_session_refuses() -> None:
    with pytest.raises(TelemetryError, match="loopback"):
        open_session(["tcp/0.0.0.0:7447"], [])  # forbid: refused before zenoh is called
    with pytest.raises(TelemetryError, match="no endpoint"):
        open_session([], [])
    a, ep = listen_session()
    try:
        with pytest.raises(TelemetryError, match="in use") as info:
            open_session([ep], [], shared_memory=False)
        assert "\n" not in str(info.value)
        assert ".rs:" not in str(info.value)
    finally:
        close_quietly(a)


def test_keys() -> None:
    assert KEYS.telemetry == "vfctest/arm1/telemetry"
    assert KEYS.status == "vfctest/arm1/status"
    assert KEYS.events == "vfctest/arm1/events"
    assert KEYS.cmd_stop == "vfctest/arm1/cmd/stop"
    assert KEYS.alive == "vfctest/arm1/alive"
    assert Keys("lab/vfc", "a").telemetry == "lab/vfc/a/telemetry"
    for prefix, arm in (("vfc", "a/b"), ("vfc", "*"), ("/vfc", "a"), ("vfc", ""), ("v c", "a")):
        with pytest.raises(TelemetryError):
            Keys(prefix, arm)


# --- the publisher over loopback ---------------------------------------------------------
def test_telemetry_arrives_exactly(pair: tuple[zenoh.Session, zenoh.Session]) -> None:
    a, b = pair
    sub = b.declare_subscriber(KEYS.telemetry, zenoh.handlers.FifoChannel(100))
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=5))
    try:
        assert wait_for(lambda: pub.has_subscribers)
        pub.start()
        rows = [make_row(i) for i in range(23)]
        for row in rows:
            pub.offer(row)
        pub.flush()  # the last 3
        batches = receive(sub, len(rows))
        assert [len(b) for b in batches] == [5, 5, 5, 5, 3]
        assert all(b.dropped_before == 0 for b in batches)
        got = rows_of(batches)
        for k, name in enumerate(SAMPLE_FIELDS):
            np.testing.assert_array_equal(got[name], [r[k] for r in rows])
        pub.close()
        stats = pub.stats
        assert stats["offered"] == stats["published"] == 23
        assert (stats["dropped"], stats["messages"], stats["send_errors"]) == (0, 5, 0)
        pub.close()  # idempotent
        pub.offer(make_row(99))  # after close: ignored, counted when its batch would go
    finally:
        pub.close()
        undeclare_quietly(sub)


def test_status_at_its_rate(pair: tuple[zenoh.Session, zenoh.Session]) -> None:
    a, b = pair
    sub = b.declare_subscriber(KEYS.status, zenoh.handlers.FifoChannel(100))
    tel = b.declare_subscriber(KEYS.telemetry, zenoh.handlers.FifoChannel(100))  # or none sent
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=4, status_s=0.1))
    try:
        assert wait_for(lambda: is_matching(pub._pub_status) and pub.has_subscribers)
        pub.update_status(state="running", controller="two_loop", deadline_misses=2)
        for i in range(8):
            pub.offer(make_row(i))
        pub.start()
        started = time.monotonic()
        # At its rate: they keep coming (a stall only delays them), the first at once and never
        # more than one an interval after it, however long they took.
        statuses = collect(sub, 6)
        assert len(statuses) >= 6, statuses
        time.sleep(0.3)
        statuses += json_messages(sub)
        took = time.monotonic() - started
        assert len(statuses) <= 1 + took / 0.1 * (1 + RATE_SLACK), (len(statuses), took)
        assert all(s["schema"] == STATUS_SCHEMA for s in statuses)
        last = statuses[-1]
        assert (last["state"], last["controller"], last["deadline_misses"]) == (
            "running",
            "two_loop",
            2,
        )
        assert (last["published"], last["dropped"], last["events_dropped"]) == (8, 0, 0)
        assert last["cycle"] == 7
        assert last["tau"] == [make_row(7)[14], make_row(7)[15]]
        with_lateness = [s for s in statuses if s["lateness_us"] is not None]
        assert len(with_lateness) == 1  # only the status after the 8 samples were sent
        assert with_lateness[0]["lateness_us"]["max"] == round(6 * 2.0**-16 * 1e6, 1)
        assert list(last) == ["schema", *STATUS_FIELDS]
        with pytest.raises(TypeError, match="published"):
            pub.update_status(published=3)
    finally:
        pub.close()
        undeclare_quietly(tel)
        undeclare_quietly(sub)


def test_event_arrives(pair: tuple[zenoh.Session, zenoh.Session]) -> None:
    a, b = pair
    sub = b.declare_subscriber(KEYS.events, zenoh.handlers.FifoChannel(100))
    pub = TelemetryPublisher(a, KEYS, settings())
    try:
        assert wait_for(lambda: is_matching(pub._pub_events))
        pub.start()
        pub.event("fault", "drive 2: EMCY 0x3210", t=1.25, cycle=500)
        got = collect(sub, 1)
        assert got == [
            {
                "schema": EVENT_SCHEMA,
                "kind": "fault",
                "t": 1.25,
                "cycle": 500,
                "message": "drive 2: EMCY 0x3210",
                "seq": 0,
                "run": pub.run_id,
            }
        ]
        assert re.fullmatch(r"[0-9a-f]{16}", pub.run_id)
        other = TelemetryPublisher(a, KEYS, settings())
        other.close()
        assert other.run_id != pub.run_id  # one a publisher: a service started again
        with pytest.raises(ValueError, match="kind"):
            pub.event("oops", "x")
    finally:
        pub.close()
        undeclare_quietly(sub)


def test_events_bounded_and_counted(pair: tuple[zenoh.Session, zenoh.Session]) -> None:
    a, b = pair
    sub = b.declare_subscriber(KEYS.events, zenoh.handlers.FifoChannel(100))
    pub = TelemetryPublisher(a, KEYS, settings(), event_queue=3)
    try:
        assert wait_for(lambda: is_matching(pub._pub_events))
        for i in range(5):
            pub.event("state", f"e{i}")
        assert pub.stats["events_dropped"] == 2
        pub.close()  # sends what is queued, without a thread ever started
        got = collect(sub, 3)
        assert [e["message"] for e in got] == ["e2", "e3", "e4"]
        assert pub.stats["events"] == 3
    finally:
        pub.close()
        undeclare_quietly(sub)


def _replies(session: zenoh.Session) -> list[bytes]:
    """The replies of a get on the events key."""
    return [r.ok.payload.to_bytes() for r in session.get(KEYS.events, timeout=WAIT_S) if r.ok]


def test_a_get_on_the_events_key_answers_every_event_said_dropped_ones_too(
    pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    """The history is the run's events (events.jsonl's EventLog), numbered in the order they
    were said: those a full queue dropped before anyone heard them included."""
    from vfc_hil.telemetry.events import EventLog

    a, b = pair
    log = EventLog()
    pub = TelemetryPublisher(a, KEYS, settings(), event_queue=2, history=log)
    try:
        for i in range(4):
            pub.event("state", f"e{i}", cycle=i)
        assert pub.stats["events_dropped"] == 2
        assert wait_for(lambda: bool(_replies(b)))  # the queryable is known to b
        (reply,) = _replies(b)
        expected = [
            {"schema": EVENT_SCHEMA, "kind": "state", "t": None, "cycle": i, "message": f"e{i}",
             "seq": i, "run": pub.run_id}
            for i in range(4)
        ]  # fmt: skip
        assert json.loads(reply) == {"schema": "vfc-hil/event-history/1", "events": expected}
        assert reply == encode_json({"schema": "vfc-hil/event-history/1", "events": expected})
        assert log.events == expected
    finally:
        pub.close()


def test_a_late_subscriber_gets_what_was_said_before_it_then_the_rest_each_once(
    pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    """The feed's subscriber is declared before its get: an event said between the two comes
    both ways and is given once; the history's come first."""
    from vfc_hil.telemetry import eventfeed

    a, b = pair
    pub = TelemetryPublisher(a, KEYS, settings())
    pub.start()
    feed: eventfeed.EventFeed | None = None
    try:
        pub.event("state", "starting: drives")
        pub.event("state", "running two_loop", t=0.0, cycle=0)

        class Between:
            """The subscriber's session; an event is said between its subscriber and its get."""

            def declare_subscriber(self, *args: Any, **kwargs: Any) -> Any:
                return b.declare_subscriber(*args, **kwargs)

            def liveliness(self) -> Any:
                return b.liveliness()

            def get(self, *args: Any, **kwargs: Any) -> Any:
                if pub.stats["events"] < 3:  # the first get only
                    assert wait_for(lambda: is_matching(pub._pub_events))
                    pub.event("fault", "tolerated: 1 cycle without feedback", t=1.0, cycle=400)
                    assert wait_for(lambda: pub.stats["events"] == 3)
                return b.get(*args, **kwargs)

        feed = eventfeed.EventFeed(Between(), KEYS, 64)  # type: ignore[arg-type]
        got: list[dict[str, Any]] = []

        def some() -> bool:
            got.extend(feed.events())
            return len(got) >= 3

        assert wait_for(some)
        pub.event("stop", "remote stop requested: test", t=2.0, cycle=800)
        assert wait_for(lambda: some() and len(got) >= 4)
        time.sleep(0.2)
        got.extend(feed.events())
        assert [(e["seq"], e["message"]) for e in got] == [
            (0, "starting: drives"),
            (1, "running two_loop"),
            (2, "tolerated: 1 cycle without feedback"),
            (3, "remote stop requested: test"),
        ]
    finally:
        if feed is not None:
            feed.undeclare()
        pub.close()


def test_a_feed_started_before_its_service_asks_again_when_the_service_comes(
    pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    """A view opened before the run: its first get finds nobody, and what the service says
    before its subscription matches never reaches it live. The service's liveliness token is
    its cue to ask again: each event once (the history's, then the live), and a service started
    anew, numbering from 0, is heard from its start too."""
    from vfc_hil.telemetry.eventfeed import EventFeed
    from vfc_hil.telemetry.events import EventLog

    a, b = pair
    feed = EventFeed(b, KEYS, 64)
    got: list[tuple[int, str]] = []

    def heard(n: int) -> bool:
        got.extend((e["seq"], e["message"]) for e in feed.events())
        return len(got) >= n

    try:
        for run in ("first", "second"):
            pub = TelemetryPublisher(a, KEYS, settings(), history=EventLog())
            try:
                # Not started: its events are kept for a get, and sent live only once it runs.
                pub.event("state", f"starting {run}")
                assert wait_for(lambda: heard(len(got) + 1))  # from the history, asked anew
                pub.start()  # now "starting" goes live as well: not given twice
                pub.event("state", f"running {run}", t=0.0, cycle=0)
                assert wait_for(lambda: heard(len(got) + 1))
                time.sleep(0.2)
                heard(0)
            finally:
                pub.close()  # its token goes: the next one numbers from 0
        assert got == [(0, "starting first"), (1, "running first"),
                       (0, "starting second"), (1, "running second")]  # fmt: skip
    finally:
        feed.undeclare()


def test_the_numbers_a_feed_remembers_stay_bounded_over_a_long_run(
    pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    """Only those a history can hold again: the run's first KEPT_HEAD and its last KEPT_TAIL."""
    from vfc_hil.telemetry.eventfeed import EventFeed
    from vfc_hil.telemetry.events import KEPT_HEAD, KEPT_TAIL

    _, b = pair
    feed = EventFeed(b, KEYS, 64)
    try:
        said = [{"seq": i, "message": f"e{i}"} for i in range(10 * (KEPT_HEAD + KEPT_TAIL))]
        assert feed._new(said) == said
        assert len(feed._given) <= KEPT_HEAD + 2 * KEPT_TAIL
        # A history of that run now: its head and tail, all given already.
        assert feed._new([*said[:KEPT_HEAD], *said[-KEPT_TAIL:]]) == []
    finally:
        feed.undeclare()


class _Channel:
    """A zenoh FIFO handler's polling side, filled by the test."""

    def __init__(self, items: list[Any] | None = None, *, closes: bool = False) -> None:
        self.items = list(items or [])
        self.closes = closes  # a get's replies: empty then means over

    def try_recv(self) -> Any:
        if self.items:
            return self.items.pop(0)
        if self.closes:
            raise zenoh.ZError("closed")
        return None

    def undeclare(self) -> None:
        pass


def _sample(payload: dict[str, Any] | None = None, *, kind: Any = zenoh.SampleKind.PUT) -> Any:
    data = encode_json(payload) if payload is not None else b""
    return types.SimpleNamespace(kind=kind, payload=zenoh.ZBytes(data))


class _Session:
    """What an EventFeed asks of a session, in the order the test makes zenoh deliver it."""

    def __init__(self) -> None:
        self.events, self.alive = _Channel(), _Channel()
        self.histories: list[list[dict[str, Any]]] = []  # what each get answers, in turn

    def declare_subscriber(self, *args: Any, **kwargs: Any) -> _Channel:
        return self.events

    def liveliness(self) -> Any:
        return types.SimpleNamespace(declare_subscriber=lambda *a, **k: self.alive)

    def get(self, *args: Any, **kwargs: Any) -> _Channel:
        events = self.histories.pop(0) if self.histories else []
        reply = types.SimpleNamespace(ok=_sample(event_history_message(events)))
        return _Channel([reply] if events else [], closes=True)


def test_a_runs_last_event_heard_after_its_token_went_does_not_hide_the_next_runs() -> None:
    """The token's going and the events are two key expressions: the first run's "completed"
    heard after its token went (often: both come as the service closes) took the second run's
    number 2 in a feed that forgot numbers when the token went, and the second run's
    "completed" was never given. Numbers are the run's (`run`)."""
    from vfc_hil.telemetry.eventfeed import EventFeed

    def said(run: str) -> list[dict[str, Any]]:
        return [event_message("state", m, seq=i, run=run)
                for i, m in enumerate(("starting", "running", "completed"))]  # fmt: skip

    first, second = said("a"), said("b")
    session = _Session()
    session.histories = [[], first[:2], second[:2]]
    feed = EventFeed(session, KEYS, 64)  # type: ignore[arg-type]
    got = []
    session.alive.items = [_sample()]  # the first service comes
    got += feed.events()
    session.alive.items = [_sample(kind=zenoh.SampleKind.DELETE)]  # it goes, heard first
    session.events.items = [_sample(first[2])]  # then its "completed"
    got += feed.events()
    session.alive.items = [_sample()]  # the second comes
    got += feed.events()
    session.events.items = [_sample(second[2])]
    got += feed.events()
    assert got == [*first, *second]
    # Its history once more (the token seen again): nothing twice.
    session.alive.items = [_sample()]
    session.histories = [second]
    assert feed.events() == []


def test_a_feed_with_no_service_gives_the_live_events_at_once(
    pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    """No queryable answers: the get ends at once and live events are not held back."""
    from vfc_hil.telemetry.eventfeed import EventFeed

    a, b = pair
    feed = EventFeed(b, KEYS, 64)
    pub = TelemetryPublisher(a, KEYS, settings())
    try:
        assert wait_for(lambda: is_matching(pub._pub_events))
        pub.start()
        pub.event("state", "running inverse_dynamics", t=0.0, cycle=0)
        got: list[dict[str, Any]] = []

        def some() -> bool:
            got.extend(feed.events())
            return bool(got)

        assert wait_for(some)
        assert [e["message"] for e in got] == ["running inverse_dynamics"]
    finally:
        feed.undeclare()
        pub.close()


def test_drops_counted_and_explained(pair: tuple[zenoh.Session, zenoh.Session]) -> None:
    a, b = pair
    sub = b.declare_subscriber(KEYS.telemetry, zenoh.handlers.FifoChannel(100))
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=5, queue_batches=2))
    try:
        assert wait_for(lambda: pub.has_subscribers)
        for i in range(50):  # 10 batches into a queue of 2, the thread not started
            pub.offer(make_row(i))
        assert pub.stats["dropped"] == 40
        pub.start()
        first = receive(sub, 10)
        assert [(b.dropped_before, int(b.rows["cycle"][0])) for b in first] == [(40, 40), (0, 45)]
        # The gap before the first message is what it says was dropped before it.
        assert int(first[0].rows["cycle"][0]) - 0 == first[0].dropped_before
        for i in range(50, 60):  # the thread keeps up now
            pub.offer(make_row(i))
        later = receive(sub, 10)
        assert [b.dropped_before for b in later] == [0, 0]
        pub.close()
        stats = pub.stats
        assert (stats["offered"], stats["published"], stats["dropped"]) == (60, 20, 40)
    finally:
        pub.close()
        undeclare_quietly(sub)


def test_liveliness_token(pair: tuple[zenoh.Session, zenoh.Session]) -> None:
    a, b = pair

    def alive() -> bool:
        replies = b.liveliness().get(KEYS.alive, timeout=1.0)
        return any(r.ok is not None and str(r.ok.key_expr) == KEYS.alive for r in replies)

    pub = TelemetryPublisher(a, KEYS, settings())
    try:
        assert wait_for(alive)
        pub.close()
        assert wait_for(lambda: not alive())
    finally:
        pub.close()


def test_remote_stop(pair: tuple[zenoh.Session, zenoh.Session]) -> None:
    a, b = pair
    pub = TelemetryPublisher(a, KEYS, settings())
    events = b.declare_subscriber(KEYS.events, zenoh.handlers.FifoChannel(10))
    stopper = b.declare_publisher(KEYS.cmd_stop)
    try:
        pub.start()
        assert not pub.stop_requested.is_set()
        assert wait_for(lambda: is_matching(stopper))
        stopper.put("operator:  e-stop\npressed")
        assert pub.stop_requested.wait(WAIT_S)
        assert pub.stop_reason == "operator: e-stop pressed"
        got = collect(events, 1)
        assert got[0]["kind"] == "stop"
        assert "operator: e-stop pressed" in got[0]["message"]
    finally:
        undeclare_quietly(stopper)
        undeclare_quietly(events)
        pub.close()


# A reason or an event of a peer that would drive the terminal it is printed on, and the line
# the service records and subscribers print instead.
HOSTILE = f"{ESC_RED}red{BEL} \u202eevil"
HOSTILE_SHOWN = "\\x1b[31mred\\x07 \\u202eevil"


def test_a_remote_stop_reason_is_recorded_without_control_characters(
    pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    """ESC, BEL and U+202E come as visible escapes in stop_reason and the stop's event; a long
    reason is cut to MAX_REASON_CHARS (an ellipsis last)."""
    a, b = pair
    pub = TelemetryPublisher(a, KEYS, settings())
    events = b.declare_subscriber(KEYS.events, zenoh.handlers.FifoChannel(10))
    stopper = b.declare_publisher(KEYS.cmd_stop)
    try:
        pub.start()
        assert wait_for(lambda: is_matching(stopper))
        stopper.put(HOSTILE)
        assert pub.stop_requested.wait(WAIT_S)
        stopper.put("x" * (5 * MAX_REASON_CHARS))
        got = collect(events, 2)
    finally:
        undeclare_quietly(stopper)
        undeclare_quietly(events)
        pub.close()
    assert pub.stop_reason == HOSTILE_SHOWN
    assert [e["message"] for e in got] == [
        f"remote stop requested: {HOSTILE_SHOWN}",
        f"remote stop requested: {'x' * (MAX_REASON_CHARS - 1)}…",
    ]
    assert pub.stop_reason is not None
    assert_clean(pub.stop_reason)


def result_of(states: dict[int, str | None], words: dict[int, int], heard: set[int]) -> LoopResult:
    return LoopResult("stopped", "remote stop (test)", 10, Timing(), words,
                      heard_after_stop=frozenset(heard), states=states)  # fmt: skip


def test_the_drives_after_the_stop_are_those_that_answered_it() -> None:
    """A drive that answered the stop: the state its answer showed; one that did not: none,
    never the state it had before the stop; the nodes start-up names, unknown likewise."""
    result = result_of({1: "switch on disabled", 2: "operation enabled"},
                       {1: 0x0250, 2: 0x0637}, heard={1})  # fmt: skip
    assert drives_after_stop(result) == [
        {"node": 1, "state": "switch on disabled", "word": 0x0250, "answered_stop": True},
        {"node": 2, "state": None, "word": None, "answered_stop": False},
    ]
    startup = LoopResult("stopped", "drive 1 sent no boot-up", 0, Timing(), {})
    assert drives_after_stop(startup, (1, 2)) == [
        {"node": n, "state": None, "word": None, "answered_stop": False} for n in (1, 2)
    ]


def test_the_last_status_says_the_outcome_and_the_drives_after_the_stop(
    pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    """While running the status says the drives operation enabled; the last one, sent as the
    publisher closes, says the outcome and what the stop left (drive 2 did not answer it)."""
    a, b = pair
    sub = b.declare_subscriber(KEYS.status, zenoh.handlers.FifoChannel(256))
    pub = TelemetryPublisher(a, KEYS, settings(status_s=0.05))
    enabled = [{"node": n, "state": "operation enabled", "word": 0x0637} for n in (1, 2)]
    try:
        assert wait_for(lambda: is_matching(pub._pub_status))
        pub.update_status(state="running", drives=enabled)
        pub.start()
        got = collect(sub, 1)
        assert got[-1]["drives"] == enabled
        pub.final_status(result_of({1: "switch on disabled", 2: "operation enabled"},
                                   {1: 0x0250, 2: 0x0637}, heard={1}))  # fmt: skip
        pub.close()

        def last_came() -> bool:
            got.extend(json_messages(sub))
            return bool(got[-1]["state"] == "stopped")

        assert wait_for(last_came)
    finally:
        undeclare_quietly(sub)
        pub.close()
    assert got[-1]["drives"] == [
        {"node": 1, "state": "switch on disabled", "word": 0x0250, "answered_stop": True},
        {"node": 2, "state": None, "word": None, "answered_stop": False},
    ]


# --- the commands ------------------------------------------------------------------------
def test_record_writes_a_plottable_run(
    pair: tuple[zenoh.Session, zenoh.Session], tmp_path: Path
) -> None:
    a, b = pair
    out = tmp_path / "rec"
    stop = commands.Stop()
    result: list[int] = []
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=10, queue_batches=64))
    recorder = threading.Thread(
        target=lambda: result.append(commands.record(b, KEYS, out, 10.0, stop, quiet_s=0.2))
    )
    recorder.start()
    try:
        assert wait_for(lambda: pub.has_subscribers and is_matching(pub._pub_events))
        pub.start()
        pub.update_status(controller="two_loop")
        # cycles 50..54 never logged by the loop (say, missed feedback): a gap of 5
        rows = [make_row(i) for i in range(200) if not 50 <= i < 55]
        for row in rows:
            pub.offer(row)
        time.sleep(0.3)  # a status with the controller's name
        pub.event("state", "completed", cycle=200)
        pub.close()  # the token goes: record ends once the data stops
        recorder.join(WAIT_S)
        assert not recorder.is_alive()
    finally:
        stop.set()
        recorder.join(WAIT_S)
        pub.close()
    assert result == [0]
    samples = read_samples(out / "samples.csv")
    for k, name in enumerate(COLUMNS):
        np.testing.assert_array_equal(samples[name], [r[k] for r in rows])
    header = (out / "samples.csv").read_text().splitlines()[0]
    assert header == ",".join(COLUMNS)
    extra = np.loadtxt(out / "telemetry.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(extra[:, 2], [r[16] for r in rows])
    info = json.loads((out / "recording.json").read_text())
    assert info["outcome"] == "service ended"
    assert (info["received"], info["messages"], info["rejected"]) == (195, 20, 0)
    assert (info["first_cycle"], info["last_cycle"]) == (0, 199)
    assert info["gaps"]["missing_cycles"] == 5
    assert info["gaps"]["gap_count"] == 1
    assert info["gaps"]["publisher_dropped"] == 0
    assert info["controller"] == "two_loop"
    assert info["events"][-1]["message"] == "completed"
    paths = write_figures(out)
    assert len(paths) == 4
    assert all(p.stat().st_size > 0 for p in paths)
    # A second recording into the same directory is refused.
    assert commands.record(b, KEYS, out, 0.1, None) == 2


def test_record_counts_the_cycles_before_its_first_message(tmp_path: Path) -> None:
    """The issue's recording: its first message began at cycle 40 and said dropped_before 0 (the
    publisher had sent cycles 0-39, to nobody); the recording must count those 40 as missing."""
    rec = commands._Recording(tmp_path)
    try:
        got = [*range(40, 80), *range(80, 100), *range(103, 120)]  # 100..102 lost on the way
        rec.add(decode_batch(encode_batch([make_row(i) for i in got[:40]], dropped_before=0)))
        rec.add(decode_batch(encode_batch([make_row(i) for i in got[40:]], dropped_before=0)))
    finally:
        rec.close()
    missing = sorted(set(range(rec.last_cycle + 1)) - set(got))  # type: ignore[operator]
    assert missing == [*range(40), 100, 101, 102]
    assert rec.gaps() == {
        "publisher_dropped": 0,
        "dropped_before_first_message": 0,
        "missing_before_first": 40,
        "missing_cycles": len(missing),
        "gap_count": 2,
        "out_of_order": 0,
    }
    assert read_samples(tmp_path / "samples.csv")["cycle"].tolist() == got


def test_a_recorder_that_connects_late_gets_the_kept_batches_and_counts_the_rest(
    tmp_path: Path,
) -> None:
    """Batches offered before any subscriber are kept, not sent to nobody; what the full queue
    dropped meanwhile is in the first message's dropped_before and in recording.json."""
    a, ep = listen_session()
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=10, queue_batches=2))
    b: zenoh.Session | None = None
    recorder: threading.Thread | None = None
    stop = commands.Stop()
    result: list[int] = []
    out = tmp_path / "rec"
    try:
        for i in range(10):
            pub.offer(make_row(i))
        pub._send_batches()  # what the thread does every POLL_S: with nobody there, nothing
        assert pub.stats["published"] == 0
        for i in range(10, 50):  # 4 more batches into a queue of 2: cycles 0..29 dropped
            pub.offer(make_row(i))
        assert (pub.stats["unheard"], pub.stats["dropped"]) == (30, 0)
        b = open_session([], [ep], shared_memory=False)
        session = b
        recorder = threading.Thread(
            target=lambda: result.append(
                commands.record(session, KEYS, out, WAIT_S, stop, quiet_s=0.2)
            )
        )
        recorder.start()
        assert wait_for(lambda: pub.has_subscribers)
        pub._send_batches()  # the two kept, now that a subscriber matches
        assert pub.stats["published"] == 20
        for i in range(50, 60):
            pub.offer(make_row(i))
        pub.close()  # sends the last; the token goes: record ends once the data stops
        recorder.join(WAIT_S)
        assert not recorder.is_alive()
    finally:
        stop.set()
        if recorder is not None:
            recorder.join(WAIT_S)
        pub.close()
        if b is not None:
            close_quietly(b)
        close_quietly(a)
    assert result == [0]
    assert read_samples(out / "samples.csv")["cycle"].tolist() == list(range(30, 60))
    info = json.loads((out / "recording.json").read_text())
    assert (info["first_cycle"], info["last_cycle"], info["received"]) == (30, 59, 30)
    assert info["gaps"] == {
        "publisher_dropped": 0,
        "dropped_before_first_message": 30,
        "missing_before_first": 30,
        "missing_cycles": 30,
        "gap_count": 1,
        "out_of_order": 0,
    }
    stats = pub.stats
    assert (stats["offered"], stats["published"], stats["unheard"]) == (60, 30, 30)


def test_sigterm_ends_a_recording_with_its_files(tmp_path: Path) -> None:
    """`vfc-hil record` sent SIGTERM: samples.csv complete, recording.json written, exit 130."""
    import os
    import signal
    import subprocess
    import sys

    a, ep = listen_session()
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=10))
    out = tmp_path / "rec"
    argv = [sys.executable, "-m", "vfc_hil", "record", "--out", str(out),
            "--zenoh-connect", ep, "--set", f"zenoh.key_prefix={KEYS.prefix}",
            "--set", f"arm.name={KEYS.arm}"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert wait_for(lambda: pub.has_subscribers or proc.poll() is not None, 20.0)
        assert proc.poll() is None, proc.communicate()
        pub.start()
        for i in range(95):
            pub.offer(make_row(i))
        pub.flush()
        samples = out / "samples.csv"
        assert wait_for(lambda: samples.read_text().count("\n") == 1 + 95, 10.0)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        pub.close()
        close_quietly(a)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    info = json.loads((out / "recording.json").read_text())
    assert (info["outcome"], info["signal"]) == ("interrupted", "SIGTERM")
    assert (info["received"], info["messages"], info["last_cycle"]) == (95, 10, 94)
    assert info["service_alive_at_end"] is True
    assert read_samples(samples)["cycle"].tolist() == list(range(95))
    assert stdout.splitlines()[-1].startswith("recorded 95 samples in 10 messages (interrupted)")
    assert not (out / "recording.json.tmp").exists()


def test_record_nothing_received(pair: tuple[zenoh.Session, zenoh.Session], tmp_path: Path) -> None:
    _, b = pair
    assert commands.record(b, KEYS, tmp_path / "empty", 0.2, None) == 1
    assert json.loads((tmp_path / "empty" / "recording.json").read_text())["received"] == 0
    # Nothing to lose: a retry into the same directory replaces it (another file there: not).
    assert commands.check_out(tmp_path / "empty") is None
    assert commands.record(b, KEYS, tmp_path / "empty", 0.2, None) == 1
    (tmp_path / "empty" / "notes.txt").write_text("mine\n")
    assert commands.check_out(tmp_path / "empty") == (
        f"--out: {tmp_path / 'empty' / 'samples.csv'} exists: record into a new directory"
    )


def test_stop_command(pair: tuple[zenoh.Session, zenoh.Session], capsys: Any) -> None:
    a, b = pair
    t0 = time.monotonic()
    assert commands.stop(b, KEYS, "nobody home", 0.5) == 1
    assert time.monotonic() - t0 < 5.0  # it gave up (a loaded machine may take a while more)
    assert "no service" in capsys.readouterr().err
    pub = TelemetryPublisher(a, KEYS, settings())
    try:
        pub.start()
        assert commands.stop(b, KEYS, "bench test", WAIT_S) == 0
        assert pub.stop_requested.is_set()
        assert pub.stop_reason == "bench test"
        assert "stop delivered to vfctest/arm1/cmd/stop" in capsys.readouterr().out
    finally:
        pub.close()


def test_stop_sends_and_prints_a_reason_without_control_characters(
    pair: tuple[zenoh.Session, zenoh.Session], capsys: Any
) -> None:
    """`vfc-hil stop --reason` puts the reason as the service records it; the acknowledgement it
    prints (any peer can send one) has its control characters escaped too."""
    a, b = pair
    heard: list[bytes] = []
    events = a.declare_publisher(KEYS.events)

    def fake_service(sample: zenoh.Sample) -> None:  # acknowledges with the reason as it came
        heard.append(sample.payload.to_bytes())
        ack = {"schema": EVENT_SCHEMA, "kind": "stop", "t": None, "cycle": None,
               "message": f"{sample.payload.to_string()} {RLO}{BEL}"}  # fmt: skip
        events.put(encode_json(ack))

    sub = a.declare_subscriber(KEYS.cmd_stop, fake_service)
    try:
        assert commands.stop(b, KEYS, f"  {HOSTILE}\n ", WAIT_S) == 0
    finally:
        undeclare_quietly(sub)
        undeclare_quietly(events)
    assert heard == [HOSTILE_SHOWN.encode()]
    out = capsys.readouterr().out
    assert out == (
        f"stop delivered to {KEYS.cmd_stop}; the service: {HOSTILE_SHOWN} \\u202e\\x07\n"
    )


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("tty", [False, True])
def test_monitor_prints_status_and_events(
    pair: tuple[zenoh.Session, zenoh.Session], tty: bool
) -> None:
    a, b = pair
    out = _Terminal() if tty else io.StringIO()
    stop = threading.Event()
    result: list[int] = []
    pub = TelemetryPublisher(a, KEYS, settings(status_s=0.05))
    viewer = threading.Thread(
        target=lambda: result.append(commands.monitor(b, KEYS, stop, 0.1, out=out))
    )
    viewer.start()
    try:
        assert wait_for(lambda: is_matching(pub._pub_status) and is_matching(pub._pub_events))
        pub.update_status(state="running", e_c=0.00125, speed=0.1, tau=[1.0, -2.0])
        pub.start()
        pub.event("fault", "drive 1: EMCY 0x2310", cycle=12)
        assert wait_for(lambda: "e_C +1.250 mm" in out.getvalue() and "EMCY" in out.getvalue())
    finally:
        stop.set()
        viewer.join(WAIT_S)
        pub.close()
    assert result == [0]
    text = out.getvalue()
    assert "event fault at cycle 12: drive 1: EMCY 0x2310" in text
    assert "running" in text
    assert "tau +1.00 -2.00 N m" in text
    # On a terminal the view is redrawn in place; otherwise plain lines.
    assert ("\r\x1b[K" in text) == tty


def test_monitor_prints_a_peers_control_characters_escaped(
    pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    """An event and a status state holding ESC, BEL and U+202E (any peer can publish them) are
    printed with those escaped: the only control character in the output is the newline."""
    a, b = pair
    out = io.StringIO()
    stop = threading.Event()
    pub = TelemetryPublisher(a, KEYS, settings(status_s=0.05))
    viewer = threading.Thread(target=lambda: commands.monitor(b, KEYS, stop, 0.1, out=out))
    viewer.start()
    try:
        assert wait_for(lambda: is_matching(pub._pub_status) and is_matching(pub._pub_events))
        pub.update_status(state=HOSTILE)
        pub.start()
        pub.event("fault", HOSTILE, cycle=12)
        assert wait_for(lambda: out.getvalue().count(HOSTILE_SHOWN) >= 2)
    finally:
        stop.set()
        viewer.join(WAIT_S)
        pub.close()
    lines = out.getvalue().splitlines()
    assert f"event fault at cycle 12: {HOSTILE_SHOWN}" in lines
    assert any(line.startswith(f"{HOSTILE_SHOWN} cycle ") for line in lines)
    for line in lines:
        assert_clean(line)


def test_no_new_files_in_dev_shm() -> None:
    assert _shm_names() - SHM_BEFORE == set()


def test_sigterm_ends_a_monitor_as_ctrl_c_does(tmp_path: Path) -> None:
    """`vfc-hil monitor` sent SIGTERM ends as on Ctrl-C, its documented end: its subscriptions
    undeclared, exit 0, no traceback (SIGTERM used to kill it where it stood)."""
    import os
    import signal
    import subprocess
    import sys

    a, ep = listen_session()
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=10))
    argv = [sys.executable, "-m", "vfc_hil", "monitor", "--zenoh-connect", ep,
            "--set", f"zenoh.key_prefix={KEYS.prefix}",
            "--set", f"arm.name={KEYS.arm}"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert wait_for(lambda: pub.has_subscribers or proc.poll() is not None, 20.0)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        pub.close()
        close_quietly(a)
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert stdout.splitlines()[0] == f"monitoring {KEYS.base} (Ctrl-C ends)"
