"""The shipped box of plants, configs/robustness-box.yaml: what tools/make_box_suite.py writes,
every case inside the box the issue defines, its corners a balanced fraction of the box's and
its sample a Latin hypercube."""

from __future__ import annotations

import importlib.util
import itertools
import json
import sys
from collections import Counter
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from tests.conftest import CONFIGS, REPO
from vfc_hil.config import load_config
from vfc_hil.control.arm import CICESE
from vfc_hil.runs.sweep.cases import load_suite
from vfc_hil.runs.sweep.shared import SuiteCase

SUITE = CONFIGS / "robustness-box.yaml"
ENCODERS = (1024000, 655360)  # the CICESE arm's, the base's plant.encoder_counts_per_rev
# The box as the issue gives it: a factor's range on the CICESE preset's numbers.
COULOMB = (0.25, 3.0)
STATIC_RATIO = (1.0, 2.5)
STRIBECK_VELOCITY = (0.005, 0.05)
RIPPLE = (0.0, 0.4)
RIPPLE_CYCLES = (1, 30)
MASS_2 = (1.0, 1.5)
INERTIA = (1.0, 1.6)
VISCOUS = (0.5, 3.0)
DELAY = (0, 3)
ENCODER_DIVISOR = (1.0, 16.0)  # down to 64000 counts a revolution
SPEED = (0.1, 0.3)
KEYS = [
    "plant.arm.coulomb_friction_nm", "plant.friction.model", "plant.friction.static_ratio",
    "plant.friction.stribeck_velocity_rad_s", "plant.friction.ripple_fraction",
    "plant.friction.ripple_cycles_per_rev", "plant.arm.mass_kg", "plant.arm.inertia_kgm2",
    "plant.arm.viscous_friction_nms", "plant.actuation_delay_cycles",
    "plant.encoder_counts_per_rev", "field.speed_mps",
]  # fmt: skip
REL = 1e-9  # the file's numbers are rounded to 6 significant digits: a bound is met exactly


@pytest.fixture(scope="module")
def generator() -> ModuleType:
    """tools/make_box_suite.py, a script rather than a package module."""
    spec = importlib.util.spec_from_file_location(
        "make_box_suite", REPO / "tools" / "make_box_suite.py"
    )
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _inside(value: float, bounds: tuple[float, float]) -> bool:
    low, high = bounds
    return low * (1 - REL) <= value <= high * (1 + REL)


def _factor(values: list[float], preset: tuple[float, float]) -> float:
    """The one factor both joints' values are of the preset's (they are scaled alike)."""
    a, b = (v / p for v, p in zip(values, preset, strict=True))
    assert a == pytest.approx(b, rel=1e-5), (values, preset)
    return a


def _factors(case: SuiteCase) -> dict[str, Any]:
    """The case's point of the box, as the issue's factors, each checked as it is read."""
    sets = dict(case.sets)
    assert list(sets) == KEYS
    mass = sets["plant.arm.mass_kg"]
    assert mass[0] == CICESE.mass_kg[0]  # the payload is on link 2
    vs = sets["plant.friction.stribeck_velocity_rad_s"]
    cycles = sets["plant.friction.ripple_cycles_per_rev"]
    counts = sets["plant.encoder_counts_per_rev"]
    assert vs[0] == vs[1]
    assert cycles[0] == cycles[1]
    assert all(isinstance(n, int) for n in (*cycles, *counts))
    assert counts[0] / ENCODERS[0] == pytest.approx(counts[1] / ENCODERS[1], abs=1e-5)
    assert sets["plant.friction.model"] == "stribeck"
    return {
        "coulomb": _factor(sets["plant.arm.coulomb_friction_nm"], CICESE.coulomb_friction_nm),
        "static_ratio": sets["plant.friction.static_ratio"],
        "vs": vs[0],
        "ripple": sets["plant.friction.ripple_fraction"],
        "cycles": cycles[0],
        "mass_2": mass[1] / CICESE.mass_kg[1],
        "inertia": _factor(sets["plant.arm.inertia_kgm2"], CICESE.inertia_kgm2),
        "viscous": _factor(sets["plant.arm.viscous_friction_nms"], CICESE.viscous_friction_nms),
        "delay": sets["plant.actuation_delay_cycles"],
        "divisor": ENCODERS[0] / counts[0],
        "speed": sets["field.speed_mps"],
    }


BOUNDS = {
    "coulomb": COULOMB, "static_ratio": STATIC_RATIO, "vs": STRIBECK_VELOCITY,
    "ripple": RIPPLE, "cycles": RIPPLE_CYCLES, "mass_2": MASS_2, "inertia": INERTIA,
    "viscous": VISCOUS, "delay": DELAY, "divisor": ENCODER_DIVISOR, "speed": SPEED,
}  # fmt: skip


def test_the_shipped_suite_is_what_the_generator_writes(generator: ModuleType) -> None:
    assert generator.suite_text() == SUITE.read_text(encoding="utf-8")
    assert generator.main(["--check"], write=lambda _: None) == 0
    header = SUITE.read_text(encoding="utf-8").split("\nschema:")[0]
    assert "#   python tools/make_box_suite.py\n" in header + "\n"
    assert f"seed {generator.SEED}" in header


def test_the_check_fails_on_a_stale_file(generator: ModuleType, tmp_path: Path) -> None:
    stale = tmp_path / "robustness-box.yaml"
    stale.write_text(SUITE.read_text(encoding="utf-8").replace("lhs-63", "lhs-99"))
    said: list[str] = []
    assert generator.main(["--check", "--out", str(stale)], write=said.append) == 1
    assert said == [f"{stale}: not what tools/make_box_suite.py writes: run it"]
    assert generator.main(["--out", str(stale)], write=said.append) == 0
    assert stale.read_bytes() == SUITE.read_bytes()


def test_the_cases_are_the_nominal_the_corners_and_the_sample() -> None:
    suite = load_suite("robustness-box")
    assert suite.base == "arm"
    names = [c.name for c in suite.cases]
    assert names == ["nominal", *(f"corner-{i:02d}" for i in range(32)),
                     *(f"lhs-{i:02d}" for i in range(64))]  # fmt: skip
    assert suite.cases[0].sets == ()


def test_every_case_is_inside_the_box() -> None:
    for case in load_suite("robustness-box").cases[1:]:
        for name, value in _factors(case).items():
            assert _inside(value, BOUNDS[name]), (case.name, name, value)


def test_the_corners_are_a_balanced_fraction_with_the_extreme_ones() -> None:
    corners = [_factors(c) for c in load_suite("robustness-box").cases[1:33]]
    ends = np.array(
        [[_end(f[name], BOUNDS[name]) for name in BOUNDS] for f in corners], dtype=np.int64
    )
    assert ends[0].tolist() == [0] * len(BOUNDS)  # corner-00: every side at its low end
    assert ends[-1].tolist() == [1] * len(BOUNDS)  # corner-31: at its high end
    assert len({tuple(row) for row in ends}) == 32
    for j in range(len(BOUNDS)):
        assert ends[:, j].sum() == 16  # each side at each end in half the corners
    for j, k in itertools.combinations(range(len(BOUNDS)), 2):
        pairs = Counter(zip(ends[:, j].tolist(), ends[:, k].tolist(), strict=True))
        assert pairs == {(0, 0): 8, (0, 1): 8, (1, 0): 8, (1, 1): 8}
    # Resolution IV: no side's column is the product of two others' (no main effect aliased
    # with a two-factor interaction; the pairs' balance above keeps it from another's).
    signs = 2 * ends - 1
    for j, k, m in itertools.permutations(range(len(BOUNDS)), 3):
        assert not np.array_equal(signs[:, j], signs[:, k] * signs[:, m])


def _end(value: float, bounds: tuple[float, float]) -> int:
    """0 at the low end, 1 at the high end: a corner is at one or the other on each side."""
    low, high = bounds
    if value == pytest.approx(low, rel=REL):
        return 0
    assert value == pytest.approx(high, rel=REL), (value, bounds)
    return 1


def test_the_sample_is_a_seeded_latin_hypercube(generator: ModuleType) -> None:
    points = generator.latin_hypercube(generator.SEED, 64, 8)
    assert points.shape == (64, len(BOUNDS))
    strata = np.sort(np.floor(points * 64).astype(np.int64), axis=0)
    assert (strata == np.arange(64)[:, None]).all()  # one point in each stratum of each side
    again = generator.latin_hypercube(generator.SEED, 64, 8)
    assert np.array_equal(points, again)
    assert not np.array_equal(points, generator.latin_hypercube(generator.SEED + 1, 64, 8))

    # Kept is the candidate whose closest two points are farthest apart.
    def closest(p: np.ndarray) -> float:
        d = np.sqrt(((p[:, None, :] - p[None, :, :]) ** 2).sum(-1))
        return float(d[np.triu_indices(len(p), k=1)].min())

    assert closest(generator.latin_hypercube(generator.SEED, 64, 8)) >= closest(
        generator.latin_hypercube(generator.SEED, 64, 1)
    )


def test_the_samples_whole_values_are_spread_over_their_range() -> None:
    sample = [_factors(c) for c in load_suite("robustness-box").cases[33:]]
    assert Counter(f["delay"] for f in sample) == {0: 16, 1: 16, 2: 16, 3: 16}
    assert set(range(1, 31)) <= {f["cycles"] for f in sample}
    assert min(f["divisor"] for f in sample) < 2  # the fine and the coarse
    assert max(f["divisor"] for f in sample) > 8


def test_every_case_loads_and_the_controller_keeps_the_cicese_model(tmp_path: Path) -> None:
    from vfc_hil.runs.sweep.planning import plan

    p = plan(config=None, grid_items=[], suite_name="robustness-box", sets=[],
             out=tmp_path / "out", figures=False)  # fmt: skip
    assert p.refused == {}  # the checks before motion take every plant of the box
    assert len(p.tasks) == 97
    suite = load_suite("robustness-box")
    for case in suite.cases[1::16]:  # a few of them in full: the plant changes, not the model
        cfg = load_config(suite.base, [f"{k}={json.dumps(v)}" for k, v in case.sets])
        assert cfg.arm.params == CICESE
        sets = dict(case.sets)
        assert list(cfg.plant_arm.mass_kg) == sets["plant.arm.mass_kg"]
        assert list(cfg.plant.encoder_counts_per_rev) == sets["plant.encoder_counts_per_rev"]
        assert cfg.field.speed_mps == sets["field.speed_mps"]


# Plants of the box that stopped configs/arm-robust.yaml within 0.4 s before its anti-windup
# and velocity observer (a joint past its speed limit, the tip out of the workspace): delay 3,
# most with encoders a sixteenth as fine, at 0.3 m/s.
STOPPED_EARLY = ["corner-04", "corner-06", "corner-16", "corner-18", "corner-30", "lhs-13"]
WITHOUT_THEM = [
    "controller.anti_windup=false",
    "controller.velocity.estimator=euler",
    "controller.adaptive.two_loop.position_gain=[0, 0]",
    "controller.adaptive.velocity_scale_rad_s=[0.008, 0.003]",
]


def _simulate_case(name: str, extra: list[str], out: Path) -> dict[str, Any]:
    from vfc_hil.rundir.samples import SampleLog
    from vfc_hil.runs.offline import simulate

    case = next(c for c in load_suite("robustness-box").cases if c.name == name)
    sets = [f"{k}={json.dumps(v)}" for k, v in case.sets]
    cfg = load_config(CONFIGS / "arm-robust.yaml", [*sets, "run.duration_s=5", *extra])
    with SampleLog(out / "samples.csv", cfg.run.log_chunk_rows) as log:
        outcome = simulate(cfg, log)
    return {"outcome": outcome.outcome, "reason": outcome.stop_reason}


@pytest.mark.parametrize("name", STOPPED_EARLY)
def test_the_recommended_option_runs_the_plants_that_stopped_it(name: str, tmp_path: Path) -> None:
    now = _simulate_case(name, [], tmp_path)
    assert now["outcome"] == "completed", now
    before = _simulate_case(name, WITHOUT_THEM, tmp_path)
    assert before["outcome"] == "stopped", before
