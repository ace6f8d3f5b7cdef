"""The offline closed loop: controller and simulated plant stepped together, no bus, no clock.

Deterministic: the same configuration gives the same log, bit for bit. Each cycle k reads the
encoders at t = kT, steps the controller, hands the torque to the plant and advances it by T.
The encoders are read and the torque is quantised as the drives of `drives.protocol` do it (its
plugin's `wire`: CiA 402, encoder increments and per mille of the rated torque; ODrive, motor
turns and motor torque as float32; MIT, the reply's 16-bit position unwrapped and the command's
12-bit torque), and the plant's actuation delay
stands for the drives applying a torque from the next cycle on (the synchronous RPDO; the
simulated ODrive holding it until the next request; the MIT command carrying it being the next
cycle's start), so that `vfc-hil run --lockstep` and this loop compute the same trajectory.
Until the first torque takes effect, the drives of a protocol that holds the arm at its enable
(its plugin's `hold_at_enable`) produce the torque start-up enabled them with: the model's
gravity at the posture they report, as the wire carries it (`vfc_hil.runtime.lifecycle`); the
others zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from .. import registry
from ..config import Config
from ..config.build import build_controller, build_field
from ..control.model import ArmModel
from ..drives.wire import Wire
from ..plant.rigid_body import ArmPlant, TruthRecorder, plant_from_config
from ..rundir.samples import SampleLog
from ..runtime.safety import SafetyLimits, SafetyMonitor, TorqueSlew

ProgressFn = Callable[[int, int], None]
DEG_PER_REV = 360.0


def wire(cfg: Config) -> Wire:
    """The drives of `cfg.drives.protocol`, as the offline loop sees them (its plugin's)."""
    wired: Wire = registry.plugin(cfg.drives.protocol).wire(cfg)
    return wired


def hold_torque(cfg: Config, plant: ArmPlant) -> tuple[float, float]:
    """The joint torques the drives produce from their enable on, as the lifecycle computes
    them from the posture they report (`DriveLifecycle._check_posture`) and the wire carries
    them."""
    drives = wire(cfg)  # its own position readers: the loop's start unwrapping afresh
    counts = drives.read(plant)
    q1, q2 = (c * DEG_PER_REV / n for c, n in zip(counts, drives.counts_per_rev, strict=True))
    hold = ArmModel(cfg.arm.params).gravity(math.radians(q1), math.radians(q2))
    received = drives.quantise(hold)
    return received[0], received[1]


@dataclass(frozen=True)
class LoopOutcome:
    outcome: str  # "completed" | "stopped" | "interrupted"
    stop_reason: str | None
    cycles: int
    stop_cycle: int | None = None  # the cycle whose sample stopped the run


def simulate(
    cfg: Config,
    log: SampleLog,
    progress: ProgressFn | None = None,
    progress_every: int = 0,
    truth: TruthRecorder | None = None,
) -> LoopOutcome:
    """Run `cfg.cycles` cycles, appending every sample to `log`; stop safely on a limit or a
    math fault, logging the sample that stopped it with the zero torque that was then applied.
    `truth` keeps the plant's state of every sample, the one its encoders were read from."""
    field = build_field(cfg)
    drives = wire(cfg)
    controller = build_controller(
        cfg, field, counts_per_rev=drives.counts_per_rev, position_step=drives.position_step
    )
    plant = plant_from_config(cfg)
    if registry.plugin(cfg.drives.protocol).hold_at_enable:
        plant.preload(hold_torque(cfg, plant))
    safety = SafetyMonitor(SafetyLimits.from_config(cfg))
    slew = TorqueSlew(cfg.limits.torque_step_nm)  # as the loop over CAN bounds it
    period = cfg.loop.period_s
    total = cfg.cycles
    k = 0
    try:
        for k in range(total):
            if truth is not None:
                truth.record(k, plant.state)
            step = controller.step(drives.read(plant))
            breach = safety.check(step)
            if breach is not None:
                plant.command((0.0, 0.0))
                step = step._replace(tau=(0.0, 0.0))
                x = step.x
                e_c = field.contour_error(x[0], x[1])
                log.append(k * period, k, step, e_c, math.hypot(*step.xd))
                return LoopOutcome("stopped", f"{breach} at cycle {k}", k, k)
            # What the drives receive (CiA 402: per mille of their rated torque).
            received = drives.quantise(slew(step.tau))
            tau = (received[0], received[1])
            step = step._replace(tau=tau)
            plant.command(tau)
            plant.advance(period)
            x = step.x
            log.append(k * period, k, step, field.contour_error(x[0], x[1]), math.hypot(*step.xd))
            if progress is not None and progress_every and (k + 1) % progress_every == 0:
                progress(k + 1, total)
    except ArithmeticError as exc:  # a singular Jacobian, the field's centre, an overflow
        plant.command((0.0, 0.0))
        return LoopOutcome("stopped", f"{exc} at cycle {k}", k, k)
    except OSError as exc:
        if log.failed is None:  # not the log's: not a full disk
            raise
        # The log's write (a full disk): what is on disk stays readable.
        return LoopOutcome("stopped", log.cannot_write(exc), k, k)
    except KeyboardInterrupt:
        return LoopOutcome("interrupted", "interrupted", k)
    return LoopOutcome("completed", None, total)
