"""The paper's two velocity field controllers, stepping from encoder counts to joint torques.

Both share the measurement path of REFERENCE.md section 5: counts -> q, Euler backward
difference for qd (qd_0 = 0), x = h(q), xd = J qd, then the control law, viscous friction
compensation and saturation. They know nothing of CAN or time beyond the period T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .fields import VelocityField
from .model import ArmModel, Mat2, Vec2, inv2, mulv2

TWO_PI = 2.0 * math.pi


class ControlStep(NamedTuple):
    """What one step measured and decided: everything the sample log records."""

    q: Vec2
    qd: Vec2
    x: Vec2
    xd: Vec2
    v: Vec2
    tau: Vec2
    saturated: bool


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
    counts_per_rev: tuple[int, int]
    torque_limit_nm: Vec2
    compensate_viscous: bool = True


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
        self.xi: Vec2 = (0.0, 0.0)

    def reset(self) -> None:
        """Forget the previous sample and zero the integrators, as at start-up."""
        self._q_prev = None
        self.xi = (0.0, 0.0)

    def step(self, counts: tuple[int, int]) -> ControlStep:
        m = self.model
        t = self.period_s
        q1 = counts[0] * self._rad_per_count[0]
        q2 = counts[1] * self._rad_per_count[1]
        prev = self._q_prev
        if prev is None:
            qd1 = qd2 = 0.0
        else:
            qd1 = (q1 - prev[0]) / t
            qd2 = (q2 - prev[1]) / t
        self._q_prev = (q1, q2)

        x = m.forward(q1, q2)
        jac = m.jacobian(q1, q2)
        jinv = inv2(jac)
        jdot = m.jacobian_dot(q1, q2, qd1, qd2)
        xd = mulv2(jac, (qd1, qd2))
        v, dvdx = self.field.evaluate(x[0], x[1])
        ev = (v[0] - xd[0], v[1] - xd[1])

        u = self._law(jinv, jdot, dvdx, (qd1, qd2), xd, v, ev)

        # tau = M u + C qd + g + Fv qd
        mm = m.mass_matrix(q2)
        cq = mulv2(m.coriolis(q2, qd1, qd2), (qd1, qd2))
        g = m.gravity(q1, q2)
        tau1 = mm[0] * u[0] + mm[1] * u[1] + cq[0] + g[0] + self._fv[0] * qd1
        tau2 = mm[2] * u[0] + mm[3] * u[1] + cq[1] + g[1] + self._fv[1] * qd2

        self.xi = (self.xi[0] + t * ev[0], self.xi[1] + t * ev[1])

        lim1, lim2 = self._limit
        sat1 = min(max(tau1, -lim1), lim1)
        sat2 = min(max(tau2, -lim2), lim2)
        saturated = sat1 != tau1 or sat2 != tau2
        return ControlStep((q1, q2), (qd1, qd2), x, xd, v, (sat1, sat2), saturated)

    def _law(
        self, jinv: Mat2, jdot: Mat2, dvdx: Mat2, qd: Vec2, xd: Vec2, v: Vec2, ev: Vec2
    ) -> Vec2:
        """The joint acceleration command u that M multiplies."""
        raise NotImplementedError


class InverseDynamicsVFC(_VelocityFieldController):
    """Paper eqs. (7), (9), (10): u0 = J^-1 [dv/dx xd + Kv (v - xd) + Kp xi - Jdot qd]."""

    kind = "inverse_dynamics"

    def __init__(self, setup: ControllerSetup, gains: InverseDynamicsGains) -> None:
        super().__init__(setup)
        self.gains = gains

    def _law(
        self, jinv: Mat2, jdot: Mat2, dvdx: Mat2, qd: Vec2, xd: Vec2, v: Vec2, ev: Vec2
    ) -> Vec2:
        kp = self.gains.kp
        kv = self.gains.kv
        xi = self.xi
        a = mulv2(dvdx, xd)
        b = mulv2(kv, ev)
        c = mulv2(kp, xi)
        d = mulv2(jdot, qd)
        return mulv2(jinv, (a[0] + b[0] + c[0] - d[0], a[1] + b[1] + c[1] - d[1]))


class TwoLoopVFC(_VelocityFieldController):
    """Paper eqs. (10)-(14): a kinematic outer loop giving qd_des, a joint velocity inner loop."""

    kind = "two_loop"

    def __init__(self, setup: ControllerSetup, gains: TwoLoopGains) -> None:
        super().__init__(setup)
        self.gains = gains
        self.z: Vec2 = (0.0, 0.0)

    def reset(self) -> None:
        super().reset()
        self.z = (0.0, 0.0)

    def _law(
        self, jinv: Mat2, jdot: Mat2, dvdx: Mat2, qd: Vec2, xd: Vec2, v: Vec2, ev: Vec2
    ) -> Vec2:
        g = self.gains
        kxi = mulv2(g.k, self.xi)
        qd_des = mulv2(jinv, (v[0] + kxi[0], v[1] + kxi[1]))
        # qdd_des = J^-1 [dv/dx xd + K (v - xd)] - J^-1 Jdot J^-1 [v + K xi]
        a = mulv2(dvdx, xd)
        b = mulv2(g.k, ev)
        c = mulv2(jdot, qd_des)
        qdd_des = mulv2(jinv, (a[0] + b[0] - c[0], a[1] + b[1] - c[1]))
        e_v = (qd_des[0] - qd[0], qd_des[1] - qd[1])
        kve = mulv2(g.kv, e_v)
        kpz = mulv2(g.kp, self.z)
        t = self.period_s
        self.z = (self.z[0] + t * e_v[0], self.z[1] + t * e_v[1])
        return (qdd_des[0] + kve[0] + kpz[0], qdd_des[1] + kve[1] + kpz[1])


Controller = InverseDynamicsVFC | TwoLoopVFC
