"""`vfc-hil run`: the service over CAN, from opening the bus to the last NMT stop.

Configure (bus, drives over SDO/NMT), activate (enable), run the cyclic loop, deactivate
(quick stop, disable, NMT stop), and always leave a complete run directory behind.
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from .build import build_controller, build_field
from .config import Clock, Config, ConfigError
from .controllers import ControlStep
from .drive_master import DriveError, DriveMaster
from .histogram import DurationHistogram
from .loop import CyclicLoop, LoopResult, LoopSettings, Timing
from .realtime import realtime_settings
from .safety import SafetyLimits, SafetyMonitor, TorqueSlew, plausibility_from_config
from .samplelog import SampleLog
from .signals import NotedSignal, Stalled, Terminated, signals_noted

US_PER_S = 1e6
MS_PER_S = 1e3
STARTUP_STALL_SDO_TIMEOUTS = 3  # see run_over_can
SHUTDOWN_CYCLES = 5  # cycles allowed for each step of the stop (quick stop, disable voltage)


class BusError(Exception):
    """The CAN bus could not be opened; one line for the user."""


@dataclass
class RunOutcome:
    result: LoopResult
    warnings: list[str]
    telemetry: dict[str, Any] | None = None  # the publisher's counts, when it ran
    stop_reaction_s: float | None = None  # from a remote stop's arrival to the loop's decision


class TelemetryUnavailable(Exception):
    """The Zenoh session could not be opened; one line for the user."""


@contextlib.contextmanager
def _telemetry(cfg: Config) -> Iterator[Any]:
    """The publisher of vfc/<arm>/..., open for the whole run, or None when switched off."""
    if not cfg.zenoh.enabled:
        yield None
        return
    from .telemetry.publisher import TelemetryPublisher
    from .telemetry.session import Keys, TelemetryError, ZenohSettings, close_quietly, open_session

    z = cfg.zenoh
    try:
        session = open_session(z.listen, z.connect, z.shared_memory)
    except TelemetryError as exc:
        raise TelemetryUnavailable(
            f"{exc} (another vfc-hil running? use --zenoh-listen, or --set zenoh.enabled=false)"
        ) from None
    try:
        settings = ZenohSettings(**dataclasses.asdict(z))
        publisher = TelemetryPublisher(session, Keys(z.key_prefix, cfg.arm.name), settings)
        publisher.update_status(state="starting", controller=cfg.controller.kind)
        publisher.start()
        try:
            yield publisher
        finally:
            publisher.close()
    finally:
        close_quietly(session)


def check_can_config(cfg: Config, source: str) -> None:
    """What a run over CAN needs beyond what `simulate` does."""
    if cfg.plant.actuation_delay_cycles != 1:
        raise ConfigError(
            source,
            "plant.actuation_delay_cycles",
            "must be 1 for a run over CAN: a synchronous RPDO acts at the next SYNC",
        )
    lp = cfg.loop
    if lp.clock == "realtime" and lp.feedback_timeout_s >= lp.period_s:
        # A TPDO carries no cycle counter: one later than the next SYNC would pass for that
        # cycle's. A deadline inside the period lets the loop drain it as stale instead.
        raise ConfigError(
            source,
            "loop.feedback_timeout_s",
            f"({lp.feedback_timeout_s:g} s) must be shorter than loop.period_s "
            f"({lp.period_s:g} s), or a late TPDO would pass for the next cycle's; lower it "
            "with the period",
        )
    if cfg.simulator.embedded and cfg.bus.get("interface") != "virtual":
        raise ConfigError(
            source,
            "simulator.embedded",
            f"the embedded simulated arm needs bus.interface: virtual, not "
            f"{cfg.bus.get('interface')!r}; run `firmware-sim --config FILE` beside the service",
        )


def open_bus(cfg: Config) -> can.BusABC:
    try:
        return can.Bus(**cfg.bus)
    except (can.CanError, OSError, ValueError, TypeError, ImportError) as exc:
        desc = ", ".join(f"{k}={v}" for k, v in cfg.bus.items())
        raise BusError(f"cannot open CAN bus ({desc}): {exc}") from None


@contextlib.contextmanager
def _can_logger(cfg: Config, path: Path | None, warnings: list[str]) -> Iterator[None]:
    """Record every frame on the bus from a bus instance of its own, off the loop's thread."""
    if path is None:
        yield
        return
    try:
        writer = can.Logger(path)  # format from the suffix: .log is candump -L
    except (OSError, ValueError) as exc:
        why = getattr(exc, "strerror", None) or exc
        raise BusError(f"cannot write the CAN log {path}: {why}") from None
    try:
        bus = open_bus(cfg)
    except BusError:
        writer.stop()
        raise
    # The bound method, not the writer: Notifier.stop() would close a listener that has `stop`,
    # before what its thread had not taken yet is written.
    notifier = can.Notifier(bus, [writer.on_message_received])
    try:
        yield
    finally:
        notifier.stop()
        # A lockstep loop that never waits leaves the log's thread little time: the rest is here.
        try:
            while (msg := bus.recv(0.0)) is not None:
                writer.on_message_received(msg)
        except (OSError, ValueError) as exc:
            warnings.append(f"the CAN log {path} is incomplete: {exc}")
        writer.stop()
        bus.shutdown()


@contextlib.contextmanager
def _embedded_arm(cfg: Config, lockstep: bool) -> Iterator[Any]:
    if not cfg.simulator.embedded:
        yield None
        return
    from firmware_sim.node import SimulatedArm

    clock: Clock = "lockstep" if lockstep else "realtime"
    arm = SimulatedArm(cfg, open_bus(cfg), clock, inline=True)
    try:
        yield arm
    finally:
        arm.stop()


def run_over_can(
    cfg: Config,
    log: SampleLog,
    lockstep: bool,
    can_log: Path | None = None,
    status: Callable[[float, ControlStep, float, float], None] | None = None,
) -> RunOutcome:
    """Configure, activate, cycle, deactivate. Whatever goes wrong at any step, the drives the
    service touched are stopped before anything else, and the outcome says what it was."""
    warnings: list[str] = []
    bus = open_bus(cfg)
    try:
        with (
            _telemetry(cfg) as telemetry,
            _can_logger(cfg, can_log, warnings),
            _embedded_arm(cfg, lockstep) as arm,
            signals_noted() as signals,  # from here to the stop, raised only where it is safe
        ):
            if telemetry is not None:
                telemetry.event("state", "starting: drives being configured")
            master = DriveMaster(cfg, bus, interrupted=signals.check)
            # Start-up checks for signals between its steps; an SDO exchange, retried once,
            # takes up to two SDO timeouts. Longer without a check is a blocked call.
            signals.watch_stalls(STARTUP_STALL_SDO_TIMEOUTS * cfg.drives.sdo_timeout_s
                                 + cfg.loop.stall_timeout_s)  # fmt: skip
            try:
                master.connect()
                if arm is not None:
                    arm.start()
                loop = _configure_and_activate(cfg, master, bus, log, lockstep, status, telemetry,
                                               signals)  # fmt: skip
            except BaseException as exc:  # every way out of start-up, a bug's too
                # Every drive start-up touched is disabled first (best effort, drive by drive).
                signals.watch_stop()
                warnings.extend(master.disable_all())
                master.release_bus()
                result = _startup_result(exc)
                if telemetry is not None:
                    kind = "stop" if result.outcome == "interrupted" else "fault"
                    telemetry.event(kind, f"{result.stop_reason} during start-up", cycle=0)
                return RunOutcome(result, warnings, None)
            master.release_bus()
            if telemetry is not None:
                telemetry.event("state", f"running {cfg.controller.kind}", t=0.0, cycle=0)
            try:
                with realtime_settings(cfg.loop, warnings):
                    result = loop.run()  # never raises: its stop comes first on every way out
            except BaseException as exc:  # realtime_settings itself, around the loop
                loop.shut_down()
                result = LoopResult("error", f"internal error: {exc!r}", 0, loop.timing,
                                    dict(loop.statuswords), error=exc)  # fmt: skip
            warnings.extend(f"stop: {failure}" for failure in result.stop_failures)
            if result.bus_blocked:
                warnings.append("NMT stop not sent: the CAN bus blocked")
            else:
                warnings.extend(master.nmt_stop())
            reaction = None
            requested = None if telemetry is None else telemetry.stop_requested_at
            if requested is not None and result.stopped_at is not None:
                reaction = result.stopped_at - requested
            if telemetry is not None:
                kind = "state" if result.outcome == "completed" else "stop"
                cycle = result.cycles if result.stop_cycle is None else result.stop_cycle
                telemetry.event(
                    kind, result.stop_reason or "completed", t=result.stop_t, cycle=cycle
                )
                telemetry.update_status(state=result.outcome)
    finally:
        with contextlib.suppress(can.CanError, OSError):
            bus.shutdown()
    # Read after the publisher closed: its last batches are out and counted.
    return RunOutcome(result, warnings, _telemetry_stats(telemetry), reaction)


def _configure_and_activate(
    cfg: Config,
    master: DriveMaster,
    bus: can.BusABC,
    log: SampleLog,
    lockstep: bool,
    status: Callable[[float, ControlStep, float, float], None] | None,
    telemetry: Any,
    signals: NotedSignal,
) -> CyclicLoop:
    """Communication up (SDO/NMT), the loop built from what the drives reported, power up."""
    infos = master.configure()
    field = build_field(cfg)
    counts = (infos[0].counts_per_rev, infos[1].counts_per_rev)
    controller = build_controller(cfg, field, counts_per_rev=counts)
    lp = cfg.loop
    settings = LoopSettings(
        period_s=lp.period_s,
        cycles=cfg.cycles,
        lockstep=lockstep,
        feedback_timeout_s=lp.lockstep_timeout_s if lockstep else lp.feedback_timeout_s,
        spin_s=lp.spin_s,
        master_node_id=cfg.master.node_id,
        heartbeat_period_s=cfg.master.heartbeat_period_ms / MS_PER_S,
        status_interval_s=lp.status_interval_s,
        shutdown_cycles=SHUTDOWN_CYCLES,
        max_missed_cycles=lp.max_missed_cycles,
        heartbeat_timeout_s=cfg.drives.heartbeat_timeout_ms / MS_PER_S,
        max_malformed_cycles=lp.max_malformed_cycles,
        sync_send_tolerance_s=lp.sync_send_tolerance_s,
        min_sync_gap_s=lp.min_sync_gap_periods * lp.period_s,
        send_timeout_s=lp.send_timeout_s,
        max_gap_s=lp.max_gap_s,
        # Lockstep may wait lockstep_timeout_s for a TPDO, beating all the while.
        stall_s=lp.stall_timeout_s,
        max_error_frame_cycles=lp.max_error_frame_cycles,
        torque_actual_tolerance_permille=cfg.drives.torque_actual_tolerance_permille,
        # The stop's waits are real time's, in lockstep too: a drive that does not answer the
        # stop is not waited for as long as a lockstep cycle may wait.
        shutdown_wait_s=max(lp.period_s, lp.feedback_timeout_s),
    )
    loop = CyclicLoop(
        bus, settings, controller, field, infos, log, status=status, telemetry=telemetry,
        safety=SafetyMonitor(SafetyLimits.from_config(cfg)), signals=signals,
        plausibility=plausibility_from_config(cfg, counts),
        slew=TorqueSlew(cfg.limits.torque_step_nm),
    )  # fmt: skip
    master.enable()
    signals.check()
    return loop


def _startup_result(exc: BaseException) -> LoopResult:
    """What ended start-up, as the loop would describe it."""
    error = None
    if isinstance(exc, DriveError | Stalled):
        outcome, reason = "stopped", str(exc)
    elif isinstance(exc, KeyboardInterrupt):
        outcome = "interrupted"
        reason = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
    elif isinstance(exc, can.CanError | OSError):
        outcome, reason = "stopped", f"CAN bus: {exc}"
    else:
        outcome, error = "error", exc
        reason = f"internal error during start-up: {type(exc).__name__}: {exc}"
    return LoopResult(outcome, reason, 0, Timing(), {}, error=error)


def _telemetry_stats(telemetry: Any) -> dict[str, Any] | None:
    return None if telemetry is None else dict(telemetry.stats)


def timing_summary(timing: Timing) -> dict[str, Any]:
    def pct(values: DurationHistogram, q: float) -> float | None:
        v = values.quantile(q)
        return None if v is None else v * US_PER_S

    def most(values: DurationHistogram) -> float | None:
        return None if values.max is None else values.max * US_PER_S

    return {
        "lateness_us": {
            "p50": pct(timing.lateness, 0.5),
            "p99": pct(timing.lateness, 0.99),
            "max": most(timing.lateness),
        },
        "deadline_misses": timing.deadline_misses,
        "feedback_misses": timing.feedback_misses,
        "uncertain_syncs": timing.uncertain_syncs,
        "implausible_samples": timing.implausible_samples,
        "skipped_cycles": timing.skipped_cycles,
        "loop_s": timing.loop_s,
        "compute_us": {"p50": pct(timing.compute, 0.5), "p99": pct(timing.compute, 0.99)},
        "feedback_us": {
            "p50": pct(timing.feedback, 0.5),
            "p99": pct(timing.feedback, 0.99),
            "max": most(timing.feedback),
        },
    }


def status_line(t: float, step: ControlStep, e_c: float, lateness: float) -> None:
    speed = (step.xd[0] ** 2 + step.xd[1] ** 2) ** 0.5
    sys.stderr.write(
        f"\r  t {t:7.2f} s   e_C {e_c * 1e3:+8.3f} mm   speed {speed:.4f} m/s   "
        f"tau {step.tau[0]:+7.2f} {step.tau[1]:+6.2f} N m   lateness {lateness * US_PER_S:6.0f} us"
    )
    sys.stderr.flush()
