"""The simulated arm: energy, agreement with the controller's model, encoders, delay, the dry
friction's models, and its configuration apart from the controller's."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from tests.conftest import CONFIGS
from vfc_hil.config import load_config
from vfc_hil.config.build import build_controller
from vfc_hil.control.arm import CICESE, PELICAN, ArmParams
from vfc_hil.control.model import ArmModel, mulv2
from vfc_hil.plant.rigid_body import ArmPlant, DryFriction, PlantConfig, plant_from_config
from vfc_hil.rundir.samples import SampleLog, read_samples
from vfc_hil.runs.offline import hold_torque, simulate

CPR = (1_024_000, 655_360)
T = 0.0025
Q0 = (math.pi / 4, math.pi / 2)
FRICTIONLESS = dataclasses.replace(
    CICESE, viscous_friction_nms=(0.0, 0.0), coulomb_friction_nm=(0.0, 0.0)
)


def plant(arm: ArmParams = CICESE, coulomb: bool = True, delay: int = 0, substeps: int = 4):
    return ArmPlant(PlantConfig(arm, coulomb, CPR, T / substeps, delay), Q0)


def test_energy_is_conserved_without_friction_or_torque() -> None:
    """RK4 at T/4 over 10 s of free swinging: relative energy drift below 1e-6."""
    p = plant(FRICTIONLESS)
    p.state = (0.3, 1.2, 0.5, -1.0)
    e0 = p.energy()
    for _ in range(int(10.0 / T)):
        p.advance(T)
    assert abs(p.energy() - e0) / e0 < 1e-6


@pytest.mark.parametrize("shaped", [False, True], ids=["coulomb", "stribeck-sticking"])
def test_friction_only_dissipates(shaped: bool) -> None:
    """Free swinging from a moving state until it comes to rest: the energy never rises (with
    stiction, the joints' stops and sticking included)."""
    friction = DryFriction(stribeck=True, static_nm=(14.0, 3.5)) if shaped else DryFriction()
    p = ArmPlant(PlantConfig(CICESE, True, CPR, T / 4, 0, friction), Q0)
    p.state = (0.3, 1.2, 0.5, -1.0)
    last = p.energy()
    for _ in range(2000):
        p.advance(T)
        now = p.energy()
        assert now <= last + 1e-9
        last = now
    if shaped:
        assert p.state[2:] == (0.0, 0.0)  # at rest, and held there exactly


@pytest.mark.parametrize("arm", [CICESE, PELICAN], ids=["cicese", "pelican"])
@pytest.mark.parametrize(
    "state", [(0.3, 1.2, 0.5, -1.0), (-1.0, 2.5, -0.2, 0.7), (math.pi / 4, math.pi / 2, 0.0, 0.0)]
)
def test_plant_and_controller_model_agree(arm: ArmParams, state) -> None:
    """Two independent derivations: the model's tau = M qdd + C qd + g + f, fed to the plant,
    gives back the same qdd."""
    model = ArmModel(arm)
    p = plant(arm)
    q1, q2, w1, w2 = state
    qdd = (0.7, -1.3)
    mq = mulv2(model.mass_matrix(q2), qdd)
    cq = mulv2(model.coriolis(q2, w1, w2), (w1, w2))
    g = model.gravity(q1, q2)
    f = model.friction(w1, w2)
    tau = (mq[0] + cq[0] + g[0] + f[0], mq[1] + cq[1] + g[1] + f[1])
    d = p.derivative(state, tau)
    assert d[:2] == (w1, w2)
    assert d[2:] == pytest.approx(qdd, rel=1e-9, abs=1e-9)


def test_gravity_torque_holds_the_arm_still() -> None:
    model = ArmModel(CICESE)
    p = plant(coulomb=False)
    p.command(model.gravity(*Q0))
    for _ in range(400):
        p.advance(T)
    assert p.state == pytest.approx((*Q0, 0.0, 0.0), abs=1e-9)


def test_encoder_counts_floor_to_whole_counts() -> None:
    p = plant()
    assert p.encoder_counts() == (128_000, 163_840)  # exactly 1/8 and 1/4 of a turn
    p.state = (-1e-9, 2 * math.pi / CPR[1] * 10.5, 0.0, 0.0)
    assert p.encoder_counts() == (-1, 10)


def test_one_cycle_actuation_delay_applies_the_previous_command() -> None:
    p = plant(delay=1)
    p.command((5.0, 1.0))
    assert p.applied_torque == (0.0, 0.0)
    p.advance(T)
    p.command((6.0, 2.0))
    assert p.applied_torque == (5.0, 1.0)
    undelayed = plant(delay=0)
    undelayed.command((5.0, 1.0))
    assert undelayed.applied_torque == (5.0, 1.0)


def test_advance_splits_into_substeps_no_longer_than_the_maximum() -> None:
    """Same dt in 4 sub-steps or in 40: RK4's error is far below the encoder resolution."""
    coarse, fine = plant(FRICTIONLESS, substeps=4), plant(FRICTIONLESS, substeps=40)
    for p in (coarse, fine):
        p.state = (0.3, 1.2, 0.5, -1.0)
        for _ in range(400):
            p.advance(T)
    assert coarse.state == pytest.approx(fine.state, abs=1e-8)


@pytest.mark.parametrize(
    ("bad", "match"),
    [({"max_substep_s": 0.0}, "max_substep"), ({"actuation_delay_cycles": -1}, "delay")],
)
def test_bad_plant_config_is_rejected(bad, match) -> None:
    cfg = dataclasses.replace(PlantConfig(CICESE, True, CPR, T, 0), **bad)
    with pytest.raises(ValueError, match=match):
        ArmPlant(cfg, Q0)


# --- dry friction --------------------------------------------------------------------------
DRY = dataclasses.replace(CICESE, coulomb_friction_nm=(4.0, 1.0))  # levels exact in binary
STRIBECK = DryFriction(stribeck=True, static_nm=(6.0, 1.5), stribeck_velocity_rad_s=(0.02, 0.05))
RIPPLE = DryFriction(ripple_fraction=0.2, ripple_cycles_per_rev=(12.0, 7.0),
                     ripple_phase_rad=(0.0, math.pi / 2))  # fmt: skip


def dry_plant(friction: DryFriction, coulomb: bool = True) -> ArmPlant:
    return ArmPlant(PlantConfig(DRY, coulomb, CPR, T / 4, 0, friction), Q0)


def test_coulomb_friction_is_its_level_at_any_state() -> None:
    p = dry_plant(DryFriction())
    for state in [(0.0, 0.0, 0.0, 0.0), (1.0, -2.0, 1e-9, -5.0), (3.0, 0.3, -0.01, 0.02)]:
        assert p.dry_levels(*state) == (4.0, 1.0)


def test_stribeck_falls_from_the_static_level_to_coulomb() -> None:
    p = dry_plant(STRIBECK)
    assert p.dry_levels(0.3, 1.2, 0.0, 0.0) == (6.0, 1.5)  # at rest: Fs exactly
    # At the Stribeck velocity: Fc + (Fs - Fc) / e, either sign.
    expected = (4.0 + 2.0 * math.exp(-1.0), 1.0 + 0.5 * math.exp(-1.0))
    assert p.dry_levels(0.3, 1.2, 0.02, -0.05) == expected
    assert p.dry_levels(0.3, 1.2, -0.02, 0.05) == expected
    assert p.dry_levels(0.3, 1.2, 0.04, 0.1) == (
        4.0 + 2.0 * math.exp(-4.0),
        1.0 + 0.5 * math.exp(-4.0),
    )
    assert p.dry_levels(0.3, 1.2, 2.0, -5.0) == (4.0, 1.0)  # 100 vs: Coulomb exactly


def test_ripple_varies_the_level_with_each_joints_angle() -> None:
    p = dry_plant(RIPPLE)
    q1, q2 = math.pi / 24, 0.4  # sin(12 q1) = 1; joint 2 at its own angle and phase
    f1, f2 = p.dry_levels(q1, q2, 0.5, 0.5)
    assert f1 == 4.0 * (1.0 + 0.2 * math.sin(12.0 * q1))
    assert f1 == pytest.approx(4.8, abs=1e-12)
    assert f2 == 1.0 * (1.0 + 0.2 * math.sin(7.0 * q2 + math.pi / 2))
    assert p.dry_levels(-q1, 0.0, 0.5, 0.5) == pytest.approx((3.2, 1.2), abs=1e-12)
    # Stribeck and ripple together: the whole dry level is rippled.
    both = dry_plant(dataclasses.replace(STRIBECK, ripple_fraction=0.2))
    assert both.dry_levels(q1, 0.0, 0.0, 0.0) == pytest.approx((6.0 * 1.2, 1.5), abs=1e-12)


@pytest.mark.parametrize(
    "friction", [DryFriction(), STRIBECK, RIPPLE], ids=["coulomb", "stribeck", "ripple"]
)
def test_the_dynamics_subtract_the_dry_level_against_the_velocity(friction: DryFriction) -> None:
    """The plant's acceleration is that of the plant without dry friction under the torque
    less the level times sign(qd); sign(0) = 0."""
    p, none = dry_plant(friction), dry_plant(friction, coulomb=False)
    for q1, q2, w1, w2 in [(0.3, 1.2, 0.01, -0.03), (1.1, 2.0, -0.5, 0.0), (0.2, 0.9, 0.0, 0.2)]:
        f1, f2 = p.dry_levels(q1, q2, w1, w2)
        s1, s2 = (w1 > 0) - (w1 < 0), (w2 > 0) - (w2 < 0)
        got = p.acceleration(q1, q2, w1, w2, 3.0, 0.5)
        want = none.acceleration(q1, q2, w1, w2, 3.0 - f1 * s1, 0.5 - f2 * s2)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_without_coulomb_friction_no_model_adds_any() -> None:
    for friction in (STRIBECK, RIPPLE):
        assert dry_plant(friction, coulomb=False).dry_levels(0.3, 0.1, 0.0, 0.3) == (0.0, 0.0)


def test_a_torque_between_coulomb_and_static_breaks_away_only_without_stribeck() -> None:
    """Joint 2 held against gravity plus 1.2 Fc: under Coulomb friction it slides, under
    Stribeck friction (Fs = 1.5 Fc) it sticks: neither joint moves at all."""
    model = ArmModel(DRY)
    moved = {}
    for name, friction in (("coulomb", DryFriction()), ("stribeck", STRIBECK)):
        p = dry_plant(friction)
        q1, q2 = p.state[0], p.state[1]
        g1, g2 = model.gravity(q1, q2)
        p.command((g1, g2 + 1.2))
        for _ in range(400):
            p.advance(T)
        moved[name] = abs(p.state[1] - q2)
        if name == "stribeck":
            assert p.state == (q1, q2, 0.0, 0.0)
    assert moved["coulomb"] > 1.0


# The box's worst dry friction on joint 2 (configs/robustness-box.yaml): Coulomb x3, static
# 2.5 x that, vs 0.05 rad/s, inertias x1.6. Chattering about zero velocity without a stiction
# state, this joint broke away at 79 % of Fs and crept 5 mrad before it.
BOX_ARM = dataclasses.replace(
    CICESE, coulomb_friction_nm=(21.51, 5.202), inertia_kgm2=(2.0256, 0.1488)
)
BOX_FRICTION = DryFriction(
    stribeck=True, static_nm=(53.775, 13.005), stribeck_velocity_rad_s=(0.05, 0.05)
)


@pytest.mark.parametrize("substeps", [4, 64])
def test_a_joint_breaks_away_at_its_static_level_whatever_the_sub_step(substeps: int) -> None:
    """Joint 2's torque beyond gravity ramped by 0.01 N m a period from 12.5 N m: not a count
    of motion (of either joint) until it passes Fs, then it goes."""
    p = ArmPlant(PlantConfig(BOX_ARM, True, CPR, T / substeps, 0, BOX_FRICTION), Q0)
    g1, g2 = ArmModel(BOX_ARM).gravity(*Q0)
    start = p.state
    extra = 12.5
    while p.state == start and extra < 14.0:
        extra += 0.01
        p.command((g1, g2 + extra))
        p.advance(T)
    assert extra == pytest.approx(13.005, abs=0.011)
    assert p.state[0] == start[0]  # joint 1 held by its own static level against the reaction


def test_a_sliding_joint_that_comes_to_rest_sticks_there() -> None:
    """Joint 2 set turning at 0.5 rad/s under the gravity hold alone: friction stops it, and from
    then on its velocity is exactly zero and its angle does not change (no chatter)."""
    p = ArmPlant(PlantConfig(BOX_ARM, True, CPR, T / 4, 0, BOX_FRICTION), Q0)
    g = ArmModel(BOX_ARM).gravity(*Q0)
    p.state = (Q0[0], Q0[1], 0.0, 0.5)
    p.command(g)
    stopped_at = None
    for k in range(200):
        p.advance(T)
        if p.state[3] == 0.0 and stopped_at is None:
            stopped_at = k, p.state
        if stopped_at is not None:
            assert p.state[1:] == (stopped_at[1][1], 0.0, 0.0)
    assert stopped_at is not None
    assert stopped_at[0] < 100
    assert p.state[1] > Q0[1]  # it turned the way it was going before it stopped


@pytest.mark.parametrize(("static_nm", "holds"), [(1000.0, True), (1e-3, False)])
def test_a_stuck_joint_holds_against_the_other_joints_motion_within_its_level(
    static_nm: float, holds: bool
) -> None:
    """Joint 1 driven 20 N m beyond its friction and gravity while joint 2 is at rest under its
    gravity hold: the coupling's reaction is held by a large static level and not by a tiny one."""
    arm = dataclasses.replace(CICESE, coulomb_friction_nm=(1e-3, 1e-3))
    friction = DryFriction(stribeck=True, static_nm=(1e-3, static_nm))
    p = ArmPlant(PlantConfig(arm, True, CPR, T / 4, 0, friction), Q0)
    g1, g2 = ArmModel(arm).gravity(*Q0)
    p.command((g1 + 20.0, g2))
    for _ in range(40):
        p.advance(T)
    assert p.state[0] > Q0[0] + 0.01
    assert (p.state[1] == Q0[1]) is holds


def test_while_both_joints_slide_the_stiction_model_integrates_as_the_relay_does() -> None:
    """A shaped friction equal to Coulomb's (Stribeck with Fs = Fc), both joints moving and not
    reversing: the stick-slip integration follows the plain one's trajectory."""
    shaped = dry_plant(DryFriction(stribeck=True, static_nm=(4.0, 1.0)))
    plain = dry_plant(DryFriction())
    for p in (shaped, plain):
        p.state = (Q0[0], Q0[1], 0.8, -0.6)
        p.command((30.0, -2.0))
    for _ in range(40):
        shaped.advance(T)
        plain.advance(T)
        assert shaped.state[2] > 0.0
        assert shaped.state[3] < 0.0
    assert shaped.state == pytest.approx(plain.state, rel=1e-12, abs=1e-12)


# --- actuation delay -----------------------------------------------------------------------
@pytest.mark.parametrize("n", [0, 1, 2, 5])
def test_a_torque_takes_effect_exactly_n_cycles_later(n: int) -> None:
    p = plant(delay=n)
    applied = []
    for k in range(10):
        p.command((float(k + 1), -float(k + 1)))
        applied.append(p.applied_torque)
        p.advance(T)
    assert applied == [(0.0, 0.0)] * n + [(float(k + 1), -float(k + 1)) for k in range(10 - n)]


def test_simulate_with_a_longer_delay_acts_that_much_later(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Through the offline loop: with a delay of 3 the torques the plant holds are those logged
    three cycles before (before them the gravity hold torque start-up enabled the drives with)."""
    cfg = load_config(
        CONFIGS / "arm.yaml", ["run.duration_s=0.05", "plant.actuation_delay_cycles=3"]
    )
    held = []
    original = ArmPlant.advance

    def spy(self: ArmPlant, dt: float) -> None:
        held.append(self.applied_torque)
        original(self, dt)

    monkeypatch.setattr(ArmPlant, "advance", spy)
    hold = hold_torque(cfg, plant_from_config(cfg))
    assert hold == (28.5, 1.29)  # the model's gravity at the start, as the drives receive it
    with SampleLog(tmp_path / "samples.csv", 100) as log:
        simulate(cfg, log)
    s = read_samples(tmp_path / "samples.csv")
    logged = list(zip(s["tau1"].tolist(), s["tau2"].tolist(), strict=True))
    assert len(held) == len(logged) == 20
    assert held == [hold] * 3 + logged[:-3]


# --- the plant apart from the controller's model -------------------------------------------
def test_plant_arm_changes_the_plant_and_not_the_controller() -> None:
    overrides = ["plant.arm.mass_kg=[25, 4.66]", "plant.arm.coulomb_friction_nm=[3.5, 0.9]"]
    cfg = load_config(CONFIGS / "arm.yaml", overrides)
    plant_ = plant_from_config(cfg)
    assert plant_.config.arm == dataclasses.replace(
        CICESE, mass_kg=(25.0, 4.66), coulomb_friction_nm=(3.5, 0.9)
    )
    assert plant_.dry_levels(0.0, 0.0, 1.0, 1.0) == (3.5, 0.9)
    model = build_controller(cfg).model
    reference = ArmModel(CICESE)
    assert [getattr(model, k) for k in ArmModel.__slots__] == [
        getattr(reference, k) for k in ArmModel.__slots__
    ]


def test_plant_from_config_takes_the_friction_section() -> None:
    cfg = load_config(None, ["plant.friction.model=stribeck", "plant.friction.static_nm=[null, 2]",
                             "plant.friction.ripple_fraction=0.1",
                             "plant.friction.ripple_phase_deg=[90, 0]"])  # fmt: skip
    fr = plant_from_config(cfg).config.friction
    assert fr == DryFriction(
        stribeck=True,
        static_nm=(1.5 * 7.17, 2.0),
        stribeck_velocity_rad_s=(0.01, 0.01),
        ripple_fraction=0.1,
        ripple_cycles_per_rev=(12.0, 12.0),
        ripple_phase_rad=(math.pi / 2, 0.0),
    )
    # The defaults: Coulomb alone, the constant level of old.
    assert not plant_from_config(load_config(None)).config.friction.shaped


def test_a_braked_joint_holds_and_the_free_one_falls_alone() -> None:
    """Joint 2 braked: it keeps its angle and zero velocity while joint 1, unheld, falls; both
    braked, nothing moves; released, the arm integrates as before."""
    cfg = load_config(None, [])
    plant = plant_from_config(cfg)
    q0 = plant.state
    plant.set_brakes((True, True))
    plant.advance(0.1)
    assert plant.state == q0
    plant.set_brakes((False, True))
    plant.advance(0.1)
    q1, q2, w1, w2 = plant.state
    assert (q2, w2) == (q0[1], 0.0)
    assert q1 != q0[0]  # unheld, zero torque: it falls
    assert w1 != 0.0
    plant.set_brakes((True, True))
    assert plant.state[2:] == (0.0, 0.0)  # a brake stops its joint at once


def test_with_a_sticking_friction_a_braked_joint_holds_and_the_free_one_moves_alone() -> None:
    """The stick-slip integration keeps the brakes: joint 1 braked keeps its angle exactly though
    its gravity (about 27 N m) is beyond its static level (14), while joint 2, its gravity beyond
    its own, falls; both braked, nothing moves."""
    arm = dataclasses.replace(CICESE, coulomb_friction_nm=(7.17, 0.5))
    friction = DryFriction(stribeck=True, static_nm=(14.0, 0.8))
    p = ArmPlant(PlantConfig(arm, True, CPR, T / 4, 0, friction), Q0)
    p.set_brakes((True, False))
    for _ in range(40):
        p.advance(T)
    q1, q2, w1, w2 = p.state
    assert (q1, w1) == (Q0[0], 0.0)
    assert q2 != Q0[1]
    assert w2 != 0.0
    p.set_brakes((False, False))
    p.advance(T)
    assert p.state[0] != Q0[0]  # released, joint 1 breaks away: the brake was what held it
    p.set_brakes((True, True))
    held = p.state
    p.advance(0.1)
    assert p.state == held
