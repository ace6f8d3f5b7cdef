"""The service side of telemetry: samples, status and events out, remote stop in.

The real-time loop calls `offer()` once per cycle: it appends the row to a list and, every
`batch_cycles` rows, moves the list into a bounded deque of batches; no lock, no encoding, no
I/O, not even a wake-up of the publisher thread, which looks at the deque every POLL_S (events
and close() do wake it). The thread encodes with one struct.pack per row and publishes. When
it cannot keep up, the oldest batch is dropped and counted, and the next message sent says how
many samples were dropped before it.

While nothing subscribes to the telemetry the thread sends none: the queue keeps the latest
batches (`unheard` counts what it drops meanwhile) and the first subscriber to match gets them.
A recorder started with the service connects a few hundred milliseconds after it listens, often
after the first batches: sent to nobody, those were lost with nothing to say so.

With live ROS 2 topics (`ros2`, vfc_hil.telemetry.ros2), every batch is also handed to a queue of
their own, as bounded, which the same thread empties into them whether or not anything
subscribes to the telemetry; each status goes to them too, the last one included.

The status goes with congestion control DROP while the run lasts (a stuck subscriber must not
hold the thread up), but the last one, which close() sends, with BLOCK: it is what a page or a
recorder keeps of the run once the service is gone (its outcome, the drives after the stop).

Threads: `offer`, `update_status`, `final_status`, `flush` and `close` belong to the loop's
thread; `event` may be called from any thread; the stop subscriber's callback runs in a zenoh
thread and only sets an Event and queues an event.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections import deque
from collections.abc import Collection, Iterable, Mapping
from operator import itemgetter
from typing import Any, Protocol, TypeVar

import zenoh

from .events import EventLog
from .ros2 import Ros2Topics
from .schema import (
    FIELD_INDEX,
    MAX_SAMPLES,
    STATUS_FIELDS,
    STATUS_SCHEMA,
    SampleRow,
    SchemaError,
    encode_batch,
    encode_json,
    event_history_message,
    event_message,
)
from .session import Keys, TelemetryError, ZenohSettings, is_matching, undeclare_quietly
from .text import one_line

EVENT_QUEUE = 256  # events waiting to be sent; beyond, the oldest is dropped and counted
POLL_S = 0.02  # the publisher thread looks for new batches this often
RUN_ID_BYTES = 8  # an event's `run`: 16 hex digits, random, one publisher's
CLOSE_TIMEOUT_S = 2.0  # close(): at most this long for the thread and the last messages
LATENESS_WINDOW = 65536  # lateness values kept between two status messages, at most
MAX_REASON_CHARS = 200  # of a remote stop's reason, its escapes counted (text.printable)
TELEMETRY_ENCODING = zenoh.Encoding("application/octet-stream").with_schema("vfc-hil/telemetry/1")
JSON_ENCODING = zenoh.Encoding("application/json")

# Status fields the service may set with update_status(); the rest are the publisher's counts.
SETTABLE_STATUS = frozenset(STATUS_FIELDS) - {"published", "dropped", "events_dropped"}
_LATENESS = itemgetter(FIELD_INDEX["lateness"])

Batch = tuple[int, list[SampleRow]]  # (sequence number of its first sample, rows)
_Entity = TypeVar("_Entity")


class StoppedRun(Protocol):
    """What the last status needs of a run's result (the loop's LoopResult): telemetry sits
    below the loop and does not import it."""

    @property
    def outcome(self) -> str: ...
    @property
    def drive_words(self) -> Mapping[int, int]: ...
    @property
    def states(self) -> Mapping[int, str | None]: ...
    @property
    def heard_after_stop(self) -> Collection[int]: ...


def drives_after_stop(result: StoppedRun, nodes: Iterable[int] = ()) -> list[dict[str, Any]]:
    """The status's `drives` once the drives are stopped: a drive that answered the stop has the
    state its answer showed; one that did not has none (null state and word, `answered_stop`
    false), since what it said before the stop is no longer known to hold. `nodes`: drives the
    result may not name (start-up ends before the loop has their words)."""
    heard = result.heard_after_stop
    out = []
    for node in dict.fromkeys([*result.drive_words, *nodes]):
        if node in heard:
            state, word = result.states.get(node), result.drive_words.get(node)
        else:
            state, word = None, None
        out.append({"node": node, "state": state, "word": word, "answered_stop": node in heard})
    return out


def _percentile(ordered: list[float], q: float) -> float:
    """Nearest rank of an ascending, non-empty list."""
    rank = max(1, -(-len(ordered) * q // 1))  # ceil(n q), at least 1
    return ordered[min(len(ordered), int(rank)) - 1]


def _lateness_us(window: list[float]) -> dict[str, float] | None:
    if not window:
        return None
    ordered = sorted(window)
    return {
        "p50": round(_percentile(ordered, 0.50) * 1e6, 1),
        "p99": round(_percentile(ordered, 0.99) * 1e6, 1),
        "max": round(ordered[-1] * 1e6, 1),
    }


class TelemetryPublisher:
    """Publishes `keys.telemetry`, `keys.status`, `keys.events`; holds `keys.alive`; obeys
    `keys.cmd_stop` by setting `stop_requested` (the loop acts on it)."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        settings: ZenohSettings,
        *,
        event_queue: int = EVENT_QUEUE,
        close_timeout_s: float = CLOSE_TIMEOUT_S,
        history: EventLog | None = None,
        ros2: Ros2Topics | None = None,
    ) -> None:
        """`history`: the run's events (events.jsonl's), where every event is kept as it is
        queued, in the caller's thread; a get on `keys.events` is answered from it, so that a
        subscriber that comes late has what was said before it. None: a log of its own.
        `ros2`: the live ROS 2 topics the samples and statuses also go to (the caller closes
        them, after this publisher)."""
        if not 1 <= settings.batch_cycles <= MAX_SAMPLES:
            raise ValueError(f"batch_cycles must be 1..{MAX_SAMPLES}, got {settings.batch_cycles}")
        if settings.queue_batches < 1:
            raise ValueError(f"queue_batches must be >= 1, got {settings.queue_batches}")
        if not settings.status_interval_s > 0:
            raise ValueError(f"status_interval_s must be > 0, got {settings.status_interval_s}")
        if event_queue < 1:
            raise ValueError(f"event_queue must be >= 1, got {event_queue}")
        self.keys = keys
        self.stop_requested = threading.Event()
        self.stop_reason: str | None = None
        self.stop_requested_at: float | None = None
        self._batch_cycles = settings.batch_cycles
        self._status_interval = settings.status_interval_s
        self._close_timeout = close_timeout_s
        # Loop's thread (producer) only writes these:
        self._batch: list[SampleRow] = []
        self._seq = 0  # samples handed over to the queue so far
        self._dropped = 0  # samples dropped from the queue while batches were being sent
        self._unheard = 0  # samples dropped from the queue while it was kept for no subscriber
        self._queue_limit = settings.queue_batches
        self._queue: deque[Batch] = deque(maxlen=settings.queue_batches)
        self._ros2 = ros2
        self._ros_queue: deque[Batch] = deque(maxlen=settings.queue_batches)
        self._ros_dropped = 0  # samples the ROS 2 topics' queue dropped, full
        self._status_fields: dict[str, Any] = {"state": "starting"}
        self._closed = False
        # Publisher thread (consumer) only writes these:
        self._holding = False  # no subscriber: batches are kept (False until the thread knows)
        self._next_seq = 0  # the sample after the last one sent (or given up on)
        self._published = 0
        self._lost = 0  # samples whose message zenoh refused
        self._messages = 0
        self._events_sent = 0
        self._statuses = 0
        self._send_errors = 0
        self._lateness: list[float] = []
        self._last_row: SampleRow | None = None
        self.error: str | None = None  # why the thread stopped early, if it did
        # Events come from any thread.
        self._event_limit = event_queue
        self._events: deque[dict[str, Any]] = deque(maxlen=event_queue)
        self._events_lock = threading.Lock()
        self._events_dropped = 0
        self._history = history if history is not None else EventLog()
        self._event_seq = 0  # the next event's number
        # The run that numbers them (`run`): a subscriber tells two runs' numbers apart by it,
        # not by when it hears the first run's token go.
        self.run_id = secrets.token_hex(RUN_ID_BYTES)
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._send_lock = threading.Lock()  # one sender at a time: the thread, or close()
        self._thread: threading.Thread | None = None
        self._entities: list[Any] = []
        try:
            self._pub_telemetry = self._declare(
                session.declare_publisher(
                    keys.telemetry,
                    encoding=TELEMETRY_ENCODING,
                    congestion_control=zenoh.CongestionControl.DROP,
                )
            )
            self._pub_status = self._declare(
                session.declare_publisher(
                    keys.status,
                    encoding=JSON_ENCODING,
                    congestion_control=zenoh.CongestionControl.DROP,
                )
            )
            # The last status: never dropped (see the module's docstring).
            self._pub_last_status = self._declare(
                session.declare_publisher(
                    keys.status,
                    encoding=JSON_ENCODING,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )
            )
            self._pub_events = self._declare(
                session.declare_publisher(
                    keys.events,
                    encoding=JSON_ENCODING,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )
            )
            # Replied from a thread of zenoh-python's own (indirect), not from inside zenoh's
            # runtime: a reply is a send, which may wait on the transport.
            self._history_q = self._declare(
                session.declare_queryable(
                    keys.events, zenoh.handlers.Callback(self._on_history_query, indirect=True)
                )
            )
            self._stop_sub = self._declare(
                session.declare_subscriber(
                    keys.cmd_stop, zenoh.handlers.Callback(self._on_stop, indirect=False)
                )
            )
            self._token = self._declare(session.liveliness().declare_token(keys.alive))
        except zenoh.ZError as exc:
            self._undeclare_all()
            raise TelemetryError(f"cannot declare telemetry on {keys.base}: {exc}") from None

    def _declare(self, entity: _Entity) -> _Entity:
        self._entities.append(entity)
        return entity

    def _undeclare_all(self) -> None:
        # The token first: a watcher sees the service go before its keys do.
        for entity in reversed(self._entities):
            undeclare_quietly(entity)
        self._entities.clear()

    # --- the loop's side: O(1), never blocks ---------------------------------------------
    def offer(self, row: SampleRow) -> None:
        """One sample, the values of schema.SAMPLE_FIELDS in order."""
        batch = self._batch
        batch.append(row)
        if len(batch) >= self._batch_cycles:
            self._hand_over()

    def _hand_over(self) -> None:
        batch = self._batch
        if not batch:
            return
        self._batch = []
        seq = self._seq
        self._seq = seq + len(batch)
        if self._closed:
            self._dropped += len(batch)
            return
        queue = self._queue
        if len(queue) >= self._queue_limit:
            # Only this thread appends, so after this popleft the append cannot overflow; the
            # publisher thread may have taken the oldest first, then nothing is dropped.
            try:
                _, oldest = queue.popleft()
            except IndexError:
                pass
            else:
                if self._holding:
                    self._unheard += len(oldest)
                else:
                    self._dropped += len(oldest)
        queue.append((seq, batch))
        if self._ros2 is not None:
            ros = self._ros_queue
            if len(ros) >= self._queue_limit:  # as above: the thread may have taken it first
                try:
                    _, oldest = ros.popleft()
                except IndexError:
                    pass
                else:
                    self._ros_dropped += len(oldest)
            ros.append((seq, batch))
        # No self._wake.set(): waking a waiting thread is a futex call on the loop's thread,
        # dearer than the batch; the publisher's thread finds the batch within POLL_S.

    def flush(self) -> None:
        """Hand the partial batch over to the publisher thread."""
        self._hand_over()

    def update_status(self, **fields: Any) -> None:
        """Set status fields (state, controller, cycle, t, e_c, speed, tau, lateness_us,
        deadline_misses); published with the next status message."""
        unknown = fields.keys() - SETTABLE_STATUS
        if unknown:
            raise TypeError(f"not a settable status field: {', '.join(sorted(unknown))}")
        merged = dict(self._status_fields)
        merged.update(fields)
        self._status_fields = merged  # one reference swap: the thread sees old or new

    def final_status(self, result: StoppedRun, nodes: Iterable[int] = ()) -> None:
        """The run's outcome and the drives as the stop left them (`drives_after_stop`), for the
        last status: the drives' states published while the run lasted are from before it."""
        self.update_status(state=result.outcome, drives=drives_after_stop(result, nodes))

    # --- any thread ----------------------------------------------------------------------
    def event(
        self, kind: str, message: str, t: float | None = None, cycle: int | None = None
    ) -> None:
        """Queue an event (kind: state, fault or stop), numbered and kept in the history; a full
        queue drops its oldest, counted (the history keeps it)."""
        with self._events_lock:  # numbered, kept and queued in one order
            ev = event_message(kind, message, t, cycle, self._event_seq, self.run_id)
            self._event_seq += 1
            self._history.keep(ev)
            if self._closed:
                self._events_dropped += 1
                return
            events = self._events
            if len(events) >= self._event_limit:
                try:
                    events.popleft()
                except IndexError:
                    pass
                else:
                    self._events_dropped += 1
            events.append(ev)
        self._wake.set()

    def _on_history_query(self, query: zenoh.Query) -> None:
        """A get on the events key, in a zenoh thread: one reply, the events kept so far."""
        try:
            reply = encode_json(event_history_message(self._history.events))
            query.reply(self.keys.events, reply, encoding=JSON_ENCODING)
        except Exception:  # never let an exception into zenoh's thread
            self._send_errors += 1

    def _on_stop(self, sample: zenoh.Sample) -> None:
        """A put on cmd/stop, in a zenoh thread."""
        try:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            try:
                text = sample.payload.to_string()
            except ValueError:
                text = sample.payload.to_bytes().hex()
            # Printed and recorded (stderr, summary.json, events): no control characters.
            reason = one_line(text, MAX_REASON_CHARS) or "vfc-hil stop"
            first = not self.stop_requested.is_set()
            if first:
                self.stop_reason = reason
                self.stop_requested_at = time.perf_counter()  # the loop's clock
            self.stop_requested.set()
            self.event("stop", f"remote stop requested: {reason}")
        except Exception:  # never let an exception into zenoh's thread
            self.stop_requested.set()

    @property
    def has_subscribers(self) -> bool:
        """Whether anything subscribes to the telemetry key right now."""
        return is_matching(self._pub_telemetry)

    @property
    def stats(self) -> dict[str, Any]:
        """Counts so far: samples offered, published, dropped (while sending) and unheard
        (dropped while no subscriber was there to send to); messages; events; with ROS 2 topics,
        theirs (`ros2`: messages sent, not made for want of a subscriber, dropped)."""
        stats: dict[str, Any] = {
            "offered": self._seq + len(self._batch),
            "published": self._published,
            "dropped": self._dropped + self._lost,
            "unheard": self._unheard,
            "messages": self._messages,
            "events": self._events_sent,
            "events_dropped": self._events_dropped,
            "status_messages": self._statuses,
            "send_errors": self._send_errors,
        }
        if self._ros2 is not None:
            stats["ros2"] = {**self._ros2.stats, "dropped": self._ros_dropped}
        return stats

    # --- the publisher thread ------------------------------------------------------------
    def start(self) -> None:
        """Start the publisher thread (once)."""
        if self._thread is not None or self._closed:
            return
        self._thread = threading.Thread(target=self._run, name="vfc-telemetry", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        interval = self._status_interval
        next_status = time.monotonic()
        wake = self._wake
        try:
            while not self._stopping.is_set():
                with self._send_lock:
                    self._send_batches()
                    self._send_ros()
                    self._send_events()
                    now = time.monotonic()
                    if now >= next_status:
                        self._send_status()
                        next_status = max(next_status + interval, now)
                wake.wait(min(POLL_S, max(0.0, next_status - time.monotonic())))
                wake.clear()
        except Exception as exc:  # the loop must go on without telemetry
            self.error = f"telemetry thread stopped: {type(exc).__name__}: {exc}"

    def _send_batches(self, deadline: float | None = None, *, hold: bool = True) -> None:
        """Send the queued batches in order; with `hold`, none while nothing subscribes."""
        queue = self._queue
        if hold and queue:
            self._holding = not self.has_subscribers
            if self._holding:
                return
        put = self._pub_telemetry.put
        while deadline is None or time.monotonic() < deadline:
            try:
                seq, rows = queue.popleft()
            except IndexError:
                return
            dropped = seq - self._next_seq
            try:
                put(encode_batch(rows, dropped))
            except (zenoh.ZError, SchemaError):
                # Not sent: left out of _next_seq, so the next message counts these as dropped.
                self._lost += len(rows)
                self._send_errors += 1
                continue
            self._next_seq = seq + len(rows)
            self._published += len(rows)
            self._messages += 1
            self._last_row = rows[-1]
            if len(self._lateness) < LATENESS_WINDOW:
                self._lateness.extend(map(_LATENESS, rows))

    def _send_ros(self, deadline: float | None = None) -> None:
        """The queued batches to the ROS 2 topics, in order."""
        ros2 = self._ros2
        if ros2 is None:
            return
        queue = self._ros_queue
        while deadline is None or time.monotonic() < deadline:
            try:
                seq, rows = queue.popleft()
            except IndexError:
                return
            ros2.joint_states(seq, rows)

    def _send_events(self, deadline: float | None = None) -> None:
        events = self._events
        while deadline is None or time.monotonic() < deadline:
            try:
                ev = events.popleft()
            except IndexError:
                return
            try:
                self._pub_events.put(encode_json(ev))
            except zenoh.ZError:
                self._send_errors += 1
                with self._events_lock:
                    self._events_dropped += 1
                continue
            self._events_sent += 1

    def status_message(self) -> dict[str, Any]:
        """The status object as it would be published now."""
        fields = self._status_fields
        last = self._last_row
        status: dict[str, Any] = {"schema": STATUS_SCHEMA}
        for name in STATUS_FIELDS:
            status[name] = fields.get(name)
        if last is not None:  # what the loop has not said yet, from the last sample sent
            for name in ("cycle", "t", "e_c", "speed"):
                if status[name] is None:
                    status[name] = last[FIELD_INDEX[name]]
            if status["tau"] is None:
                status["tau"] = [last[FIELD_INDEX["tau1"]], last[FIELD_INDEX["tau2"]]]
        if "lateness_us" not in fields:
            status["lateness_us"] = _lateness_us(self._lateness)
        status["published"] = self._published
        status["dropped"] = self._dropped + self._lost
        status["events_dropped"] = self._events_dropped
        return status

    def _send_status(self, *, last: bool = False) -> None:
        status = self.status_message()
        self._lateness = []
        publisher = self._pub_last_status if last else self._pub_status
        if self._ros2 is not None:
            self._ros2.diagnostics(status)
        try:
            publisher.put(encode_json(status))
        except zenoh.ZError:
            self._send_errors += 1
            return
        self._statuses += 1

    # --- the end -------------------------------------------------------------------------
    def close(self) -> None:
        """Flush, send what is queued (bounded in time), a last status; undeclare; idempotent."""
        if self._closed:
            return
        self._hand_over()
        self._closed = True
        deadline = time.monotonic() + self._close_timeout
        thread = self._thread
        if thread is not None:
            self._stopping.set()
            self._wake.set()
            thread.join(max(0.0, deadline - time.monotonic()))
            if thread.is_alive():
                self.error = f"telemetry thread did not stop within {self._close_timeout:g} s"
        if self._send_lock.acquire(timeout=max(0.0, deadline - time.monotonic())):
            try:
                self._send_batches(deadline, hold=False)  # the end: what is kept goes now
                self._send_ros(deadline)
                self._send_events(deadline)
                self._send_status(last=True)
            finally:
                self._send_lock.release()
        self._undeclare_all()

    def __enter__(self) -> TelemetryPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
