"""The velocity field controllers, stepping from encoder counts to joint torques: the paper's
two and Li & Horowitz's passive one (`PassiveVFC`).

All share the measurement path of docs/model.md (The two controllers): counts -> q, Euler
backward difference for qd (qd_0 = 0), x = h(q), xd = J qd, then the control law, friction
compensation (viscous; with `vfc_hil.control.friction`, adaptive Coulomb or a momentum observer) and
saturation. They know nothing of CAN or time beyond the period T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .fields import VelocityField
from .friction import (
    AdaptiveCoulomb,
    AdaptiveGravity,
    AdaptiveSettings,
    GravitySettings,
    MomentumObserver,
    ObserverSettings,
    PositionLevels,
    PositionLevelSettings,
)
from .model import ArmModel, Mat2, ModelTerms, SingularJacobianError, Vec2, inv2
from .passive import Coupling, PassiveSettings, coupling, kinetic_energy
from .velocity import VelocityObserver, VelocitySettings

TWO_PI = 2.0 * math.pi


def singularity_reason(q2: float) -> str:
    """J lost rank: det J = l1 l2 sin q2, so q2 is a multiple of pi."""
    shape = "stretched out" if math.cos(q2) > 0.0 else "folded back"
    return f"the arm at the kinematic singularity (q2 = {math.degrees(q2):.1f} deg, {shape})"


def _inverse(jac: Mat2, q2: float) -> Mat2:
    try:
        return inv2(jac)
    except SingularJacobianError:  # say where the arm is, not what the algebra saw
        raise SingularJacobianError(singularity_reason(q2)) from None


class ControlStep(NamedTuple):
    """What one step measured and decided: everything the sample log records."""

    q: Vec2
    qd: Vec2
    x: Vec2
    xd: Vec2
    v: Vec2
    tau: Vec2
    saturated: bool
    # What the friction compensation estimated (`Controller.estimate_names`), N m; () without.
    estimates: tuple[float, ...] = ()


@dataclass(frozen=True)
class InverseDynamicsGains:
    kp: Mat2
    kv: Mat2


@dataclass(frozen=True)
class TwoLoopGains:
    kp: Mat2
    kv: Mat2
    k: Mat2


@dataclass(frozen=True)
class ControllerSetup:
    """What both laws need besides their gains."""

    model: ArmModel
    field: VelocityField
    period_s: float
    counts_per_rev: tuple[float, float]  # the drives' position unit: counts, turns, rad
    torque_limit_nm: Vec2
    compensate_viscous: bool = True
    adaptive: AdaptiveSettings | None = None  # adaptive Coulomb compensation
    observer: ObserverSettings | None = None  # momentum observer compensation
    passive: PassiveSettings | None = None  # the passive law's (PassiveVFC only)
    gravity: GravitySettings | None = None  # with adaptive: the gravity parameters' error too
    # Anti-windup: the torque's per-cycle step bound (`limits.torque_step_nm`), applied here as
    # the loop applies it, and on a sample the bound or the saturation changed the torque, the
    # updates that would ask more of a limited joint are undone. None: neither (the paper's law).
    torque_step_nm: Vec2 | None = None
    velocity: VelocitySettings | None = None  # the velocity observer; None: Euler's difference
    # The smallest position change the drives report [rad] (a CiA 402 count); 0: finer than the
    # observer's noise bound looks at (ODrive's and MIT's interpolated or fine positions).
    position_step_rad: Vec2 = (0.0, 0.0)
    position: PositionLevelSettings | None = None  # with adaptive: levels by joint position too


class _VelocityFieldController:
    """Measurement, friction compensation and saturation common to both laws."""

    kind: str

    def __init__(self, setup: ControllerSetup) -> None:
        if setup.period_s <= 0.0:
            raise ValueError("period must be positive")
        model = setup.model
        self.model = model
        self.field = setup.field
        self.period_s = setup.period_s
        cpr = setup.counts_per_rev
        self._rad_per_count = (TWO_PI / cpr[0], TWO_PI / cpr[1])
        self._limit = setup.torque_limit_nm
        self._fv = (model.fv1, model.fv2) if setup.compensate_viscous else (0.0, 0.0)
        self._q_prev: Vec2 | None = None
        self._dt = setup.period_s  # time since the previous sample, for the integrators
        self.xi: Vec2 = (0.0, 0.0)
        self._step_nm = setup.torque_step_nm
        self._tau_prev: Vec2 | None = None  # the last torque out, for the step bound
        self.held = 0  # samples of which the anti-windup undid an update
        self.velocity = (
            None
            if setup.velocity is None
            else VelocityObserver(setup.velocity, setup.period_s, setup.position_step_rad)
        )
        self.adaptive = None if setup.adaptive is None else AdaptiveCoulomb(setup.adaptive)
        self.observer = (
            None if setup.observer is None else MomentumObserver(setup.observer, setup.period_s)
        )
        self.gravity = (
            None
            if setup.gravity is None or self.adaptive is None
            else AdaptiveGravity(setup.gravity)
        )
        self.levels = (
            None
            if setup.position is None or self.adaptive is None
            else PositionLevels(setup.position)
        )
        estimator = self.adaptive or self.observer
        names: tuple[str, ...] = () if estimator is None else estimator.names
        for extra in (self.gravity, self.levels):
            if extra is not None:
                names += extra.names
        self.estimate_names = names

    def reset(self) -> None:
        """Forget the previous sample and zero the integrators, as at start-up."""
        self._q_prev = None
        self._tau_prev = None
        self.xi = (0.0, 0.0)
        if self.velocity is not None:
            self.velocity.reset()
        if self.levels is not None:
            self.levels.reset()
        if self.adaptive is not None:
            self.adaptive.reset()
        if self.observer is not None:
            self.observer.reset()
        if self.gravity is not None:
            self.gravity.reset()

    def step(self, counts: tuple[float, float], periods: float = 1) -> ControlStep:
        """One sample, `periods` sample periods after the previous one.

        The paper's law assumes exactly one; a loop on a real clock passes the SYNC interval it
        measured (a late SYNC, a lost sample), so that the Euler difference and the integrators
        span the time that really passed.
        """
        m = self.model
        t, q1, q2, qd1, qd2 = self._measure(counts, periods)
        x, jac, jdot, mm, cq, g = m.terms(q1, q2, qd1, qd2)
        jinv = _inverse(jac, q2)
        xd = (jac[0] * qd1 + jac[1] * qd2, jac[2] * qd1 + jac[3] * qd2)
        v, dvdx = self.field.evaluate(x[0], x[1])
        ev = (v[0] - xd[0], v[1] - xd[1])

        u1, u2 = self._law(jinv, jdot, dvdx, qd1, qd2, xd, v, ev)

        # tau = M u + C qd + g + Fv qd
        fv = self._fv
        tau1 = mm[0] * u1 + mm[1] * u2 + cq[0] + g[0] + fv[0] * qd1
        tau2 = mm[2] * u1 + mm[3] * u2 + cq[1] + g[1] + fv[1] * qd2

        estimates: tuple[float, ...] = ()
        adaptive = self.adaptive
        observer = self.observer
        gravity = self.gravity
        signs = y = sines = (0.0, 0.0)
        adapt_gravity = adapt_levels = False
        if adaptive is not None:
            # Near the contour only, the gravity correction and the levels adapt: during the
            # approach their regressors hardly change, or pass positions never met again.
            near = (
                abs(self.field.contour_error(x[0], x[1]))
                if gravity is not None or self.levels is not None
                else 0.0
            )
            estimates = adaptive.estimates  # the level this sample applies
            comp, signs = adaptive.torque(self._desired(jinv, v))
            tau1 += comp[0]
            tau2 += comp[1]
            # Updated after use (below), with the integrators' values of this sample.
            y = self._adaptive_error(jac, ev, adaptive.c)
            if gravity is not None:
                estimates = (*estimates, *gravity.estimates)
                sines = (math.sin(q1), math.sin(q1 + q2))
                comp = gravity.torque(sines)
                tau1 += comp[0]
                tau2 += comp[1]
                adapt_gravity = near < gravity.s.band_m
            levels = self.levels
            if levels is not None:
                comp = levels.torque((q1, q2), signs)
                estimates = (*estimates, *levels.applied)
                tau1 += comp[0]
                tau2 += comp[1]
                adapt_levels = near < levels.s.band_m
        elif observer is not None:
            estimates = d_hat = self._observed(observer, mm, g, q2, qd1, qd2, t)
            tau1 += d_hat[0]
            tau2 += d_hat[1]

        lim1, lim2 = self._limit
        sat1 = min(max(tau1, -lim1), lim1)
        sat2 = min(max(tau2, -lim2), lim2)
        saturated = sat1 != tau1 or sat2 != tau2
        step_nm = self._step_nm
        if step_nm is not None:
            sat1, sat2 = self._bounded(sat1, sat2, step_nm)
        before = None if step_nm is None else self._snapshot()
        self.xi = (self.xi[0] + t * ev[0], self.xi[1] + t * ev[1])
        self._advance()
        if adaptive is not None:
            adaptive.update(signs, mm, y, t)
            if gravity is not None and adapt_gravity:
                gravity.update(sines, mm, y, t)
            if self.levels is not None and adapt_levels:
                cut = (0.0, 0.0) if step_nm is None else (tau1 - sat1, tau2 - sat2)
                self.levels.update((q1, q2), signs, mm, y, t, cut)
        if before is not None and (sat1 != tau1 or sat2 != tau2):
            # The arm did not get the torque the law asked for: what of this sample's updates
            # would ask for more of it is undone, the rest kept (conditional integration).
            self._hold_into_limits(before, (tau1 - sat1, tau2 - sat2), jinv, signs, sines)
        if observer is not None:
            observer.sent((sat1, sat2))
        velocity = self.velocity
        if velocity is not None:
            # The acceleration the torque sent asks of the model's arm: u, less what the
            # limits cut, through M^-1.
            mi = inv2(mm)
            c1, c2 = sat1 - tau1, sat2 - tau2
            velocity.commanded((u1 + mi[0] * c1 + mi[1] * c2, u2 + mi[2] * c1 + mi[3] * c2))
        return ControlStep((q1, q2), (qd1, qd2), x, xd, v, (sat1, sat2), saturated, estimates)

    def _bounded(self, tau1: float, tau2: float, step_nm: Vec2) -> Vec2:
        """The torque within the step bound from the last one, as `TorqueSlew` bounds it (the
        first unbounded)."""
        prev = self._tau_prev
        if prev is not None:
            tau1 = min(max(tau1, prev[0] - step_nm[0]), prev[0] + step_nm[0])
            tau2 = min(max(tau2, prev[1] - step_nm[1]), prev[1] + step_nm[1])
        self._tau_prev = (tau1, tau2)
        return tau1, tau2

    def _snapshot(self) -> tuple[Vec2, Vec2, Vec2, Vec2]:
        """xi, the law's z, Fc_hat and dth_hat before this sample's updates."""
        a, g = self.adaptive, self.gravity
        zero = (0.0, 0.0)
        return (
            self.xi,
            self._z_state(),
            zero if a is None else a.fc_hat,
            zero if g is None else g.dth,
        )

    def _hold_into_limits(
        self,
        before: tuple[Vec2, Vec2, Vec2, Vec2],
        excess: Vec2,
        jinv: Mat2,
        signs: Vec2,
        sines: Vec2,
    ) -> None:
        """Undo each update whose torque on a limited joint has the sign of what the limit cut
        off. Their torques, to first order: z_i and Fc_hat_i s_i on joint i, J^-1 dxi and
        Y_g ddth on both (the levels by position keep theirs in their own update)."""
        xi0, z0, fc0, dth0 = before

        def pushes(d1: float, d2: float) -> bool:
            return d1 * excess[0] > 0.0 or d2 * excess[1] > 0.0

        held = False
        dx1, dx2 = self.xi[0] - xi0[0], self.xi[1] - xi0[1]
        if pushes(jinv[0] * dx1 + jinv[1] * dx2, jinv[2] * dx1 + jinv[3] * dx2):
            self.xi = xi0
            held = True
        z = self._z_state()
        kept_z = (
            z0[0] if (z[0] - z0[0]) * excess[0] > 0.0 else z[0],
            z0[1] if (z[1] - z0[1]) * excess[1] > 0.0 else z[1],
        )
        if kept_z != z:
            self._set_z(kept_z)
            held = True
        a = self.adaptive
        if a is not None:
            f = a.fc_hat
            kept_f = (
                fc0[0] if (f[0] - fc0[0]) * signs[0] * excess[0] > 0.0 else f[0],
                fc0[1] if (f[1] - fc0[1]) * signs[1] * excess[1] > 0.0 else f[1],
            )
            if kept_f != f:
                a.fc_hat = kept_f
                held = True
            g = self.gravity
            if g is not None:
                d4, d5 = g.dth[0] - dth0[0], g.dth[1] - dth0[1]
                if pushes(d4 * sines[0] + d5 * sines[1], d5 * sines[1]):
                    g.dth = dth0
                    held = True
        if held:
            self.held += 1

    def _z_state(self) -> Vec2:
        """The law's joint-space integrator (the two-loop law's z); none: zero."""
        return (0.0, 0.0)

    def _set_z(self, z: Vec2) -> None:
        """Set the law's joint-space integrator (none: nothing to set)."""

    def _advance(self) -> None:
        """Advance the law's own integrators (the two-loop law's z) by this sample."""

    def _observed(
        self,
        observer: MomentumObserver,
        mm: Mat2,
        g: Vec2,
        q2: float,
        qd1: float,
        qd2: float,
        dt: float,
    ) -> Vec2:
        """The momentum observer's disturbance estimate at this sample, whose beta is
        C^T qd - g - Fv qd from the model (what the compensation adds to the torque)."""
        ctq = self.model.coriolis_transpose_qd(q2, qd1, qd2)
        fv = self._fv
        beta = (ctq[0] - g[0] - fv[0] * qd1, ctq[1] - g[1] - fv[1] * qd2)
        return observer.observe(mm, (qd1, qd2), beta, dt)

    def _measure(
        self, counts: tuple[float, float], periods: float
    ) -> tuple[float, float, float, float, float]:
        """(dt, q1, q2, qd1, qd2): the angles, and the Euler velocity over the dt since the
        previous sample (zero at the first)."""
        t = self.period_s if periods == 1 else self.period_s * periods
        self._dt = t
        q1 = counts[0] * self._rad_per_count[0]
        q2 = counts[1] * self._rad_per_count[1]
        prev = self._q_prev
        if self.velocity is not None:
            qd1, qd2 = self.velocity.estimate((q1, q2), t)
        elif prev is None:
            qd1 = qd2 = 0.0
        else:
            qd1 = (q1 - prev[0]) / t
            qd2 = (q2 - prev[1]) / t
        self._q_prev = (q1, q2)
        return t, q1, q2, qd1, qd2

    def _desired(self, jinv: Mat2, v: Vec2) -> Vec2:
        """The joint velocity the law asks for at this sample, whose sign friction takes."""
        raise NotImplementedError

    def _adaptive_error(self, jac: Mat2, ev: Vec2, c: float) -> Vec2:
        """y of the adaptive update Fc_hat' = Gamma s . M^-1 y (docs/model.md)."""
        raise NotImplementedError

    def _law(
        self,
        jinv: Mat2,
        jdot: Mat2,
        dvdx: Mat2,
        qd1: float,
        qd2: float,
        xd: Vec2,
        v: Vec2,
        ev: Vec2,
    ) -> Vec2:
        """The joint acceleration command u that M multiplies (hot path: arithmetic inlined)."""
        raise NotImplementedError


class InverseDynamicsVFC(_VelocityFieldController):
    """Paper eqs. (7), (9), (10): u0 = J^-1 [dv/dx xd + Kv (v - xd) + Kp xi - Jdot qd]."""

    kind = "inverse_dynamics"

    def __init__(self, setup: ControllerSetup, gains: InverseDynamicsGains) -> None:
        super().__init__(setup)
        self.gains = gains

    def _law(
        self,
        jinv: Mat2,
        jdot: Mat2,
        dvdx: Mat2,
        qd1: float,
        qd2: float,
        xd: Vec2,
        v: Vec2,
        ev: Vec2,
    ) -> Vec2:
        kp = self.gains.kp
        kv = self.gains.kv
        xi1, xi2 = self.xi
        xd1, xd2 = xd
        e1, e2 = ev
        r1 = (
            dvdx[0] * xd1 + dvdx[1] * xd2
            + kv[0] * e1 + kv[1] * e2
            + kp[0] * xi1 + kp[1] * xi2
            - jdot[0] * qd1 - jdot[1] * qd2
        )  # fmt: skip
        r2 = (
            dvdx[2] * xd1 + dvdx[3] * xd2
            + kv[2] * e1 + kv[3] * e2
            + kp[2] * xi1 + kp[3] * xi2
            - jdot[2] * qd1 - jdot[3] * qd2
        )  # fmt: skip
        return (jinv[0] * r1 + jinv[1] * r2, jinv[2] * r1 + jinv[3] * r2)

    def _desired(self, jinv: Mat2, v: Vec2) -> Vec2:
        # The joint velocity that gives the field's: qd_des = J^-1 v(x).
        return (jinv[0] * v[0] + jinv[1] * v[1], jinv[2] * v[0] + jinv[3] * v[1])

    def _adaptive_error(self, jac: Mat2, ev: Vec2, c: float) -> Vec2:
        # The field error enters as J M^-1 (Fc_hat s - Fc sign qd): y = J^T (ev + c xi).
        a1 = ev[0] + c * self.xi[0]
        a2 = ev[1] + c * self.xi[1]
        return (jac[0] * a1 + jac[2] * a2, jac[1] * a1 + jac[3] * a2)


class TwoLoopVFC(_VelocityFieldController):
    """Paper eqs. (10)-(14): a kinematic outer loop giving qd_des, a joint velocity inner loop."""

    kind = "two_loop"

    def __init__(self, setup: ControllerSetup, gains: TwoLoopGains) -> None:
        super().__init__(setup)
        self.gains = gains
        self.z: Vec2 = (0.0, 0.0)
        # This sample's qd_des, qd_des - qd and z (before its update), for the adaptive law.
        self._qdes: Vec2 = (0.0, 0.0)
        self._evj: Vec2 = (0.0, 0.0)
        self._z_used: Vec2 = (0.0, 0.0)
        self._z_next: Vec2 = (0.0, 0.0)

    def reset(self) -> None:
        super().reset()
        self.z = (0.0, 0.0)

    def _advance(self) -> None:
        self.z = self._z_next

    def _z_state(self) -> Vec2:
        return self.z

    def _set_z(self, z: Vec2) -> None:
        self.z = z

    def _desired(self, jinv: Mat2, v: Vec2) -> Vec2:
        return self._qdes

    def _adaptive_error(self, jac: Mat2, ev: Vec2, c: float) -> Vec2:
        # The inner loop's error enters as M^-1 (Fc_hat s - Fc sign qd): y = e_v + c z.
        e1, e2 = self._evj
        z1, z2 = self._z_used
        return (e1 + c * z1, e2 + c * z2)

    def _law(
        self,
        jinv: Mat2,
        jdot: Mat2,
        dvdx: Mat2,
        qd1: float,
        qd2: float,
        xd: Vec2,
        v: Vec2,
        ev: Vec2,
    ) -> Vec2:
        g = self.gains
        k, kv, kp = g.k, g.kv, g.kp
        xi1, xi2 = self.xi
        z1, z2 = self.z
        xd1, xd2 = xd
        e1, e2 = ev
        # qd_des = J^-1 [v + K xi]
        w1 = v[0] + k[0] * xi1 + k[1] * xi2
        w2 = v[1] + k[2] * xi1 + k[3] * xi2
        qdes1 = jinv[0] * w1 + jinv[1] * w2
        qdes2 = jinv[2] * w1 + jinv[3] * w2
        # qdd_des = J^-1 [dv/dx xd + K (v - xd)] - J^-1 Jdot J^-1 [v + K xi]
        #         = J^-1 [dv/dx xd + K (v - xd) - Jdot qd_des]
        r1 = (
            dvdx[0] * xd1 + dvdx[1] * xd2 + k[0] * e1 + k[1] * e2
            - jdot[0] * qdes1 - jdot[1] * qdes2
        )  # fmt: skip
        r2 = (
            dvdx[2] * xd1 + dvdx[3] * xd2 + k[2] * e1 + k[3] * e2
            - jdot[2] * qdes1 - jdot[3] * qdes2
        )  # fmt: skip
        # e_v = qd_des - qd; u = qdd_des + Kv e_v + Kp z; z <- z + T e_v
        ev1 = qdes1 - qd1
        ev2 = qdes2 - qd2
        t = self._dt
        self._z_next = (z1 + t * ev1, z2 + t * ev2)
        self._qdes = (qdes1, qdes2)
        self._evj = (ev1, ev2)
        self._z_used = (z1, z2)
        return (
            jinv[0] * r1 + jinv[1] * r2 + kv[0] * ev1 + kv[1] * ev2 + kp[0] * z1 + kp[1] * z2,
            jinv[2] * r1 + jinv[3] * r2 + kv[2] * ev1 + kv[3] * ev2 + kp[2] * z1 + kp[3] * z2,
        )


class PassiveVFC(_VelocityFieldController):
    """Li & Horowitz's passive velocity field control, on the field's joint velocity V(q) =
    J^-1 v(x), with the fictitious flywheel's speed qd_F a state of the controller.

    tau = taubar (the arm's share, `vfc_hil.control.passive.coupling`) + g + Fv qd (+ the observer's
    d_hat); the flywheel advances by its share, qd_F <- qd_F + dt tau_F / M_F, and is held within
    the speed that holds all of Ebar, so that it stays finite whatever the arm does.
    """

    kind = "passive"
    # estimates.csv: the flywheel's speed (rad/s), the augmented kinetic energy and the arm's (J)
    names: tuple[str, str, str] = ("qd_f", "energy_j", "arm_energy_j")

    def __init__(self, setup: ControllerSetup) -> None:
        if setup.passive is None:
            raise ValueError("the passive law needs its settings")
        if setup.adaptive is not None:  # its update needs a Lyapunov error this law has not
            raise ValueError("the passive law takes no adaptive Coulomb compensation")
        if setup.torque_step_nm is not None:
            raise ValueError("the passive law has no integrators for the anti-windup to hold")
        if setup.velocity is not None:
            raise ValueError("the passive law commands no acceleration for the velocity observer")
        super().__init__(setup)
        s = setup.passive
        for x in (s.gamma, s.energy_j, s.flywheel_inertia_kgm2):
            if not x > 0.0:
                raise ValueError("gamma, the energy and the flywheel's inertia must be positive")
        if not 0.0 < s.speed_scale <= 1.0:
            raise ValueError("the speed scale must be in (0, 1]")
        self.settings = s
        # The speed at which the flywheel alone holds all of Ebar: its bound.
        self.qd_f_max = math.sqrt(2.0 * s.energy_j / s.flywheel_inertia_kgm2)
        self._qd_f0 = s.speed_scale * self.qd_f_max
        self.qd_f = self._qd_f0
        self.estimate_names = (*self.estimate_names, *self.names)

    def reset(self) -> None:
        super().reset()
        self.qd_f = self._qd_f0

    def law(
        self, q1: float, q2: float, qd1: float, qd2: float, qd_f: float
    ) -> tuple[ModelTerms, Vec2, Vec2, Coupling]:
        """The model's terms, xd, v(x) and the coupling taubar at (q, qd, qd_F): the law itself,
        with no state (a test integrates it in continuous time)."""
        x, jac, jdot, mm, _, _ = terms = self.model.terms(q1, q2, qd1, qd2)
        jinv = _inverse(jac, q2)
        xd = (jac[0] * qd1 + jac[1] * qd2, jac[2] * qd1 + jac[3] * qd2)
        v, dvdx = self.field.evaluate(x[0], x[1])
        big_v = (jinv[0] * v[0] + jinv[1] * v[1], jinv[2] * v[0] + jinv[3] * v[1])
        # V' = dV/dq qd = J^-1 (dv/dx xd - Jdot V), from d/dt (J^-1) = -J^-1 Jdot J^-1.
        r1 = dvdx[0] * xd[0] + dvdx[1] * xd[1] - jdot[0] * big_v[0] - jdot[1] * big_v[1]
        r2 = dvdx[2] * xd[0] + dvdx[3] * xd[1] - jdot[2] * big_v[0] - jdot[3] * big_v[1]
        v_dot = (jinv[0] * r1 + jinv[1] * r2, jinv[2] * r1 + jinv[3] * r2)
        cor = self.model.coriolis(q2, qd1, qd2)
        return terms, xd, v, coupling(self.settings, mm, cor, big_v, v_dot, (qd1, qd2), qd_f)

    def step(self, counts: tuple[float, float], periods: float = 1) -> ControlStep:
        s = self.settings
        t, q1, q2, qd1, qd2 = self._measure(counts, periods)
        qd_f = self.qd_f
        (x, _, _, mm, _, g), xd, v, cp = self.law(q1, q2, qd1, qd2, qd_f)
        fv = self._fv
        extra1 = g[0] + fv[0] * qd1  # what is not the coupling: gravity, friction compensation
        extra2 = g[1] + fv[1] * qd2
        estimates: tuple[float, ...] = ()
        observer = self.observer
        if observer is not None:
            estimates = d_hat = self._observed(observer, mm, g, q2, qd1, qd2, t)
            extra1 += d_hat[0]
            extra2 += d_hat[1]
        mf = s.flywheel_inertia_kgm2
        arm = kinetic_energy(mm, (qd1, qd2))
        estimates = (*estimates, qd_f, arm + 0.5 * mf * qd_f * qd_f, arm)
        tau1 = cp.tau[0] + extra1
        tau2 = cp.tau[1] + extra2
        lim1, lim2 = self._limit
        sat1 = min(max(tau1, -lim1), lim1)
        sat2 = min(max(tau2, -lim2), lim2)
        saturated = sat1 != tau1 or sat2 != tau2
        tau_f = cp.tau_f
        if saturated and qd_f != 0.0:
            # The arm got less (or more) coupling than taubar: the flywheel gives up exactly
            # the power the arm received, qd^T tau_arm + qd_F tau_F = 0, as taubar's skew does.
            tau_f = -(qd1 * (sat1 - extra1) + qd2 * (sat2 - extra2)) / qd_f
        bound = self.qd_f_max
        self.qd_f = min(max(qd_f + t * tau_f / mf, -bound), bound)
        if observer is not None:
            observer.sent((sat1, sat2))
        return ControlStep((q1, q2), (qd1, qd2), x, xd, v, (sat1, sat2), saturated, estimates)


Controller = InverseDynamicsVFC | TwoLoopVFC | PassiveVFC
