"""The limits every sample is checked against before its torque may leave: pure, no bus, no clock.

A vertical direct-drive arm hurts when torque goes wrong, so each controller step is checked
before its torque is sent: a non-finite torque, a torque held at its saturation limit too long,
a posture near the kinematic singularity (|sin q2| small: det J = l1 l2 sin q2, so J^-1 and the
torques blow up), a joint angle or speed outside its range, the tip outside the workspace box.
The offline simulation and the loop over CAN use the same checks, so that they stop alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .config import Config
from .controllers import ControlStep

Range = tuple[float, float]


@dataclass(frozen=True)
class SafetyLimits:
    joint_rad: tuple[Range, Range]
    joint_speed_rad_s: tuple[float, float]
    workspace_m: tuple[Range, Range]
    min_abs_sin_q2: float
    max_saturated_cycles: int  # consecutive saturated samples tolerated; one more stops

    @classmethod
    def from_config(cls, cfg: Config) -> SafetyLimits:
        lim = cfg.limits
        j1, j2 = lim.joint_deg
        return cls(
            joint_rad=(
                (math.radians(j1[0]), math.radians(j1[1])),
                (math.radians(j2[0]), math.radians(j2[1])),
            ),
            joint_speed_rad_s=lim.joint_speed_rad_s,
            workspace_m=lim.workspace_m,
            min_abs_sin_q2=lim.min_abs_sin_q2,
            max_saturated_cycles=round(lim.saturated_s / cfg.loop.period_s),
        )


class SafetyMonitor:
    """Checks one step after another; holds the one piece of state, the saturation run."""

    def __init__(self, limits: SafetyLimits) -> None:
        self.limits = limits
        self.saturated_cycles = 0
        # The bounds flattened for the test every cycle makes (a few comparisons, no loops).
        (j1, j2), (x1, x2) = limits.joint_rad, limits.workspace_m
        self._bounds = (*j1, *j2, *limits.joint_speed_rad_s, *x1, *x2, limits.min_abs_sin_q2)

    def check(self, step: ControlStep) -> str | None:
        """The reason this step's torque must not be sent, or None."""
        q1lo, q1hi, q2lo, q2hi, w1, w2, x1lo, x1hi, x2lo, x2hi, sin_min = self._bounds
        q1, q2 = step.q
        qd1, qd2 = step.qd
        x1, x2 = step.x
        t1, t2 = step.tau
        # NaN fails every comparison, so any non-finite value takes the slow path too.
        if (
            q1lo <= q1 <= q1hi and q2lo <= q2 <= q2hi
            and -w1 <= qd1 <= w1 and -w2 <= qd2 <= w2
            and x1lo <= x1 <= x1hi and x2lo <= x2 <= x2hi
            and abs(math.sin(q2)) >= sin_min
            and math.isfinite(t1) and math.isfinite(t2)
            and not step.saturated
        ):  # fmt: skip
            self.saturated_cycles = 0
            return None
        return self._breach(step)

    def _breach(self, step: ControlStep) -> str | None:
        """Which limit the step breaches, worded for the user (or None: only saturated)."""
        lim = self.limits
        tau = step.tau
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            return f"non-finite torque ({tau[0]!r}, {tau[1]!r})"
        q2 = step.q[1]
        for joint, (angle, (low, high)) in enumerate(zip(step.q, lim.joint_rad, strict=True), 1):
            if not low <= angle <= high:
                return (
                    f"joint {joint} at {math.degrees(angle):.1f} deg, outside its limits "
                    f"[{math.degrees(low):g}, {math.degrees(high):g}] deg"
                )
        for joint, (speed, bound) in enumerate(zip(step.qd, lim.joint_speed_rad_s, strict=True), 1):
            if not abs(speed) <= bound:  # `not <=` also catches NaN
                return f"joint {joint} speed {speed:.3g} rad/s beyond its limit {bound:g} rad/s"
        if abs(math.sin(q2)) < lim.min_abs_sin_q2:
            return (
                f"near the singularity: |sin q2| = {abs(math.sin(q2)):.3g} below "
                f"{lim.min_abs_sin_q2:g} (q2 = {math.degrees(q2):.1f} deg)"
            )
        for axis, (pos, (low, high)) in enumerate(zip(step.x, lim.workspace_m, strict=True), 1):
            if not low <= pos <= high:
                return f"tip x{axis} = {pos:.3f} m outside the workspace [{low:g}, {high:g}] m"
        if step.saturated:
            self.saturated_cycles += 1
            if self.saturated_cycles > lim.max_saturated_cycles:
                return (
                    f"torque saturated for {self.saturated_cycles} consecutive cycles "
                    f"(tau = {tau[0]:.1f}, {tau[1]:.2f} N m)"
                )
        else:
            self.saturated_cycles = 0
        return None
