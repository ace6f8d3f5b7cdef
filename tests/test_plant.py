"""The simulated arm: energy, agreement with the controller's model, encoders, delay."""

from __future__ import annotations

import dataclasses
import math

import pytest

from firmware_sim.plant import ArmPlant, PlantConfig
from vfc_hil.arm import CICESE, PELICAN, ArmParams
from vfc_hil.model import ArmModel, mulv2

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


def test_friction_only_dissipates() -> None:
    p = plant(coulomb=True)
    p.state = (0.3, 1.2, 0.5, -1.0)
    last = p.energy()
    for _ in range(400):
        p.advance(T)
        now = p.energy()
        assert now <= last + 1e-9
        last = now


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
    [({"max_substep_s": 0.0}, "max_substep"), ({"actuation_delay_cycles": 2}, "delay")],
)
def test_bad_plant_config_is_rejected(bad, match) -> None:
    cfg = dataclasses.replace(PlantConfig(CICESE, True, CPR, T, 0), **bad)
    with pytest.raises(ValueError, match=match):
        ArmPlant(cfg, Q0)
