"""Friction compensation that is not told the Coulomb level: an adaptive law and an observer.

Both add a torque to what a velocity field controller computes (docs/model.md, Friction
compensation without Fc): `AdaptiveCoulomb` estimates each joint's Coulomb level and applies it
smoothly in the sign of the desired joint velocity (with `AdaptiveGravity` and `PositionLevels`
beside it: the gravity parameters' error, and the level's variation with the joint's position),
`MomentumObserver` estimates the torque the model leaves out (friction and model error) from the
generalized momentum, and feeds it back.
Plain floats, as the controllers: they run on the loop's path every cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .model import Mat2, Vec2, inv2


@dataclass(frozen=True)
class AdaptiveSettings:
    """The adaptive law's parameters (`controller.adaptive`), for the controller that runs."""

    gain: Vec2  # Gamma, per joint
    integral_weight: float  # c in the update's error (e + c * integral), 0 <= c < min eig Kv
    velocity_scale_rad_s: Vec2  # epsilon of the smooth sign tanh(qd_des / epsilon)
    max_nm: Vec2  # the projection's upper bound
    initial_nm: Vec2  # the estimate at start-up


@dataclass(frozen=True)
class GravitySettings:
    """The adaptive gravity correction's parameters (`controller.adaptive`)."""

    gain: Vec2  # Gamma_g, per parameter (th4, th5)
    max_nm: Vec2  # the projection's bound on |dth4_hat|, |dth5_hat|
    band_m: float  # adapts only while the tip is within this distance of the contour


@dataclass(frozen=True)
class ObserverSettings:
    """The momentum observer's parameters (`controller.observer`)."""

    bandwidth_rad_s: Vec2  # K_O: the estimate follows the disturbance with time constant 1/K_O
    delay_cycles: int  # the drives apply a torque this many cycles after it is computed


def _clamp(x: float, low: float, high: float) -> float:
    return low if x < low else high if x > high else x


def _minv_y(mass: Mat2, y: Vec2) -> Vec2:
    """M^-1 y: the adaptive updates' common factor (B^T (w' + c w), docs/model.md)."""
    mi = inv2(mass)
    return (mi[0] * y[0] + mi[1] * y[1], mi[2] * y[0] + mi[3] * y[1])


class AdaptiveCoulomb:
    """tau_c = Fc_hat . s(qd_des), s = tanh(qd_des / eps); Fc_hat' = Gamma s . M^-1 y, projected.

    y is the controller's tracking error in the form its Lyapunov analysis gives (the
    controller computes it): the update then cancels the estimation error's cross term in the
    derivative of V = x^T P x / 2 + Fc_tilde^T Gamma^-1 Fc_tilde / 2.
    """

    names: tuple[str, str] = ("fc_hat1", "fc_hat2")  # estimates.csv's columns

    def __init__(self, settings: AdaptiveSettings) -> None:
        for x in (*settings.gain, *settings.velocity_scale_rad_s, *settings.max_nm):
            if not x > 0.0:
                raise ValueError("adaptive gains, velocity scales and bounds must be positive")
        self.s = settings
        self.c = settings.integral_weight
        self.fc_hat: Vec2 = (0.0, 0.0)
        self.reset()

    def reset(self) -> None:
        m1, m2 = self.s.max_nm
        i1, i2 = self.s.initial_nm
        self.fc_hat = (_clamp(i1, 0.0, m1), _clamp(i2, 0.0, m2))

    @property
    def estimates(self) -> Vec2:
        return self.fc_hat

    def torque(self, qd_des: Vec2) -> tuple[Vec2, Vec2]:
        """The compensation torque at this sample, and the smooth signs it used."""
        e1, e2 = self.s.velocity_scale_rad_s
        s1 = math.tanh(qd_des[0] / e1)
        s2 = math.tanh(qd_des[1] / e2)
        return (self.fc_hat[0] * s1, self.fc_hat[1] * s2), (s1, s2)

    def update(self, signs: Vec2, mass: Mat2, y: Vec2, dt: float) -> None:
        """One Euler step of the update law over dt, then the projection onto [0, max]."""
        w1, w2 = _minv_y(mass, y)
        g1, g2 = self.s.gain
        m1, m2 = self.s.max_nm
        f1, f2 = self.fc_hat
        self.fc_hat = (
            _clamp(f1 + dt * g1 * signs[0] * w1, 0.0, m1),
            _clamp(f2 + dt * g2 * signs[1] * w2, 0.0, m2),
        )


class AdaptiveGravity:
    """tau_g = Y_g(q) dth_hat, Y_g = [[sin q1, sin(q1 + q2)], [0, sin(q1 + q2)]]; dth_hat' =
    Gamma_g Y_g^T M^-1 y, projected onto |dth_hat_i| <= max_i.

    The model's gravity is g(q) = Y_g(q) (th4, th5): a plant whose masses differ from the
    model's has th4 + dth4, th5 + dth5, an error the Coulomb estimate cannot hold (it has the
    sign of a velocity, not of a position). The regressor is the model's own, so nothing of the
    plant is told; the update is the Coulomb one's with Y_g in place of diag(s), and the same y.
    """

    names: tuple[str, str] = ("dth4_hat", "dth5_hat")  # estimates.csv's columns

    def __init__(self, settings: GravitySettings) -> None:
        if not all(x >= 0.0 for x in settings.gain) or not all(x > 0.0 for x in settings.max_nm):
            raise ValueError("adaptive gravity gains must be >= 0 and its bounds positive")
        if not settings.band_m > 0.0:
            raise ValueError("adaptive gravity band must be positive")
        self.s = settings
        self.dth: Vec2 = (0.0, 0.0)

    def reset(self) -> None:
        self.dth = (0.0, 0.0)

    @property
    def estimates(self) -> Vec2:
        return self.dth

    def torque(self, sines: Vec2) -> Vec2:
        """Y_g(q) dth_hat; sines = (sin q1, sin(q1 + q2))."""
        d4, d5 = self.dth
        g2 = d5 * sines[1]
        return (d4 * sines[0] + g2, g2)

    def update(self, sines: Vec2, mass: Mat2, y: Vec2, dt: float) -> None:
        """One Euler step of dth_hat' = Gamma_g Y_g^T M^-1 y, then the projection."""
        w1, w2 = _minv_y(mass, y)
        g4, g5 = self.s.gain
        m4, m5 = self.s.max_nm
        d4, d5 = self.dth
        self.dth = (
            _clamp(d4 + dt * g4 * sines[0] * w1, -m4, m4),
            _clamp(d5 + dt * g5 * sines[1] * (w1 + w2), -m5, m5),
        )


class MomentumObserver:
    """De Luca's generalized-momentum observer: r = K_O (p - p0 - integral of (tau + C^T qd - g
    - Fv qd - r)), p = M(q) qd; r converges to minus the unmodelled torque d, which is fed back.

    d is what the model leaves out of M qdd + C qd + g + Fv qd + d = tau (Coulomb friction, a
    model error), so the estimate d_hat = -r has the sign of a friction torque: the controller
    adds it. No acceleration is needed, and the estimate's error decays as exp(-K_O t).
    """

    names: tuple[str, str] = ("d_hat1", "d_hat2")  # estimates.csv's columns

    def __init__(self, settings: ObserverSettings, period_s: float) -> None:
        k1, k2 = settings.bandwidth_rad_s
        if not (k1 > 0.0 and k2 > 0.0):
            raise ValueError("observer bandwidths must be positive")
        if k1 * period_s >= 1.0 or k2 * period_s >= 1.0:
            raise ValueError("observer bandwidth times the period must be below 1")
        if settings.delay_cycles < 0:
            raise ValueError("observer delay must be >= 0 cycles")
        self.k = (k1, k2)
        self.delay = settings.delay_cycles
        self.r: Vec2 = (0.0, 0.0)
        self._sigma: Vec2 = (0.0, 0.0)
        self._p0: Vec2 | None = None
        self._beta: Vec2 = (0.0, 0.0)  # the previous sample's C^T qd - g - Fv qd
        self._sent: list[Vec2] = []  # the torques commanded, the newest last

    def reset(self) -> None:
        self.r = (0.0, 0.0)
        self._sigma = (0.0, 0.0)
        self._p0 = None
        self._beta = (0.0, 0.0)
        self._sent = []

    @property
    def estimates(self) -> Vec2:
        return (-self.r[0], -self.r[1])

    def observe(self, mass: Mat2, qd: Vec2, beta: Vec2, dt: float) -> Vec2:
        """Advance over the dt since the previous sample; return d_hat for this sample.

        beta = C(q, qd)^T qd - g(q) - Fv qd at this sample; the torque that acted over the
        interval is the one commanded `delay_cycles` samples before the previous one.
        """
        p1 = mass[0] * qd[0] + mass[1] * qd[1]
        p2 = mass[2] * qd[0] + mass[3] * qd[1]
        if self._p0 is None:
            self._p0 = (p1, p2)
        else:
            sent = self._sent
            i = len(sent) - 1 - self.delay
            tau = sent[i] if i >= 0 else (0.0, 0.0)
            b = self._beta
            r = self.r
            s1 = self._sigma[0] + dt * (tau[0] + b[0] + r[0])
            s2 = self._sigma[1] + dt * (tau[1] + b[1] + r[1])
            self._sigma = (s1, s2)
            p0 = self._p0
            self.r = (self.k[0] * (p1 - p0[0] - s1), self.k[1] * (p2 - p0[1] - s2))
        self._beta = beta
        return (-self.r[0], -self.r[1])

    def sent(self, tau: Vec2) -> None:
        """The torque the controller commanded at this sample, for the integral to come."""
        sent = self._sent
        sent.append(tau)
        if len(sent) > self.delay + 1:
            del sent[0]


@dataclass(frozen=True)
class PositionLevelSettings:
    """The dry friction levels by joint position (`controller.adaptive.position_*`)."""

    bins: int  # levels a revolution, per joint
    gain: Vec2  # Gamma_p, per joint
    max_nm: Vec2  # the projection's bound on each level's magnitude
    band_m: float  # adapts only while the tip is within this distance of the contour


class PositionLevels:
    """tau_p,i = L_i(q_i) s_i: each joint's dry friction level, beyond Fc_hat_i, as a function
    of its position, linear between `bins` levels a revolution; L_i' = Gamma_p,i s_i
    phi(q_i) (M^-1 y)_i, projected onto |L| <= max.

    A level that varies with position (a seal's or gear's ripple, a tight spot) is a Coulomb
    level whose regressor is s_i phi(q_i), phi the interpolation's two weights: the update is
    the Coulomb one's with it, and the same argument bounds it (docs/model.md, Friction that
    varies with position). Near a joint's reversal, where it is slow whatever the lap, the
    levels take up some of the Stribeck friction's excess too.
    """

    names: tuple[str, str] = ("fc_pos1", "fc_pos2")  # estimates.csv: the level applied

    def __init__(self, settings: PositionLevelSettings) -> None:
        if settings.bins < 1:
            raise ValueError("the position levels need at least one bin a revolution")
        if not all(x >= 0.0 for x in settings.gain) or not all(x > 0.0 for x in settings.max_nm):
            raise ValueError("position level gains must be >= 0 and their bounds positive")
        self.s = settings
        self._per_rad = settings.bins / (2.0 * math.pi)
        self.levels: tuple[list[float], list[float]] = ([], [])
        self.applied: Vec2 = (0.0, 0.0)
        self.reset()

    def reset(self) -> None:
        n = self.s.bins
        self.levels = ([0.0] * n, [0.0] * n)
        self.applied = (0.0, 0.0)

    def _at(self, q: float) -> tuple[int, int, float]:
        """The two bins about q and the weight of the second."""
        u = (q * self._per_rad) % self.s.bins
        i = int(u)
        n = self.s.bins
        return i % n, (i + 1) % n, u - i

    def torque(self, q: Vec2, signs: Vec2) -> Vec2:
        """The levels at q, applied in the smooth signs the Coulomb estimate uses."""
        out = []
        for j in (0, 1):
            i, k, f = self._at(q[j])
            lv = self.levels[j]
            out.append((1.0 - f) * lv[i] + f * lv[k])
        self.applied = (out[0], out[1])
        return (out[0] * signs[0], out[1] * signs[1])

    def update(self, q: Vec2, signs: Vec2, mass: Mat2, y: Vec2, dt: float, excess: Vec2) -> None:
        """One Euler step of the update at the two bins about each joint's position, then the
        projection. A joint whose torque a limit cut (`excess`, what was cut: zero if none)
        keeps the levels whose change would ask more of it."""
        w = _minv_y(mass, y)
        for j in (0, 1):
            step = dt * self.s.gain[j] * signs[j] * w[j]
            if step * signs[j] * excess[j] > 0.0:
                continue
            i, k, f = self._at(q[j])
            lv = self.levels[j]
            m = self.s.max_nm[j]
            lv[i] = _clamp(lv[i] + step * (1.0 - f), -m, m)
            lv[k] = _clamp(lv[k] + step * f, -m, m)
