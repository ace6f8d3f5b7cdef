"""Telemetry → the page's display messages: decimation, per-page queues, history for late pages.

The decimation, the queues and the hub are pure (no zenoh, no clock): `Hub` is fed batches,
statuses and events and hands each page (`ClientQueue`) its messages. `LiveFeed` is the Zenoh
side: one more subscriber of the service's keys, so the service's loop, its recording and what
`record` writes are the same with or without a page open.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..telemetry.schema import encode_json, event_run

if TYPE_CHECKING:
    import zenoh

    from ..telemetry.session import Keys

Columns = dict[str, npt.NDArray[Any]]

# What a display point is made of, from a telemetry row (or a samples.csv row).
SOURCE_FIELDS: tuple[str, ...] = (
    "t", "cycle", "q1", "q2", "x1", "x2", "e_c", "speed", "v1", "v2", "tau1", "tau2",
    "lateness", "drive_word1", "drive_word2",
)  # fmt: skip
# The arrays of a `samples` message (docs/view.md), in order.
DISPLAY_FIELDS: tuple[str, ...] = (
    "t", "cycle", "q1", "q2", "x1", "x2", "e_c", "speed", "v_speed", "tau1", "tau2",
    "lateness", "drive_word1", "drive_word2",
)  # fmt: skip
INTEGER_FIELDS = frozenset({"cycle", "drive_word1", "drive_word2"})
# A period and a rate written in decimal are not exact in binary: 1 / (0.0025 s x 50 Hz) must
# give a stride of 8, not 9.
RATE_TOLERANCE = 1e-9
MAX_EVENTS = 1000  # events kept for a page opened mid-run (the newest), as `record` keeps

SAMPLES = "samples"
STATUS = "status"
EVENT = "event"
ALIVE = "alive"
RESET = "reset"
END = "end"


# --- decimation (pure) --------------------------------------------------------------------
def display_stride(period_s: float, rate_hz: float) -> int:
    """Cycles per display point so that at most `rate_hz` points show a second of run time."""
    return max(1, math.ceil(1.0 / (period_s * rate_hz) * (1.0 - RATE_TOLERANCE)))


def buckets(first_cycle: int, last_cycle: int, stride: int) -> int:
    """How many buckets of `stride` cycles the cycles first..last touch (Decimator's)."""
    return last_cycle // stride - first_cycle // stride + 1


def replay_stride(first_cycle: int, last_cycle: int, max_points: int) -> int:
    """The fewest cycles a bucket so that cycles first..last give at most `max_points` points.

    Buckets go by cycle number, so a run that does not start at a bucket's start (a recording)
    may touch one bucket more than its length over the stride."""
    span = last_cycle - first_cycle + 1
    # Enough: then (last - first) / k < max - 1 and it fits; for one point, k > last.
    enough = last_cycle + 1 if max_points == 1 else math.ceil(span / (max_points - 1))
    for stride in range(max(1, math.ceil(span / max_points)), enough):
        if buckets(first_cycle, last_cycle, stride) <= max_points:
            return stride
    return enough


def empty_columns() -> Columns:
    return {name: np.empty(0, dtype=_dtype(name)) for name in SOURCE_FIELDS}


def _dtype(name: str) -> type[np.generic]:
    return np.int64 if name == "cycle" else np.float64


def _take(cols: Mapping[str, npt.NDArray[Any]], sel: Any) -> Columns:
    return {name: cols[name][sel] for name in SOURCE_FIELDS}


class Decimator:
    """Buckets of `stride` cycles (cycle // stride) → one point each: the bucket's last sample,
    its lateness the bucket's largest, so that a late SYNC shows however much is left out.

    Buckets go by cycle number, not by count, so a live page and a replay of the same run show
    the same cycles, and a lost message shortens its buckets rather than shifting the rest. A
    bucket is given out once its last cycle arrives or a later bucket begins; `flush` gives out
    the one still open (the run ended).
    """

    def __init__(self, stride: int) -> None:
        if stride < 1:
            raise ValueError("stride must be >= 1")
        self.stride = stride
        self._open = empty_columns()

    def add(self, rows: Mapping[str, npt.NDArray[Any]]) -> Columns:
        """The points of the buckets these rows (in cycle order) complete."""
        cols = {
            name: np.concatenate([self._open[name], np.asarray(rows[name], dtype=_dtype(name))])
            for name in SOURCE_FIELDS
        }
        cycle = cols["cycle"]
        n = int(cycle.shape[0])
        if n == 0:
            return display_columns(cols)
        bucket = cycle // self.stride
        ends = np.flatnonzero(bucket[1:] != bucket[:-1])
        if cycle[-1] % self.stride == self.stride - 1:
            ends = np.append(ends, n - 1)
        if ends.size == 0:
            self._open = cols
            return display_columns(_take(cols, slice(0, 0)))
        last = int(ends[-1])
        self._open = _take(cols, slice(last + 1, None))
        return _points(_take(cols, slice(0, last + 1)), ends)

    def flush(self) -> Columns:
        """The open bucket's point (none if no bucket is open); the decimator starts afresh."""
        cols, self._open = self._open, empty_columns()
        n = int(cols["cycle"].shape[0])
        return _points(cols, np.array([n - 1])) if n else display_columns(cols)


def _points(cols: Columns, ends: npt.NDArray[np.intp]) -> Columns:
    """One point per bucket ending at each of `ends` (the buckets cover all of `cols`)."""
    starts = np.concatenate([[0], ends[:-1] + 1]).astype(np.intp)
    out = _take(cols, ends)
    # fmax: a bucket's unknown (NaN) latenesses do not hide a known one; all unknown: NaN.
    out["lateness"] = np.fmax.reduceat(cols["lateness"], starts)
    return display_columns(out)


def display_columns(cols: Mapping[str, npt.NDArray[Any]]) -> Columns:
    """The DISPLAY_FIELDS of source columns: v_speed is |v(x)| from v1, v2."""
    out = {name: cols[name] for name in DISPLAY_FIELDS if name in cols}
    out["v_speed"] = np.hypot(cols["v1"], cols["v2"])
    return {name: out[name] for name in DISPLAY_FIELDS}


def concat(parts: list[Columns]) -> Columns:
    if not parts:
        return display_columns(empty_columns())
    return {name: np.concatenate([p[name] for p in parts]) for name in DISPLAY_FIELDS}


def points(cols: Mapping[str, npt.NDArray[Any]]) -> int:
    return int(cols["t"].shape[0])


def _jsonable(name: str, values: npt.NDArray[Any]) -> list[Any]:
    """JSON has no NaN: an unknown value (a run directory without lateness) is null."""
    if values.dtype.kind in "iu":
        return values.tolist()  # type: ignore[no-any-return]
    out: list[Any] = values.tolist()
    integer = name in INTEGER_FIELDS
    return [None if not math.isfinite(v) else int(v) if integer else v for v in out]


def samples_data(cols: Mapping[str, npt.NDArray[Any]]) -> dict[str, Any]:
    """The arrays of a `samples` message."""
    return {name: _jsonable(name, cols[name]) for name in DISPLAY_FIELDS}


# --- messages and the per-page queue ------------------------------------------------------
@dataclass(frozen=True)
class Message:
    """One Server-Sent Event: its name, its JSON object, the display points it holds."""

    event: str
    data: Mapping[str, Any]
    points: int = 0


def sse(event: str, data: Mapping[str, Any]) -> bytes:
    return b"event: " + event.encode("ascii") + b"\ndata: " + encode_json(data) + b"\n\n"


class ClientQueue:
    """The messages waiting for one page. Bounded: when full, the oldest `samples` message goes
    (its points told in the next one's `client_dropped`), so a slow page shows the latest data
    late rather than the server holding everything; a queue of no samples drops its oldest."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = capacity
        self._queue: collections.deque[Message] = collections.deque()
        self._cond = threading.Condition()
        self._closed = False
        self.shown = 0  # display points written to this page
        self.dropped = 0  # display points dropped for it
        self.dropped_messages = 0
        self._dropped_told = 0  # of `dropped`, what a samples message has said

    def put(self, msg: Message) -> None:
        with self._cond:
            if self._closed:
                return
            if len(self._queue) >= self.capacity:
                self._drop_one()
            self._queue.append(msg)
            self._cond.notify()

    def _drop_one(self) -> None:
        for i, queued in enumerate(self._queue):
            if queued.event == SAMPLES:
                del self._queue[i]
                self.dropped += queued.points
                break
        else:
            self._queue.popleft()
        self.dropped_messages += 1

    def get(self, timeout_s: float) -> list[Message] | None:
        """What is waiting (waiting up to `timeout_s` for something); None once closed."""
        with self._cond:
            self._cond.wait_for(lambda: self._queue or self._closed, timeout_s)
            if self._closed:
                return None
            got = list(self._queue)
            self._queue.clear()
            return got

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def encode(self, msg: Message) -> bytes:
        """The bytes for this page: a `samples` message gets `shown` (points sent to it so far)
        and `client_dropped` (points dropped for it since the previous samples message); a
        reset starts `shown` again, as the page starts its plots again."""
        if msg.event != SAMPLES:
            if msg.event == RESET:
                self.shown = 0
            return sse(msg.event, msg.data)
        self.shown += msg.points
        with self._cond:
            dropped = self.dropped - self._dropped_told
            self._dropped_told = self.dropped
        return sse(SAMPLES, {**msg.data, "shown": self.shown, "client_dropped": dropped})


# --- the hub: one live source, many pages -------------------------------------------------
class Hub:
    """Turns what the service publishes into messages for every page, and keeps what a page
    opened mid-run needs: the last status, the events (the newest MAX_EVENTS), whether the
    service is alive and the display points of the last `history_s` of run time.

    Decimated points wait in `pending` until `flush` (every push interval) sends them as one
    `samples` message. Thread-safe: the feed adds from its thread, pages subscribe from theirs.
    """

    def __init__(self, stride: int, history_s: float, client_queue: int) -> None:
        self._lock = threading.Lock()
        self._decimator = Decimator(stride)
        self._history_s = history_s
        self._client_queue = client_queue
        self._clients: list[ClientQueue] = []
        self._history: collections.deque[Columns] = collections.deque()
        self._pending: list[Columns] = []
        self._events: collections.deque[dict[str, Any]] = collections.deque(maxlen=MAX_EVENTS)
        self._status: dict[str, Any] | None = None
        self._alive: bool | None = None
        self._last_cycle: int | None = None
        self._events_since_batch = 0  # events after the latest telemetry: a new run's, maybe
        self._telemetry_run: str | None = None  # the `run` of the newest event when it came
        self.received = 0
        self.dropped_before = 0
        self.missing = 0
        self.resets = 0

    # feeding
    def add_batch(self, rows: Mapping[str, npt.NDArray[Any]], dropped_before: int) -> None:
        cycles = np.asarray(rows["cycle"], dtype=np.int64)
        with self._lock:
            if cycles.size and self._last_cycle is not None and cycles[0] < self._last_cycle:
                self._reset()
            self.received += int(cycles.size)
            self.dropped_before += dropped_before
            self._events_since_batch = 0
            if self._events:
                self._telemetry_run = event_run(self._events[-1])
            if cycles.size:
                previous = cycles[0] - 1 if self._last_cycle is None else self._last_cycle
                steps = np.diff(cycles, prepend=previous)
                self.missing += int(np.sum(steps[steps > 1] - 1))
                self._last_cycle = int(cycles[-1])
            self._pend(self._decimator.add(rows))

    def _pend(self, cols: Columns) -> None:
        if points(cols):
            self._pending.append(cols)

    def _reset(self) -> None:
        """A new run (its cycles start again): what a page shows of the old one goes, but for
        the events that came after the old run's last telemetry and after its service went (if
        the page saw it go), and are not the old run's by their `run`: the new run's start-up
        says "starting" and "running" before its first sample, and the old run's "completed" may
        be heard after its service went."""
        self._pend(self._decimator.flush())
        self._flush_locked()
        self._history.clear()
        since = list(self._events)[len(self._events) - self._events_since_batch :]
        old = self._telemetry_run
        kept = [ev for ev in since if old is None or event_run(ev) != old]
        self._events.clear()
        self._events.extend(kept)
        self._status = None
        self._last_cycle = None
        self.received = self.dropped_before = self.missing = 0
        self.resets += 1
        self._broadcast(Message(RESET, {}))
        for event in kept:
            self._broadcast(Message(EVENT, event))

    def add_status(self, status: dict[str, Any]) -> None:
        with self._lock:
            self._status = status
            self._broadcast(Message(STATUS, status))

    def add_event(self, event: dict[str, Any]) -> None:
        with self._lock:
            self._events.append(event)
            self._events_since_batch = min(self._events_since_batch + 1, len(self._events))
            self._broadcast(Message(EVENT, event))

    def set_alive(self, alive: bool) -> None:
        with self._lock:
            self._alive = alive
            if not alive:  # the run ended: its last bucket will not be completed
                self._pend(self._decimator.flush())
                self._events_since_batch = 0  # and what it said is the old run's
            self._broadcast(Message(ALIVE, {"alive": alive}))

    def flush(self) -> None:
        """Send the points decimated since the last flush to every page, as one message."""
        with self._lock:
            self._flush_locked()

    def _flush_locked(self) -> None:
        if not self._pending:
            return
        cols = concat(self._pending)
        self._pending.clear()
        self._history.append(cols)
        horizon = float(cols["t"][-1]) - self._history_s
        while float(self._history[0]["t"][-1]) < horizon:
            self._history.popleft()
        first = self._history[0]
        if float(first["t"][0]) < horizon:  # a push may span more run time (lockstep)
            self._history[0] = {name: v[first["t"] >= horizon] for name, v in first.items()}
        self._broadcast(self._samples(cols))

    def _samples(self, cols: Columns) -> Message:
        data = {
            **samples_data(cols),
            "received": self.received,
            "dropped_before": self.dropped_before,
            "missing": self.missing,
        }
        return Message(SAMPLES, data, points(cols))

    def _broadcast(self, msg: Message) -> None:
        for client in self._clients:
            client.put(msg)

    # pages
    def subscribe(self) -> ClientQueue:
        """A new page's queue, holding first what the page missed."""
        client = ClientQueue(self._client_queue)
        with self._lock:
            if self._alive is not None:
                client.put(Message(ALIVE, {"alive": self._alive}))
            if self._status is not None:
                client.put(Message(STATUS, self._status))
            for event in self._events:
                client.put(Message(EVENT, event))
            if self._history:
                client.put(self._samples(concat(list(self._history))))
            self._clients.append(client)
        return client

    def unsubscribe(self, client: ClientQueue) -> None:
        with self._lock:
            if client in self._clients:
                self._clients.remove(client)
        client.close()

    def close(self) -> None:
        with self._lock:
            clients, self._clients = self._clients, []
        for client in clients:
            client.close()


# --- the Zenoh side -----------------------------------------------------------------------
POLL_S = 0.01  # how often the subscribers are looked at while nothing arrives (as `record`)
TELEMETRY_QUEUE = 4096  # messages zenoh buffers for the view (~7 min at 10/s): it never blocks
EVENT_QUEUE = 256
STATUS_QUEUE = 64
ALIVE_QUEUE = 16
JOIN_S = 2.0  # how long closing waits for the feed's thread


class LiveFeed:
    """Subscribes to an arm's telemetry, status, events and liveliness and feeds a Hub, flushing
    it every `push_interval_s`, in a thread of its own until `close`."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        hub: Hub,
        push_interval_s: float,
        *,
        on_reject: Callable[[str], None] | None = None,
    ) -> None:
        self.session = session
        self.keys = keys
        self.hub = hub
        self.push_interval_s = push_interval_s
        self.rejected = 0
        self._events_rejected = 0  # of those, the event feed's
        self._on_reject = on_reject
        self._stop = threading.Event()
        self._entities: list[Any] = []
        self._thread = threading.Thread(target=self._run, name="vfc-hil view feed", daemon=True)

    def start(self) -> None:
        import zenoh

        from ..telemetry.eventfeed import EventFeed

        fifo = zenoh.handlers.FifoChannel
        s, k = self.session, self.keys
        # Telemetry last, as `record` does: the batches the service kept until a subscriber
        # matched come once the other three are known.
        self._events = EventFeed(s, k, EVENT_QUEUE)  # what was said before the view came, too
        self._entities.append(self._events)
        self._status = s.declare_subscriber(k.status, fifo(STATUS_QUEUE))
        self._entities.append(self._status)
        self._alive = s.liveliness().declare_subscriber(k.alive, fifo(ALIVE_QUEUE), history=True)
        self._entities.append(self._alive)
        self._telemetry = s.declare_subscriber(k.telemetry, fifo(TELEMETRY_QUEUE))
        self._entities.append(self._telemetry)
        self._thread.start()

    def _run(self) -> None:
        import zenoh

        from ..telemetry.schema import STATUS_SCHEMA, SchemaError, decode_batch, decode_json
        from ..telemetry.text import printable

        def drain(sub: Any) -> list[zenoh.Sample]:
            got = []
            while (sample := sub.try_recv()) is not None:
                got.append(sample)
            return got

        def reject(what: str, exc: Exception) -> None:
            self.rejected += 1
            if self.rejected == 1 and self._on_reject is not None:  # printed: a peer's text
                self._on_reject(printable(f"skipping a message on {what}: {exc}"))

        next_push = time.monotonic()
        while not self._stop.is_set():
            try:
                busy = False
                for sample in drain(self._alive):
                    self.hub.set_alive(sample.kind == zenoh.SampleKind.PUT)
                for sample in drain(self._status):
                    try:
                        self.hub.add_status(decode_json(sample.payload.to_bytes(), STATUS_SCHEMA))
                    except SchemaError as exc:
                        reject(self.keys.status, exc)
                for event in self._events.events():
                    self.hub.add_event(event)
                if self._events.rejected > self._events_rejected:
                    self._events_rejected = self._events.rejected
                    reject(self.keys.events, SchemaError("not a vfc-hil/event/1 message"))
                for sample in drain(self._telemetry):
                    busy = True
                    try:
                        batch = decode_batch(sample.payload.to_bytes())
                    except SchemaError as exc:
                        reject(self.keys.telemetry, exc)
                        continue
                    self.hub.add_batch(batch.rows, batch.dropped_before)
            except zenoh.ZError:  # the session closed under us: the view is ending
                return
            except Exception as exc:  # a bug must not freeze the page without a word
                reject("the view's feed", exc)
                busy = False  # and, should it repeat, not spin
            now = time.monotonic()
            if now >= next_push:
                self.hub.flush()
                next_push = now + self.push_interval_s
            if not busy:
                self._stop.wait(POLL_S)

    def close(self) -> None:
        from ..telemetry.session import undeclare_quietly

        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(JOIN_S)
        for entity in reversed(self._entities):
            undeclare_quietly(entity)
        self._entities.clear()
