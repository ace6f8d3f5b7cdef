"""`controller.velocity.estimator: observer`: the joint velocity from an extended state observer
driven by the commanded acceleration (docs/model.md, The velocity)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import CONFIGS
from vfc_hil.cli.main import main
from vfc_hil.config import ConfigError, load_config
from vfc_hil.control.velocity import (
    VelocityObserver,
    VelocitySettings,
    bandwidth_for,
    observer_gains,
    quantization_noise,
)

T = 0.0025
ROBUST = str(CONFIGS / "arm-robust.yaml")


@pytest.mark.parametrize("bandwidth", [50.0, 250.0, 390.0])
def test_the_gains_put_the_three_error_poles_at_exp_minus_omega_t(bandwidth: float) -> None:
    l1, l2, l3 = observer_gains(T, bandwidth)
    f = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    error = (np.eye(3) - np.array([[l1], [l2], [l3]]) @ np.array([[1.0, 0.0, 0.0]])) @ f
    # The characteristic polynomial, not the eigenvalues: a triple root's computed values
    # scatter by the cube root of rounding.
    pole = math.exp(-bandwidth * T)
    np.testing.assert_allclose(np.poly(error), np.poly([pole, pole, pole]), atol=1e-12)


def motion(k: int) -> tuple[float, float, float]:
    """q, qd, qdd of a joint swinging at 1 Hz, 0.2 rad: the acceleration a law would command."""
    w = 2 * math.pi
    t = k * T
    return 0.2 * math.sin(w * t), 0.2 * w * math.cos(w * t), -0.2 * w * w * math.sin(w * t)


def observe(
    counts_per_rev: float, delay: int, told: int, bandwidth: float = 250.0, n: int = 2000
) -> tuple[float, float]:
    """RMS velocity error (rad/s) of the observer and of the Euler difference over the last
    half of n samples, the acceleration acting `delay` cycles after it is commanded and the
    observer told `told`."""
    obs = VelocityObserver(VelocitySettings((bandwidth, bandwidth), told), T)
    step = 2 * math.pi / counts_per_rev
    errors, euler = [], []
    prev = None
    for k in range(n):
        q, qd, _ = motion(k)
        measured = math.floor(q / step) * step
        est = obs.estimate((measured, measured), T)
        # The acceleration commanded now is the one that acts over [k + delay, k + delay + 1].
        # Over an interval the motion's mean acceleration is what moves the joint.
        a = (motion(k + delay + 1)[1] - motion(k + delay)[1]) / T
        obs.commanded((a, a))
        if k >= n // 2:
            errors.append(est[0] - qd)
            if prev is not None:
                euler.append((measured - prev) / T - qd)
        prev = measured
    return float(np.sqrt(np.mean(np.square(errors)))), float(np.sqrt(np.mean(np.square(euler))))


def test_with_fine_encoders_and_the_delay_told_it_follows_the_motion_without_lag() -> None:
    """Euler's difference is the velocity half a period before (7 mrad/s rms here); what is
    left of the observer's is the acceleration's change within a period."""
    rms, euler = observe(1e12, delay=1, told=1)
    assert euler > 5e-3
    assert rms < 1e-4


@pytest.mark.parametrize(("bandwidth", "quieter"), [(250.0, 2.5), (100.0, 6.0)])
def test_with_coarse_encoders_it_is_quieter_than_euler(bandwidth: float, quieter: float) -> None:
    """16,000 counts a revolution: the Euler difference's step is 0.157 rad/s."""
    rms, euler = observe(16_000, delay=1, told=1, bandwidth=bandwidth)
    assert euler > 0.03
    assert rms < euler / quieter


def test_a_delay_it_is_not_told_is_the_unexplained_acceleration_it_follows() -> None:
    """Told 1 cycle, the arm 3: what the command does not explain the observer's third state
    takes up, within its bandwidth: an error under a thousandth of the motion's 1.26 rad/s."""
    right, _ = observe(1e12, delay=3, told=3)
    wrong, _ = observe(1e12, delay=3, told=1)
    assert right < 1e-4
    assert right < wrong < 1e-3


def test_the_quantization_noise_is_the_observers_response_to_a_counts_white_rounding() -> None:
    """The steady-state covariance against the observer run on a ramp with a uniform error of
    one count's width added, white (seeded), as the formula models it. Rounding a smooth
    motion is less white than that: 0.6 of it in a trial, so the bound errs on the quiet side."""
    count = 2 * math.pi / 16_000
    obs = VelocityObserver(VelocitySettings((250.0, 250.0), 0), T)
    rng = np.random.default_rng(23)
    errors = []
    speed = 0.3
    for k in range(40_000):
        measured = speed * k * T + count * (rng.random() - 0.5)
        est = obs.estimate((measured, measured), T)
        obs.commanded((0.0, 0.0))
        if k > 1000:
            errors.append(est[0] - speed)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert rms == pytest.approx(quantization_noise(T, 250.0, count), rel=0.05)


def test_the_noise_bound_lowers_the_bandwidth_of_a_coarse_encoder_only() -> None:
    fine, coarse = 2 * math.pi / 1_024_000, 2 * math.pi / 16_000
    assert bandwidth_for(T, 250.0, fine, 0.01) == 250.0
    assert bandwidth_for(T, 250.0, coarse, 0.0) == 250.0  # no bound asked
    w = bandwidth_for(T, 250.0, coarse, 0.01)
    assert 100.0 < w < 150.0
    assert quantization_noise(T, w, coarse) == pytest.approx(0.01, rel=1e-6)
    obs = VelocityObserver(VelocitySettings((250.0, 250.0), 1, 0.01), T, (fine, coarse))
    assert obs.bandwidth_rad_s == (250.0, w)


def test_the_first_sample_is_at_rest_as_euler_has_it() -> None:
    obs = VelocityObserver(VelocitySettings((250.0, 250.0), 1), T)
    assert obs.estimate((0.3, 1.2), T) == (0.0, 0.0)


@pytest.mark.parametrize(
    ("sets", "keys"),
    [
        (["controller.velocity.bandwidth_rad_s=[250, 400]"], ["bandwidth_rad_s", "period_s"]),
        (["controller.kind=passive"], ["controller.velocity.estimator", "passive"]),
    ],
)
def test_a_setting_it_cannot_take_is_refused_naming_the_keys(
    sets: list[str], keys: list[str]
) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(None, ["controller.velocity.estimator=observer", *sets])
    for key in keys:
        assert key in str(err.value)


@pytest.mark.parametrize("estimator", ["observer", "euler"])
def test_encoders_of_16000_counts_run_under_a_millimetre_with_it(
    tmp_path: Path, estimator: str
) -> None:
    """One count of joint 1 moves the tip by up to 0.35 mm; with the Euler difference the
    torque rides the step bound and the error is several millimetres. arm-robust as shipped:
    its noise bound lowers the observer's bandwidth for these encoders to 126 and 93 rad/s."""
    argv = ["simulate", "-c", ROBUST, "--out", str(tmp_path / "run"), "--no-figures"]
    for item in (
        "plant.encoder_counts_per_rev=[16000,10240]",
        "controller.anti_windup=true",
        f"controller.velocity.estimator={estimator}",
    ):
        argv += ["--set", item]
    code = main(argv)
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    peak = s["contour_error_m"]["peak_abs_ss"]
    if estimator == "observer":
        assert code == 0, s["stop_reason"]
        assert peak < 1e-3  # measured 0.70 mm
    else:
        # Stopped, never settled within run.settle_band_m (no steady state), or far off.
        assert s["outcome"] != "completed" or peak is None or peak > 2e-3


def test_lockstep_run_with_the_robust_options_equals_simulate(tmp_path: Path) -> None:
    """The observer, the anti-windup and the levels by position run in the service's loop as
    offline: samples and estimates bit for bit (the levels' band wide enough that they adapt
    within the short run)."""
    from tests.test_run import assert_lockstep_equals_simulate

    args = ("--set", "controller.friction_compensation=adaptive",
            "--set", "controller.kind=two_loop",
            "--set", "controller.anti_windup=true",
            "--set", "controller.velocity.estimator=observer",
            "--set", "controller.adaptive.two_loop.position_gain=[1000, 5]",
            "--set", "controller.adaptive.position_band_m=1",
            "--set", "run.duration_s=1")  # fmt: skip
    _, sim_dir = assert_lockstep_equals_simulate(tmp_path, *args)
    est = (sim_dir / "estimates.csv").read_text().splitlines()
    assert est[0].endswith("fc_pos1,fc_pos2")
    assert any(float(row.split(",")[-2]) != 0.0 for row in est[1:])  # the levels did adapt


@pytest.mark.parametrize(
    ("config", "lowered"),
    [("arm.yaml", True), ("arm-odrive.yaml", False), ("arm-mit.yaml", False)],
)
def test_the_noise_bound_takes_the_drives_position_step_not_their_unit(
    config: str, lowered: bool
) -> None:
    """A CiA 402 drive reports whole counts: 16,000 a revolution lower the bandwidth. An ODrive
    counts motor turns and an MIT actuator its rad, as floats finer than that: the bound must
    not take their unit (a turn, a radian) for a count."""
    from vfc_hil.config.build import build_controller
    from vfc_hil.runs.offline import wire

    cfg = load_config(
        CONFIGS / config,
        [
            "controller.kind=two_loop",
            "controller.velocity.estimator=observer",
            "plant.encoder_counts_per_rev=[16000, 10240]",
        ],
    )
    drives = wire(cfg)
    ctrl = build_controller(
        cfg, counts_per_rev=drives.counts_per_rev, position_step=drives.position_step
    )
    assert ctrl.velocity is not None
    bandwidth = ctrl.velocity.bandwidth_rad_s
    if lowered:
        assert bandwidth == pytest.approx((126.4, 92.7), abs=0.1)
    else:
        assert bandwidth == (250.0, 250.0)


def test_lockstep_run_with_coarse_encoders_takes_the_same_bound(tmp_path: Path) -> None:
    """The drives' position step reaches the controller over the bus (DriveInfo) as offline
    (Wire): the lowered bandwidth is the same, bit for bit."""
    from tests.test_run import assert_lockstep_equals_simulate

    args = ("--set", "controller.kind=two_loop",
            "--set", "controller.friction_compensation=adaptive",
            "--set", "controller.velocity.estimator=observer",
            "--set", "plant.encoder_counts_per_rev=[16000, 10240]",
            "--set", "run.duration_s=1")  # fmt: skip
    assert_lockstep_equals_simulate(tmp_path, *args)
