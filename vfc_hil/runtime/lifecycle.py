"""The drives' lifecycle, after ros2_control's hardware components: each step has one meaning,
and every way out of any of them ends in a defined state.

    configure   communication up: NMT reset, boot-up, SDO configuration, NMT start; the loop
                built from what the drives reported (rated torque, encoder resolution); the
                posture they report checked as the configured one was (`runtime.precheck`)
    activate    power up: shutdown -> switch on -> enable operation, over SDO; the service's
                heartbeat (a protocol's keepalive) from before the first enable, on a thread of
                its own (`runtime.heartbeat`), until the loop's first cycle sends its own
    cycles      the cyclic loop (`runtime.loop`), which runs the stop (zero torque and quick
                stop, then disable voltage) first on every way out of its cycles
    deactivate  NMT stop, once the cycles' stop is done
    on_error    the way out of configure or activate, whatever raised: every drive start-up
                touched is disabled (SDO) and NMT stopped, drive by drive, best effort; then
                start-up's heartbeat ends
"""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Callable
from typing import Any

import can

from .. import registry
from ..config import Config
from ..config.build import build_controller, build_field
from ..control.controllers import ControlStep
from ..control.model import ArmModel
from ..drives.session import DriveError, DriveInfo, StartupSession
from ..rundir.samples import SampleLog
from .heartbeat import StartupHeartbeat
from .loop import CyclicLoop, LoopResult, LoopSettings, Timing, describe_ending
from .precheck import check_task
from .realtime import realtime_settings
from .safety import SafetyLimits, SafetyMonitor, TorqueSlew, plausibility_from_config
from .signals import NotedSignal, Stalled
from .spin import SpinSettings
from .stopping import ControlledStop, StopSettings

MS_PER_S = 1e3
SHUTDOWN_CYCLES = 5  # cycles allowed for each step of the stop (quick stop, disable voltage)
DEG_PER_REV = 360.0
MEASURED_POSTURE = "the posture the drives report (position actual)"


class DriveLifecycle:
    """configure -> activate -> cycles -> deactivate, or on_error out of the first two."""

    def __init__(
        self,
        cfg: Config,
        bus: can.BusABC,
        log: SampleLog,
        lockstep: bool,
        signals: NotedSignal,
        warnings: list[str],
        status: Callable[[float, ControlStep, float, float], None] | None = None,
        telemetry: Any = None,
        arm: Any = None,
        events: Any = None,
    ) -> None:
        self.cfg = cfg
        self.bus = bus
        self.log = log
        self.lockstep = lockstep
        self.signals = signals
        self.warnings = warnings
        self.status = status
        self.telemetry = telemetry
        self.events = events  # the loop's (vfc_hil.runtime.loop.Events); None: the telemetry's
        self.arm = arm  # the embedded simulated arm, started with the communication
        self._plugin = registry.plugin(cfg.drives.protocol)
        self.master: StartupSession = self._plugin.session(cfg, bus, signals.check, _tell, lockstep)
        self.loop: CyclicLoop | None = None
        self.realtime: dict[str, Any] | None = None  # the process settings the cycles ran with
        # Each joint's torque as its drive is enabled: the model's gravity where the drives
        # report the arm to be (set by configure).
        self.hold_nm: tuple[float, float] = (0.0, 0.0)
        self._process = contextlib.ExitStack()  # the loop's process settings, from activate on
        self._heartbeat: StartupHeartbeat | None = None  # from before the enable to the loop

    def configure(self) -> None:
        cfg = self.cfg
        self.signals.watch_stalls(_startup_stall_s(cfg))
        self.master.connect()
        if self.arm is not None:
            self.arm.start()
        infos = self.master.configure()
        self.warnings.extend(self.master.warnings)
        self._check_posture(infos)
        self.loop = self._build_loop(infos)

    def _check_posture(self, infos: list[DriveInfo]) -> None:
        """A real arm starts where it was left, not at plant.initial_q_deg: the posture its
        drives report is checked before any of them is enabled (a refusal ends start-up, and
        on_error disables the drives)."""
        counts = self.master.positions()
        q1, q2 = (c * DEG_PER_REV / i.counts_per_rev for c, i in zip(counts, infos, strict=True))
        refusal = check_task(self.cfg, (q1, q2), MEASURED_POSTURE)
        if refusal is not None:
            raise DriveError(f"drives not enabled: {refusal.message}")
        self.hold_nm = ArmModel(self.cfg.arm.params).gravity(math.radians(q1), math.radians(q2))

    def activate(self) -> None:
        """The loop's process settings first (SCHED_FIFO, locked memory, the heap collected
        and frozen: tens of milliseconds), then the enable: between it and the first cycle
        nothing waits, since an arm that start-up enabled is held only by its hold torque."""
        self.realtime = self._process.enter_context(
            realtime_settings(self.cfg.loop, self.warnings, deadlines=not self.lockstep)
        )
        self._start_heartbeat()
        self.master.enable(self.hold_nm)
        self.signals.check()
        self.master.release_bus()  # from here the loop alone reads the bus

    def _start_heartbeat(self) -> None:
        """The service's heartbeat from here on, its first one before the enable's first frame:
        a drive's consumer arms at the first heartbeat it hears (CiA 301), so that a service
        that dies from now on leaves no drive enabled longer than the consumer's timeout. For a
        protocol with one only: ODrive's axes and MIT's actuators have none (their watchdog and
        CAN timeout are fed by the torque commands)."""
        loop = self.loop
        assert loop is not None, "activate before configure"
        protocol = loop.protocol
        msg = protocol.keepalive()
        if msg is None:
            return
        signals = self.signals
        self._heartbeat = StartupHeartbeat(
            self.bus, msg, protocol.keepalive_period_s, lambda: signals.last_beat,
            _startup_stall_s(self.cfg), self.master.send_lock, self.cfg.loop.send_timeout_s,
        )  # fmt: skip
        self._heartbeat.start()

    def _stop_heartbeat(self) -> None:
        """Start-up's heartbeat ends (none of it after this), what went wrong with it warned
        about; nothing here raises."""
        beat, self._heartbeat = self._heartbeat, None
        if beat is not None:
            beat.stop()
            self.warnings.extend(beat.describe())

    def cycles(self) -> LoopResult:
        """The cyclic loop; it never raises: its stop comes first on every way out. Start-up's
        heartbeat ends right before it, since the loop sends its own from its first cycle on.
        The process settings are undone once it stopped the drives."""
        loop = self.loop
        assert loop is not None, "cycles before configure"
        self._stop_heartbeat()
        try:
            return loop.run()
        except BaseException as exc:  # a bug loop.run let through: the stop all the same
            loop.shut_down()
            return LoopResult("error", f"internal error: {exc!r}", 0, loop.timing,
                              dict(loop.drive_words), error=exc)  # fmt: skip
        finally:
            self._restore_process()

    def _restore_process(self) -> None:
        try:
            self._process.close()
        except Exception as exc:  # the drives are stopped already; the run's result stands
            self.warnings.append(f"process settings not restored: {exc!r}")

    def deactivate(self, result: LoopResult) -> None:
        """NMT stop, drive by drive; not tried on a bus that blocked the stop already."""
        self.warnings.extend(f"stop: {failure}" for failure in result.stop_failures)
        if result.bus_blocked:
            self.warnings.append("NMT stop not sent: the CAN bus blocked")
        else:
            self.warnings.extend(self.master.deactivate())

    def on_error(self, exc: BaseException) -> LoopResult:
        """Every drive start-up touched disabled first; then start-up's heartbeat ends (the
        drives' consumers stop any that missed the disable); then what ended start-up,
        described."""
        self.signals.watch_stop()
        try:
            self.warnings.extend(self.master.disable_all())
        except Stalled as blocked:  # a send of it blocked: the bus carries nothing now
            self.warnings.append(f"disable not finished: {blocked}")
        self._stop_heartbeat()
        self.master.release_bus()
        self._restore_process()
        return _startup_result(exc)

    def _build_loop(self, infos: list[DriveInfo]) -> CyclicLoop:
        cfg = self.cfg
        field = build_field(cfg)
        counts = (infos[0].counts_per_rev, infos[1].counts_per_rev)
        steps = (infos[0].position_step, infos[1].position_step)
        controller = build_controller(cfg, field, counts_per_rev=counts, position_step=steps)
        lp = cfg.loop
        settings = LoopSettings(
            period_s=lp.period_s,
            cycles=cfg.cycles,
            lockstep=self.lockstep,
            feedback_timeout_s=lp.lockstep_timeout_s if self.lockstep else lp.feedback_timeout_s,
            spin_s=lp.spin_s,
            spin=_spin_settings(cfg) if lp.spin_adaptive else None,
            status_interval_s=lp.status_interval_s,
            shutdown_cycles=_shutdown_cycles(cfg),
            max_missed_cycles=lp.max_missed_cycles,
            heartbeat_timeout_s=(
                math.inf
                if not self._plugin.heartbeat
                else cfg.drives.heartbeat_timeout_ms / MS_PER_S
            ),
            max_malformed_cycles=lp.max_malformed_cycles,
            sync_send_tolerance_s=lp.sync_send_tolerance_s,
            min_sync_gap_s=lp.min_sync_gap_periods * lp.period_s,
            send_timeout_s=lp.send_timeout_s,
            max_gap_s=lp.max_gap_s,
            # Lockstep may wait lockstep_timeout_s for a TPDO, beating all the while.
            stall_s=lp.stall_timeout_s,
            max_error_frame_cycles=lp.max_error_frame_cycles,
            # A drive that does not answer the stop is not waited for as long as a lockstep
            # cycle may wait (a signal's stop ends within a second).
            **self._plugin.loop_settings(cfg, infos),
            shutdown_wait_s=(
                min(lp.lockstep_timeout_s, lp.stop_wait_s)
                if self.lockstep
                else max(lp.period_s, lp.feedback_timeout_s)
            ),
            # Real time too: a step's answers may queue behind a flood of other frames.
            stop_busy_wait_s=min(lp.lockstep_timeout_s, lp.stop_wait_s),
            **_miss_window(cfg),
        )
        protocol = self._plugin.cyclic(cfg, infos, settings, self.hold_nm)
        return CyclicLoop(
            self.bus, settings, controller, field, infos, self.log, status=self.status,
            telemetry=self.telemetry, safety=SafetyMonitor(SafetyLimits.from_config(cfg)),
            signals=self.signals, plausibility=plausibility_from_config(cfg, counts),
            slew=TorqueSlew(cfg.limits.torque_step_nm), protocol=protocol, events=self.events,
            hold=_hold_law(cfg, counts),
        )  # fmt: skip


def _hold_law(cfg: Config, counts_per_rev: tuple[float, float]) -> ControlledStop | None:
    """The controlled stop's law (`stop.controlled`), on the encoder scale the drives report."""
    if not cfg.stop.controlled:
        return None
    model = ArmModel(cfg.arm.params)
    return ControlledStop(model, StopSettings.from_config(cfg), counts_per_rev, cfg.loop.period_s)


def _miss_window(cfg: Config) -> dict[str, int]:
    """loop.miss_window_s and loop.max_miss_fraction, in cycles."""
    lp = cfg.loop
    window = max(1, round(lp.miss_window_s / lp.period_s))
    return {"miss_window_cycles": window, "max_window_misses": int(lp.max_miss_fraction * window)}


def _spin_settings(cfg: Config) -> SpinSettings:
    lp = cfg.loop
    return SpinSettings(
        max_s=lp.spin_s,
        adaptive=lp.spin_adaptive,
        min_s=lp.spin_min_s,
        quantile=lp.spin_quantile,
        margin=lp.spin_margin,
        window_cycles=lp.spin_window_cycles,
        narrow_s=lp.spin_narrow_s,
        period_s=lp.period_s,
    )


def _shutdown_cycles(cfg: Config) -> int:
    """Cycles each stop step may take to be confirmed, beyond the time its drives take to show
    the new state (an ODrive's next heartbeat); the zero torque goes out in the step's first
    cycle whatever the wait."""
    shown_s = registry.plugin(cfg.drives.protocol).stop_seen_after_s(cfg)
    return SHUTDOWN_CYCLES + math.ceil(shown_s / cfg.loop.period_s)


def _startup_stall_s(cfg: Config) -> float:
    """Start-up's stall bound: longer than this without a check of its is a blocked call (the
    signal watchdog interrupts it, and start-up's heartbeat falls silent): the protocol's
    longest call, and the loop's stall bound beyond it."""
    longest = registry.plugin(cfg.drives.protocol).longest_call_s(cfg)
    return longest + cfg.loop.stall_timeout_s


def _tell(message: str) -> None:
    print(f"vfc-hil: {message}", file=sys.stderr, flush=True)


def _startup_result(exc: BaseException) -> LoopResult:
    """What ended start-up, as the loop would describe it."""
    outcome, reason, error = describe_ending(exc)
    return LoopResult(outcome, reason, 0, Timing(), {}, error=error)
