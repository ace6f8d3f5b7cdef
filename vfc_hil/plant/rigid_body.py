"""Rigid-body plant of a vertical 2R arm with viscous and Coulomb friction.

Written from the physical parameters (masses, lengths, inertias) in its own Lagrangian form,
not from the controller's base-parameter model, so that an error in either shows up as a
disagreement instead of being copied into both.

Integration: classic RK4 over sub-steps, the torque held constant over the whole period (a
zero-order hold, as a drive's current loop does between two setpoints).

Brakes: a joint may be held (`set_brakes`), as a drive's brake holds it while the drive is
disabled: its velocity is zero, and the other joint moves alone (the held joint's reaction is
the brake's). The offline loop holds none.

Dry friction: Fc sign(qd) with sign(0) = 0 (Coulomb), or (Fc + (Fs - Fc) exp(-(qd/vs)^2))
sign(qd) (Stribeck), either times 1 + r sin(n q + phase) (position ripple). Coulomb's constant
level is evaluated at every RK4 stage with no stiction state: a joint whose net torque stays
below it chatters about zero velocity with an amplitude of about Fc h / M (h the sub-step), a
few mrad/s, whose mean friction balances the applied torque as static friction would. A shaped
level does not average so: at those speeds a Stribeck level is already below Fs (a joint broke
away at 79 % of Fs and crept 5 mrad before it, with 4 sub-steps at 400 Hz). A shaped friction
therefore sticks (`_advance_stick_slip`): a joint at rest stays at rest while the torque that
holds it is within its static level, and a moving joint that reaches zero velocity stops there.
"""

from __future__ import annotations

import math
from array import array
from collections import deque
from dataclasses import dataclass

from ..config import Config
from ..control.arm import ArmParams

State = tuple[float, float, float, float]  # q1, q2, qd1, qd2
Pair = tuple[float, float]
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class DryFriction:
    """The dry friction's shape beyond the Coulomb level Fc (the arm's): the default is Fc
    sign(qd) alone."""

    stribeck: bool = False
    static_nm: Pair = (0.0, 0.0)  # Fs per joint (Stribeck), at least Fc
    stribeck_velocity_rad_s: Pair = (0.01, 0.01)  # vs per joint (Stribeck)
    ripple_fraction: float = 0.0  # r: the level times 1 + r sin(n q + phase)
    ripple_cycles_per_rev: Pair = (12.0, 12.0)  # n per joint
    ripple_phase_rad: Pair = (0.0, 0.0)

    @property
    def shaped(self) -> bool:
        """Whether the level depends on the state (else it is Fc, as it always was)."""
        return self.stribeck or self.ripple_fraction != 0.0


COULOMB = DryFriction()


@dataclass(frozen=True)
class PlantConfig:
    """How the simulated arm differs from an ideal one, and how finely it is integrated."""

    arm: ArmParams
    coulomb_friction: bool
    counts_per_rev: tuple[int, int]
    max_substep_s: float
    actuation_delay_cycles: int = 0
    friction: DryFriction = COULOMB


class ArmPlant:
    """The arm's state, advanced in time under a held torque, read back through encoders."""

    def __init__(self, config: PlantConfig, q0: tuple[float, float]) -> None:
        if config.max_substep_s <= 0.0:
            raise ValueError("max_substep_s must be positive")
        if config.actuation_delay_cycles < 0:
            raise ValueError("actuation delay is a whole number of cycles >= 0")
        a = config.arm
        self.config = config
        self._l1, self._l2 = a.link_length_m
        lc1, lc2 = a.com_m
        m1, m2 = a.mass_kg
        i1, i2 = a.inertia_kgm2
        g0 = a.gravity_mps2
        # Lagrangian coefficients of the two-link arm.
        self._a = m1 * lc1 * lc1 + i1 + m2 * (self._l1 * self._l1 + lc2 * lc2) + i2
        self._b = m2 * self._l1 * lc2
        self._d = m2 * lc2 * lc2 + i2
        self._g1 = g0 * (m1 * lc1 + m2 * self._l1)
        self._g2 = g0 * m2 * lc2
        self._fv1, self._fv2 = a.viscous_friction_nms
        self._fc1, self._fc2 = a.coulomb_friction_nm if config.coulomb_friction else (0.0, 0.0)
        fr = config.friction
        # The default (Coulomb, no ripple) keeps its constant level, with no shaping arithmetic,
        # so its trajectory does not depend on the shaped terms' rounding.
        self._shaped = config.coulomb_friction and fr.shaped
        self._stribeck = fr.stribeck
        fs1, fs2 = fr.static_nm
        self._dfs1, self._dfs2 = fs1 - self._fc1, fs2 - self._fc2  # Fs - Fc
        vs1, vs2 = fr.stribeck_velocity_rad_s
        self._ivs1, self._ivs2 = 1.0 / vs1, 1.0 / vs2
        self._ripple = fr.ripple_fraction
        self._rn1, self._rn2 = fr.ripple_cycles_per_rev
        self._rp1, self._rp2 = fr.ripple_phase_rad
        self._counts_per_rad = (
            config.counts_per_rev[0] / TWO_PI,
            config.counts_per_rev[1] / TWO_PI,
        )
        self.state: State = (q0[0], q0[1], 0.0, 0.0)
        self.time_s = 0.0
        self._tau: tuple[float, float] = (0.0, 0.0)
        # The torques commanded and not yet applied, oldest first: n of them with a delay of n.
        self._pending: deque[tuple[float, float]] = deque(
            [(0.0, 0.0)] * config.actuation_delay_cycles
        )
        self._brakes: tuple[bool, bool] = (False, False)
        # (cycle start's time stamp, the tip's true speed then), the last ones, when kept.
        self.tip_speeds: deque[tuple[float, float]] | None = None

    # --- brakes ------------------------------------------------------------------------------
    @property
    def brakes(self) -> tuple[bool, bool]:
        """Which joints are held."""
        return self._brakes

    def set_brakes(self, brakes: tuple[bool, bool]) -> None:
        """Hold these joints from now on (a held joint stops at once), release the others."""
        self._brakes = (bool(brakes[0]), bool(brakes[1]))
        q1, q2, w1, w2 = self.state
        self.state = (q1, q2, 0.0 if self._brakes[0] else w1, 0.0 if self._brakes[1] else w2)

    def tip_speed(self) -> float:
        """|J(q) qd| of the plant's own state, m/s."""
        q1, q2, w1, w2 = self.state
        q12, w12 = q1 + q2, w1 + w2
        v1 = self._l1 * math.cos(q1) * w1 + self._l2 * math.cos(q12) * w12
        v2 = self._l1 * math.sin(q1) * w1 + self._l2 * math.sin(q12) * w12
        return math.hypot(v1, v2)

    def keep_tip_speeds(self, count: int) -> None:
        """Keep the tip's true speed at each of the last `count` cycle starts (`note_tip`)."""
        self.tip_speeds = deque(maxlen=count)

    def note_tip(self, timestamp: float) -> None:
        """A cycle start at `timestamp` (the host's time.time) saw the plant as it is now."""
        if self.tip_speeds is not None:
            self.tip_speeds.append((timestamp, self.tip_speed()))

    def peak_tip_speed(self, since: float, until: float) -> float | None:
        """The tip's most speed at the cycle starts from the last one before `since` to `until`
        (None: none kept)."""
        kept = self.tip_speeds
        if not kept:
            return None
        speeds = [v for t, v in kept if since <= t <= until]
        before = [v for t, v in kept if t < since]
        if before:
            speeds.append(before[-1])
        return max(speeds) if speeds else None

    def preload(self, tau: tuple[float, float]) -> None:
        """The torque the drives produce from their enable until the first torque commanded
        takes effect (with an actuation delay of n, the n periods before it): the hold torque
        they were enabled with, instead of zero."""
        self._pending = deque([tau] * len(self._pending))
        if not self._pending:
            self._tau = tau

    # --- inputs and outputs ------------------------------------------------------------------
    def command(self, tau: tuple[float, float]) -> None:
        """Set the torque to hold; with a delay of n cycles it takes effect n commands (one
        a cycle) later, the zero torque until then."""
        if self._pending:
            self._pending.append(tau)
            self._tau = self._pending.popleft()
        else:
            self._tau = tau

    @property
    def applied_torque(self) -> tuple[float, float]:
        return self._tau

    def encoder_counts(self) -> tuple[int, int]:
        """Positions as an incremental encoder reports them: floor to whole counts."""
        q1, q2, _, _ = self.state
        return (
            math.floor(q1 * self._counts_per_rad[0]),
            math.floor(q2 * self._counts_per_rad[1]),
        )

    # --- dynamics ----------------------------------------------------------------------------
    def acceleration(
        self, q1: float, q2: float, w1: float, w2: float, tau1: float, tau2: float
    ) -> tuple[float, float]:
        """Joint accelerations: M(q)^-1 (tau - c(q, qd) - g(q) - f(qd))."""
        c2 = math.cos(q2)
        bc2 = self._b * c2
        h = self._b * math.sin(q2)
        m11 = self._a + 2.0 * bc2
        m12 = self._d + bc2
        m22 = self._d
        g12 = self._g2 * math.sin(q1 + q2)
        fc1, fc2 = self.dry_levels(q1, q2, w1, w2) if self._shaped else (self._fc1, self._fc2)
        # Coriolis and centrifugal torques, gravity, friction (sign(0) = 0).
        r1 = (
            tau1
            + h * (2.0 * w1 * w2 + w2 * w2)
            - self._g1 * math.sin(q1)
            - g12
            - self._fv1 * w1
            - fc1 * ((w1 > 0.0) - (w1 < 0.0))
        )
        r2 = tau2 - h * w1 * w1 - g12 - self._fv2 * w2 - fc2 * ((w2 > 0.0) - (w2 < 0.0))
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    def dry_levels(self, q1: float, q2: float, w1: float, w2: float) -> Pair:
        """The dry friction's magnitude per joint at this state (its sign is the velocity's)."""
        f1, f2 = self._fc1, self._fc2
        if not self._shaped:
            return f1, f2
        if self._stribeck:
            u1 = w1 * self._ivs1
            u2 = w2 * self._ivs2
            f1 += self._dfs1 * math.exp(-u1 * u1)
            f2 += self._dfs2 * math.exp(-u2 * u2)
        if self._ripple:
            f1 *= 1.0 + self._ripple * math.sin(self._rn1 * q1 + self._rp1)
            f2 *= 1.0 + self._ripple * math.sin(self._rn2 * q2 + self._rp2)
        return f1, f2

    def derivative(self, s: State, tau: tuple[float, float]) -> State:
        q1, q2, w1, w2 = s
        a1, a2 = self.acceleration(q1, q2, w1, w2, tau[0], tau[1])
        return (w1, w2, a1, a2)

    def advance(self, dt: float) -> None:
        """Integrate over dt under the held torque, in equal RK4 sub-steps of at most the max."""
        if dt <= 0.0:
            return
        if all(self._brakes):
            self.time_s += dt  # nothing moves
            return
        if self._shaped:
            self._advance_stick_slip(dt)
            return
        if any(self._brakes):
            self._advance_braked(dt)
            return
        n = max(1, math.ceil(dt / self.config.max_substep_s - 1e-9))
        h = dt / n
        hh = 0.5 * h
        h6 = h / 6.0
        t1, t2 = self._tau
        acc = self.acceleration
        q1, q2, w1, w2 = self.state
        for _ in range(n):
            # Classic RK4 on (q, w) with dq/dt = w, dw/dt = acc(q, w), stage by stage.
            a11, a12 = acc(q1, q2, w1, w2, t1, t2)
            v21, v22 = w1 + hh * a11, w2 + hh * a12
            a21, a22 = acc(q1 + hh * w1, q2 + hh * w2, v21, v22, t1, t2)
            v31, v32 = w1 + hh * a21, w2 + hh * a22
            a31, a32 = acc(q1 + hh * v21, q2 + hh * v22, v31, v32, t1, t2)
            v41, v42 = w1 + h * a31, w2 + h * a32
            a41, a42 = acc(q1 + h * v31, q2 + h * v32, v41, v42, t1, t2)
            q1 += h6 * (w1 + 2.0 * v21 + 2.0 * v31 + v41)
            q2 += h6 * (w2 + 2.0 * v22 + 2.0 * v32 + v42)
            w1 += h6 * (a11 + 2.0 * a21 + 2.0 * a31 + a41)
            w2 += h6 * (a12 + 2.0 * a22 + 2.0 * a32 + a42)
        self.state = (q1, q2, w1, w2)
        self.time_s += dt

    def _advance_stick_slip(self, dt: float) -> None:
        """`advance` with stiction: each sub-step first decides which joints stick (at rest, held
        within the static level, or braked) and which slide (with the friction's sign fixed for
        the sub-step: the velocity's, or the way the joint breaks away), then integrates by RK4
        with the held joints at rest; a sliding joint whose velocity changed sign stops."""
        n = max(1, math.ceil(dt / self.config.max_substep_s - 1e-9))
        h = dt / n
        q1, q2, w1, w2 = self.state
        for _ in range(n):
            held, signs = self._stick_or_slide(q1, q2, w1, w2)
            acc = self._held_acceleration
            k11, k12 = acc(q1, q2, w1, w2, held, signs)
            v21, v22 = w1 + 0.5 * h * k11, w2 + 0.5 * h * k12
            k21, k22 = acc(q1 + 0.5 * h * w1, q2 + 0.5 * h * w2, v21, v22, held, signs)
            v31, v32 = w1 + 0.5 * h * k21, w2 + 0.5 * h * k22
            k31, k32 = acc(q1 + 0.5 * h * v21, q2 + 0.5 * h * v22, v31, v32, held, signs)
            v41, v42 = w1 + h * k31, w2 + h * k32
            k41, k42 = acc(q1 + h * v31, q2 + h * v32, v41, v42, held, signs)
            q1 += h / 6.0 * (w1 + 2.0 * v21 + 2.0 * v31 + v41)
            q2 += h / 6.0 * (w2 + 2.0 * v22 + 2.0 * v32 + v42)
            w1 += h / 6.0 * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
            w2 += h / 6.0 * (k12 + 2.0 * k22 + 2.0 * k32 + k42)
            # A velocity that crossed zero within the sub-step stops there; the next one decides.
            if w1 * signs[0] < 0.0:
                w1 = 0.0
            if w2 * signs[1] < 0.0:
                w2 = 0.0
        self.state = (q1, q2, w1, w2)
        self.time_s += dt

    def _stick_or_slide(
        self, q1: float, q2: float, w1: float, w2: float
    ) -> tuple[tuple[bool, bool], tuple[float, float]]:
        """Which joints are held over the next sub-step, and the friction's sign of each that
        slides (0 for a held one). A joint at rest stays while the torque that holds it at rest,
        the sliding joint's motion given, is within its static level; else, the one beyond it
        most first, it breaks away the way that torque pushes."""
        signs = [float((w1 > 0.0) - (w1 < 0.0)), float((w2 > 0.0) - (w2 < 0.0))]
        held = [not signs[0], not signs[1]]  # a braked joint's velocity is zero
        if not (held[0] or held[1]):
            return (False, False), (signs[0], signs[1])
        r = self._residual_without_dry(q1, q2, w1, w2, self._tau)
        f = self.dry_levels(q1, q2, w1, w2)
        m12 = self._d + self._b * math.cos(q2)
        for _ in range(2):
            a1, a2 = self._solve(q2, r[0] - f[0] * signs[0], r[1] - f[1] * signs[1], held)
            need = (r[0] - m12 * a2, r[1] - m12 * a1)  # a held joint's own acceleration is 0
            excess = [
                abs(need[j]) - f[j] if held[j] and not self._brakes[j] else -math.inf
                for j in (0, 1)
            ]
            j = 0 if excess[0] >= excess[1] else 1
            if excess[j] <= 0.0:
                break
            held[j] = False
            signs[j] = float((need[j] > 0.0) - (need[j] < 0.0))
        return (held[0], held[1]), (signs[0], signs[1])

    def _held_acceleration(
        self,
        q1: float,
        q2: float,
        w1: float,
        w2: float,
        held: tuple[bool, bool],
        signs: tuple[float, float],
    ) -> tuple[float, float]:
        """The accelerations at this RK4 stage: the held joints' zero, the sliding ones' with
        their friction's level at this state and its sign fixed for the sub-step."""
        r1, r2 = self._residual_without_dry(q1, q2, w1, w2, self._tau)
        f1, f2 = self.dry_levels(q1, q2, w1, w2)
        return self._solve(q2, r1 - f1 * signs[0], r2 - f2 * signs[1], held)

    def _residual_without_dry(
        self, q1: float, q2: float, w1: float, w2: float, tau: tuple[float, float]
    ) -> tuple[float, float]:
        """tau - c(q, qd) - g(q) - Fv qd per joint: what the dry friction holds or gives way to."""
        h = self._b * math.sin(q2)
        g12 = self._g2 * math.sin(q1 + q2)
        t1, t2 = tau
        r1 = t1 + h * (2.0 * w1 * w2 + w2 * w2) - self._g1 * math.sin(q1) - g12 - self._fv1 * w1
        r2 = t2 - h * w1 * w1 - g12 - self._fv2 * w2
        return r1, r2

    def _solve(
        self, q2: float, r1: float, r2: float, held: tuple[bool, bool] | list[bool]
    ) -> tuple[float, float]:
        """M(q)^-1 r with the held joints' accelerations zero (their reaction is the friction's
        or the brake's)."""
        c2 = math.cos(q2)
        if held[0]:
            return 0.0, (0.0 if held[1] else r2 / self._d)
        m11 = self._a + 2.0 * self._b * c2
        if held[1]:
            return r1 / m11, 0.0
        m12 = self._d + self._b * c2
        det = m11 * self._d - m12 * m12
        return (self._d * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    def _advance_braked(self, dt: float) -> None:
        """`advance` with one joint held: the free one alone, RK4 on its own (q, w)."""
        self.time_s += dt
        free = 0 if self._brakes[1] else 1
        n = max(1, math.ceil(dt / self.config.max_substep_s - 1e-9))
        h = dt / n
        q = list(self.state[:2])
        w = self.state[2 + free]
        tau = self._tau

        def acc(qf: float, wf: float) -> float:
            q[free] = qf
            vel = [0.0, 0.0]
            vel[free] = wf
            r = self._residual(q[0], q[1], vel[0], vel[1], tau)
            c2 = math.cos(q[1])
            m_ff = self._a + 2.0 * self._b * c2 if free == 0 else self._d
            return r[free] / m_ff

        qf = q[free]
        for _ in range(n):
            a1 = acc(qf, w)
            a2 = acc(qf + 0.5 * h * w, w + 0.5 * h * a1)
            a3 = acc(qf + 0.5 * h * (w + 0.5 * h * a1), w + 0.5 * h * a2)
            a4 = acc(qf + h * (w + 0.5 * h * a2), w + h * a3)
            qf, w = (qf + h / 6.0 * (w + 2.0 * (w + 0.5 * h * a1) + 2.0 * (w + 0.5 * h * a2)
                                     + (w + h * a3)),
                     w + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4))  # fmt: skip
        q[free] = qf
        vel = [0.0, 0.0]
        vel[free] = w
        self.state = (q[0], q[1], vel[0], vel[1])

    def _residual(
        self, q1: float, q2: float, w1: float, w2: float, tau: tuple[float, float]
    ) -> tuple[float, float]:
        """tau - c(q, qd) - g(q) - f(qd) per joint, the Coulomb level's relay (sign(0) = 0): the
        braked integration's; a shaped friction's is `_held_acceleration`'s."""
        r1, r2 = self._residual_without_dry(q1, q2, w1, w2, tau)
        return (
            r1 - self._fc1 * ((w1 > 0.0) - (w1 < 0.0)),
            r2 - self._fc2 * ((w2 > 0.0) - (w2 < 0.0)),
        )

    def energy(self) -> float:
        """Kinetic plus potential energy (zero with both links hanging down at rest)."""
        q1, q2, w1, w2 = self.state
        c2 = math.cos(q2)
        m11 = self._a + 2.0 * self._b * c2
        m12 = self._d + self._b * c2
        kinetic = 0.5 * (m11 * w1 * w1 + 2.0 * m12 * w1 * w2 + self._d * w2 * w2)
        potential = self._g1 * (1.0 - math.cos(q1)) + self._g2 * (1.0 - math.cos(q1 + q2))
        return kinetic + potential


class TruthRecorder:
    """The plant's state at each cycle's sample instant (what its encoders were read from), kept
    in memory, at most `cycles` of them: nothing is written on the control loop's path; the run
    writes them out when it is over (`vfc_hil.rundir.truth`)."""

    __slots__ = ("_states", "capacity")

    def __init__(self, cycles: int) -> None:
        self.capacity = cycles
        self._states = array("d")  # q1, q2, qd1, qd2 of cycle 0, then of cycle 1, ...

    def __len__(self) -> int:
        return len(self._states) // 4

    def record(self, cycle: int, state: State) -> None:
        """Keep the state of `cycle`: the next one, or again one kept (a phase that resumed
        without advancing); one beyond the capacity, or past a gap, is not kept."""
        n = len(self._states) // 4
        if cycle == n and n < self.capacity:
            self._states.extend(state)
        elif 0 <= cycle < n:
            self._states[4 * cycle : 4 * cycle + 4] = array("d", state)

    def state(self, cycle: int) -> State:
        s = self._states
        return s[4 * cycle], s[4 * cycle + 1], s[4 * cycle + 2], s[4 * cycle + 3]

    def states(self) -> array[float]:
        """All kept states, flat: 4 numbers a cycle."""
        return self._states


def friction_from_config(cfg: Config) -> DryFriction:
    """The dry friction's shape of `plant.friction`, its levels from the plant's arm."""
    f = cfg.plant.friction
    n1, n2 = f.ripple_cycles_per_rev
    p1, p2 = f.ripple_phase_deg
    return DryFriction(
        stribeck=f.model == "stribeck",
        static_nm=f.static_levels(cfg.plant_arm.coulomb_friction_nm),
        stribeck_velocity_rad_s=f.stribeck_velocity_rad_s,
        ripple_fraction=f.ripple_fraction,
        ripple_cycles_per_rev=(float(n1), float(n2)),
        ripple_phase_rad=(math.radians(p1), math.radians(p2)),
    )


# The cycle starts of the stop's category 0 steps, and a few before its decision, kept too.
TIP_MARGIN = 64


def tip_speeds_kept(cfg: Config) -> int:
    """How many cycle starts' tip speeds a simulated arm keeps: the longest controlled stop's
    (stop.max_s) and a margin."""
    return math.ceil(cfg.stop.max_s / cfg.loop.period_s) + TIP_MARGIN


def plant_from_config(cfg: Config) -> ArmPlant:
    """The simulated arm described by a run configuration, at its initial posture: the
    controller's arm with `plant.arm` over it, the friction of `plant.friction`."""
    p = cfg.plant
    q1, q2 = p.initial_q_deg
    return ArmPlant(
        PlantConfig(
            arm=cfg.plant_arm,
            coulomb_friction=p.coulomb_friction,
            counts_per_rev=p.encoder_counts_per_rev,
            max_substep_s=cfg.loop.period_s / p.substeps,
            actuation_delay_cycles=p.actuation_delay_cycles,
            friction=friction_from_config(cfg),
        ),
        (math.radians(q1), math.radians(q2)),
    )
