"""`drives.protocol: mit` and the `mit` section: validated like the rest, one line per mistake."""

from __future__ import annotations

import pytest

from tests.conftest import CONFIGS
from vfc_hil.config import ConfigError, load_config
from vfc_hil.drives.mit import codec as p
from vfc_hil.drives.mit.settings import settings_of as mit_settings

MIT = ("drives.protocol=mit", "limits.torque_nm=[18, 15]")  # the default presets: AK80-9s


def test_mit_is_chosen_by_name_and_its_ranges_are_the_presets_with_the_overrides() -> None:
    cfg = load_config(None, [*MIT, "mit.gear_ratio=[2, 1]", "mit.direction=[1, -1]"])
    assert cfg.drives.protocol == "mit"
    assert mit_settings(cfg).joint_ranges() == (p.PRESETS["ak80_9"], p.PRESETS["ak80_9"])
    assert (mit_settings(cfg).gear_ratio, mit_settings(cfg).direction) == ((2.0, 1.0), (1, -1))
    overrides = ["mit.preset=[ak10_9, mini_cheetah]", "mit.ranges.t_max=[null, 20]",
                 "mit.ranges.v_min=[-30, -30]"]  # fmt: skip
    cfg = load_config(None, [*MIT, *overrides])
    shoulder, elbow = mit_settings(cfg).joint_ranges()
    assert (shoulder.t_min, shoulder.t_max, shoulder.v_min) == (-65.0, 65.0, -30.0)
    assert (elbow.t_min, elbow.t_max, elbow.v_min, elbow.v_max) == (-18.0, 20.0, -30.0, 65.0)


def test_arm_mit_is_the_cicese_arm_direct_drive_on_an_ak10_9_and_an_ak80_9_over_pi() -> None:
    cfg = load_config(CONFIGS / "arm-mit.yaml")
    assert cfg.arm.name == "cicese"
    assert mit_settings(cfg).gear_ratio == (1.0, 1.0)
    shoulder, elbow = mit_settings(cfg).joint_ranges()
    assert (shoulder.t_max, elbow.t_max) == (65.0, 18.0)
    assert shoulder.p_max == elbow.p_max == pytest.approx(3.14159265)
    # 4x finer than the presets' +-12.5 rad: the Euler velocity's step at 400 Hz.
    assert shoulder.euler_velocity_quantum(0.0025) == pytest.approx(0.0384, abs=1e-4)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["mit.preset=[ak80_9, ak60_6]"], "mit.preset: unknown preset 'ak60_6' (one of: "
         "mini_cheetah, ak80_9, ak10_9, ak70_10)"),
        (["mit.ranges.t_max=18"], "mit.ranges: t_max: null (the presets') or a pair [joint1, "
         "joint2], got 18"),
        (["mit.ranges.t_max=[18, true]"], "mit.ranges: t_max: each is null (the preset's) or a "
         "finite number, got True"),
        (["mit.ranges.tmax=[1, 1]"], "mit.ranges.tmax: unknown key (did you mean 't_max'?)"),
        ([*MIT, "mit.ranges.t_min=[18, null]"], "mit.ranges.t_min: torque range [18.0, 18.0] is "
         "empty in single precision"),
        ([*MIT, "mit.ranges.p_max=[2, 12.5]"], "mit.ranges.p_max: joint 1's range of motion "
         "(limits.joint_deg) is [-2.967, 2.967] rad at the actuator, beyond its position range "
         "[-12.5, 2]: the position would wrap, and start-up could not tell where the arm is"),
        ([*MIT, "mit.gear_ratio=[1, 5]"], "mit.gear_ratio: joint 2's range of motion "
         "(limits.joint_deg) is [-14.84, 14.84] rad at the actuator, beyond its position range "
         "[-12.5, 12.5]: the position would wrap, and start-up could not tell where the arm is"),
        (["drives.protocol=mit"], "limits.torque_nm: joint 1's limit (150 N m) is beyond what "
         "its actuator can be sent (18 N m at the joint: torque range [-18, 18] N m, gear ratio "
         "1)"),
        ([*MIT, "mit.can_timeout_s=0.03"], "mit.can_timeout_s: (0.03 s) must be longer than "
         "loop.max_gap_s (0.03 s): the loop may send no command that long before it stops the "
         "run itself"),
        (["mit.can_timeout_s=3"], "mit.can_timeout_s: must be > 0 and at most 2.5 s (the "
         "firmware's 100000 cycles)"),
        (["mit.direction=[1, 0]"], "mit.direction: each is 1 or -1"),
        (["mit.torque_tolerance_nm=[-1, 0]"], "mit.torque_tolerance_nm: must be >= 0"),
        (["mit.state_timeout_s=0"], "mit.state_timeout_s: must be > 0"),
    ],
)  # fmt: skip
def test_mit_mistakes_are_one_line(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(None, overrides)
    assert str(err.value) == f"--set: {message}"


def test_the_mit_checks_apply_to_mit_actuators_only() -> None:
    """A CiA 402 arm keeps its 150 N m limit and any mit section it does not use."""
    cfg = load_config(None, ["mit.ranges.t_max=[1, 1]", "mit.can_timeout_s=0.01"])
    assert cfg.limits.torque_nm == (150.0, 15.0)
