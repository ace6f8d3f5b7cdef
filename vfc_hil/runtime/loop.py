"""The cyclic loop: the one place that owns time, sends SYNC and decides deadlines.

Each cycle is read -> update -> write: housekeeping (frames that came since the last cycle,
heartbeats, signals, a remote stop, the gap since the last used sample), wait for the cycle's
deadline (`vfc_hil.runtime.schedule`; the spin before it as long as the wake-ups need,
`vfc_hil.runtime.spin`), start the cycle (CiA 402: SYNC), collect every drive's answer
to it within the feedback deadline, step the controller on the positions, check the step against
the safety limits, send each drive its torque. The loop alone reads the bus while it runs, so
every frame (feedback, EMCY, heartbeat, anyone else's) is seen in order by one thread. What the
frames are is the drive protocol's (`vfc_hil.drives.base`); when to send them, how long to
wait and what to do about a fault is the loop's, the same for every protocol.

Every way out of the cycles, whatever raised (a fault, a signal, a `CanError`, a full disk, a
bug), runs `shut_down` before anything else: zero torque and quick stop at once, then disable
voltage, frame by frame, best effort; then the way out is described in the `LoopResult` (a bug
keeps its exception, for the caller to show once the drives are stopped).

Which feedback is used: an answer counts for this cycle only if it carries this cycle's tag
(CiA 402 with `sync-echo`: its statusword echoes this SYNC's counter), or, untagged, if no
earlier request of its drive is still open, if in real time it was received inside its cycle
start's window (`LoopSettings.answer_window_s`), and if the drive's own sampling time says so
where it sends one (`Feedback.sampled_us`); a late answer to an earlier cycle is counted and
dropped, and a second answer to one cycle is someone else's. A sample is used only
if the acceleration it implies is one the arm can make (`safety.SamplePlausibility`), and its
torque is bounded in its change per cycle (`safety.TorqueSlew`). Missing and refused samples
are tolerated for `max_missed_cycles` consecutive cycles (the drives hold their last torque),
and the time without a used sample is bounded by `max_gap_s` whatever caused it.

Traffic only a third party could send (a SYNC, an RPDO to our drives: a bus does not deliver a
node its own frames), torque actual that disagrees with what was commanded, error frames that
keep coming and a bus out of error active each stop the run, as do an EMCY, a drive heartbeat
silent or in another NMT state, a statusword outside OPERATION ENABLED, a breach of the safety
limits, a remote stop, SIGINT and SIGTERM (a signal at the next check: it is noted, never raised
inside a send, see `vfc_hil.runtime.signals`).
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import can

from ..control.controllers import Controller, ControlStep
from ..control.fields import VelocityField
from ..drives.base import SHARED, DriveProtocol, Feedback, PartialFeedback, SharedFeedback, Verdict
from ..drives.session import DriveError, DriveInfo
from ..exitcodes import EXIT_FAULT, EXIT_INTERRUPTED
from ..rundir.samples import SampleLog
from .histogram import DurationHistogram
from .safety import SafetyMonitor, SamplePlausibility, TorqueSlew
from .schedule import Schedule
from .signals import NotedSignal, Stalled, Terminated, signals_noted
from .spin import Spin, SpinSettings
from .stopping import ControlledStop, Phase


class Telemetry(Protocol):
    """What the loop needs of a telemetry publisher (vfc_hil.telemetry.publisher)."""

    stop_requested: threading.Event
    stop_reason: str | None

    def offer(self, row: tuple[float | int, ...]) -> None: ...

    def update_status(self, **fields: Any) -> None: ...

    def event(
        self, kind: str, message: str, t: float | None = None, cycle: int | None = None
    ) -> None: ...


class Events(Protocol):
    """Where the loop says what a person should know (a telemetry publisher, or a run's
    vfc_hil.telemetry.events.EventLog when there is none)."""

    def event(
        self, kind: str, message: str, t: float | None = None, cycle: int | None = None
    ) -> None: ...


Clock = Callable[[], float]
StatusFn = Callable[[float, ControlStep, float, float], None]  # t, step, e_c, lateness_s

US_PER_S = 1e6
STAMP_SPAN = 2**32  # a drive's time stamp (CiA 301 0x1013, us) wraps at this
BUS_STATE_WORDS = {can.BusState.PASSIVE: "error passive", can.BusState.ERROR: "bus off (error)"}


class LoopStop(Exception):
    """A reason to leave the loop and stop the drives; the message is the one-line reason.

    `category` is the stop it calls for (IEC 60204-1): 0, torque off at once, where the
    feedback cannot be trusted; 1, the controlled stop (`vfc_hil.runtime.stopping`), where it
    can."""

    category = 0


class OrderlyStop(LoopStop):
    """A stop whose cause leaves the feedback trusted: a limit breached by a plausible sample,
    a remote stop, a timing fault, the disk."""

    category = 1


class DriveFault(OrderlyStop):
    """A drive's own fault (`Verdict.FAULT`): its torque is off by its own doing; the other
    drives are stopped under control, on its readings still."""

    def __init__(self, reason: str, joint: int) -> None:
        super().__init__(reason)
        self.joint = joint


class Starved(OrderlyStop):
    """The loop missed too many cycles over its window (`LoopSettings.max_window_misses`)."""


class FeedbackMissing(LoopStop):
    """Not every drive's answer of this cycle arrived by its deadline."""


class BusFault(LoopStop):
    """The CAN bus refused a send or a receive (python-can's CanError, an OSError)."""


class LogFault(OrderlyStop):
    """The sample log could not be written (a full disk)."""


def stop_category(ended: BaseException | None) -> int:
    """The stop category that whatever ended the cycles allows (the end of the run: None)."""
    if isinstance(ended, Stalled):
        return 0  # a call blocked: nothing the loop sends now is known to arrive in time
    if ended is None or isinstance(ended, KeyboardInterrupt):
        return 1  # the run's end, SIGINT, SIGTERM
    if isinstance(ended, LoopStop):
        return ended.category
    # The controller's J^-1 at the singularity: the hold law needs none. Any other exception is
    # a bug, after which no law of this process is trusted.
    return 1 if isinstance(ended, ArithmeticError) else 0


@dataclass
class Timing:
    """Per-cycle figures, in seconds; summarised into summary.json's `timing`."""

    lateness: DurationHistogram = field(default_factory=DurationHistogram)  # SYNC out - deadline
    compute: DurationHistogram = field(
        default_factory=DurationHistogram
    )  # last TPDO in to RPDOs out
    feedback: DurationHistogram = field(default_factory=DurationHistogram)  # SYNC out to last TPDO
    deadline_misses: int = 0  # cycles without feedback in time, or whose RPDOs left late
    feedback_misses: int = 0  # cycles skipped for want of a TPDO within the deadline
    uncertain_syncs: int = 0  # cycles whose SYNC took too long to send: no sample taken
    implausible_samples: int = 0  # samples refused for the acceleration they imply
    ambiguous_answers: int = 0  # untagged answers not used: an earlier request was still open
    skipped_cycles: int = 0  # deadlines skipped after the loop itself overran whole periods
    loop_s: float = 0.0  # wall-clock time of the cyclic phase, first SYNC to last RPDO
    cpu_s: float = 0.0  # the process's CPU time over the cyclic phase, every thread's
    thread_cpu_s: float = 0.0  # of it, the loop's thread's (the rest: telemetry, watchdogs)
    spun_s: float = 0.0  # of it, the spins before the deadlines (the core burnt waiting)
    spin_s: float | None = None  # the spin once the drives were stopped (None: lockstep)
    spin_widened: int = 0  # late wake-ups that widened the adaptive spin at once (burst, stall)


@dataclass
class FrameCounts:
    """Frames the loop did not act on; summarised into summary.json's `frames`."""

    malformed: int = 0  # from a drive's COB-ID, but of the wrong length or content: ignored
    unexpected: int = 0  # from any other COB-ID (another node on the bus): ignored
    error_frames: int = 0  # CAN error frames the interface delivered
    late_tpdos: int = 0  # answers to an earlier SYNC than the one being collected: dropped
    torque_steps_limited: int = 0  # cycles in which limits.torque_step_nm bounded the torque


@dataclass
class LoopResult:
    outcome: str  # completed | stopped | interrupted | error (a bug: see `error`)
    stop_reason: str | None
    cycles: int
    timing: Timing
    drive_words: dict[int, int]
    stopped_at: float | None = None  # the loop's clock when it decided to stop
    stop_cycle: int | None = None  # the cycle in which the stop was decided
    stop_t: float | None = None  # that cycle's time in the log's time base (s from the start)
    frames: FrameCounts = field(default_factory=FrameCounts)
    heard_after_stop: frozenset[int] = frozenset()  # drives that answered the stop's SYNCs
    error: BaseException | None = None  # the bug that ended the cycles, raised again by the caller
    stop_failures: tuple[str, ...] = ()  # frames of the stop that could not be sent
    protocol: str = ""  # the drives' protocol (`DriveProtocol.name`); "": start-up's end
    # Each drive's state, named, as its answers to the stop showed it (None: no answer to the
    # stop that shows its state now).
    states: dict[int, str | None] = field(default_factory=dict)
    bus_blocked: bool = False  # a send of the stop blocked: the bus cannot carry frames now
    stop: StopRecord | None = None  # how the drives were stopped (None: start-up's stop)


@dataclass
class StopRecord:
    """The stop, for summary.json's `stop`: its category, why that one, how long it took from
    the decision to torque off, and the tip's peak speed over that time (measured)."""

    category: int
    why: str  # why this category: the cause's, or what cut a controlled stop short
    duration_s: float = 0.0
    peak_tip_speed_mps: float | None = None  # from the decision to torque off; None: no sample
    phase: str | None = None  # the controlled stop's last phase (vfc_hil.runtime.stopping.Phase)
    final_q_deg: tuple[float, float] | None = None  # the posture at torque off (measured)
    escalated: str | None = None  # why a controlled stop became category 0 part way
    deadline_misses: int = 0  # of the controlled stop's cycles (the run's own are `Timing`'s)
    # The host's time.time() of the decision and of torque off: the simulated arm's truth
    # between them (`firmware_sim`) is the tip's true peak speed.
    decided_wall: float = 0.0
    torque_off_wall: float = 0.0


@dataclass(frozen=True)
class LoopSettings:
    period_s: float
    cycles: int
    lockstep: bool
    feedback_timeout_s: float
    spin_s: float
    status_interval_s: float
    shutdown_cycles: int
    max_missed_cycles: int
    heartbeat_timeout_s: float  # a drive's heartbeat silent this long stops the run
    max_malformed_cycles: int
    # Real time: a cycle start sent later than this after its deadline is uncertain (`_cycle`).
    sync_send_tolerance_s: float = math.inf
    min_sync_gap_s: float = 0.0  # real time: a deadline nearer the last SYNC is skipped
    send_timeout_s: float | None = None  # every send waits at most this long for the bus
    max_gap_s: float = math.inf  # longer without a used sample stops the run
    stall_s: float | None = None  # the watchdog's bound on a call that blocks
    max_error_frame_cycles: int = 2**31  # consecutive cycles with an error frame tolerated
    shutdown_wait_s: float = 0.1  # the stop waits this long for each SYNC's answers, ...
    stop_busy_wait_s: float = 0.1  # ... and up to this long while other frames keep coming
    # Real time: an answer is used only if its reception time stamp (python-can's, in this
    # host's time.time) lies this long at most after its cycle start went out; None: not placed.
    answer_window_s: float | None = None
    # An answer with the drive's own sampling time (`Feedback.sampled_us`) is this cycle's only
    # if that time advanced by the time between the cycle starts, within this; None: unchecked.
    sample_time_tolerance_s: float | None = None
    # More missed cycles than this among any `miss_window_cycles` in a row stop the run.
    miss_window_cycles: int = 1
    max_window_misses: int = 2**31
    spin: SpinSettings | None = None  # the spin adapted to the wake-ups; None: spin_s, fixed


@dataclass
class CycleState:
    """What one cycle hands the next: counters of the fault rules and the last sample's time."""

    cycle: int = -1
    missed: int = 0  # consecutive cycles without a usable sample
    malformed: int = 0  # consecutive cycles in which a drive sent a malformed frame
    error_frames: int = 0  # consecutive cycles in which the bus delivered an error frame
    gap: int = 1  # periods since the last sample the controller saw
    last_sample_sync: float | None = None  # real time: when that sample's SYNC left
    last_sample_at: float = 0.0  # the loop's clock at the last used sample (or the start)
    last_sync: float | None = None  # real time: when the last SYNC left
    next_status: float = 0.0


class CyclicLoop:
    """Cycle start -> answers -> controller -> torques, for the drives described by `drives`,
    in the frames of `protocol` (CiA 402: SYNC -> TPDOs -> RPDOs)."""

    def __init__(
        self,
        bus: can.BusABC,
        settings: LoopSettings,
        controller: Controller,
        field: VelocityField,
        drives: list[DriveInfo],
        log: SampleLog,
        protocol: DriveProtocol,
        clock: Clock = time.perf_counter,
        status: StatusFn | None = None,
        telemetry: Telemetry | None = None,
        safety: SafetyMonitor | None = None,
        signals: NotedSignal | None = None,
        plausibility: SamplePlausibility | None = None,
        slew: TorqueSlew | None = None,
        events: Events | None = None,
        hold: ControlledStop | None = None,
        cpu_clock: Clock = time.process_time,
        thread_cpu_clock: Clock = time.thread_time,
    ) -> None:
        self.bus = bus
        self.protocol = protocol
        self.signals = signals  # noted by the caller (the service's, from start-up on) or by run
        self._signals = signals or NotedSignal()
        self.s = settings
        self.controller = controller
        self.field = field
        self.drives = drives
        self.log = log
        self.clock = clock
        self.cpu_clock = cpu_clock
        self.thread_cpu_clock = thread_cpu_clock
        self._spin = None if settings.spin is None else Spin(settings.spin)
        self.status = status
        self.telemetry = telemetry
        self.events = telemetry if events is None else events
        self.safety = safety
        self.plausibility = plausibility
        self.slew = slew
        self.hold = hold  # the controlled stop's law; None: every stop is category 0
        self._law: Callable[[tuple[float, float], float], ControlStep] = controller.step
        self._stopping: ControlledStop | None = None  # the controlled stop under way
        self._stop_record: StopRecord | None = None
        self._misses: deque[int] = deque()  # the cycles of the last window that missed
        self._faulted: frozenset[int] = frozenset()  # joints whose drive faulted on its own
        self.timing = Timing()
        self.frames = FrameCounts()
        self.drive_words: dict[int, int] = {d.node_id: 0 for d in drives}  # each drive's word
        self._feedback_index = protocol.feedback_ids
        self._heartbeat_seen: dict[int, float] = {}  # node id -> the loop's clock at its last one
        self._malformed_seen = False  # a malformed frame arrived in this cycle
        self._error_frame_seen = False  # an error frame arrived in this cycle
        self.heard_after_stop: set[int] = set()  # drives whose answers showed the stop taken
        self._stop_words: dict[int, int] = {}  # their state words since
        self._next_heartbeat = 0.0  # the loop's clock when its own heartbeat is next due
        # Per tag: the cycle of the last cycle start sent with it, and for each drive the
        # cycle of the last such start it answered (a second answer is someone else's).
        self._sent_in = [-1] * protocol.tags
        self._answered_in = [[-2] * protocol.tags for _ in drives]
        self._unanswered = [0] * len(drives)  # consecutive cycle starts each drive left unanswered
        # A protocol whose answers carry no tag (one tag for every cycle): each drive's requests
        # not answered yet. An answer while an earlier one is open may be that late answer, and
        # is not used (`_cycle`); None for a tagged protocol, whose tag tells.
        self._open: list[int] | None = [0] * len(drives) if protocol.tags == 1 else None
        # An answer in several frames (`PartialFeedback`): the protocol assembles it.
        self._assembled: PartialFeedback | None = (
            protocol
            if isinstance(protocol, PartialFeedback) and protocol.feedback_parts > 1
            else None
        )
        # Where each answer's reception must lie: from `_sent_wall`, the host's time.time just
        # before the cycle start went out, to `_window` after it (`LoopSettings.answer_window_s`).
        self._window = None if settings.lockstep else settings.answer_window_s
        self._sent_wall: float | None = None  # none sent yet
        # ... and just after it: an answer stamped before then came while the send itself was
        # slow (the embedded arm answers inside it), which is no sign of a lagging drive.
        self._sent_done_wall = 0.0
        # Per drive, whether a cycle start closes its earlier requests (`_next_start`): with the
        # drive's own time stamps, or in real time for a drive that took 0x1007, until it shows
        # an answer received after its SYNC's window (then it does not honour it).
        stamped = settings.sample_time_tolerance_s is not None
        self._closes = [stamped or (self._window is not None and d.sync_window) for d in drives]
        # The drives' own sampling times: per drive, (its time stamp, the cycle start's time on
        # the loop's clock) of the last answer taken; `_start_t` is this cycle's (None: the stop's
        # cycles, whose answers only show the drives' state).
        self._stamp_tol_us = (
            None
            if settings.sample_time_tolerance_s is None
            else settings.sample_time_tolerance_s * US_PER_S
        )
        self._stamp_ref: list[tuple[int, float] | None] = [None] * len(drives)
        self._start_t: float | None = None
        self._ambiguous = False  # an answer of this cycle might answer an earlier request
        self._stop_failures: list[str] = []
        # The row of the cycle a safety check stopped: written once the drives are stopped.
        self._stop_row: tuple[float, int, ControlStep, float, float] | None = None
        self._last_row: tuple[float, int, ControlStep, float, float] | None = None  # logged
        self._t0 = 0.0  # the loop's clock at t = 0 of the log: the start of the cyclic phase
        self._bus_blocked = False
        self._keepalive = protocol.keepalive()
        # A wait for feedback is cut this short, to tell the stall watchdog it is a wait.
        self._wake_s = math.inf if settings.stall_s is None else settings.stall_s / 2

    # --- the bus: every send and receive bounded, every failure a fault ----------------------
    def _send(self, msg: can.Message, what: str) -> None:
        try:
            self.bus.send(msg, self.s.send_timeout_s)
        except (can.CanError, OSError) as exc:
            raise BusFault(f"CAN bus: the {what} could not be sent: {exc}") from None

    def _recv(self, timeout: float) -> can.Message | None:
        try:
            return self.bus.recv(timeout)
        except (can.CanError, OSError) as exc:
            raise BusFault(f"CAN bus: receive failed: {exc}") from None

    def _beat(self, now: float) -> None:
        """The service's heartbeat, every keepalive period while the loop runs or waits."""
        if self._keepalive is not None:
            self._send(self._keepalive, "service's heartbeat")
        self._next_heartbeat = now + self.protocol.keepalive_period_s

    def _next_start(self, cycle: int) -> tuple[Sequence[can.Message], int]:
        """The frames that start `cycle`, and the tag its answers carry; taken before the
        deadline, so that nothing but the send comes after it."""
        frames, tag = self.protocol.start_cycle()
        self._sent_in[tag] = cycle
        if self._open is not None:
            # An earlier request is closed where its answer cannot come any more: a time stamp
            # tells an earlier cycle's answer, and a drive that honours its synchronous window
            # (0x1007) sends none after it. Else it stays open: its answer may still come.
            closes = self._closes
            self._open = [1 if closes[i] else n + 1 for i, n in enumerate(self._open)]
        return frames, tag

    def _send_start(self, start: Sequence[can.Message]) -> None:
        """The cycle start's frames, the moment noted that places its answers; an answer in
        parts keeps none of an earlier cycle's."""
        if self._assembled is not None:
            self._assembled.drop_parts()
        if self._window is not None:
            self._sent_wall = time.time()
        for msg in start:
            self._send(msg, self.protocol.start_name)
        if self._window is not None:
            self._sent_done_wall = time.time()

    # --- frames ------------------------------------------------------------------------------
    def _collect_some(
        self, tag: int, until: float, stopping: bool = False, busy_until: float | None = None
    ) -> list[Feedback | None]:
        """The answers that carry `tag` and arrive by `until`, None for each drive whose did
        not. While stopping, another fault (an EMCY, a heartbeat) is already being handled: it
        does not cut the wait short, or the healthy drives' stop would go unconfirmed. With
        `busy_until`, each frame that is no answer moves `until` on by the wait's own length,
        up to `busy_until`: answers queued behind a flood are still read, and a quiet bus ends
        the wait as soon as ever (a silent drive's SYNCs are not held back from the others)."""
        got: list[Feedback | None] = [None] * len(self.drives)
        missing = len(self.drives)
        clock = self.clock
        signals = self._signals
        patience = until - clock()
        # While stopping, a fault that another frame shows is not raised (see above).
        other_fault: contextlib.AbstractContextManager[None] = (
            contextlib.suppress(LoopStop) if stopping else contextlib.nullcontext()
        )
        while missing:
            now = clock()
            if not stopping and signals.pending is not None:
                signals.check()
            if now >= self._next_heartbeat:
                self._beat(now)
            # The wait stops for the heartbeat: a long one (lockstep) must not silence it, or
            # the drives' consumers would take a patient master for a dead one; and for the
            # stall watchdog, which a protocol without a heartbeat would otherwise trip.
            wait = min(until, self._next_heartbeat, now + self._wake_s) - now
            msg = self._recv(wait if wait > 0.0 else 0.0)
            signals.beat()  # a wait, or a frame: not a stall
            if msg is not None and self._take(msg, tag, got, other_fault):
                missing -= 1
                continue
            if msg is not None and busy_until is not None:
                until = min(busy_until, max(until, clock() + patience))
            if clock() >= until:  # a flood of other frames must not hold the wait past it
                return got
        return got

    def _take(
        self,
        msg: can.Message,
        tag: int,
        got: list[Feedback | None],
        other_fault: contextlib.AbstractContextManager[None],
    ) -> bool:
        """Whether `msg` is an answer still missing from `got` (then put there); any other
        frame is handled as what it is."""
        i = self._feedback_index.get(msg.arbitration_id)
        if i is None:
            with other_fault:
                self._other_frame(msg)
            return False
        found = self._feedback(i, msg)
        if found is None:
            return False
        i, fb = found
        if fb.tag != tag or got[i] is not None or not self._sampled_now(i, fb):
            with other_fault:
                self._stale_feedback(i, fb.tag)
            return False
        got[i] = fb
        if self._stamp_tol_us is not None and self._start_t is not None:
            self._stamp_ref[i] = (fb.sampled_us, self._start_t)
        self._answered_in[i][tag] = self._sent_in[tag]
        open_ = self._open
        if open_ is not None:
            self._ambiguous |= open_[i] > 1
            open_[i] = max(open_[i] - 1, 0)
        return True

    def _feedback(self, i: int, msg: can.Message) -> tuple[int, Feedback] | None:
        """(joint, its feedback) of a frame on a feedback id; None for a malformed frame
        (counted), on a SHARED id another node's (counted as unexpected), a frame received
        outside its cycle start's window (counted late) or a part of an answer still
        incomplete."""
        try:
            if i == SHARED:
                joint = self._joint_of(msg)
                if joint is None:
                    self.frames.unexpected += 1
                    return None
                i = joint
            window = self._window
            sent = self._sent_wall
            if window is not None and (sent is None or not 0.0 <= msg.timestamp - sent <= window):
                self._outside_window(i, None if sent is None else msg.timestamp - sent)
                return None
            if self._assembled is not None:
                fb = self._assembled.feedback_part(i, msg)
                return None if fb is None else (i, fb)
            return i, self.protocol.decode_feedback(i, msg.data)
        except ValueError:
            self.frames.malformed += 1  # as if it had not come
            self._malformed_seen = True
            return None

    def _outside_window(self, i: int, after_s: float | None) -> None:
        """An answer received outside the window of the last cycle start: never used. Later
        than the window, from a drive that took 0x1007, it shows that the drive does not honour
        it: from now on its earlier requests stay open until answered."""
        self.frames.late_tpdos += 1
        window = self._window
        if window is None or after_s is None or after_s <= window or not self._closes[i]:
            return
        if self._sent_wall is not None and self._sent_wall + after_s <= self._sent_done_wall:
            return
        if self._stamp_tol_us is not None:
            return  # its time stamps still tell its answers apart
        self._closes[i] = False
        if self._open is not None:
            self._open[i] = 0  # this late answer closes nothing it could be told apart from
        if self.events is not None:
            self.events.event(
                "fault",
                f"drive {self.drives[i].node_id}: an answer {after_s * 1e3:.2f} ms after its "
                f"{self.protocol.start_name}, past its synchronous window "
                f"({window * 1e3:.2f} ms): from now on an answer while an earlier "
                f"{self.protocol.start_name} is open is not used",
            )

    def _sampled_now(self, i: int, fb: Feedback) -> bool:
        """Whether the drive's own sampling time puts this answer at this cycle's start: it
        advanced from the last answer taken by the time between the two cycle starts."""
        tol = self._stamp_tol_us
        ref = self._stamp_ref[i]
        if tol is None or ref is None or self._start_t is None or fb.sampled_us < 0:
            return True
        stamp, t = ref
        advanced = (fb.sampled_us - stamp) % STAMP_SPAN
        return abs(advanced - (self._start_t - t) * US_PER_S) <= tol

    def _joint_of(self, msg: can.Message) -> int | None:
        pr = self.protocol
        if not isinstance(pr, SharedFeedback):
            raise TypeError(f"protocol {pr.name} maps an id to SHARED without feedback_joint")
        return pr.feedback_joint(msg)

    def _stale_feedback(self, i: int, tag: int) -> None:
        """An answer that does not carry the tag being collected: the late answer to an earlier
        cycle (dropped), or a second answer to one its drive answered already (someone else on
        the bus speaks as the drive)."""
        open_ = self._open
        # Untagged, while an earlier request of the drive is still open, a second answer may be
        # that request's late one (a lagging drive's answers bunch up): late, not a stranger's.
        lagging = open_ is not None and open_[i] > 0
        if self._answered_in[i][tag] == self._sent_in[tag] and not lagging:
            pr = self.protocol
            raise LoopStop(
                f"drive {self.drives[i].node_id}: a second {pr.feedback_name} for one "
                f"{pr.start_name} ({pr.describe_tag(tag)}): another node on the bus sends as the "
                "drive"
            )
        self.frames.late_tpdos += 1
        if open_ is not None:
            open_[i] = max(open_[i] - 1, 0)

    def _drain(self) -> None:
        """Take what arrived since the last cycle: late answers are dropped (or are a second
        answer: a fault), faults and heartbeats are handled. For a period at most: a flood
        that outlasts it is left to the cycle's wait, which ends at its deadline (and the
        loop's gap bound then stops the run)."""
        clock = self.clock
        until = clock() + self.s.period_s
        while (msg := self._recv(0.0)) is not None:
            i = self._feedback_index.get(msg.arbitration_id)
            if i is None:
                self._other_frame(msg)
            elif (found := self._feedback(i, msg)) is not None:
                self._stale_feedback(found[0], found[1].tag)
            if clock() >= until:
                return

    def _other_frame(self, msg: can.Message) -> None:
        """A frame other than feedback: an error frame is counted; what the protocol makes of
        the rest (a fault, a third party's command, a heartbeat) acts on the run."""
        if msg.is_error_frame:
            self.frames.error_frames += 1
            self._error_frame_seen = True
            return
        reading = self.protocol.other_frame(msg)
        verdict = reading.verdict
        if verdict is Verdict.ALIVE:
            self._heartbeat_seen[self.drives[reading.joint].node_id] = self.clock()
        elif verdict is Verdict.STOP:
            raise LoopStop(reading.reason)
        elif verdict is Verdict.FAULT:
            if self._stopping is None:
                raise DriveFault(reading.reason, reading.joint)
            if reading.joint not in self._faulted:  # another drive's too: nothing holds now
                raise LoopStop(reading.reason)
        elif verdict is Verdict.MALFORMED:
            self.frames.malformed += 1
            self._malformed_seen = True
        elif verdict is Verdict.UNEXPECTED:
            self.frames.unexpected += 1

    # --- the loop ----------------------------------------------------------------------------
    def run(self) -> LoopResult:
        """Run every cycle, then stop the drives, whatever ended the cycles: under control
        where the cause allows it (category 1), then torque off (category 0)."""
        s = self.s
        t0 = self._t0 = self.clock()
        cpu0, thread0 = self.cpu_clock(), self.thread_cpu_clock()
        with contextlib.ExitStack() as stack:
            if self.signals is None:
                self._signals = stack.enter_context(signals_noted())
            self._signals.watch_stalls(s.stall_s)
            st = CycleState(last_sample_at=t0)
            self._heartbeat_seen = {d.node_id: t0 for d in self.drives}  # heard during start-up
            ended: BaseException | None = None
            try:
                self._cycles(st, Schedule(t0, s.period_s, s.cycles, s.lockstep, s.min_sync_gap_s))
            except BaseException as exc:  # every way out, a bug's too
                ended = exc
            stopped_at = self.clock()
            cpu, thread_cpu = self.cpu_clock() - cpu0, self.thread_cpu_clock() - thread0
            decided = st.cycle
            record, ended = self._controlled_stop(ended, st, t0)  # before anything else
            torque_off = self.clock()
            record.torque_off_wall = time.time()
            self.shut_down()
            # On the arm's time: lockstep's wall clock runs at no particular rate.
            record.duration_s = (
                (st.cycle - decided) * s.period_s if s.lockstep else torque_off - stopped_at
            )
            st.cycle = decided  # the result names the cycle of the decision
            self._stop_record = record
            if self._stop_row is not None:
                # A write that fails is kept in the log's `failed`; the stop's reason stands.
                with contextlib.suppress(LogFault):
                    self._log(*self._stop_row)
            self._last_status()
            self._time_the_cycles(stopped_at - t0, cpu, thread_cpu)
            return self._result(ended, st, t0, stopped_at)

    def _time_the_cycles(self, loop_s: float, cpu_s: float, thread_cpu_s: float) -> None:
        timing = self.timing
        timing.loop_s, timing.cpu_s, timing.thread_cpu_s = loop_s, cpu_s, thread_cpu_s
        if not self.s.lockstep:
            spin = self._spin
            timing.spin_s = self.s.spin_s if spin is None else spin.spin_s
            timing.spin_widened = 0 if spin is None else spin.widened

    def _controlled_stop(
        self, ended: BaseException | None, st: CycleState, t0: float
    ) -> tuple[StopRecord, BaseException | None]:
        """Category 1 where `ended` allows it and a controlled stop is configured: the cycles go
        on under the hold law until the arm rests at its rest posture. Whatever cuts it short (a
        fault, a second signal, a phase past its bound) is category 0 at once, as the caller's
        `shut_down` next. Returns the stop's record and what ended the run: `ended`, or what
        cut the stop short of a run that had completed."""
        category = stop_category(ended)
        last = self._stop_row or self._last_row
        step = None if last is None else last[2]
        record = StopRecord(category, _category_why(ended, category), decided_wall=time.time())
        if step is not None:
            record.peak_tip_speed_mps = math.hypot(step.xd[0], step.xd[1])
        hold = self.hold
        if category == 0 or hold is None or step is None:
            if category == 1:
                record.category = 0
                record.why = (
                    "no sample used yet: nothing to hold the arm with"
                    if hold is not None
                    else "stop.controlled is false"
                )
            return record, ended
        s = self.s
        hold.begin(step)
        if isinstance(ended, DriveFault):
            self._faulted = frozenset({ended.joint})
            hold.release(ended.joint)
        self._stopping = hold
        self._law = hold.step
        signalled = isinstance(ended, KeyboardInterrupt)
        self._signals.controlled_stop(EXIT_INTERRUPTED if signalled else EXIT_FAULT)
        bound = math.ceil(hold.s.max_s / s.period_s) + 1
        schedule = Schedule(t0, s.period_s, st.cycle + 1 + bound, s.lockstep, s.min_sync_gap_s)
        schedule.cycle = st.cycle
        run_timing, self.timing = self.timing, Timing()  # the run's figures are the run's
        try:
            self._cycles(st, schedule, hold)
            if not hold.done:
                raise LoopStop(f"the controlled stop outlasted stop.max_s ({hold.s.max_s:g} s)")
        except BaseException as exc:  # every way out: torque off at once, next
            record.category = 0
            record.escalated = _describe_escalation(exc, hold)
            if ended is None or not isinstance(exc, LoopStop | KeyboardInterrupt):
                ended = exc  # a completed run's stop cut short, or a bug: that is the ending
        finally:
            self._stopping = None
            stop_timing, self.timing = self.timing, run_timing
        record.deadline_misses = stop_timing.deadline_misses
        record.phase = hold.phase.value
        record.peak_tip_speed_mps = hold.peak_tip_speed_mps
        q = hold.posture
        if q is not None:
            record.final_q_deg = (math.degrees(q[0]), math.degrees(q[1]))
        return record, ended

    def _result(
        self, ended: BaseException | None, st: CycleState, t0: float, stopped_at: float
    ) -> LoopResult:
        """What ended the cycles, described once the drives are stopped."""
        outcome, reason, error = describe_ending(ended, max(st.cycle, 0))
        frames = self.frames
        if self.slew is not None:
            frames.torque_steps_limited = self.slew.limited
        common: dict[str, Any] = {
            "timing": self.timing,
            "drive_words": dict(self.drive_words),
            "protocol": self.protocol.name,
            "states": {
                n: None if (w := self._stop_words.get(n)) is None else self.protocol.state(w)
                for n in self.drive_words
            },
            "frames": frames,
            "stop": self._stop_record,
            "heard_after_stop": frozenset(self.heard_after_stop),
            "error": error,
            "stop_failures": tuple(self._stop_failures),
            "bus_blocked": self._bus_blocked,
        }
        if outcome == "completed":
            return LoopResult(outcome, None, self.s.cycles, **common)
        cycle = min(max(st.cycle, 0), self.s.cycles)
        t = cycle * self.s.period_s if self.s.lockstep else stopped_at - t0
        return LoopResult(outcome, reason, cycle, stopped_at=stopped_at, stop_cycle=cycle,
                          stop_t=t, **common)  # fmt: skip

    def _cycles(
        self, st: CycleState, schedule: Schedule, hold: ControlledStop | None = None
    ) -> None:
        """The cycles of `schedule`; with `hold`, those of the controlled stop, until it is
        done (a phase past its bound raises)."""
        s = self.s
        clock = self.clock
        timing = self.timing
        while True:
            if hold is not None:
                if hold.done:
                    return
                overdue = hold.overdue()
                if overdue is not None:
                    raise LoopStop(overdue)
            st.cycle = schedule.cycle + 1  # what housekeeping finds stops this cycle's torque
            self._housekeeping(st)
            slot = schedule.next(clock(), st.last_sync)
            if slot is None:
                return
            st.cycle = slot.cycle
            if slot.skipped:
                # They are misses, and a gap in the log.
                timing.deadline_misses += slot.skipped
                timing.skipped_cycles += slot.skipped
                st.gap += slot.skipped
            # A gap past its bound first: a stall is category 0, a starved loop category 1.
            self._check_gap(st)
            if slot.skipped:
                self._window_miss(slot.cycle - 1, slot.skipped)
            start, tag = self._next_start(slot.cycle)
            # What came while waiting came before the request: it answers none of this cycle's.
            # Drained as the spin before the deadline begins, in its time; an untagged protocol
            # (whose answers would otherwise be taken for this cycle's) drains what the spin
            # brought once more, right before its start, unless its answers' reception stamps
            # place them (a frame stamped before the start is no answer to it).
            wake = None
            if s.lockstep:
                self._drain()
            else:
                spin = self._spin
                wake = wait_until(
                    clock, slot.deadline, s.spin_s if spin is None else spin.spin_s, self._drain
                )
                if self._open is not None and self._window is None:
                    self._drain()
            t_sync = clock()  # the cycle starts now: python-can's send time is not lateness
            self._send_start(start)
            if wake is not None:  # after the start: between the deadline and it, nothing more
                self._learn(wake)
            self._start_t = slot.cycle * s.period_s if s.lockstep else t_sync
            self._cycle(st, slot.deadline, t_sync, tag)

    def _learn(self, wake: Wake) -> None:
        """The wait's figures, and the adaptive spin told its wake-up."""
        self.timing.spun_s += wake.spun_s
        if self._spin is not None and wake.late_s is not None:
            self._spin.woke(wake.late_s)

    def _housekeeping(self, st: CycleState) -> None:
        """Between cycles: what came since the last one, the heartbeats, a signal, a remote
        stop, the bus's state."""
        s = self.s
        self._signals.beat()
        self._drain()
        self._check_heartbeats(self.clock())
        st.malformed = st.malformed + 1 if self._malformed_seen else 0
        self._malformed_seen = False
        if st.malformed > s.max_malformed_cycles:
            raise LoopStop(
                f"malformed frames from the drives in {st.malformed} consecutive cycles "
                f"({self.frames.malformed} in all)"
            )
        st.error_frames = st.error_frames + 1 if self._error_frame_seen else 0
        self._error_frame_seen = False
        if st.error_frames > s.max_error_frame_cycles:
            raise LoopStop(
                f"CAN bus: error frames in {st.error_frames} consecutive cycles "
                f"({self.frames.error_frames} in all)"
            )
        state = self.bus.state
        if state is not can.BusState.ACTIVE:
            raise LoopStop(f"CAN bus: the controller is {BUS_STATE_WORDS.get(state, state.name)}")
        if self._signals.pending is not None:
            self._signals.check()
        tel = self.telemetry
        if tel is not None and self._stopping is None and tel.stop_requested.is_set():
            raise OrderlyStop(f"remote stop ({tel.stop_reason or 'vfc-hil stop'})")

    def _check_gap(self, st: CycleState, gap_s: float | None = None) -> None:
        """Too long without a used sample, whatever caused it (a stall, a flood, skips): as a
        cycle begins, and (`gap_s`) for the interval a sample would span, since a stall in the
        wait for the deadline comes after the first check."""
        s = self.s
        if gap_s is None:
            gap_s = st.gap * s.period_s if s.lockstep else self.clock() - st.last_sample_at
        if gap_s > s.max_gap_s:
            raise LoopStop(
                f"no sample used for {gap_s * 1e3:.0f} ms (loop.max_gap_s "
                f"{s.max_gap_s * 1e3:.0f} ms) at cycle {st.cycle}: the loop stalled or the bus "
                "did not carry the feedback"
            )

    def _check_heartbeats(self, now: float) -> None:
        timeout = self.s.heartbeat_timeout_s
        for node, seen in self._heartbeat_seen.items():
            if now - seen > timeout:
                raise LoopStop(
                    f"drive {node}: heartbeat lost (none for {(now - seen) * 1e3:.0f} ms, "
                    f"timeout {timeout * 1e3:.0f} ms)"
                )

    def _miss(self, st: CycleState, reason: str, lateness: float) -> None:
        """A cycle without a usable sample: no RPDO goes out, each drive holds its last torque;
        one too many in a row stops the run."""
        st.missed += 1
        st.gap += 1
        self.timing.lateness.add(lateness)
        self._window_miss(st.cycle)
        if st.missed > self.s.max_missed_cycles:
            raise FeedbackMissing(f"{reason} ({st.missed} consecutive cycles)")
        if st.missed == 1 and self.events is not None:
            self.events.event("fault", f"tolerated: {reason}", cycle=st.cycle)

    def _window_miss(self, cycle: int, count: int = 1) -> None:
        """`count` cycles up to `cycle` missed: too many within the window is a starved loop.
        Not in the controlled stop: a stop that starves still holds the arm against gravity,
        where torque off would drop it; its phases' bounds and loop.max_gap_s bound it."""
        if self._stopping is not None:
            return
        s = self.s
        window = s.miss_window_cycles
        misses = self._misses
        misses.extend(range(cycle - min(count, window) + 1, cycle + 1))
        while misses and misses[0] <= cycle - window:
            misses.popleft()
        if len(misses) > s.max_window_misses:
            raise Starved(
                f"the loop missed {len(misses)} of the last {window} cycles "
                f"({window * s.period_s * 1e3:.0f} ms, loop.max_miss_fraction "
                f"{s.max_window_misses / window:.2g}) at cycle {cycle}: it is starved of CPU "
                "time or of feedback"
            )

    def _cycle(self, st: CycleState, deadline: float, t_sync: float, tag: int) -> None:
        """The rest of a cycle whose start (its answers carrying `tag`) left at `t_sync`."""
        s = self.s
        clock = self.clock
        timing = self.timing
        cycle = st.cycle
        st.last_sync = t_sync
        # The drives latch their encoders when the SYNC reaches the bus, somewhere in this
        # send. If it took long (the thread was preempted), that instant is not known well
        # enough for the Euler velocity over the SYNC interval: the sample is dropped like a
        # missing one, and the next one spans the gap. (The in-process bus with the embedded arm
        # answers inside the send: a slow answer costs it too.)
        uncertain = not s.lockstep and clock() - t_sync > s.sync_send_tolerance_s
        if s.lockstep:
            deadline = t_sync
        lateness = t_sync - deadline
        if t_sync >= self._next_heartbeat:
            self._beat(t_sync)
        self._ambiguous = False
        got = self._collect_some(tag, deadline + s.feedback_timeout_s)
        pr = self.protocol
        unanswered = self._unanswered
        most = pr.max_unanswered
        for i, fb in enumerate(got):
            unanswered[i] = unanswered[i] + 1 if fb is None else 0
            if most is not None and unanswered[i] > most:
                raise FeedbackMissing(
                    f"drive {self.drives[i].node_id} answered none of {unanswered[i]} "
                    f"{pr.start_name}s in a row (cycle {cycle}): its next answer could pass for "
                    f"a later {pr.start_name}'s"
                )
        if None in got:
            absent = [d.node_id for d, g in zip(self.drives, got, strict=True) if g is None]
            timing.feedback_misses += 1
            timing.deadline_misses += 1
            names = ", ".join(str(n) for n in absent)
            self._miss(st, f"no {pr.feedback_name} from drive {names} at cycle {cycle}", lateness)
            return
        if self._ambiguous:
            timing.ambiguous_answers += 1
            self._miss(
                st, f"an answer of cycle {cycle} may answer an earlier {pr.start_name}: one was "
                "still unanswered, and the answers carry no tag", lateness,
            )  # fmt: skip
            return
        t_in = clock()
        counts = self._read_drives(got, cycle)  # type: ignore[arg-type]
        if uncertain:
            timing.uncertain_syncs += 1
            self._miss(
                st, f"{pr.start_name} of cycle {cycle} took too long to send, no sample", lateness
            )
            return
        periods: float = (
            st.gap if s.lockstep or st.last_sample_sync is None
            else (t_sync - st.last_sample_sync) / s.period_s
        )  # fmt: skip
        if not s.lockstep:
            self._check_gap(st, periods * s.period_s)
        if self.plausibility is not None:
            implausible = self.plausibility.check((counts[0], counts[1]), periods * s.period_s)
            if implausible is not None:
                timing.implausible_samples += 1
                self._miss(st, f"{implausible} at cycle {cycle}", lateness)
                return
        st.last_sample_sync = t_sync
        st.last_sample_at = t_in
        step = self._law((counts[0], counts[1]), periods)
        st.missed = 0
        st.gap = 1
        self._update_and_write(st, step, t_sync, t_in, lateness, deadline)

    def _read_drives(self, got: list[Feedback], cycle: int) -> list[float]:
        """Each drive's answer checked (its state, its torque actual); the positions, unwrapped."""
        pr = self.protocol
        positions = []
        faulted = self._faulted
        for i, fb in enumerate(got):
            self.drive_words[self.drives[i].node_id] = fb.word
            if faulted and i in faulted:  # in FAULT by its own doing: its position still holds
                positions.append(pr.unwrap(i, fb.position))
                continue
            reason = pr.check_feedback(i, fb, cycle)
            if reason is not None:
                raise LoopStop(reason)
            positions.append(pr.unwrap(i, fb.position))
        return positions

    def _update_and_write(
        self,
        st: CycleState,
        step: ControlStep,
        t_sync: float,
        t_in: float,
        lateness: float,
        deadline: float,
    ) -> None:
        """Check the step, bound its torque, send it, log it."""
        s = self.s
        clock = self.clock
        timing = self.timing
        cycle = st.cycle
        tau = step.tau
        t = cycle * s.period_s if s.lockstep else t_sync - self._t0
        if self._stopping is not None:
            self._write_hold(st, step, lateness, deadline)
            return
        breach = self.safety.check(step) if self.safety is not None else None
        if breach is not None or not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            # Logged with the torque that now goes out, none, after the stop: a log's write may
            # wait on the disk, and nothing comes before the stop.
            stopped = step._replace(tau=(0.0, 0.0))
            x = stopped.x
            speed = math.hypot(step.xd[0], step.xd[1])
            self._stop_row = (t, cycle, stopped, self.field.contour_error(x[0], x[1]), speed)
            raise OrderlyStop(f"{breach or f'non-finite torque {tau}'} at cycle {cycle}")
        received = self._send_torque(tau)
        t_out = clock()
        timing.lateness.add(lateness)
        timing.feedback.add(t_in - t_sync)
        timing.compute.add(t_out - t_in)
        self._late_rpdos(t_out, deadline, cycle)
        sent = step._replace(tau=(received[0], received[1]))
        e_c = self.field.contour_error(step.x[0], step.x[1])
        speed = math.hypot(step.xd[0], step.xd[1])
        self._log(t, cycle, sent, e_c, speed)
        self._last_row = (t, cycle, sent, e_c, speed)
        tel = self.telemetry
        if tel is not None:
            words = self.drive_words
            tel.offer((t, cycle, *step.q, *step.qd, *step.x, *step.xd, *step.v, e_c,
                       speed, *sent.tau, lateness, *words.values()))  # fmt: skip
        if t_out >= st.next_status:
            st.next_status = t_out + s.status_interval_s
            if self.status is not None:
                self.status(t, step, e_c, lateness)
            if tel is not None:
                pr = self.protocol
                drives = [{"node": n, "state": pr.state(w), "word": w}
                          for n, w in self.drive_words.items()]  # fmt: skip
                tel.update_status(
                    state="running", cycle=cycle, t=t, e_c=e_c, speed=speed,
                    tau=list(sent.tau), deadline_misses=timing.deadline_misses, drives=drives,
                )  # fmt: skip

    def _write_hold(
        self, st: CycleState, step: ControlStep, lateness: float, deadline: float
    ) -> None:
        """A cycle of the controlled stop: its torque checked against what still applies (the
        joints' speed once the arm was at rest: braking starts from whatever speed the decision
        found, bounded in time instead; the workspace, the singularity and the joint limits are
        the task's), sent through the slew bound, not logged (samples.csv holds the run)."""
        s = self.s
        tau = step.tau
        speed_limit = self.safety.limits.joint_speed_rad_s if self.safety is not None else None
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            raise LoopStop(f"the controlled stop's torque is not finite {tau} at cycle {st.cycle}")
        hold = self._stopping
        if speed_limit is not None and hold is not None and hold.phase is not Phase.BRAKING:
            for joint, (w, bound) in enumerate(zip(step.qd, speed_limit, strict=True), 1):
                if not abs(w) <= bound:
                    raise LoopStop(
                        f"joint {joint} speed {w:.3g} rad/s beyond its limit {bound:g} rad/s "
                        f"during the controlled stop, at cycle {st.cycle}"
                    )
        self._send_torque(tau)
        t_out = self.clock()
        self.timing.lateness.add(lateness)
        self._late_rpdos(t_out, deadline, st.cycle)
        if t_out >= st.next_status:
            st.next_status = t_out + s.status_interval_s
            tel = self.telemetry
            if tel is not None:
                tel.update_status(state="stopping", tau=list(tau))

    def _send_torque(self, tau: tuple[float, float]) -> tuple[float, ...]:
        """`tau` through the slew bound to the drives; the torques as they travel."""
        if self.slew is not None:
            tau = self.slew(tau)
        commands, received = self.protocol.torque_frames(tau)
        names = self.protocol.command_names
        for i, msg in enumerate(commands):
            self._send(msg, names[i])
        return received

    def _late_rpdos(self, t_out: float, deadline: float, cycle: int) -> None:
        """RPDOs that left after the next deadline: a miss (real time)."""
        s = self.s
        if not s.lockstep and t_out > deadline + s.period_s:
            self.timing.deadline_misses += 1
            self._window_miss(cycle)

    def _last_status(self) -> None:
        """The last logged sample's figures in the service's last status: statuses go out every
        loop.status_interval_s of the loop's clock, so a lockstep run, far faster than that,
        would end saying the figures of its first cycle."""
        tel = self.telemetry
        row = self._stop_row or self._last_row
        if tel is None or row is None:
            return
        t, cycle, step, e_c, speed = row
        tel.update_status(cycle=cycle, t=t, e_c=e_c, speed=speed, tau=list(step.tau),
                          deadline_misses=self.timing.deadline_misses)  # fmt: skip

    def _log(self, t: float, cycle: int, step: ControlStep, e_c: float, speed: float) -> None:
        try:
            self.log.append(t, cycle, step, e_c, speed)
        except OSError as exc:
            raise LogFault(self.log.cannot_write(exc)) from None

    # --- the stop ----------------------------------------------------------------------------
    def _stop_send(self, msg: can.Message, what: str) -> bool:
        """One frame of the stop, best effort: a failure is noted, never raised; a send that
        blocked (the watchdog interrupted it) ends the stop, as the bus carries nothing."""
        if self._bus_blocked:
            return False
        self._signals.beat()
        try:
            self.bus.send(msg, self.s.send_timeout_s)
        except (can.CanError, OSError) as exc:
            self._stop_failures.append(f"{what}: {exc}")
            return False
        except Stalled as exc:
            self._stop_failures.append(f"{what}: {exc}")
            self._bus_blocked = True
            return False
        return True

    def _stop_commands(self, step: int) -> None:
        pr = self.protocol
        for i, name in enumerate(pr.command_names):
            msg = pr.stop_frames(step, i)
            if msg is not None:  # None: the step's frames are the cycle start (protocols.base)
                self._stop_send(msg, name)

    def shut_down(self) -> None:
        """The protocol's stop steps (CiA 402: zero torque and quick stop at once, then disable
        voltage): cycle by cycle, bounded, frame by frame (a send that fails does not keep the
        other drives from their stop). Never raises.

        A drive applies a command at the next cycle start, so the stop is carried by a few more
        cycles; they are not logged. (A protocol whose commands are its cycle start, MIT, has
        `stop_frames` return None: each step's frames are those cycle starts themselves.) A
        drive that does not answer does not hold the stop up.

        Which answers tell the drives' state now: an answer that still shows the state from
        before the stop, one the stop's first step does not accept as done, may be a lagging
        drive's answer to an earlier cycle start (a 3-bit echo repeats every 8), so it confirms
        nothing; from the first answer showing the stop taken on, a drive's answers are current
        (they come in order), and it is in `heard_after_stop`.
        Each step's wait ends at its bound whatever else the bus delivers meanwhile (a flood
        of error frames is read and counted, and does not end it sooner).
        """
        wait = self.s.shutdown_wait_s
        pr = self.protocol
        self._signals.watch_stop()
        self._start_t = None  # the stop's answers show the drives' state, never a sample
        before = dict(self.drive_words)
        busy_s = self.s.stop_busy_wait_s
        for step in range(pr.stop_steps):
            self._stop_commands(step)
            for _ in range(self.s.shutdown_cycles):
                if self._bus_blocked:
                    return
                start, tag = pr.start_cycle()
                self._sent_in[tag] = -1  # not a cycle: answers to it are never a second one
                # Every frame, each on its own (MIT's are one per drive: drive 1's failure must
                # not keep drive 2 from its stop); none out: the next cycle tries again.
                if self._assembled is not None:
                    self._assembled.drop_parts()
                if self._window is not None:
                    self._sent_wall = time.time()
                sent = [self._stop_send(m, f"{pr.start_name} of the stop") for m in start]
                if self._window is not None:
                    self._sent_done_wall = time.time()
                if not any(sent):
                    continue
                try:
                    now = self.clock()
                    until = now + busy_s
                    got = self._collect_some(tag, now + wait, stopping=True, busy_until=until)
                except (LoopStop, Stalled) as exc:
                    self._stop_failures.append(f"the stop's feedback: {exc}")
                    self._bus_blocked = isinstance(exc, Stalled)
                    break
                for d, fb in zip(self.drives, got, strict=True):
                    if fb is None:
                        continue
                    node = d.node_id
                    self.drive_words[node] = fb.word
                    # A state the stop's first step leaves (CiA 402: anything but OPERATION
                    # ENABLED) shows the drive off the run's torque, whatever it was before.
                    off = pr.stop_done(0, [fb.word])
                    if node in self.heard_after_stop or fb.word != before[node] or off:
                        self.heard_after_stop.add(node)
                        self._stop_words[node] = fb.word
                if None in got:
                    break
                if pr.stop_done(step, list(self.drive_words.values())):
                    break
                self._stop_commands(step)


def _category_why(ended: BaseException | None, category: int) -> str:
    """Why `ended` allows the stop category it does, for summary.json."""
    if ended is None:
        return "the run completed: the feedback is trusted"
    if isinstance(ended, DriveFault):
        return (
            "a drive's own fault: its torque is off by its own doing, the others are stopped "
            "under control on its readings"
        )
    if category == 1:
        return "the feedback is still trusted"
    if isinstance(ended, Stalled):
        return "the service stalled: nothing it sends is known to arrive in time"
    if isinstance(ended, LoopStop):
        return "the feedback, the drives or the bus cannot be trusted"
    return "an internal error: no law of this process is trusted"


def _describe_escalation(exc: BaseException, hold: ControlledStop) -> str:
    """Why a controlled stop became category 0, in its phase."""
    if isinstance(exc, Stalled):
        why = str(exc)
    elif isinstance(exc, KeyboardInterrupt):
        why = "a second signal (SIGTERM)" if isinstance(exc, Terminated) else "a second Ctrl-C"
    elif isinstance(exc, LoopStop | can.CanError | OSError):
        why = str(exc)
    else:
        why = f"internal error: {type(exc).__name__}: {exc}"
    return f"{why} (controlled stop {hold.phase.value}, {hold.elapsed_s:.2f} s in)"


class Wake(NamedTuple):
    """How a wait went: how long after the spin was meant to begin the sleep and `before_spin`
    were done (None: no sleep, the cycle's work ran past that time), and how long it spun."""

    late_s: float | None
    spun_s: float


def wait_until(
    clock: Clock,
    deadline: float,
    spin_s: float,
    before_spin: Callable[[], None] | None = None,
    sleep: Callable[[float], None] = time.sleep,
) -> Wake:
    """Sleep until `spin_s` before `deadline`, then spin on `clock`: a sleep alone wakes up to
    tens of microseconds late, a spin alone burns the core. `before_spin` runs between the two,
    in the spin's time. (`tools/bench_loop.py` runs it bare, for the machine's own floor.)"""
    begin = deadline - spin_s
    coarse = begin - clock()
    if coarse > 0.0:
        sleep(coarse)
    if before_spin is not None:
        before_spin()
    now = ready = clock()
    while now < deadline:
        now = clock()
    return Wake(ready - begin if coarse > 0.0 else None, now - ready)


def describe_ending(
    ended: BaseException | None, cycle: int | None = None
) -> tuple[str, str | None, BaseException | None]:
    """(outcome, one-line reason, the bug to show) for whatever ended a run: the cycles
    (`cycle`, the one in which it happened) or start-up (None). One table for both."""
    if ended is None:
        return "completed", None, None
    if isinstance(ended, LoopStop | Stalled | DriveError):
        return "stopped", str(ended), None
    if isinstance(ended, ArithmeticError) and cycle is not None:  # a singular J, the centre
        return "stopped", f"{ended} at cycle {cycle}", None
    if isinstance(ended, KeyboardInterrupt):
        reason = "terminated (SIGTERM)" if isinstance(ended, Terminated) else "interrupted"
        return "interrupted", reason, None
    if isinstance(ended, can.CanError | OSError) and cycle is None:  # the loop wraps its own
        return "stopped", f"CAN bus: {ended}", None
    during = "" if cycle is not None else " during start-up"
    return "error", f"internal error{during}: {type(ended).__name__}: {ended}", ended
