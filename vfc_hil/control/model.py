"""The controller's model of the arm: kinematics h, J, Jdot and dynamics M, C, g, friction.

Plain floats on closed-form 2x2 expressions: one controller step must cost microseconds, and
numpy's per-call overhead on 2x2 arrays is larger than the arithmetic (docs/architecture.md).
Matrices are row-major 4-tuples ``(a11, a12, a21, a22)``; vectors are 2-tuples.
The general pseudo-inverse for m <= n lives in `pinv` for code written beyond two joints.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .arm import ArmParams

Vec2 = tuple[float, float]
Mat2 = tuple[float, float, float, float]


class SingularJacobianError(ArithmeticError):
    """The Jacobian lost rank: the arm is at (or numerically at) a kinematic singularity."""


def inv2(m: Mat2) -> Mat2:
    """Inverse of a 2x2 matrix in closed form."""
    a, b, c, d = m
    det = a * d - b * c
    if det == 0.0 or not math.isfinite(det):
        raise SingularJacobianError(f"singular 2x2 matrix (det = {det})")
    k = 1.0 / det
    return (d * k, -b * k, -c * k, a * k)


def mul2(a: Mat2, b: Mat2) -> Mat2:
    a11, a12, a21, a22 = a
    b11, b12, b21, b22 = b
    return (
        a11 * b11 + a12 * b21,
        a11 * b12 + a12 * b22,
        a21 * b11 + a22 * b21,
        a21 * b12 + a22 * b22,
    )


def mulv2(m: Mat2, v: Vec2) -> Vec2:
    return (m[0] * v[0] + m[1] * v[1], m[2] * v[0] + m[3] * v[1])


def pinv(j: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Right pseudo-inverse J^T (J J^T)^-1 of a full-row-rank m x n Jacobian (m <= n)."""
    jm = np.asarray(j, dtype=float)
    m, n = jm.shape
    if m > n:
        raise ValueError(f"right pseudo-inverse needs m <= n, got a {m}x{n} matrix")
    gram = jm @ jm.T
    if np.linalg.matrix_rank(gram) < m:
        raise SingularJacobianError("J J^T is singular")
    return np.asarray(jm.T @ np.linalg.inv(gram), dtype=float)


class ModelTerms(NamedTuple):
    """Everything one controller step needs from the model at (q, qd), trig computed once."""

    x: Vec2
    jac: Mat2
    jac_dot: Mat2
    mass: Mat2
    coriolis_qd: Vec2  # C(q, qd) qd
    gravity: Vec2


class ArmModel:
    """Kinematics and rigid-body dynamics of a vertical 2R arm in base-parameter form."""

    __slots__ = ("fc1", "fc2", "fv1", "fv2", "l1", "l2", "th1", "th2", "th3", "th4", "th5")

    def __init__(self, params: ArmParams) -> None:
        self.l1, self.l2 = params.link_length_m
        self.th1, self.th2, self.th3, self.th4, self.th5 = params.base_parameters()
        self.fv1, self.fv2 = params.viscous_friction_nms
        self.fc1, self.fc2 = params.coulomb_friction_nm

    # --- kinematics -------------------------------------------------------------------------
    def forward(self, q1: float, q2: float) -> Vec2:
        """Tip position h(q); q1 from the downward vertical, q2 relative to link 1."""
        q12 = q1 + q2
        return (
            self.l1 * math.sin(q1) + self.l2 * math.sin(q12),
            -self.l1 * math.cos(q1) - self.l2 * math.cos(q12),
        )

    def jacobian(self, q1: float, q2: float) -> Mat2:
        q12 = q1 + q2
        a = self.l1 * math.cos(q1)
        b = self.l2 * math.cos(q12)
        c = self.l1 * math.sin(q1)
        d = self.l2 * math.sin(q12)
        return (a + b, b, c + d, d)

    def jacobian_dot(self, q1: float, q2: float, qd1: float, qd2: float) -> Mat2:
        q12 = q1 + q2
        w12 = qd1 + qd2
        a = self.l1 * math.sin(q1) * qd1
        b = self.l2 * math.sin(q12) * w12
        c = self.l1 * math.cos(q1) * qd1
        d = self.l2 * math.cos(q12) * w12
        return (-a - b, -b, c + d, d)

    def det_jacobian(self, q2: float) -> float:
        return self.l1 * self.l2 * math.sin(q2)

    def terms(self, q1: float, q2: float, qd1: float, qd2: float) -> ModelTerms:
        """h, J, Jdot, M, C qd and g at once: the same values as the methods below, faster."""
        s1 = math.sin(q1)
        c1 = math.cos(q1)
        q12 = q1 + q2
        s12 = math.sin(q12)
        c12 = math.cos(q12)
        w12 = qd1 + qd2
        l1s1 = self.l1 * s1
        l1c1 = self.l1 * c1
        l2s12 = self.l2 * s12
        l2c12 = self.l2 * c12
        a = l1s1 * qd1
        b = l2s12 * w12
        c = l1c1 * qd1
        d = l2c12 * w12
        hc2 = self.th2 * math.cos(q2)
        hs2 = self.th2 * math.sin(q2)
        m12 = self.th3 + hc2
        g2 = self.th5 * s12
        return ModelTerms(
            (l1s1 + l2s12, -l1c1 - l2c12),
            (l1c1 + l2c12, l2c12, l1s1 + l2s12, l2s12),
            (-a - b, -b, c + d, d),
            (self.th1 + 2.0 * hc2, m12, m12, self.th3),
            (-hs2 * (qd2 * qd1 + w12 * qd2), hs2 * qd1 * qd1),
            (self.th4 * s1 + g2, g2),
        )

    # --- dynamics ---------------------------------------------------------------------------
    def mass_matrix(self, q2: float) -> Mat2:
        c2 = self.th2 * math.cos(q2)
        m12 = self.th3 + c2
        return (self.th1 + 2.0 * c2, m12, m12, self.th3)

    def coriolis(self, q2: float, qd1: float, qd2: float) -> Mat2:
        """C(q, qd) in Christoffel form, so that Mdot - 2C is skew-symmetric."""
        s = self.th2 * math.sin(q2)
        return (-s * qd2, -s * (qd1 + qd2), s * qd1, 0.0)

    def coriolis_transpose_qd(self, q2: float, qd1: float, qd2: float) -> Vec2:
        """C(q, qd)^T qd in closed form: the momentum observer's term (Mdot = C + C^T)."""
        return (0.0, -self.th2 * math.sin(q2) * qd1 * (qd1 + qd2))

    def gravity(self, q1: float, q2: float) -> Vec2:
        g2 = self.th5 * math.sin(q1 + q2)
        return (self.th4 * math.sin(q1) + g2, g2)

    def viscous_friction(self, qd1: float, qd2: float) -> Vec2:
        return (self.fv1 * qd1, self.fv2 * qd2)

    def friction(self, qd1: float, qd2: float) -> Vec2:
        """Viscous plus Coulomb friction f(qd), with sign(0) = 0."""
        return (
            self.fv1 * qd1 + self.fc1 * _sign(qd1),
            self.fv2 * qd2 + self.fc2 * _sign(qd2),
        )


def _sign(x: float) -> float:
    return (x > 0.0) - (x < 0.0)
