"""What every protocol's start-up and shut-down share, as the lifecycle uses them: the session's
interface, what it learns of each drive, and its one error."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final, Protocol

import can

if TYPE_CHECKING:
    from ..config import Config

from ..errors import FaultError

POLL_S: Final = 0.005  # a wait looks for a noted signal this often


class DriveError(FaultError):
    """A drive did not do what the start-up or shut-down sequence asked; one line for the user."""


@dataclass(frozen=True)
class DriveInfo:
    """What the service learnt from a drive at start-up; the cyclic path converts with it."""

    node_id: int
    rated_torque_nm: float  # 0x6076
    # 0x608F: increments per motor revolution (ODrive: the gear ratio, the loop counting turns)
    counts_per_rev: int | float
    # CiA 402: the drive took the synchronous window 0x1007: it drops a TPDO it could not send
    # inside it, so that a later SYNC closes the earlier one (`LoopSettings.answer_window_s`).
    sync_window: bool = False
    # The smallest position change it reports, in counts (CiA 402: 1, whole increments); 0:
    # finer than the controller bounds anything by (`Wire.position_step`).
    position_step: float = 0.0


class SendLock(Protocol):
    """threading.Lock's interface, as far as the sender uses it (canopen's send lock is one)."""

    def acquire(self, blocking: bool = ..., timeout: float = ...) -> bool: ...

    def release(self) -> None: ...


Waiting = Callable[[str], None]  # told what start-up waits for, a line each


class StartupSession(Protocol):
    """A protocol's start-up and shut-down services, as the lifecycle uses them (CiA 402:
    `DriveMaster`, over SDO and NMT; ODrive: `OdriveSession`, over CANSimple; MIT:
    `MitSession`, its special frames)."""

    warnings: list[str]  # what configure found worth saying, a line each

    @property
    def send_lock(self) -> SendLock:
        """Held by each of its sends: start-up's heartbeat, sent from a thread of its own, holds
        it too (python-can does not promise that a bus may be sent on from two threads at
        once)."""
        ...

    def connect(self) -> None: ...

    def configure(self) -> list[DriveInfo]: ...

    def positions(self) -> Sequence[float]:
        """Each drive's position in the controller's counts, before any is enabled."""
        ...

    def enable(self, hold_nm: tuple[float, float]) -> None:
        """Power up every drive; `hold_nm` is each joint's torque (N m, at the joint) that its
        drive produces from the instant it is enabled: the model's gravity at the measured
        posture, so that an arm without brakes does not fall before the first cycle."""
        ...

    def release_bus(self) -> None: ...

    def disable_all(self) -> list[str]:
        """Best effort, never raises: the failures, one line each."""
        ...

    def deactivate(self) -> list[str]:
        """The lifecycle's deactivate, once the loop's stop is done (CiA 402: NMT stop; ODrive:
        IDLE again; MIT: exit motor mode), best effort: the failures, one line each."""
        ...


class BusSession:
    """What the sessions over a protocol's own frames share (ODrive's, MIT's; CiA 402's is
    canopen's): the bus read only while it waits, the lock its sends hold, a send that the bus
    refuses as a DriveError, and a bounded wait that reads the bus and looks for a noted signal
    at each poll. A protocol's session says what a frame means to it (`_take`) and what else a
    wait does (`_on_poll`)."""

    def __init__(
        self,
        cfg: Config,
        bus: can.BusABC,
        interrupted: Callable[[], None] = lambda: None,
        waiting: Waiting = lambda message: None,
    ) -> None:
        self.cfg = cfg
        self.bus = bus
        # Held by each send: whatever else sends during start-up holds it too (these protocols
        # have no master heartbeat, so nothing does).
        self.send_lock = threading.Lock()
        self.warnings: list[str] = []  # what configure found worth saying: nothing, so far
        self._interrupted = interrupted
        self._waiting = waiting
        self.node_ids = tuple(cfg.drives.node_ids)
        self._joint = {n: i for i, n in enumerate(self.node_ids)}
        self.touched: set[int] = set()  # drives start-up sent anything to: stopped on failure

    def connect(self) -> None:
        """Nothing to start: the session reads the bus only while it waits."""

    def release_bus(self) -> None:
        """Nothing to stop: the loop alone reads the bus from here."""

    def _send_frame(self, msg: can.Message, what: str) -> None:
        try:
            with self.send_lock:
                self.bus.send(msg, self.cfg.loop.send_timeout_s)
        except (can.CanError, OSError) as exc:
            raise DriveError(f"CAN bus: the {what} could not be sent: {exc}") from None

    def _wait(self, done: Callable[[], bool], timeout: float) -> bool:
        """Read the bus until `done()` or `timeout` s have passed; signals are looked for at
        each poll, and the protocol's `_on_poll` runs."""
        deadline = time.monotonic() + timeout
        while not done():
            now = time.monotonic()
            if now >= deadline:
                return False
            self._interrupted()
            self._on_poll(now)
            try:
                msg = self.bus.recv(min(POLL_S, deadline - now))
            except (can.CanError, OSError) as exc:
                raise DriveError(f"CAN bus: receive failed: {exc}") from None
            if msg is not None:
                self._take(msg)
        return True

    def _on_poll(self, now: float) -> None:
        """What a wait does besides reading the bus, at each poll (ODrive: feed the watchdog)."""

    def _take(self, msg: can.Message) -> None:
        """Note what `msg` says to the session, if anything."""
        raise NotImplementedError
