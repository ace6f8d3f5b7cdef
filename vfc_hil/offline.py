"""The offline closed loop: controller and simulated plant stepped together, no bus, no clock.

Deterministic: the same configuration gives the same log, bit for bit. Each cycle k reads the
encoders at t = kT, steps the controller, hands the torque to the plant and advances it by T.
The torque is quantised as a CiA 402 drive receives it (per mille of its rated torque), and
the plant's actuation delay stands for the synchronous RPDO, so that `vfc-hil run --lockstep`
and this loop compute the same trajectory.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from firmware_sim.plant import plant_from_config

from .build import build_controller, build_field
from .config import Config
from .protocols.cia402 import permille_to_torque, torque_to_permille
from .samplelog import SampleLog

ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True)
class LoopOutcome:
    outcome: str  # "completed" | "stopped" | "interrupted"
    stop_reason: str | None
    cycles: int


def simulate(
    cfg: Config,
    log: SampleLog,
    progress: ProgressFn | None = None,
    progress_every: int = 0,
) -> LoopOutcome:
    """Run `cfg.cycles` cycles, appending every sample to `log`; stop safely on a math fault."""
    field = build_field(cfg)
    controller = build_controller(cfg, field)
    plant = plant_from_config(cfg)
    period = cfg.loop.period_s
    rated = cfg.drives.rated_torque_nm
    total = cfg.cycles
    k = 0
    try:
        for k in range(total):
            step = controller.step(plant.encoder_counts())
            tau = step.tau
            if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
                plant.command((0.0, 0.0))
                return LoopOutcome("stopped", f"non-finite torque {tau} at cycle {k}", k)
            # What a CiA 402 drive receives: per mille of its rated torque.
            tau = (
                permille_to_torque(torque_to_permille(tau[0], rated[0]), rated[0]),
                permille_to_torque(torque_to_permille(tau[1], rated[1]), rated[1]),
            )
            step = step._replace(tau=tau)
            plant.command(tau)
            plant.advance(period)
            x = step.x
            log.append(k * period, k, step, field.contour_error(x[0], x[1]), math.hypot(*step.xd))
            if progress is not None and progress_every and (k + 1) % progress_every == 0:
                progress(k + 1, total)
    except ArithmeticError as exc:  # a singular Jacobian, the field's centre, an overflow
        plant.command((0.0, 0.0))
        return LoopOutcome("stopped", f"{exc} at cycle {k}", k)
    except KeyboardInterrupt:
        return LoopOutcome("interrupted", "interrupted", k)
    return LoopOutcome("completed", None, total)
