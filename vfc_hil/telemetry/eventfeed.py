"""A subscriber's events: those the service said before the subscriber came, then the live ones,
each once and in order.

The service answers a get on its events key with the events it kept (`vfc-hil/event-history/1`,
docs/telemetry.md). The feed declares its subscriber first, then asks: an event said between
the two arrives both ways, and is given once, by its number (`seq`). It asks again whenever the
service's liveliness token appears: a subscriber started before its service was connected too
late to hear what the service said first ("starting"), and its first get found nobody to ask.

A service started again numbers from 0: numbers are remembered per run (the events' `run`).
The token's going cannot mark the change: it comes on a key expression of its own, and is often
heard before the old run's last event ("completed"), which would then take the new run's number.
Events without a `run` (a service from before it) are forgotten when the token goes, as before.
"""

from __future__ import annotations

from typing import Any

import zenoh

from .events import KEPT_HEAD, KEPT_TAIL
from .schema import EVENT_HISTORY_SCHEMA, EVENT_SCHEMA, SchemaError, decode_json, event_run
from .session import Keys, undeclare_quietly

RUNS_REMEMBERED = 2  # the run there now, and the one before it, whose last events come late
HISTORY_TIMEOUT_S = 2.0  # how long the history may take to come before the live events go on
ALIVE_QUEUE = 16  # liveliness changes zenoh keeps between two polls


class EventFeed:
    """Poll `events()`: the events not given yet, the history's first. Nothing blocks."""

    def __init__(self, session: zenoh.Session, keys: Keys, capacity: int) -> None:
        self.rejected = 0  # messages that were not events
        self._session = session
        self._keys = keys
        self._sub = session.declare_subscriber(keys.events, zenoh.handlers.FifoChannel(capacity))
        self._entities: list[Any] = [self._sub]
        self._history: zenoh.Handler[zenoh.Reply] | None = None
        self._ask_again = False  # the service came while a get was under way
        self._earlier: list[dict[str, Any]] = []  # the history's events, as they come
        self._held: list[dict[str, Any]] = []  # live events while the history is awaited
        self._given = Numbers()
        try:
            self._alive = session.liveliness().declare_subscriber(
                keys.alive, zenoh.handlers.FifoChannel(ALIVE_QUEUE), history=True
            )
            self._entities.append(self._alive)
            self._ask()
        except zenoh.ZError:
            self.undeclare()
            raise

    def events(self) -> list[dict[str, Any]]:
        while (change := self._alive.try_recv()) is not None:
            if change.kind == zenoh.SampleKind.PUT:  # the service came: what did it say?
                self._ask_again = self._history is not None
                if self._history is None:
                    self._ask()
            else:  # it went: a service that does not say its run numbers from 0 again
                self._given.forget(None)
        live = []
        while (sample := self._sub.try_recv()) is not None:
            ev = self._decode(sample.payload.to_bytes(), EVENT_SCHEMA)
            if ev is not None:
                live.append(ev)
        if self._history is None:
            return self._new(live)
        self._held.extend(live)
        self._poll_history()
        if self._history is not None:
            return []
        earlier, held = self._earlier, self._held
        self._earlier, self._held = [], []
        if self._ask_again:
            self._ask_again = False
            self._ask()
        return self._new([*earlier, *held])

    def undeclare(self) -> None:
        """Stop listening (as a zenoh subscriber's undeclare: `undeclare_quietly` takes it)."""
        for entity in reversed(self._entities):
            undeclare_quietly(entity)
        self._entities.clear()

    # --- internals ---------------------------------------------------------------------------
    def _ask(self) -> None:
        self._history = self._session.get(self._keys.events, timeout=HISTORY_TIMEOUT_S)

    def _poll_history(self) -> None:
        """Take the history's reply; its get is over when its channel is closed."""
        replies = self._history
        while replies is not None:
            try:
                reply = replies.try_recv()
            except zenoh.ZError:  # empty and closed: the get is over
                self._history = None
                return
            if reply is None:
                return
            if reply.ok is None:
                continue
            history = self._decode(reply.ok.payload.to_bytes(), EVENT_HISTORY_SCHEMA)
            events = history.get("events") if history is not None else None
            for ev in events if isinstance(events, list) else []:
                if isinstance(ev, dict) and ev.get("schema") == EVENT_SCHEMA:
                    self._earlier.append(ev)

    def _new(self, events: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """Those of `events` not given yet (by `run` and `seq`; one without `seq` is new)."""
        return [ev for ev in events if self._given.first_time(ev)]

    def _decode(self, data: bytes, schema: str) -> dict[str, Any] | None:
        try:
            return decode_json(data, schema)
        except SchemaError:
            self.rejected += 1
            return None


class Numbers:
    """The events given so far, by run and number; bounded over runs and within a run."""

    def __init__(self) -> None:
        self._runs: dict[str | None, set[int]] = {}  # oldest run first
        self._top: dict[str | None, int] = {}

    def first_time(self, ev: dict[str, Any]) -> bool:
        """Whether `ev` was not given before (and remember that it now is)."""
        seq = ev.get("seq")
        if not isinstance(seq, int) or isinstance(seq, bool):
            return True
        run = event_run(ev)
        given = self._runs.pop(run, None)  # and back in, as the newest
        if given is None:
            given = set()
            while len(self._runs) >= RUNS_REMEMBERED:
                oldest = next(iter(self._runs))
                del self._runs[oldest]
                self._top.pop(oldest, None)
        self._runs[run] = given
        if seq in given:
            return False
        given.add(seq)
        top = self._top[run] = max(self._top.get(run, -1), seq)
        if len(given) > KEPT_HEAD + 2 * KEPT_TAIL:
            # A history holds a run's first KEPT_HEAD and last KEPT_TAIL: those between come
            # no more.
            low = top - KEPT_TAIL
            self._runs[run] = {s for s in given if s < KEPT_HEAD or s >= low}
        return True

    def forget(self, run: str | None) -> None:
        """The numbers of `run`: its service went, and one like it numbers from 0 again."""
        self._runs.pop(run, None)
        self._top.pop(run, None)

    def __len__(self) -> int:
        return sum(map(len, self._runs.values()))
