"""`controller.anti_windup`: the law bounds its own torque's steps as the loop does, and on a
sample a limit changed undoes the updates of its integrators and adaptive estimates that ask for
more of what was cut (docs/model.md, Integrators that know the limits)."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import pytest

from tests.conftest import CONFIGS
from tests.test_controllers import CPR, FIELD, LIMITS, MODEL, T, diag
from vfc_hil.cli.main import main
from vfc_hil.config import ConfigError, load_config
from vfc_hil.control.controllers import (
    ControllerSetup,
    InverseDynamicsGains,
    InverseDynamicsVFC,
    TwoLoopGains,
    TwoLoopVFC,
)
from vfc_hil.control.friction import AdaptiveSettings
from vfc_hil.runtime.safety import TorqueSlew

ADAPTIVE = AdaptiveSettings((100.0, 0.5), 15.0, (0.008, 0.003), (30.0, 8.0), (0.0, 0.0))
ROBUST = str(CONFIGS / "arm-robust.yaml")


def make(
    kind: str, step_nm: tuple[float, float] | None, limits: tuple[float, float] = LIMITS
) -> InverseDynamicsVFC | TwoLoopVFC:
    setup = ControllerSetup(MODEL, FIELD, T, CPR, limits, adaptive=ADAPTIVE, torque_step_nm=step_nm)
    if kind == "inverse_dynamics":
        return InverseDynamicsVFC(setup, InverseDynamicsGains(diag(2000, 2000), diag(20, 20)))
    return TwoLoopVFC(setup, TwoLoopGains(diag(550, 550), diag(100, 100), diag(25, 25)))


def approach(n: int) -> list[tuple[int, int]]:
    """Encoder counts of an arm moving off the start posture (45, 90 deg), a little each cycle."""
    return [
        (round((0.785 + 2e-4 * k) * CPR[0] / (2 * math.pi)),
         round((1.571 - 3e-4 * k) * CPR[1] / (2 * math.pi)))
        for k in range(n)
    ]  # fmt: skip


def state(ctrl: InverseDynamicsVFC | TwoLoopVFC) -> tuple[object, ...]:
    assert ctrl.adaptive is not None
    return (ctrl.xi, getattr(ctrl, "z", None), ctrl.adaptive.fc_hat)


KINDS = ["inverse_dynamics", "two_loop"]


@pytest.mark.parametrize("kind", KINDS)
def test_its_steps_are_the_loops_bound_so_that_the_loops_never_acts(kind: str) -> None:
    bound = (0.5, 0.05)
    ctrl = make(kind, bound)
    slew = TorqueSlew(bound)
    taus = [ctrl.step(c).tau for c in approach(200)]
    assert ctrl.held > 0  # the approach asks for more than the bound
    for a, b in itertools.pairwise(taus):
        assert abs(b[0] - a[0]) <= bound[0] + 1e-12
        assert abs(b[1] - a[1]) <= bound[1] + 1e-12
    assert [slew(tau) for tau in taus] == taus
    assert slew.limited == 0


def test_what_would_ask_more_of_a_limited_joint_is_undone_the_rest_kept() -> None:
    """Conditional integration, update by update: each one's torque on a joint the limit cut
    (to first order: z_i and Fc_hat_i s_i on joint i, J^-1 dxi on both) of the sign of what was
    cut is undone."""
    ctrl = make("two_loop", (1.0, 1.0))
    assert isinstance(ctrl, TwoLoopVFC)
    assert ctrl.adaptive is not None
    before = ((0.0, 0.0), (0.0, 0.0), (1.0, 1.0), (0.0, 0.0))
    identity = (1.0, 0.0, 0.0, 1.0)
    ctrl.xi, ctrl.z, ctrl.adaptive.fc_hat = (1.0, 1.0), (1.0, 1.0), (2.0, 2.0)
    # Joint 1 was cut from above (it asked for more than it got), joint 2 from below.
    ctrl._hold_into_limits(before, (0.5, -0.5), identity, (1.0, 1.0), (0.0, 0.0))
    assert ctrl.xi == (0.0, 0.0)  # J^-1 dxi = (1, 1): more on joint 1
    assert ctrl.z == (0.0, 1.0)  # z1 up: more on joint 1, undone; z2 up: kept
    assert ctrl.adaptive.fc_hat == (1.0, 2.0)  # the same with s = (1, 1)
    assert ctrl.held == 1
    ctrl.xi, ctrl.z, ctrl.adaptive.fc_hat = (-1.0, 1.0), (-1.0, 1.0), (2.0, 2.0)
    ctrl._hold_into_limits(before, (0.5, -0.5), identity, (-1.0, 1.0), (0.0, 0.0))
    assert (ctrl.xi, ctrl.z, ctrl.adaptive.fc_hat) == ((-1.0, 1.0), (-1.0, 1.0), (2.0, 2.0))
    assert ctrl.held == 1  # nothing asked more: nothing held


@pytest.mark.parametrize("kind", KINDS)
def test_a_bound_that_binds_every_sample_holds_them_against_the_law_without_it(kind: str) -> None:
    ctrl = make(kind, (1e-9, 1e-9))
    free = make(kind, None)
    cycles = approach(20)
    ctrl.step(cycles[0])
    free.step(cycles[0])
    assert state(ctrl) == state(free)  # the first torque is free, as the loop leaves it
    for c in cycles[1:]:
        ctrl.step(c)
        free.step(c)
    assert ctrl.held == len(cycles) - 1
    assert state(ctrl) != state(free)


@pytest.mark.parametrize("kind", KINDS)
def test_with_no_limit_acting_it_is_the_law_without_it(kind: str) -> None:
    ctrl = make(kind, (1e9, 1e9), limits=(1e9, 1e9))
    free = make(kind, None, limits=(1e9, 1e9))
    for c in approach(50):
        assert ctrl.step(c) == free.step(c)
    assert ctrl.held == 0
    assert state(ctrl) == state(free)


def test_the_passive_law_refuses_it_naming_the_key() -> None:
    with pytest.raises(ConfigError) as err:
        load_config(None, ["controller.kind=passive", "controller.anti_windup=true"])
    assert "controller.anti_windup" in str(err.value)


# A plant of the box (configs/robustness-box.yaml, corner-04): 3 periods of actuation delay,
# inertias x1.6 and link 2 50 % heavier, at 0.3 m/s. The stiff inner loop of arm-robust asks
# for torque changes the step bound does not pass on the approach; its integrators wound up
# and the arm oscillated to joint 2's speed limit within 0.4 s.
CORNER_04 = [
    "plant.arm.coulomb_friction_nm=[1.7925,0.4335]",
    "plant.friction.model=stribeck",
    "plant.friction.static_ratio=1.0",
    "plant.friction.stribeck_velocity_rad_s=[0.05,0.05]",
    "plant.arm.mass_kg=[23.902,5.82]",
    "plant.arm.inertia_kgm2=[2.0256,0.1488]",
    "plant.arm.viscous_friction_nms=[1.144,0.0875]",
    "plant.actuation_delay_cycles=3",
    "field.speed_mps=0.3",
]


@pytest.mark.parametrize("anti_windup", [True, False])
def test_a_box_plant_that_stopped_the_robust_option_completes_with_it(
    tmp_path: Path, anti_windup: bool
) -> None:
    sets = [
        *CORNER_04,
        f"controller.anti_windup={str(anti_windup).lower()}",
        # The anti-windup alone: arm-robust's other two remedies off.
        "controller.velocity.estimator=euler",
        "controller.adaptive.two_loop.position_gain=[0, 0]",
        "run.duration_s=10",
    ]
    argv = ["simulate", "-c", ROBUST, "--out", str(tmp_path / "run"), "--no-figures"]
    for item in sets:
        argv += ["--set", item]
    code = main(argv)
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    if anti_windup:
        assert code == 0, s["stop_reason"]
        assert s["outcome"] == "completed"
        assert s["contour_error_m"]["peak_abs_ss"] < 0.5e-3  # measured 0.16 mm
    else:
        assert s["outcome"] == "stopped"
        assert "speed" in s["stop_reason"]
