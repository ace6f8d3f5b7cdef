"""An in-process CAN channel, as a python-can interface of our own: `interface: vfc-inproc`.

pyproject.toml registers `InProcessBus` under python-can's `can.interface` entry point, so
`can.Bus(interface="vfc-inproc", channel=NAME)` opens it like any adapter. Buses opened on one
channel name in one process form a bus: a frame sent on one reaches every other, stamped with
the time of its send, each its own copy (copied slot by slot, `vfc_hil.drives.frames`).

What python-can's `virtual` interface does not have, and the embedded simulated arm needs: a
bus can hand its frames to a handler (`set_handler`) that runs inside the sender's `send`, on
the sender's thread, instead of queueing them for `recv`. Real drives answer a SYNC within
microseconds; a receive thread in the same process costs two to four wake-ups and GIL hand-overs
a cycle (docs/performance.md). With the handler, a SYNC's answers are waiting when `send`
returns.

A frame reaches the buses that queue their frames first, in the order they joined, then the
buses with a handler, in the order they got it; a handler's answers are delivered inside its
call, before its `send` returns, as a real controller has a frame on the wire before the next
one. So every queueing bus sees a frame before the answers to it, whenever it joined (with two
handlers on one channel, the second would see the first's answer before the frame). Frames sent
concurrently from different threads are delivered concurrently, and may interleave differently
at different buses, as with python-can's `virtual`.

Only python-can's public API and the contract for writing interfaces (`BusABC`: `send`,
`_recv_internal`, `shutdown`, filters through `set_filters`) are used.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, Final

import can
from can.typechecking import Channel

from .frames import copy_frame

log = logging.getLogger(__name__)

INTERFACE: Final = "vfc-inproc"  # the name pyproject.toml registers under can.interface
DEFAULT_CHANNEL: Final = "vfc-inproc-0"

FrameHandler = Callable[[can.Message], None]


class _Channel:
    """The buses open on one channel name, in the order of delivery (queueing buses, then those
    with a handler); a tuple replaced on every change, so that `send` reads it without a lock.
    Changed under `_channels_lock`."""

    __slots__ = ("buses", "name")

    def __init__(self, name: Channel) -> None:
        self.name = name
        self.buses: tuple[InProcessBus, ...] = ()

    def join(self, bus: InProcessBus) -> None:
        """Put `bus` last among the queueing buses, or last of all once it has a handler."""
        others = [b for b in self.buses if b is not bus]
        queueing = tuple(b for b in others if not b.has_handler)
        handled = tuple(b for b in others if b.has_handler)
        self.buses = (*queueing, bus, *handled) if not bus.has_handler else (*others, bus)

    def leave(self, bus: InProcessBus) -> None:
        self.buses = tuple(b for b in self.buses if b is not bus)


_channels: dict[Channel, _Channel] = {}
_channels_lock: Final = threading.Lock()


def channel_names() -> list[Channel]:
    """The channels that have an open bus now."""
    with _channels_lock:
        return list(_channels)


class InProcessBus(can.BusABC):
    """One node's bus on the in-process channel `channel` (a name: a string, a number).

    `receive_own_messages`: this bus receives its own frames too (with `is_rx` false). Every
    copy is stamped with `time.time()` at the send (one stamp for all receivers), carries the
    channel name, and has its own data. Queues are unbounded: `send` never waits, and ignores
    `timeout`. There is no file descriptor (`fileno` raises NotImplementedError, as `BusABC`
    does: python-can's Notifier then reads on a thread). `state` is always ACTIVE: no errors
    happen here. Keyword arguments of other interfaces (a bitrate) are accepted and ignored.
    """

    def __init__(
        self,
        channel: Channel = DEFAULT_CHANNEL,
        can_filters: can.typechecking.CanFilters | None = None,
        receive_own_messages: bool = False,
        **kwargs: Any,
    ) -> None:
        self.channel_info = f"{INTERFACE} channel {channel!r}"
        self.receive_own_messages = receive_own_messages
        self._channel_name = channel
        self._queue: queue.SimpleQueue[can.Message | None] = queue.SimpleQueue()
        self._handler: FrameHandler | None = None
        self._rx_lock = threading.Lock()  # the switch from queue to handler
        self._open = True
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)
        with _channels_lock:
            found = _channels.get(channel)
            if found is None:
                found = _channels[channel] = _Channel(channel)
            self._channel = found
            found.join(self)

    # --- receiving ---------------------------------------------------------------------------
    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        """The next queued frame that passes the filters: those it skips do not end the wait
        (BusABC.recv(0) would give up at the first), nor extend it."""
        self._check_open()
        if timeout is not None and timeout <= 0.0:  # a poll (the loop's drains): no clock
            while True:
                try:
                    msg = self._queue.get_nowait()
                except queue.Empty:
                    return None, True
                if msg is None:
                    self._check_open()
                elif self._matches_filters(msg):
                    return msg, True
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                msg = self._queue.get(timeout=wait)
            except queue.Empty:
                return None, True
            if msg is None:  # shutdown() woke this wait up
                self._check_open()
            elif self._matches_filters(msg):
                return msg, True

    def set_handler(self, handler: FrameHandler) -> None:
        """From now on hand every frame this bus receives (that its filters pass) to `handler`,
        inside the sender's `send` on the sender's thread, instead of queueing it for `recv`;
        the frames already queued are handed to it first, in order.

        Once per bus, not from inside a handler. An exception out of `handler` is logged, and
        the `send` that delivered the frame raises CanOperationError once the frame reached
        every other bus; a handler that must not disturb the sender catches its own.
        """
        self._check_open()
        with self._rx_lock:  # a frame delivered meanwhile waits here, and keeps its place
            if self._handler is not None:
                raise RuntimeError(f"{self.channel_info}: a bus has one handler")
            while True:
                try:
                    msg = self._queue.get_nowait()
                except queue.Empty:
                    break
                if msg is not None and self._matches_filters(msg):
                    handler(msg)
            self._handler = handler
        with _channels_lock:  # after the queueing buses, those that join later too
            self._channel.join(self)

    @property
    def has_handler(self) -> bool:
        return self._handler is not None

    def _deliver(self, msg: can.Message) -> None:
        """Take one frame (a copy of our own) off the channel."""
        if not self._open:
            return
        handler = self._handler
        if handler is None:
            with self._rx_lock:
                handler = self._handler
                if handler is None:
                    self._queue.put(msg)
                    return
        if self._matches_filters(msg):
            handler(msg)

    # --- sending -----------------------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Put `msg` on the channel: every other bus (and this one, with receive_own_messages)
        has its copy, a handler has run, when this returns.

        :raises can.CanOperationError: this bus is shut down, or a handler raised.
        """
        self._check_open()
        stamp = time.time()
        name = self._channel_name
        failures = 0
        for bus in self._channel.buses:
            own = bus is self
            if own and not self.receive_own_messages:
                continue
            copy = copy_frame(msg)
            copy.timestamp = stamp
            copy.channel = name
            copy.is_rx = not own
            try:
                bus._deliver(copy)
            except Exception:
                failures += 1
                log.exception("%s: a frame handler raised on 0x%03X", name, msg.arbitration_id)
        if failures:
            raise can.CanOperationError(
                f"{self.channel_info}: {failures} frame handler call(s) raised (logged)"
            )

    # --- closing -----------------------------------------------------------------------------
    def _check_open(self) -> None:
        if not self._open:
            raise can.CanOperationError(f"{self.channel_info}: the bus is shut down")

    def shutdown(self) -> None:
        """Leave the channel (a channel without buses is gone); a waiting `recv` wakes up and
        raises CanOperationError. Safe to call more than once."""
        super().shutdown()  # stops the periodic sends first
        if not self._open:
            return
        self._open = False
        with _channels_lock:
            channel = self._channel
            channel.leave(self)
            if not channel.buses and _channels.get(channel.name) is channel:
                del _channels[channel.name]
        self._queue.put(None)
