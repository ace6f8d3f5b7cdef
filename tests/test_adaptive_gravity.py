"""The adaptive gravity correction beside the adaptive Coulomb law, and configs/arm-robust.yaml.

The figures asserted are those measured with the shipped configuration (docs/model.md, The
adaptive gravity correction; docs/results.md, Robustness), the plant's friction and mass
never told to the controller.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import CONFIGS
from tests.test_friction import assert_figures_of_merit
from tests.test_run import SHORT, assert_lockstep_equals_simulate
from vfc_hil.cli.main import main
from vfc_hil.config import ConfigError, load_config
from vfc_hil.config.build import build_controller
from vfc_hil.control.friction import AdaptiveGravity, GravitySettings
from vfc_hil.control.model import inv2
from vfc_hil.rundir.estimates import FILENAME, read_estimates
from vfc_hil.rundir.samples import read_samples

T = 0.0025
ROBUST = str(CONFIGS / "arm-robust.yaml")
SLEW = (5.0, 0.5)  # limits.torque_step_nm
# configs/robustness.yaml's worst case for this config: every change at its worst.
COMBINED = (
    "plant.arm.coulomb_friction_nm=[14.34, 3.468]",
    "plant.arm.mass_kg=[23.902, 4.656]",
    "plant.arm.inertia_kgm2=[1.3926, 0.1116]",
    "plant.arm.viscous_friction_nms=[2.9744, 0.2275]",
    "plant.actuation_delay_cycles=2",
    "plant.encoder_counts_per_rev=[64000, 40960]",
    "plant.friction.model=stribeck",
    "plant.friction.ripple_fraction=0.2",
)
# Measured (20 s, one whole lap from 5 s, the drives enabled with the gravity hold torque):
# peak and rms |e_C| [m], torque steps [N m].
MEASURED: dict[str, dict[str, Any]] = {
    "nominal": {"peak": 0.04086e-3, "rms": 0.004878e-3, "max": (2.05, 0.44), "p99": (0.45, 0.04)},
    "combined": {"peak": 2.651e-3, "rms": 0.3257e-3, "max": (5.0, 0.5), "p99": (5.0, 0.5)},
}
SETTINGS = GravitySettings(gain=(60.0, 5.0), max_nm=(19.0, 0.9), band_m=0.001)


# --- the law ------------------------------------------------------------------------------------


def test_the_torque_is_the_models_gravity_regressor_times_the_estimate() -> None:
    law = AdaptiveGravity(SETTINGS)
    law.dth = (2.0, -0.5)
    s1, s12 = math.sin(0.7), math.sin(0.7 + 1.2)
    assert law.torque((s1, s12)) == (2.0 * s1 - 0.5 * s12, -0.5 * s12)


def test_the_update_is_one_euler_step_of_gamma_yg_transpose_minv_y() -> None:
    law = AdaptiveGravity(SETTINGS)
    law.dth = (1.0, 0.1)
    mass = (2.4, 0.1, 0.1, 0.1)
    y = (0.002, -0.001)
    sines = (math.sin(0.7), math.sin(1.9))
    law.update(sines, mass, y, T)
    mi = inv2(mass)
    w = (mi[0] * y[0] + mi[1] * y[1], mi[2] * y[0] + mi[3] * y[1])
    # Y_g^T w = (sin q1 w1, sin(q1 + q2) (w1 + w2))
    want = (1.0 + T * 60.0 * sines[0] * w[0], 0.1 + T * 5.0 * sines[1] * (w[0] + w[1]))
    assert law.dth == pytest.approx(want, rel=1e-12)
    law.reset()
    assert law.dth == (0.0, 0.0)


def test_the_projection_keeps_the_estimate_in_its_box() -> None:
    """Whatever the errors, |dth_hat_i| <= max_i, and both ends of the box are reached."""
    rng = random.Random(14)
    law = AdaptiveGravity(SETTINGS)
    seen: set[float] = set()
    for _ in range(20000):
        q1, q2 = rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
        y = (rng.gauss(0, 1) * 10 ** rng.uniform(-6, 2), rng.gauss(0, 1) * 10 ** rng.uniform(-6, 2))
        mass = (rng.uniform(2.2, 2.6), rng.uniform(0.0, 0.2), 0.0, rng.uniform(0.09, 0.11))
        mass = (mass[0], mass[1], mass[1], mass[3])
        law.update((math.sin(q1), math.sin(q1 + q2)), mass, y, T * rng.choice((1, 1, 2, 5)))
        d4, d5 = law.dth
        assert -19.0 <= d4 <= 19.0
        assert -0.9 <= d5 <= 0.9
        seen.update(v for v in (d4, d5) if abs(v) in (19.0, 0.9))
    assert seen == {19.0, -19.0, 0.9, -0.9}


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="gains must be >= 0"):
        AdaptiveGravity(GravitySettings(gain=(-1.0, 5.0), max_nm=(1.0, 1.0), band_m=0.001))
    with pytest.raises(ValueError, match="bounds positive"):
        AdaptiveGravity(GravitySettings(gain=(1.0, 5.0), max_nm=(0.0, 1.0), band_m=0.001))
    with pytest.raises(ValueError, match="band must be positive"):
        AdaptiveGravity(GravitySettings(gain=(1.0, 5.0), max_nm=(1.0, 1.0), band_m=0.0))


# --- the configuration ----------------------------------------------------------------------------


def test_off_by_default_and_its_bounds_follow_the_model() -> None:
    plain = build_controller(load_config(CONFIGS / "arm-adaptive.yaml"))
    assert plain.gravity is None
    assert plain.estimate_names == ("fc_hat1", "fc_hat2")
    robust = build_controller(load_config(ROBUST))
    assert robust.gravity is not None
    assert robust.estimate_names == (
        "fc_hat1", "fc_hat2", "dth4_hat", "dth5_hat", "fc_pos1", "fc_pos2",
    )  # fmt: skip
    m = robust.model
    assert robust.gravity.s.max_nm == (0.5 * m.th4, 0.5 * m.th5)
    assert robust.gravity.s.gain == (60.0, 5.0)
    # Only with the adaptive law: another compensation ignores the gains.
    other = load_config(ROBUST, ["controller.friction_compensation=observer"])
    assert build_controller(other).gravity is None


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("controller.adaptive.two_loop.gravity_gain=[-1, 5]", "must be >= 0"),
        ("controller.adaptive.gravity_band_m=0", "must be > 0"),
        ("controller.adaptive.gravity_max_fraction=0", "must be > 0"),
    ],
)
def test_a_bad_key_is_a_config_error(item: str, message: str) -> None:
    key = item.split("=")[0]
    with pytest.raises(ConfigError, match=message) as err:
        load_config(ROBUST, [item])
    assert key in str(err.value)


# --- closed loop ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """arm-robust.yaml nominal and with the suite's combined case, simulated once (20 s)."""
    base = tmp_path_factory.mktemp("robust")
    done = {}
    for case, sets in (("nominal", ()), ("combined", COMBINED)):
        out = base / case
        argv = ["simulate", "-c", ROBUST, "--out", str(out), "--no-figures"]
        for item in sets:
            argv += ["--set", item]
        assert main(argv) == 0
        done[case] = out
    return done


@pytest.mark.parametrize("case", list(MEASURED))
def test_the_figures_of_merit(runs: dict[str, Path], case: str) -> None:
    s: dict[str, Any] = json.loads((runs[case] / "summary.json").read_text())
    assert_figures_of_merit(s, MEASURED[case])
    e = s["contour_error_m"]
    steps = s["torque_step_nm"]
    if case == "nominal":  # smooth: the steps below the slew bound, p99 the viscous law's
        assert all(m < bound for m, bound in zip(steps["max_ss"], SLEW, strict=True))
        assert e["peak_abs_ss"] < 0.05e-3  # the box issue's nominal target
    # combined: the robustness suite's 0.5 mm is not met since the plant's Stribeck friction
    # sticks (docs/results.md): joint 2 sticks and slips through its slow phase.


def test_the_estimates_are_logged_and_the_gravity_one_holds_the_model_error(
    runs: dict[str, Path],
) -> None:
    est = read_estimates(runs["combined"] / FILENAME)
    assert est is not None
    assert list(est) == [
        "t", "cycle", "fc_hat1", "fc_hat2", "dth4_hat", "dth5_hat", "fc_pos1", "fc_pos2",
    ]  # fmt: skip
    samples = read_samples(runs["combined"] / "samples.csv")
    assert est["t"].size == samples["t"].size
    # Zero until the tip is within 1 mm of the contour (the approach), then the error of th4
    # (+20 % m2: +3.43 N m) is taken up, of its sign.
    first = int(np.flatnonzero(est["dth4_hat"])[0])  # a sample applies the estimate before
    assert abs(samples["e_c"][first - 1]) < 0.001  # its update: the first was at first - 1
    assert np.all(np.abs(samples["e_c"][: first - 1]) >= 0.001)
    assert est["t"][first] > 2.0
    assert est["dth4_hat"][-1] > 1.0


def test_lockstep_run_with_the_gravity_correction_equals_simulate(tmp_path: Path) -> None:
    """The correction runs in the service's loop: samples and estimates bit for bit (its band
    wide enough that it adapts within the short run)."""
    args = ("--set", "controller.friction_compensation=adaptive",
            "--set", "controller.kind=two_loop",
            "--set", "controller.adaptive.two_loop.gravity_gain=[60, 5]",
            "--set", "controller.adaptive.gravity_band_m=1",
            "--set", "plant.arm.mass_kg=[23.902, 4.656]", *SHORT)  # fmt: skip
    _, sim_dir = assert_lockstep_equals_simulate(tmp_path, *args)
    est = read_estimates(sim_dir / FILENAME)
    assert est is not None
    assert np.all(est["dth4_hat"][2:] != 0.0)  # it did adapt
