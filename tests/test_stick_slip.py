"""Stribeck friction that sticks, closed loop: at 400 Hz the recommended option's joints stick and
slip through their slow phases; at 2 kHz `arm-robust-2khz.yaml`'s stiffer velocity loop holds
them (docs/model.md, The box of plants: what stands in the way)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import CONFIGS
from tests.test_run import SHORT, assert_lockstep_equals_simulate
from vfc_hil.cli.main import main
from vfc_hil.rundir.truth import read_truth

# The box's Stribeck side alone: static friction 2.5 times Coulomb's, falling over 0.05 rad/s.
STRIBECK = (
    "plant.friction.model=stribeck",
    "plant.friction.static_ratio=2.5",
    "plant.friction.stribeck_velocity_rad_s=[0.05,0.05]",
)
SLEW = (5.0, 0.5)  # limits.torque_step_nm
RUNS = {
    "400hz": ("arm-robust", STRIBECK),
    "2khz": ("arm-robust-2khz", STRIBECK),
    "2khz-nominal": ("arm-robust-2khz", ()),
}
# Measured (20 s, the one whole lap from 5 s): peak |e_C| [m].
PEAK_M = {"400hz": 3.94e-3, "2khz": 0.656e-3, "2khz-nominal": 0.0205e-3}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("stick-slip")
    done = {}
    for name, (config, sets) in RUNS.items():
        out = base / name
        argv = ["simulate", "-c", str(CONFIGS / f"{config}.yaml"), "--out", str(out)]
        argv.append("--no-figures")
        for item in sets:
            argv += ["--set", item]
        assert main(argv) == 0
        done[name] = out
    return done


def _summary(run_dir: Path) -> dict[str, Any]:
    summary: dict[str, Any] = json.loads((run_dir / "summary.json").read_text())
    return summary


def _longest_stop_s(run_dir: Path) -> float:
    """The longest stretch of the steady state with joint 2's true velocity exactly zero."""
    truth = read_truth(run_dir / "truth.csv")
    steady = truth["t"] >= 5.0
    still = (truth["qd2"] == 0.0) & steady
    longest = run = 0
    for s in still:
        run = run + 1 if s else 0
        longest = max(longest, run)
    return float(longest * np.median(np.diff(truth["t"])))


@pytest.mark.parametrize("name", list(RUNS))
def test_the_figures_and_the_step_bound(runs: dict[str, Path], name: str) -> None:
    s = _summary(runs[name])
    assert s["outcome"] == "completed"
    assert s["contour_error_m"]["peak_abs_ss"] == pytest.approx(PEAK_M[name], rel=0.05)
    assert all(m <= b + 1e-9 for m, b in zip(s["torque_step_nm"]["max_ss"], SLEW, strict=True))


def test_at_400_hz_joint_2_sticks_and_slips_and_at_2_khz_the_stiffer_loop_holds_it(
    runs: dict[str, Path],
) -> None:
    """At 400 Hz joint 2 stands still for tens of milliseconds at a time where its path asks it
    to move slowly, and the slips leave millimetres; at 2 kHz a sixth of the error."""
    slow, fast = _summary(runs["400hz"]), _summary(runs["2khz"])
    assert slow["contour_error_m"]["peak_abs_ss"] > 3e-3
    assert fast["contour_error_m"]["peak_abs_ss"] < slow["contour_error_m"]["peak_abs_ss"] / 5
    assert _longest_stop_s(runs["400hz"]) > 0.05
    assert _longest_stop_s(runs["400hz"]) > 2 * _longest_stop_s(runs["2khz"])


def test_the_2_khz_option_keeps_the_nominal_target(runs: dict[str, Path]) -> None:
    """The box issue's nominal target, 0.05 mm, on the controller's own plant."""
    assert _summary(runs["2khz-nominal"])["contour_error_m"]["peak_abs_ss"] < 0.05e-3


def test_lockstep_run_with_a_sticking_plant_equals_simulate(tmp_path: Path) -> None:
    """The embedded arm sticks as `simulate`'s does: the same samples over the bus, bit for bit,
    from a start where joint 2 stands still under its static level before it breaks away."""
    sets = ("controller.kind=two_loop", "controller.friction_compensation=adaptive", *STRIBECK)
    args = tuple(a for item in sets for a in ("--set", item)) + SHORT
    _, sim_dir = assert_lockstep_equals_simulate(tmp_path, *args)
    truth = read_truth(sim_dir / "truth.csv")
    assert np.count_nonzero(truth["qd2"] == 0.0) >= 50  # stuck for over 0.1 s (measured: 101)
