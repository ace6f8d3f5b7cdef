"""The cyclic loop: the one place that owns time, sends SYNC and decides deadlines.

Each cycle: wait for the cycle's deadline (real time: sleep until shortly before it, then spin;
lockstep: none), send SYNC, collect every drive's TPDO within the feedback deadline, step the
controller on the encoder counts, check the step against the safety limits, send each drive its
RPDO. The loop alone reads the bus while it runs, so every frame (TPDO, EMCY, heartbeat) is seen
in order by one thread. Every way out of the cycles ends in `shut_down`: zero torque and quick
stop at once, then disable voltage.

Faults and what they become: missing TPDOs are tolerated for `max_missed_cycles` consecutive
cycles (counted, the drives hold their last torque), then stop the run; a malformed frame from a
drive is counted and ignored (a malformed TPDO counts as a missing one), and stops the run when
malformed frames keep coming for more than `max_malformed_cycles` consecutive cycles; a frame
from any other node is counted and ignored. An EMCY, a drive heartbeat silent for longer than
its timeout or reporting another NMT state, a statusword outside OPERATION ENABLED, a breach of
the safety limits, a remote stop, SIGINT and SIGTERM stop the run at once (a signal at the start
of the next cycle: it is noted, never raised inside a send, see `vfc_hil.signals`).
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import can

from .controllers import Controller, ControlStep
from .drive_master import DriveInfo
from .fields import VelocityField
from .frames import frame
from .histogram import DurationHistogram
from .protocols import cia402 as p
from .safety import SafetyMonitor
from .samplelog import SampleLog
from .signals import NotedSignal, Terminated, signals_noted


class Telemetry(Protocol):
    """What the loop needs of a telemetry publisher (vfc_hil.telemetry.publisher)."""

    stop_requested: threading.Event
    stop_reason: str | None

    def offer(self, row: tuple[float | int, ...]) -> None: ...

    def update_status(self, **fields: Any) -> None: ...

    def event(
        self, kind: str, message: str, t: float | None = None, cycle: int | None = None
    ) -> None: ...


Clock = Callable[[], float]
StatusFn = Callable[[float, ControlStep, float, float], None]  # t, step, e_c, lateness_s

ENABLE = p.CONTROLWORD[p.Command.ENABLE_OPERATION]
QUICK_STOP = p.CONTROLWORD[p.Command.QUICK_STOP]
DISABLE_VOLTAGE = p.CONTROLWORD[p.Command.DISABLE_VOLTAGE]
ENABLED_MASK, ENABLED_VALUE = p.STATUSWORD_PATTERN[p.State.OPERATION_ENABLED]


class LoopStop(Exception):
    """A reason to leave the loop and stop the drives; the message is the one-line reason."""


class FeedbackMissing(LoopStop):
    """Not every TPDO of this cycle arrived by its deadline."""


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
    resync_cycles: int = 0  # first cycles after a feedback miss: no sample taken (see _cycles)
    skipped_cycles: int = 0  # deadlines skipped after the loop itself overran whole periods
    loop_s: float = 0.0  # wall-clock time of the cyclic phase, first SYNC to last RPDO


@dataclass
class FrameCounts:
    """Frames the loop did not act on; summarised into summary.json's `frames`."""

    malformed: int = 0  # from a drive's COB-ID, but of the wrong length or content: ignored
    unexpected: int = 0  # from any other COB-ID (another node on the bus): ignored
    error_frames: int = 0  # CAN error frames the interface delivered


@dataclass
class LoopResult:
    outcome: str  # completed | stopped | interrupted
    stop_reason: str | None
    cycles: int
    timing: Timing
    statuswords: dict[int, int]
    stopped_at: float | None = None  # the loop's clock when it decided to stop
    stop_cycle: int | None = None  # the cycle in which the stop was decided
    stop_t: float | None = None  # that cycle's time in the log's time base (s from the start)
    frames: FrameCounts = field(default_factory=FrameCounts)
    heard_after_stop: frozenset[int] = frozenset()  # drives that answered the stop's SYNCs


@dataclass(frozen=True)
class LoopSettings:
    period_s: float
    cycles: int
    lockstep: bool
    feedback_timeout_s: float
    spin_s: float
    master_node_id: int
    heartbeat_period_s: float
    status_interval_s: float
    shutdown_cycles: int
    max_missed_cycles: int
    heartbeat_timeout_s: float  # a drive's heartbeat silent this long stops the run
    max_malformed_cycles: int
    sync_send_tolerance_s: float = math.inf  # real time: see `_cycles`
    min_sync_gap_s: float = 0.0  # real time: a deadline nearer the last SYNC is skipped


class CyclicLoop:
    """SYNC -> TPDOs -> controller -> RPDOs, for the drives described by `drives`."""

    def __init__(
        self,
        bus: can.BusABC,
        settings: LoopSettings,
        controller: Controller,
        field: VelocityField,
        drives: list[DriveInfo],
        log: SampleLog,
        clock: Clock = time.perf_counter,
        status: StatusFn | None = None,
        telemetry: Telemetry | None = None,
        safety: SafetyMonitor | None = None,
        signals: NotedSignal | None = None,
    ) -> None:
        self.bus = bus
        self.signals = signals  # noted by the caller (the service's, from start-up on) or by run
        self.s = settings
        self.controller = controller
        self.field = field
        self.drives = drives
        self.log = log
        self.clock = clock
        self.status = status
        self.telemetry = telemetry
        self.safety = safety
        self.timing = Timing()
        self.frames = FrameCounts()
        self.statuswords: dict[int, int] = {d.node_id: 0 for d in drives}
        self._unwrap = [p.PositionUnwrapper() for _ in drives]
        self._tpdo_index = {p.TPDO1_BASE + d.node_id: i for i, d in enumerate(drives)}
        self._emcy_node = {p.EMCY_BASE + d.node_id: d.node_id for d in drives}
        self._heartbeat_node = {p.HEARTBEAT_BASE + d.node_id: d.node_id for d in drives}
        self._heartbeat_seen: dict[int, float] = {}  # node id -> the loop's clock at its last one
        self._malformed_seen = False  # a malformed frame arrived in this cycle
        self.heard_after_stop: set[int] = set()  # drives whose TPDO came during shut_down
        self._next_heartbeat = 0.0  # the loop's clock when its own heartbeat is next due
        self._sync = frame(p.SYNC_ID)
        self._heartbeat = frame(
            p.HEARTBEAT_BASE + settings.master_node_id, p.encode_heartbeat(p.NmtState.OPERATIONAL)
        )
        self._rpdo = [frame(p.RPDO1_BASE + d.node_id, bytes(4)) for d in drives]

    # --- one cycle's pieces ------------------------------------------------------------------
    def _wait_until(self, deadline: float) -> None:
        clock = self.clock
        coarse = deadline - self.s.spin_s - clock()
        if coarse > 0.0:
            time.sleep(coarse)
        while clock() < deadline:
            pass

    def _collect(self, cycle: int, until: float) -> list[tuple[int, int, int]]:
        """Every drive's TPDO of this cycle (statusword, position, torque), or LoopStop."""
        got = self._collect_some(until)
        if None in got:
            absent = [d.node_id for d, g in zip(self.drives, got, strict=True) if g is None]
            names = ", ".join(str(n) for n in absent)
            raise FeedbackMissing(f"no TPDO from drive {names} at cycle {cycle}")
        return got  # type: ignore[return-value]

    def _collect_some(
        self, until: float, stopping: bool = False
    ) -> list[tuple[int, int, int] | None]:
        """The TPDOs that arrive by `until`, None for each drive whose did not. While stopping,
        another fault (an EMCY, a heartbeat) is already being handled: it does not cut the
        wait short, or the healthy drives' stop would go unconfirmed."""
        got: list[tuple[int, int, int] | None] = [None] * len(self.drives)
        missing = len(self.drives)
        recv = self.bus.recv
        clock = self.clock
        while missing:
            now = clock()
            if now >= self._next_heartbeat:
                self._beat(now)
            # The wait stops for the heartbeat: a long one (lockstep) must not silence it, or
            # the drives' consumers would take a patient master for a dead one.
            wait = min(until, self._next_heartbeat) - now
            msg = recv(wait if wait > 0.0 else 0.0)
            if msg is None:
                if clock() >= until:
                    return got
                continue
            cob = msg.arbitration_id
            i = self._tpdo_index.get(cob)
            if i is not None:
                try:
                    tpdo = p.decode_tpdo(msg.data)
                except ValueError:
                    self.frames.malformed += 1  # as if it had not come
                    self._malformed_seen = True
                    continue
                if got[i] is None:
                    missing -= 1
                got[i] = tpdo
            elif stopping:
                with contextlib.suppress(LoopStop):
                    self._other_frame(cob, msg)
            else:
                self._other_frame(cob, msg)
        return got

    def _beat(self, now: float) -> None:
        """The service's heartbeat, every heartbeat_period_s while the loop runs or waits."""
        self.bus.send(self._heartbeat)
        self._next_heartbeat = now + self.s.heartbeat_period_s

    def _drain(self) -> None:
        """Take what arrived since the last cycle: late TPDOs of a missed cycle are stale and
        dropped, EMCY and heartbeats are handled. (A TPDO later than the next SYNC could not be
        told from a fresh one: drives answer within their synchronous window, and the cycle
        after a miss gives no sample.)"""
        recv = self.bus.recv
        while (msg := recv(0.0)) is not None:
            cob = msg.arbitration_id
            if cob not in self._tpdo_index:
                self._other_frame(cob, msg)

    def _other_frame(self, cob: int, msg: can.Message) -> None:
        """A frame other than a TPDO: an EMCY stops the run, a heartbeat is noted (or stops the
        run if the drive left OPERATIONAL); anything else is counted and ignored."""
        node = self._heartbeat_node.get(cob)
        if node is not None:
            try:
                state = p.decode_heartbeat(msg.data)
            except ValueError:
                self.frames.malformed += 1
                self._malformed_seen = True
                return
            if state is not p.NmtState.OPERATIONAL:
                raise LoopStop(f"drive {node}: its heartbeat reports NMT {state.name}")
            self._heartbeat_seen[node] = self.clock()
            return
        node = self._emcy_node.get(cob)
        if node is None:
            if msg.is_error_frame:
                self.frames.error_frames += 1
            else:
                self.frames.unexpected += 1
            return
        try:
            emcy = p.Emergency.decode(msg.data)
        except ValueError:
            self.frames.malformed += 1
            self._malformed_seen = True
            return
        if not emcy.is_reset:
            raise LoopStop(
                f"drive {node}: EMCY 0x{emcy.error_code:04X} "
                f"(error register 0x{emcy.error_register:02X})"
            )

    def _check_heartbeats(self, now: float) -> None:
        timeout = self.s.heartbeat_timeout_s
        for node, seen in self._heartbeat_seen.items():
            if now - seen > timeout:
                raise LoopStop(
                    f"drive {node}: heartbeat lost (none for {(now - seen) * 1e3:.0f} ms, "
                    f"timeout {timeout * 1e3:.0f} ms)"
                )

    def _send_rpdos(self, controlword: int, torques_permille: list[int]) -> None:
        send = self.bus.send
        for msg, permille in zip(self._rpdo, torques_permille, strict=True):
            msg.data = bytearray(p.encode_rpdo(controlword, permille))
            send(msg)

    # --- the loop ----------------------------------------------------------------------------
    def run(self) -> LoopResult:
        """Run every cycle, then stop the drives, whatever ended the cycles."""
        t0 = self.clock()
        with contextlib.ExitStack() as stack:
            signals = self.signals or stack.enter_context(signals_noted())
            try:
                return self._cycles(t0, signals)
            finally:
                self.timing.loop_s = self.clock() - t0

    def _cycles(self, t0: float, signals: NotedSignal) -> LoopResult:
        s = self.s
        period = s.period_s
        clock = self.clock
        timing = self.timing
        rated = [d.rated_torque_nm for d in self.drives]
        field_error = self.field.contour_error
        next_status = 0.0
        missed = 0  # consecutive cycles without complete feedback from the drives
        after_miss = False  # the previous cycle's feedback was missing
        malformed = 0  # consecutive cycles in which a drive sent a malformed frame
        gap = 1  # periods since the last sample the controller saw (lockstep)
        last_sample_sync: float | None = None  # real time: when that sample's SYNC left
        last_sync: float | None = None  # real time: when the last SYNC left
        safety = self.safety
        self._heartbeat_seen = {d.node_id: t0 for d in self.drives}  # heard during start-up
        cycle = -1
        try:
            tel = self.telemetry
            while cycle + 1 < s.cycles:
                cycle += 1
                deadline = t0 + cycle * period
                self._drain()
                self._check_heartbeats(clock())
                if self._malformed_seen:
                    self._malformed_seen = False
                    malformed += 1
                    if malformed > s.max_malformed_cycles:
                        raise LoopStop(
                            f"malformed frames from the drives in {malformed} consecutive cycles "
                            f"({self.frames.malformed} in all)"
                        )
                else:
                    malformed = 0
                signals.check()
                if tel is not None and tel.stop_requested.is_set():
                    raise LoopStop(f"remote stop ({tel.stop_reason or 'vfc-hil stop'})")
                if not s.lockstep:
                    behind = int((clock() - deadline) // period)
                    if behind > 0:
                        # Overran by whole periods (the process or the machine stalled): skip
                        # those deadlines rather than send a burst of SYNCs whose feedback
                        # windows are already over. They are misses, and a gap in the log.
                        behind = min(behind, s.cycles - 1 - cycle)
                        timing.deadline_misses += behind
                        timing.skipped_cycles += behind
                        gap += behind
                        cycle += behind
                        deadline = t0 + cycle * period
                    if (
                        last_sync is not None
                        and deadline - last_sync < s.min_sync_gap_s
                        and cycle + 1 < s.cycles
                    ):
                        # The last SYNC left late, nearly on this deadline: skip it rather than
                        # send two SYNCs a fraction of a period apart, an interval too short
                        # for an Euler velocity that any timing error would not swamp.
                        timing.deadline_misses += 1
                        timing.skipped_cycles += 1
                        gap += 1
                        cycle += 1
                        deadline = t0 + cycle * period
                    self._wait_until(deadline)
                t_sync = clock()  # the SYNC leaves now: python-can's send time is not lateness
                self.bus.send(self._sync)
                last_sync = t_sync
                # The drives latch their encoders when the SYNC reaches the bus, somewhere in
                # this send. If it took long (the thread was preempted), that instant is not
                # known well enough for the Euler velocity over the SYNC interval: the sample
                # is dropped like a missing one, and the next one spans the gap. (A virtual bus
                # with the embedded arm answers inside the send: a slow answer costs it too.)
                uncertain = not s.lockstep and clock() - t_sync > s.sync_send_tolerance_s
                if s.lockstep:
                    deadline = t_sync
                lateness = t_sync - deadline
                if t_sync >= self._next_heartbeat:
                    self._beat(t_sync)
                try:
                    frames = self._collect(cycle, deadline + s.feedback_timeout_s)
                except FeedbackMissing as miss:
                    # No RPDO goes out: each drive holds its last torque for this cycle.
                    missed += 1
                    gap += 1
                    timing.feedback_misses += 1
                    timing.deadline_misses += 1
                    timing.lateness.add(lateness)
                    after_miss = True
                    if missed > s.max_missed_cycles:
                        raise LoopStop(f"{miss} ({missed} consecutive cycles)") from None
                    if missed == 1 and tel is not None:
                        tel.event("fault", f"tolerated: {miss}", cycle=cycle)
                    continue
                t_in = clock()
                counts = []
                for i, (sw, pos, _) in enumerate(frames):
                    self.statuswords[self.drives[i].node_id] = sw
                    if sw & ENABLED_MASK != ENABLED_VALUE:
                        state = _state(sw)
                        raise LoopStop(
                            f"drive {self.drives[i].node_id} left operation enabled: "
                            f"'{state.value if state else 'no CiA 402 state'}' "
                            f"(statusword 0x{sw:04X}) at cycle {cycle}"
                        )
                    counts.append(self._unwrap[i](pos))
                # A TPDO carries no cycle counter: after a miss, a late answer to the missed SYNC
                # that arrives after this one's passes for this cycle's, half a velocity now
                # and double the next. So the first cycle after a miss gives no sample either;
                # its stragglers are drained before the next SYNC.
                resync, after_miss = after_miss, False
                if resync:
                    # Feedback came, so the miss streak does not grow; the drives hold torque.
                    gap += 1
                    timing.resync_cycles += 1
                    timing.lateness.add(lateness)
                    continue
                if uncertain:
                    # Like a missing TPDO, without the lateness: the drives hold their torque.
                    missed += 1
                    gap += 1
                    timing.uncertain_syncs += 1
                    timing.lateness.add(lateness)
                    if missed > s.max_missed_cycles:
                        raise LoopStop(
                            f"SYNC of cycle {cycle} took too long to send, no sample "
                            f"({missed} consecutive cycles)"
                        )
                    continue
                if s.lockstep or last_sample_sync is None:
                    periods: float = gap
                else:
                    periods = (t_sync - last_sample_sync) / period
                last_sample_sync = t_sync
                step = self.controller.step((counts[0], counts[1]), periods)
                missed = 0
                gap = 1
                tau = step.tau
                breach = safety.check(step) if safety is not None else None
                if breach is not None or not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
                    # Logged with the torque that now goes out: none.
                    stopped = step._replace(tau=(0.0, 0.0))
                    t = cycle * period if s.lockstep else t_sync - t0
                    x = stopped.x
                    speed = math.hypot(step.xd[0], step.xd[1])
                    self.log.append(t, cycle, stopped, field_error(x[0], x[1]), speed)
                    raise LoopStop(f"{breach or f'non-finite torque {tau}'} at cycle {cycle}")
                permille = [p.torque_to_permille(tau[i], rated[i]) for i in range(len(rated))]
                self._send_rpdos(ENABLE, permille)
                t_out = clock()
                timing.lateness.add(lateness)
                timing.feedback.add(t_in - t_sync)
                timing.compute.add(t_out - t_in)
                if not s.lockstep and t_out > deadline + period:
                    timing.deadline_misses += 1
                sent = step._replace(
                    tau=(
                        p.permille_to_torque(permille[0], rated[0]),
                        p.permille_to_torque(permille[1], rated[1]),
                    )
                )
                t = cycle * period if s.lockstep else t_sync - t0
                e_c = field_error(step.x[0], step.x[1])
                speed = math.hypot(step.xd[0], step.xd[1])
                self.log.append(t, cycle, sent, e_c, speed)
                if tel is not None:
                    words = self.statuswords
                    tel.offer((t, cycle, *step.q, *step.qd, *step.x, *step.xd, *step.v, e_c,
                               speed, *sent.tau, lateness, *words.values()))  # fmt: skip
                if t_out >= next_status:
                    next_status = t_out + s.status_interval_s
                    if self.status is not None:
                        self.status(t, step, e_c, lateness)
                    if tel is not None:
                        tel.update_status(
                            state="running", cycle=cycle, t=t, e_c=e_c, speed=speed,
                            tau=list(sent.tau), deadline_misses=timing.deadline_misses,
                        )  # fmt: skip
        except LoopStop as stop:
            return self._stopped("stopped", str(stop), cycle, t0)
        except ArithmeticError as exc:  # a singular Jacobian, the field's centre
            return self._stopped("stopped", f"{exc} at cycle {cycle}", cycle, t0)
        except KeyboardInterrupt as why:
            reason = "terminated (SIGTERM)" if isinstance(why, Terminated) else "interrupted"
            return self._stopped("interrupted", reason, cycle, t0)
        self.shut_down()
        return LoopResult(
            "completed", None, s.cycles, timing, dict(self.statuswords), frames=self.frames,
            heard_after_stop=frozenset(self.heard_after_stop),
        )  # fmt: skip

    def _stopped(self, outcome: str, reason: str, cycle: int, t0: float) -> LoopResult:
        """Stop the drives first; then describe when the stop was decided."""
        stopped_at = self.clock()
        self.shut_down()
        cycle = max(cycle, 0)
        t = cycle * self.s.period_s if self.s.lockstep else stopped_at - t0
        return LoopResult(
            outcome, reason, cycle, self.timing, dict(self.statuswords), stopped_at, cycle, t,
            self.frames, frozenset(self.heard_after_stop),
        )  # fmt: skip

    def shut_down(self) -> None:
        """Zero torque and quick stop at once, then disable voltage: cycle by cycle, bounded.

        A synchronous RPDO acts at the next SYNC, so the stop is carried by a few more cycles;
        they are not logged. A drive that does not answer does not hold the stop up; the drives
        that did are in `heard_after_stop`, whose statuswords are then known to be current.
        """
        zero = [0] * len(self.drives)
        period = self.s.period_s
        for controlword in (QUICK_STOP, DISABLE_VOLTAGE):
            self._send_rpdos(controlword, zero)
            for _ in range(self.s.shutdown_cycles):
                self.bus.send(self._sync)
                until = self.clock() + max(period, self.s.feedback_timeout_s)
                got = self._collect_some(until, stopping=True)
                for d, tpdo in zip(self.drives, got, strict=True):
                    if tpdo is not None:
                        self.statuswords[d.node_id] = tpdo[0]
                        self.heard_after_stop.add(d.node_id)
                if None in got:
                    break
                states = {_state(sw) for sw in self.statuswords.values()}
                if controlword == QUICK_STOP and p.State.OPERATION_ENABLED not in states:
                    break
                if states <= {p.State.SWITCH_ON_DISABLED, p.State.FAULT}:
                    break
                self._send_rpdos(controlword, zero)


def _state(statusword: int) -> p.State | None:
    """The 402 state a statusword shows; None for a pattern that is none (a faulty drive's)."""
    try:
        return p.decode_state(statusword)
    except ValueError:
        return None
