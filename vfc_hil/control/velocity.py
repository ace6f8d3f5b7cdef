"""Joint velocity from encoder counts: the paper's Euler difference, or an observer that does not
differentiate the counts alone.

The observer (`controller.velocity.estimator: observer`, docs/model.md) is a per-joint extended
state observer: position, velocity and an unknown acceleration, driven by the acceleration the
law commanded (the torque that acted, through the model) and corrected by the encoder position.
What the model explains reaches the estimate without lag; the rest (friction, model error) is
the unknown acceleration, followed at the observer's bandwidth. Plain floats: it runs every cycle.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .model import Vec2


@dataclass(frozen=True)
class VelocitySettings:
    """`controller.velocity`, for the observer."""

    bandwidth_rad_s: Vec2  # omega_o per joint: the error's three poles at exp(-omega_o T)
    delay_cycles: int  # the drives apply a torque this many cycles after it is computed
    # The velocity noise the counts' rounding may leave (rms, rad/s): a joint whose encoder
    # is too coarse for it at omega_o gets the highest bandwidth that keeps it; 0: omega_o.
    noise_rad_s: float = 0.0


def observer_gains(period_s: float, bandwidth_rad_s: float) -> tuple[float, float, float]:
    """L of x_k = F x_(k-1) + L (q_k - H F x_(k-1)) with the error's poles, the eigenvalues of
    (I - L H) F, all at exp(-omega_o T): the characteristic polynomial's coefficients are affine
    in L, so four evaluations give them and a 3x3 solve places them."""
    t = period_s
    f = np.array([[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    h = np.array([[1.0, 0.0, 0.0]])

    def coefficients(gain: np.ndarray) -> np.ndarray:
        return np.poly((np.eye(3) - gain.reshape(3, 1) @ h) @ f)[1:]

    base = coefficients(np.zeros(3))
    columns = [coefficients(np.eye(3)[i]) - base for i in range(3)]
    pole = math.exp(-bandwidth_rad_s * t)
    target = np.poly([pole, pole, pole])[1:]
    gain = np.linalg.solve(np.column_stack(columns), target - base)
    return float(gain[0]), float(gain[1]), float(gain[2])


def quantization_noise(period_s: float, bandwidth_rad_s: float, count_rad: float) -> float:
    """The rms velocity error the observer leaves from positions rounded to whole counts (a
    uniform error of a count's width, variance count^2 / 12, white): the steady state of
    P = A P A^T + L L^T R, A = (I - L H) F, solved as (I - A (x) A) vec P = vec Q."""
    t = period_s
    f = np.array([[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    gain = np.array(observer_gains(t, bandwidth_rad_s)).reshape(3, 1)
    a = (np.eye(3) - gain @ np.array([[1.0, 0.0, 0.0]])) @ f
    q = gain @ gain.T * (count_rad * count_rad / 12.0)
    p = np.linalg.solve(np.eye(9) - np.kron(a, a), q.reshape(9)).reshape(3, 3)
    return math.sqrt(float(p[1, 1]))


def bandwidth_for(period_s: float, cap_rad_s: float, count_rad: float, noise_rad_s: float) -> float:
    """The highest bandwidth up to `cap_rad_s` whose quantization noise stays within
    `noise_rad_s` (the noise grows with the bandwidth); the cap itself when it does, or when no
    noise bound is asked (0)."""
    if noise_rad_s <= 0.0 or quantization_noise(period_s, cap_rad_s, count_rad) <= noise_rad_s:
        return cap_rad_s
    low, high = 0.0, cap_rad_s
    for _ in range(BISECTIONS):
        mid = 0.5 * (low + high)
        if mid > 0.0 and quantization_noise(period_s, mid, count_rad) <= noise_rad_s:
            low = mid
        else:
            high = mid
    return max(low, MIN_BANDWIDTH_FRACTION * cap_rad_s)


BISECTIONS = 40  # the bandwidth to 1e-12 of the cap
MIN_BANDWIDTH_FRACTION = 0.01  # never below this fraction of the configured bandwidth


class VelocityObserver:
    """Per joint: q_hat, qd_hat, a_hat (the acceleration the model does not explain)."""

    def __init__(
        self, settings: VelocitySettings, period_s: float, count_rad: Vec2 = (0.0, 0.0)
    ) -> None:
        """`count_rad`: each joint's count in radians, for the noise bound (0: none)."""
        if settings.delay_cycles < 0:
            raise ValueError("the actuation delay is a whole number of cycles >= 0")
        for w in settings.bandwidth_rad_s:
            if not 0.0 < w * period_s < 1.0:
                raise ValueError("the observer's bandwidth times the period must be in (0, 1)")
        self.period_s = period_s
        noise = settings.noise_rad_s
        self.bandwidth_rad_s: Vec2 = (
            bandwidth_for(period_s, settings.bandwidth_rad_s[0], count_rad[0], noise)
            if count_rad[0] > 0.0
            else settings.bandwidth_rad_s[0],
            bandwidth_for(period_s, settings.bandwidth_rad_s[1], count_rad[1], noise)
            if count_rad[1] > 0.0
            else settings.bandwidth_rad_s[1],
        )
        self.gains = (
            observer_gains(period_s, self.bandwidth_rad_s[0]),
            observer_gains(period_s, self.bandwidth_rad_s[1]),
        )
        self.delay = settings.delay_cycles
        self.reset()

    def reset(self) -> None:
        self._x: list[list[float]] | None = None
        # The commanded accelerations not yet acting: delay + 1 of them, oldest first.
        self._pending: deque[Vec2] = deque([(0.0, 0.0)] * (self.delay + 1))

    def estimate(self, q: Vec2, dt: float) -> Vec2:
        """The velocity at this sample from its positions, dt after the previous one."""
        x = self._x
        if x is None:
            self._x = [[q[0], 0.0, 0.0], [q[1], 0.0, 0.0]]
            return (0.0, 0.0)
        acting = self._pending[0]
        out = []
        for j in range(2):
            p, v, a = x[j]
            acc = acting[j] + a
            p_pred = p + dt * v + 0.5 * dt * dt * acc
            v_pred = v + dt * acc
            r = q[j] - p_pred
            l1, l2, l3 = self.gains[j]
            # The gains are the period's; a longer interval (a lost sample) scales them as the
            # continuous observer's would.
            s = dt / self.period_s
            x[j] = [p_pred + l1 * r, v_pred + l2 * r / s, a + l3 * r / (s * s)]
            out.append(x[j][1])
        return (out[0], out[1])

    def commanded(self, acceleration: Vec2) -> None:
        """The joint acceleration this sample's torque asks of the model's arm."""
        self._pending.append(acceleration)
        self._pending.popleft()
