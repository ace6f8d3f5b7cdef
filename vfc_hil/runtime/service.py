"""`vfc-hil run`: the service over CAN, from opening the bus to the last NMT stop.

The bus, the telemetry, the CAN log and the embedded arm around the drives' lifecycle
(`vfc_hil.runtime.lifecycle`: configure, activate, cycles, deactivate, on_error), and always a
complete run directory behind.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import can

from ..config import Clock, Config, ConfigError
from ..config.relations import order_error
from ..control.controllers import ControlStep
from ..drives.buses import check_drives_reachable, in_process, no_socketcan_hint
from ..drives.inproc import INTERFACE, InProcessBus
from ..errors import UsageError
from ..rundir.atomic import DiskFault
from ..rundir.dbc import write_dbc
from ..rundir.layout import dbc_beside
from ..rundir.samples import SampleLog
from ..telemetry.events import EventLog, ending, running
from .histogram import DurationHistogram
from .lifecycle import DriveLifecycle
from .loop import Events, LoopResult, StopRecord, Timing
from .signals import signals_noted

if TYPE_CHECKING:
    from ..plant.rigid_body import TruthRecorder

US_PER_S = 1e6


class BusError(UsageError):
    """The CAN bus could not be opened; one line for the user."""


@dataclass
class RunOutcome:
    result: LoopResult
    warnings: list[str]
    telemetry: dict[str, Any] | None = None  # the publisher's counts, when it ran
    stop_reaction_s: float | None = None  # from a remote stop's arrival to the loop's decision
    realtime: dict[str, Any] | None = (
        None  # the process settings in force (vfc_hil.runtime.realtime)
    )
    # The embedded arm's time inside the service's sends (its drives answer there): the part of
    # the service's CPU that a real bus would not cost it.
    simulator_busy_s: float | None = None
    # What the service said (also over Zenoh), for events.jsonl: read once the run is over.
    events: EventLog = dataclasses.field(default_factory=EventLog)
    # The embedded arm's plant state at each cycle (lockstep), for truth.csv: read once the
    # run is over, as the arm kept it in memory meanwhile (no I/O on the loop's path).
    truth: TruthRecorder | None = None
    # The embedded arm's true tip speed at its most from the stop's decision to torque off.
    true_peak_tip_speed_mps: float | None = None
    disk_faults: list[DiskFault] = dataclasses.field(default_factory=list)  # the CAN log's


class TelemetryUnavailable(UsageError):
    """The Zenoh session could not be opened; one line for the user."""


@contextlib.contextmanager
def _telemetry(cfg: Config, events: EventLog) -> Iterator[Any]:
    """The publisher of vfc/<arm>/..., open for the whole run, or None when switched off; it
    hands `events` every event it is given, and the samples and statuses to the live ROS 2
    topics when `zenoh.ros2` has them."""
    if not cfg.zenoh.enabled:
        yield None
        return
    from ..rundir.rosmsgs import RosMessages
    from ..telemetry.publisher import TelemetryPublisher
    from ..telemetry.ros2 import Ros2Topics
    from ..telemetry.session import Keys, TelemetryError, ZenohSettings, close_quietly, open_session

    z = cfg.zenoh
    try:
        session = open_session(z.listen, z.connect, z.shared_memory, z.mode)
    except TelemetryError as exc:
        hint = (
            "is the router running there? or --set zenoh.enabled=false"
            if z.mode == "client"
            else "another vfc-hil running? use --zenoh-listen, or --set zenoh.enabled=false"
        )
        raise TelemetryUnavailable(f"{exc} ({hint})") from None
    ros2 = None
    try:
        fields = {f.name for f in dataclasses.fields(ZenohSettings)}
        settings = ZenohSettings(**{k: v for k, v in vars(z).items() if k in fields})
        keys = Keys(z.key_prefix, cfg.arm.name)
        ros2 = Ros2Topics(session, z.ros2, RosMessages()) if z.ros2.enabled else None
        publisher = TelemetryPublisher(session, keys, settings, history=events, ros2=ros2)
        publisher.update_status(state="starting", controller=cfg.controller.kind)
        publisher.start()
        try:
            yield publisher
        finally:
            publisher.close()
    finally:
        if ros2 is not None:
            ros2.close()
        close_quietly(session)


def check_can_config(cfg: Config) -> None:
    """What a run over CAN needs beyond what `simulate` does."""
    if cfg.plant.actuation_delay_cycles != 1:
        label, key = cfg.blame(["plant.actuation_delay_cycles"])
        raise ConfigError(
            label,
            key,
            f"must be 1 for a run over CAN, got {cfg.plant.actuation_delay_cycles}: the drives' "
            "own delay (a synchronous RPDO acts at the next SYNC); other delays are for simulate",
        )
    lp = cfg.loop
    if lp.clock == "realtime" and lp.feedback_timeout_s >= lp.period_s:
        # The feedback of a cycle must be in before the next SYNC goes out: a deadline beyond
        # the period would collect answers while the next cycle's are due.
        raise order_error(
            cfg, ("loop.feedback_timeout_s", f"{lp.feedback_timeout_s:g} s"),
            "must be shorter than", "must be longer than", ("loop.period_s", f"{lp.period_s:g} s"),
            ", or a late TPDO would pass for the next cycle's; lower the timeout with the period",
            because=("loop.clock",),
        )  # fmt: skip
    if lp.clock == "realtime" and lp.sync_send_tolerance_s > lp.feedback_timeout_s:
        # A SYNC whose send took the whole feedback wait would still give a sample: one whose
        # Euler interval is off by up to the period (at 2 kHz the default tolerance is a period).
        raise order_error(
            cfg, ("loop.sync_send_tolerance_s", f"{lp.sync_send_tolerance_s:g} s"),
            "must be at most", "must be at least",
            ("loop.feedback_timeout_s", f"{lp.feedback_timeout_s:g} s"),
            ": a SYNC that took so long to send is no cycle start to take a sample on; a fifth "
            "of loop.period_s keeps an Euler velocity within 20 %",
            because=("loop.clock",),
        )  # fmt: skip
    interface = cfg.bus.get("interface")
    if cfg.simulator.embedded and not in_process(cfg.bus):
        label, i, key = cfg.origins.blame(["simulator.embedded", "bus.interface"])
        bus = f"an in-process bus (bus.interface: {INTERFACE}, or virtual)"
        if i == 1:
            message = f"{interface!r} is not {bus}, which the embedded simulated arm needs "
            message += "(simulator.embedded)"
        else:
            message = f"the embedded simulated arm needs {bus}, not {interface!r}"
        raise ConfigError(
            label, key, f"{message}; run `firmware-sim --config FILE` beside the service"
        )
    check_drives_reachable(cfg)


def open_bus(cfg: Config) -> can.BusABC:
    try:
        return can.Bus(**cfg.bus)
    except (can.CanError, OSError, ValueError, TypeError, ImportError) as exc:
        desc = ", ".join(f"{k}={v}" for k, v in cfg.bus.items())
        hint = no_socketcan_hint(exc)
        unregistered = INTERFACE not in can.interfaces.BACKENDS
        if not hint and cfg.bus.get("interface") == INTERFACE and unregistered:
            hint = (
                f"; {INTERFACE} is vfc-hil's own interface, which python-can finds in the "
                "installed package's metadata: install it (pip install -e ., as make does)"
            )
        raise BusError(f"cannot open CAN bus ({desc}): {exc}{hint}") from None


class _LogWriting:
    """The CAN log's listener: a write the disk refuses is kept, for the run's one line, and
    the log ends there; raised on the Notifier's thread it would be python-can's traceback."""

    def __init__(self, writer: can.Listener) -> None:
        self.writer = writer
        self.refused: OSError | None = None

    def __call__(self, msg: can.Message) -> None:
        if self.refused is None:
            try:
                self.writer.on_message_received(msg)
            except OSError as exc:
                self.refused = exc


@contextlib.contextmanager
def _can_logger(
    cfg: Config, path: Path | None, warnings: list[str], faults: list[DiskFault]
) -> Iterator[None]:
    """Record every frame on the bus from a bus instance of its own, off the loop's thread, its
    DBC beside it (`vfc_hil.rundir.dbc`); a write the disk refuses ends the log and is put in
    `faults` (the run goes on: the drives do not need it)."""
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
    try:
        write_dbc(cfg, dbc_beside(path))
    except DiskFault as fault:  # nothing has run: the run cannot start, as without its log
        writer.stop()
        bus.shutdown()
        raise BusError(f"cannot write the CAN log's DBC {fault.path}: {fault.reason}") from None
    # Not the writer itself: Notifier.stop() would close a listener that has `stop`, before
    # what its thread had not taken yet is written.
    writing = _LogWriting(writer)
    notifier = can.Notifier(bus, [writing])
    try:
        yield
    finally:
        notifier.stop()
        # A lockstep loop that never waits leaves the log's thread little time: the rest is here.
        try:
            while (msg := bus.recv(0.0)) is not None:
                writing(msg)
        except (OSError, ValueError) as exc:
            warnings.append(f"the CAN log {path} is incomplete: {exc}")
        try:
            writer.stop()  # the last buffered lines are written here
        except OSError as exc:
            writing.refused = writing.refused or exc
        if writing.refused is not None:
            faults.append(DiskFault(path, writing.refused))
        bus.shutdown()


@contextlib.contextmanager
def _embedded_arm(cfg: Config, lockstep: bool) -> Iterator[Any]:
    if not cfg.simulator.embedded:
        yield None
        return
    from ..drives.simulators import simulated_arm

    clock: Clock = "lockstep" if lockstep else "realtime"
    bus = open_bus(cfg)
    # On our in-process bus the arm answers inside the sender's send; on python-can's virtual
    # bus it has a receive thread (slower: docs/performance.md).
    arm = simulated_arm(cfg.drives.protocol, cfg.source)(
        cfg, bus, clock, inline=isinstance(bus, InProcessBus)
    )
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
    """The drives' lifecycle (`vfc_hil.runtime.lifecycle`) inside the bus, the telemetry, the CAN
    log and the embedded arm. Whatever goes wrong at any step, the drives the service touched are
    stopped before anything else, and the outcome says what it was."""
    warnings: list[str] = []
    disk_faults: list[DiskFault] = []
    events = EventLog()
    bus = open_bus(cfg)
    try:
        with (
            _telemetry(cfg, events) as telemetry,
            _can_logger(cfg, can_log, warnings, disk_faults),
            _embedded_arm(cfg, lockstep) as arm,
            signals_noted() as signals,  # from here to the stop, raised only where it is safe
        ):
            # Published and kept (the publisher keeps what it is given), or kept alone.
            say: Events = events if telemetry is None else telemetry
            say.event("state", "starting: drives being configured")
            drives = DriveLifecycle(cfg, bus, log, lockstep, signals, warnings, status=status,
                                    telemetry=telemetry, arm=arm, events=say)  # fmt: skip
            try:
                drives.configure()
                drives.activate()
                # Inside: the drives are enabled, and until the loop runs, start-up stops them.
                say.event(*running(cfg.controller.kind), t=0.0, cycle=0)
            except BaseException as exc:  # every way out of start-up, a bug's too
                result = drives.on_error(exc)
                kind = "stop" if result.outcome == "interrupted" else "fault"
                say.event(kind, f"{result.stop_reason} during start-up", cycle=0)
                if telemetry is not None:  # the outcome; no drive's state is known after it
                    telemetry.final_status(result, cfg.drives.node_ids)
                truth = None if arm is None else arm.truth
                return RunOutcome(result, warnings, None, events=events, truth=truth,
                                  disk_faults=disk_faults)  # fmt: skip
            result = drives.cycles()  # never raises: the stop comes first on every way out
            drives.deactivate(result)
            true_peak = _true_peak(arm, result)
            reaction = None
            requested = None if telemetry is None else telemetry.stop_requested_at
            if requested is not None and result.stopped_at is not None:
                reaction = result.stopped_at - requested
            kind, message = ending(result.outcome, result.stop_reason)
            cycle = result.cycles if result.stop_cycle is None else result.stop_cycle
            say.event(kind, message, t=result.stop_t, cycle=cycle)
            if telemetry is not None:  # the outcome, and the drives as the stop left them
                telemetry.final_status(result)
    finally:
        with contextlib.suppress(can.CanError, OSError):
            bus.shutdown()
    # Read after the publisher closed: its last batches are out and counted.
    busy = None if arm is None else arm.busy_s  # None: the arm has a thread of its own
    truth = None if arm is None else arm.truth
    return RunOutcome(
        result, warnings, _telemetry_stats(telemetry), reaction, drives.realtime, busy, events,
        truth, true_peak, disk_faults,
    )  # fmt: skip


def _true_peak(arm: Any, result: LoopResult) -> float | None:
    """The embedded arm's true peak tip speed over the stop (None: no embedded arm, or one that
    keeps no tip speeds)."""
    plant = getattr(arm, "plant", None)
    stop = result.stop
    if plant is None or stop is None:
        return None
    peak: float | None = plant.peak_tip_speed(stop.decided_wall, stop.torque_off_wall)
    return peak


def _telemetry_stats(telemetry: Any) -> dict[str, Any] | None:
    return None if telemetry is None else dict(telemetry.stats)


def stop_summary(stop: StopRecord | None, true_peak_mps: float | None) -> dict[str, Any] | None:
    """summary.json's `stop`: its IEC 60204-1 category and why, the time from the decision to
    torque off, the tip's peak speed over it (measured; the simulated arm's true one)."""
    if stop is None:
        return None
    return {
        "category": stop.category,
        "why": stop.why,
        "escalated": stop.escalated,
        "phase": stop.phase,
        "final_q_deg": stop.final_q_deg,
        "duration_s": stop.duration_s,
        "deadline_misses": stop.deadline_misses,
        "peak_tip_speed_mps": stop.peak_tip_speed_mps,
        "true_peak_tip_speed_mps": true_peak_mps,
    }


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
        "ambiguous_answers": timing.ambiguous_answers,
        "skipped_cycles": timing.skipped_cycles,
        "loop_s": timing.loop_s,
        "cpu_s": timing.cpu_s,
        "thread_cpu_s": timing.thread_cpu_s,
        "spun_s": timing.spun_s,
        "spin_us": None if timing.spin_s is None else timing.spin_s * US_PER_S,
        "spin_widened": timing.spin_widened,
        "compute_us": {"p50": pct(timing.compute, 0.5), "p99": pct(timing.compute, 0.99)},
        "feedback_us": {
            "p50": pct(timing.feedback, 0.5),
            "p99": pct(timing.feedback, 0.99),
            "max": most(timing.feedback),
        },
    }
