"""The cyclic loop: the one place that owns time, sends SYNC and decides deadlines.

Each cycle: wait for the cycle's deadline (real time: sleep until shortly before it, then spin;
lockstep: none), send SYNC, collect every drive's TPDO within the feedback deadline, step the
controller on the encoder counts, send each drive its RPDO. The loop alone reads the bus while
it runs, so every frame (TPDO, EMCY, heartbeat) is seen in order by one thread.
"""

from __future__ import annotations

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
from .protocols import cia402 as p
from .samplelog import SampleLog


class Telemetry(Protocol):
    """What the loop needs of a telemetry publisher (vfc_hil.telemetry.publisher)."""

    stop_requested: threading.Event
    stop_reason: str | None

    def offer(self, row: tuple[float | int, ...]) -> None: ...

    def update_status(self, **fields: Any) -> None: ...


Clock = Callable[[], float]
StatusFn = Callable[[float, ControlStep, float, float], None]  # t, step, e_c, lateness_s

ENABLE = p.CONTROLWORD[p.Command.ENABLE_OPERATION]
QUICK_STOP = p.CONTROLWORD[p.Command.QUICK_STOP]
DISABLE_VOLTAGE = p.CONTROLWORD[p.Command.DISABLE_VOLTAGE]
ENABLED_MASK, ENABLED_VALUE = p.STATUSWORD_PATTERN[p.State.OPERATION_ENABLED]


class LoopStop(Exception):
    """A reason to leave the loop and stop the drives; the message is the one-line reason."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the loop's thread like Ctrl-C, so that both end in the same safe stop."""


class FeedbackMissing(LoopStop):
    """Not every TPDO of this cycle arrived by its deadline."""


@dataclass
class Timing:
    """Per-cycle figures, in seconds; summarised into summary.json's `timing`."""

    lateness: list[float] = field(default_factory=list)  # SYNC sent minus its deadline
    compute: list[float] = field(default_factory=list)  # last TPDO in to last RPDO out
    feedback: list[float] = field(default_factory=list)  # SYNC out to the last TPDO in
    deadline_misses: int = 0  # cycles without feedback in time, or whose RPDOs left late
    feedback_misses: int = 0  # cycles skipped for want of a TPDO within the deadline
    skipped_cycles: int = 0  # deadlines skipped after the loop itself overran whole periods
    loop_s: float = 0.0  # wall-clock time of the cyclic phase, first SYNC to last RPDO


@dataclass
class LoopResult:
    outcome: str  # completed | stopped | interrupted
    stop_reason: str | None
    cycles: int
    timing: Timing
    statuswords: dict[int, int]
    stopped_at: float | None = None  # the loop's clock when it decided to stop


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
    ) -> None:
        self.bus = bus
        self.s = settings
        self.controller = controller
        self.field = field
        self.drives = drives
        self.log = log
        self.clock = clock
        self.status = status
        self.telemetry = telemetry
        self.timing = Timing()
        self.statuswords: dict[int, int] = {d.node_id: 0 for d in drives}
        self._unwrap = [p.PositionUnwrapper() for _ in drives]
        self._tpdo_index = {p.TPDO1_BASE + d.node_id: i for i, d in enumerate(drives)}
        self._emcy_node = {p.EMCY_BASE + d.node_id: d.node_id for d in drives}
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
        got: list[tuple[int, int, int] | None] = [None] * len(self.drives)
        missing = len(self.drives)
        recv = self.bus.recv
        clock = self.clock
        while missing:
            left = until - clock()
            msg = recv(left if left > 0.0 else 0.0)
            if msg is None:
                if clock() >= until:
                    absent = [d.node_id for d, g in zip(self.drives, got, strict=True) if g is None]
                    names = ", ".join(str(n) for n in absent)
                    raise FeedbackMissing(f"no TPDO from drive {names} at cycle {cycle}")
                continue
            cob = msg.arbitration_id
            i = self._tpdo_index.get(cob)
            if i is not None:
                try:
                    frame = p.decode_tpdo(msg.data)
                except ValueError as exc:
                    raise LoopStop(f"drive {self.drives[i].node_id}: bad TPDO: {exc}") from None
                if got[i] is None:
                    missing -= 1
                got[i] = frame
            else:
                self._other_frame(cob, msg)
        return got  # type: ignore[return-value]

    def _drain(self) -> None:
        """Take what arrived since the last cycle: late TPDOs of a missed cycle are stale and
        dropped, EMCY and heartbeats are handled, so that every TPDO after SYNC is fresh."""
        recv = self.bus.recv
        while (msg := recv(0.0)) is not None:
            cob = msg.arbitration_id
            if cob not in self._tpdo_index:
                self._other_frame(cob, msg)

    def _other_frame(self, cob: int, msg: can.Message) -> None:
        """A frame other than a TPDO: an EMCY stops the run; anything else is ignored here."""
        node = self._emcy_node.get(cob)
        if node is not None:
            try:
                emcy = p.Emergency.decode(msg.data)
            except ValueError:
                raise LoopStop(f"drive {node}: malformed EMCY {msg.data.hex()}") from None
            if not emcy.is_reset:
                raise LoopStop(
                    f"drive {node}: EMCY 0x{emcy.error_code:04X} "
                    f"(error register 0x{emcy.error_register:02X})"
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
        try:
            return self._cycles(t0)
        finally:
            self.timing.loop_s = self.clock() - t0

    def _cycles(self, t0: float) -> LoopResult:
        s = self.s
        period = s.period_s
        clock = self.clock
        timing = self.timing
        rated = [d.rated_torque_nm for d in self.drives]
        field_error = self.field.contour_error
        next_heartbeat = 0.0
        next_status = 0.0
        missed = 0  # consecutive cycles without complete feedback from the drives
        gap = 1  # periods since the last sample the controller saw (lockstep)
        last_sample_sync: float | None = None  # real time: when that sample's SYNC left
        cycle = -1
        try:
            tel = self.telemetry
            while cycle + 1 < s.cycles:
                cycle += 1
                deadline = t0 + cycle * period
                self._drain()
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
                    self._wait_until(deadline)
                t_sync = clock()  # the SYNC leaves now: python-can's send time is not lateness
                self.bus.send(self._sync)
                if s.lockstep:
                    deadline = t_sync
                lateness = t_sync - deadline
                if t_sync >= next_heartbeat:
                    self.bus.send(self._heartbeat)
                    next_heartbeat = t_sync + s.heartbeat_period_s
                try:
                    frames = self._collect(cycle, deadline + s.feedback_timeout_s)
                except FeedbackMissing as miss:
                    # No RPDO goes out: each drive holds its last torque for this cycle.
                    missed += 1
                    gap += 1
                    timing.feedback_misses += 1
                    timing.deadline_misses += 1
                    timing.lateness.append(lateness)
                    if missed > s.max_missed_cycles:
                        raise LoopStop(f"{miss} ({missed} consecutive cycles)") from None
                    continue
                t_in = clock()
                counts = []
                for i, (sw, pos, _) in enumerate(frames):
                    self.statuswords[self.drives[i].node_id] = sw
                    if sw & ENABLED_MASK != ENABLED_VALUE:
                        state = p.decode_state(sw)
                        raise LoopStop(
                            f"drive {self.drives[i].node_id} left operation enabled: "
                            f"'{state.value}' (statusword 0x{sw:04X}) at cycle {cycle}"
                        )
                    counts.append(self._unwrap[i](pos))
                if s.lockstep or last_sample_sync is None:
                    periods: float = gap
                else:
                    periods = (t_sync - last_sample_sync) / period
                last_sample_sync = t_sync
                step = self.controller.step((counts[0], counts[1]), periods)
                missed = 0
                gap = 1
                tau = step.tau
                if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
                    raise LoopStop(f"non-finite torque {tau} at cycle {cycle}")
                permille = [p.torque_to_permille(tau[i], rated[i]) for i in range(len(rated))]
                self._send_rpdos(ENABLE, permille)
                t_out = clock()
                timing.lateness.append(lateness)
                timing.feedback.append(t_in - t_sync)
                timing.compute.append(t_out - t_in)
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
            stopped_at = clock()
            self.shut_down()
            return LoopResult(
                "stopped", str(stop), cycle, timing, dict(self.statuswords), stopped_at
            )
        except ArithmeticError as exc:  # a singular Jacobian, the field's centre
            self.shut_down()
            return LoopResult(
                "stopped", f"{exc} at cycle {cycle}", cycle, timing, dict(self.statuswords)
            )
        except KeyboardInterrupt as why:
            self.shut_down()
            reason = "terminated (SIGTERM)" if isinstance(why, Terminated) else "interrupted"
            return LoopResult("interrupted", reason, cycle, timing, dict(self.statuswords))
        self.shut_down()
        return LoopResult("completed", None, s.cycles, timing, dict(self.statuswords))

    def shut_down(self) -> None:
        """Zero torque and quick stop at once, then disable voltage: cycle by cycle, bounded.

        A synchronous RPDO acts at the next SYNC, so the stop is carried by a few more cycles;
        they are not logged. A drive that does not answer does not hold the stop up.
        """
        zero = [0] * len(self.drives)
        period = self.s.period_s
        for controlword in (QUICK_STOP, DISABLE_VOLTAGE):
            self._send_rpdos(controlword, zero)
            for _ in range(self.s.shutdown_cycles):
                self.bus.send(self._sync)
                try:
                    frames = self._collect(
                        -1, self.clock() + max(period, self.s.feedback_timeout_s)
                    )
                except LoopStop:
                    break
                for d, (sw, _, _) in zip(self.drives, frames, strict=True):
                    self.statuswords[d.node_id] = sw
                states = {p.decode_state(sw) for sw in self.statuswords.values()}
                if controlword == QUICK_STOP and p.State.OPERATION_ENABLED not in states:
                    break
                if states <= {p.State.SWITCH_ON_DISABLED, p.State.FAULT}:
                    break
                self._send_rpdos(controlword, zero)
