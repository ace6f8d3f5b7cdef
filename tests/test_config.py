"""Tests for vfc_hil.config: every configuration mistake is one line and exit code 2.

The bad cases go through `cli.main` in-process; each fails in validation, so no simulation runs.
The good cases use `load_config` directly.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import yaml

from tests.conftest import CONFIGS, config_files
from vfc_hil.cli.main import main
from vfc_hil.config import Config, ConfigError, load_config, shipped
from vfc_hil.control.arm import CICESE, PELICAN, ArmParams
from vfc_hil.exitcodes import EXIT_USAGE

REPO = Path(__file__).resolve().parents[1]
CONFIG_FILES = config_files()
PREFIX = "vfc-hil: error: "

# Every arm parameter, as a user would write them with `arm.preset: null`.
FULL_ARM = (
    "arm:\n"
    "  name: custom\n"
    "  preset: null\n"
    "  link_length_m: [0.4, 0.3]\n"
    "  com_m: [0.1, 0.05]\n"
    "  mass_kg: [10, 2]\n"
    "  inertia_kgm2: [0.5, 0.05]\n"
    "  viscous_friction_nms: [1.0, 0.0]\n"
    "  coulomb_friction_nm: [0, 0.5]\n"
    "  gravity_mps2: 9.81\n"
)


# --- helpers ----------------------------------------------------------------------------------
def _simulate(config: Path | None, run_dir: Path, *sets: str) -> int:
    argv = ["simulate", "--out", str(run_dir), "--no-figures"]
    if config is not None:
        argv += ["--config", str(config)]
    for item in sets:
        argv += ["--set", item]
    return main(argv)


def _error_line(
    rc: int, capsys: pytest.CaptureFixture[str], run_dir: Path, source: str, key: str
) -> str:
    """Check the shape every mistake must have; return what follows ``source: key:``."""
    out, err = capsys.readouterr()
    assert rc == EXIT_USAGE
    assert out == ""
    assert "Traceback" not in err
    assert err.endswith("\n")
    lines = err.splitlines()
    assert len(lines) == 1, err
    head = f"{PREFIX}{source}: {key}: " if key else f"{PREFIX}{source}: "
    assert lines[0].startswith(head), lines[0]
    # Validation comes before the run directory: nothing half-written.
    assert not run_dir.exists()
    return lines[0][len(head) :]


def _write(tmp_path: Path, text: str | bytes, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _same(a: Config, b: Config) -> None:
    """Equal settings; where each was loaded from (`source`) takes no part in ==."""
    assert a == b


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Should anything fall back to run.out_dir ("runs"), it lands in tmp_path, not the repo.
    monkeypatch.chdir(tmp_path)


# --- bad configuration files --------------------------------------------------------------
BAD_FILES = [
    # unknown keys
    pytest.param("bogus:\n  x: 1\n", "1:1", "bogus", "unknown key", id="unknown-section"),
    pytest.param(
        "plant:\n  sub_steps: 4\n", "2:3", "plant.sub_steps", "unknown key", id="unknown-key"
    ),
    pytest.param(
        "controller:\n  inverse_dynamics:\n    kd: [1, 1]\n",
        "3:5",
        "controller.inverse_dynamics.kd",
        "unknown key",
        id="unknown-deep-key",
    ),
    pytest.param(
        "arm:\n  masses: [1, 2]\n", "2:3", "arm.masses", "unknown key", id="unknown-arm-key"
    ),
    # wrong types
    pytest.param(
        "loop:\n  period_s: fast\n",
        "2:13",
        "loop.period_s",
        "must be a number, got 'fast'",
        id="string-for-number",
    ),
    pytest.param(
        'run:\n  duration_s: "20"\n',
        "2:15",
        "run.duration_s",
        "must be a number, got '20'",
        id="quoted-number",
    ),
    pytest.param(
        "loop:\n  period_s: true\n",
        "2:13",
        "loop.period_s",
        "must be a number",
        id="bool-for-number",
    ),
    pytest.param(
        "plant:\n  coulomb_friction: 1\n",
        "2:21",
        "plant.coulomb_friction",
        "must be true or false, got 1",
        id="number-for-bool",
    ),
    pytest.param(
        "field:\n  center_m: [0.3, 0.3, 0.1]\n",
        "2:13",
        "field.center_m",
        "must be a list of 2 numbers",
        id="list-of-3-for-pair",
    ),
    pytest.param(
        "limits:\n  torque_nm: 150\n",
        "2:14",
        "limits.torque_nm",
        "must be a list of 2 numbers, got 150",
        id="number-for-pair",
    ),
    pytest.param(
        "plant:\n  initial_q_deg: [45, ninety]\n",
        "2:18",
        "plant.initial_q_deg",
        "must be a number, got 'ninety'",
        id="string-in-pair",
    ),
    pytest.param(
        "plant:\n  substeps: 4.5\n",
        "2:13",
        "plant.substeps",
        "must be an integer, got 4.5",
        id="float-for-int",
    ),
    pytest.param(
        "field:\n  radius_m: .nan\n",
        "2:13",
        "field.radius_m",
        "must be finite",
        id="nan-for-number",
    ),
    pytest.param(
        "loop:\n  period_s: " + "9" * 400 + "\n",
        "2:13",
        "loop.period_s",
        "must be finite",
        id="int-too-large-for-float",
    ),
    pytest.param("loop: 0.0025\n", "1:7", "loop", "must be a mapping", id="number-for-section"),
    pytest.param("loop:\n  period_s: null\n", "2:13", "loop.period_s", "missing", id="null-value"),
    # the loop period
    pytest.param(
        "loop:\n  period_s: 0\n", "2:13", "loop.period_s", "must be > 0", id="period-zero"
    ),
    pytest.param(
        "loop:\n  period_s: -0.0025\n", "2:13", "loop.period_s", "must be > 0", id="period-negative"
    ),
    # gains
    pytest.param(
        "controller:\n  inverse_dynamics:\n    kp: [[1, 2], [2, 1]]\n",
        "3:9",
        "controller.inverse_dynamics.kp",
        "gain matrix must be positive definite, eigenvalues are -1 and 3",
        id="gain-not-positive-definite",
    ),
    pytest.param(
        "controller:\n  two_loop:\n    k: [[25, 1], [0, 25]]\n",
        "3:8",
        "controller.two_loop.k",
        "gain matrix must be symmetric",
        id="gain-not-symmetric",
    ),
    pytest.param(
        "controller:\n  inverse_dynamics:\n    kv: [20, -20]\n",
        "3:9",
        "controller.inverse_dynamics.kv",
        "must be positive definite, eigenvalues are -20 and 20",
        id="gain-negative-diagonal",
    ),
    pytest.param(
        "controller:\n  two_loop:\n    kp: [250, 0]\n",
        "3:9",
        "controller.two_loop.kp",
        "must be positive definite, eigenvalues are 0 and 250",
        id="gain-semidefinite",
    ),
    pytest.param(
        "controller:\n  two_loop:\n    kv: [30, 30, 30]\n",
        "3:9",
        "controller.two_loop.kv",
        "must be a diagonal [a, b] or a 2x2 matrix [[a, b], [c, d]]",
        id="gain-wrong-shape",
    ),
    pytest.param(
        "controller:\n  inverse_dynamics:\n    kp: [[2000, x], [0, 2000]]\n",
        "3:9",
        "controller.inverse_dynamics.kp",
        "gain entries must be finite numbers, got 'x'",
        id="gain-string-entry",
    ),
    # choices
    pytest.param(
        "controller:\n  kind: pid\n",
        "2:9",
        "controller.kind",
        "must be one of 'inverse_dynamics', 'two_loop', 'passive', got 'pid'",
        id="bad-controller-kind",
    ),
    pytest.param(
        # YAML 1.1 reads a bare `off` as false.
        "controller:\n  friction_compensation: off\n",
        "2:26",
        "controller.friction_compensation",
        "must be one of 'viscous', 'none', 'adaptive', 'observer', got False",
        id="bare-off-is-false",
    ),
    pytest.param(
        "controller:\n  friction_compensation: adaptive\n  adaptive:\n    initial_nm: [8, 1]\n"
        "    max_nm: [7, 5]\n",
        "4:17",
        "controller.adaptive.initial_nm",
        "(8 N m, joint 1) must be at most controller.adaptive.max_nm (7 N m, joint 1)",
        id="adaptive-initial-above-max",
    ),
    pytest.param(
        "controller:\n  kind: two_loop\n  friction_compensation: adaptive\n  adaptive:\n"
        "    two_loop:\n      integral_weight: 30\n",
        "6:24",
        "controller.adaptive.two_loop.integral_weight",
        "(30 1/s) must be below controller.two_loop.kv (smallest eigenvalue 30 1/s)",
        id="adaptive-weight-not-below-kv",
    ),
    pytest.param(
        "controller:\n  adaptive:\n    velocity_scale_rad_s: [0.003, 0]\n",
        "3:27",
        "controller.adaptive.velocity_scale_rad_s",
        "must be > 0",
        id="adaptive-zero-velocity-scale",
    ),
    pytest.param(
        "controller:\n  adaptive:\n    inverse_dynamics:\n      gain: [-1, 15]\n",
        "4:13",
        "controller.adaptive.inverse_dynamics.gain",
        "must be > 0",
        id="adaptive-negative-gain",
    ),
    pytest.param(
        "controller:\n  adaptive:\n    gamma: [1, 1]\n",
        "3:5",
        "controller.adaptive.gamma",
        "unknown key",
        id="adaptive-unknown-key",
    ),
    pytest.param(
        "controller:\n  friction_compensation: observer\n  observer:\n"
        "    bandwidth_rad_s: [400, 50]\n",
        "4:22",
        "controller.observer.bandwidth_rad_s",
        "(400 rad/s) times loop.period_s (0.0025 s) must be below 1",
        id="observer-bandwidth-too-high",
    ),
    pytest.param(
        "controller:\n  observer:\n    delay_cycles: -1\n",
        "3:19",
        "controller.observer.delay_cycles",
        "must be >= 0",
        id="observer-negative-delay",
    ),
    pytest.param(
        "field:\n  direction: clockwise\n",
        "2:14",
        "field.direction",
        "must be one of 'ccw', 'cw'",
        id="bad-direction",
    ),
    pytest.param(
        "plant:\n  actuation_delay_cycles: -1\n",
        "2:27",
        "plant.actuation_delay_cycles",
        "must be >= 0",
        id="bad-delay",
    ),
    pytest.param(
        "plant:\n  actuation_delay_cycles: true\n",
        "2:27",
        "plant.actuation_delay_cycles",
        "must be an integer, got True",
        id="bool-for-delay",
    ),
    # the simulated arm apart from the model
    pytest.param(
        "plant:\n  arm:\n    masses: [1, 2]\n",
        "3:5",
        "plant.arm.masses",
        "unknown key (did you mean 'mass_kg'?); an arm parameter",
        id="unknown-plant-arm-key",
    ),
    pytest.param(
        "plant:\n  arm:\n    mass_kg: [1, 0]\n",
        "3:14",
        "plant.arm.mass_kg",
        "must be > 0",
        id="plant-arm-zero-mass",
    ),
    pytest.param(
        "plant:\n  arm:\n    coulomb_friction_nm: [-1, 0]\n",
        "3:26",
        "plant.arm.coulomb_friction_nm",
        "must be >= 0",
        id="plant-arm-negative-friction",
    ),
    pytest.param(
        "plant:\n  arm:\n    mass_kg: 3\n",
        "3:14",
        "plant.arm.mass_kg",
        "must be a list of 2 numbers, got 3",
        id="plant-arm-not-a-pair",
    ),
    pytest.param(
        "plant:\n  arm:\n    name: other\n",
        "3:5",
        "plant.arm.name",
        "unknown key; an arm parameter",
        id="plant-arm-takes-parameters-only",
    ),
    pytest.param(
        "plant:\n  friction:\n    model: lugre\n",
        "3:12",
        "plant.friction.model",
        "must be one of 'coulomb', 'stribeck', got 'lugre'",
        id="unknown-friction-model",
    ),
    pytest.param(
        "plant:\n  friction:\n    model: stribeck\n    static_nm: [7, null]\n",
        "4:16",
        "plant.friction.static_nm",
        "joint 1's static level (7 N m) is below its Coulomb level (7.17 N m, the plant's "
        "coulomb_friction_nm): Stribeck friction falls from the static level to the Coulomb level",
        id="static-below-coulomb",
    ),
    pytest.param(
        "plant:\n  friction:\n    static_nm: [-1, null]\n",
        "3:16",
        "plant.friction.static_nm",
        "must be >= 0, or null",
        id="negative-static",
    ),
    pytest.param(
        "plant:\n  friction:\n    static_ratio: 0.9\n",
        "3:19",
        "plant.friction.static_ratio",
        "must be >= 1 (static friction is at least the Coulomb level)",
        id="static-ratio-below-one",
    ),
    pytest.param(
        "plant:\n  friction:\n    stribeck_velocity_rad_s: [0.01, 0]\n",
        "3:30",
        "plant.friction.stribeck_velocity_rad_s",
        "must be > 0",
        id="zero-stribeck-velocity",
    ),
    pytest.param(
        "plant:\n  friction:\n    ripple_fraction: 1.5\n",
        "3:22",
        "plant.friction.ripple_fraction",
        "must be in [0, 1] (the dry friction stays >= 0)",
        id="ripple-beyond-one",
    ),
    pytest.param(
        "plant:\n  friction:\n    ripple_cycles_per_rev: [12, 0]\n",
        "3:28",
        "plant.friction.ripple_cycles_per_rev",
        "must be > 0",
        id="zero-ripple-cycles",
    ),
    # the arm
    pytest.param(
        "arm:\n  preset: puma560\n",
        "2:11",
        "arm.preset",
        "unknown preset 'puma560' (one of: cicese, pelican)",
        id="unknown-preset",
    ),
    pytest.param(
        "arm:\n  preset: [cicese]\n",
        "2:11",
        "arm.preset",
        "unknown preset ['cicese']",
        id="list-for-preset",
    ),
    pytest.param(
        "arm:\n  preset: null\n",
        "2:11",
        "arm.link_length_m",
        "missing (no preset to take it from)",
        id="no-preset-nothing-given",
    ),
    pytest.param(
        "arm:\n  preset: null\n  link_length_m: [0.45, 0.45]\n  com_m: [0.09, 0.05]\n",
        "2:11",
        "arm.mass_kg",
        "missing (no preset to take it from)",
        id="no-preset-some-given",
    ),
    pytest.param(
        "arm:\n  mass_kg: [-23.9, 3.88]\n", "2:12", "arm.mass_kg", "must be > 0", id="negative-mass"
    ),
    pytest.param(
        "arm:\n  viscous_friction_nms: [-1, 0]\n",
        "2:25",
        "arm.viscous_friction_nms",
        "must be >= 0",
        id="negative-friction",
    ),
    pytest.param(
        "arm:\n  gravity_mps2: 0\n", "2:17", "arm.gravity_mps2", "must be > 0", id="zero-gravity"
    ),
    pytest.param(
        'arm:\n  name: ""\n', "2:9", "arm.name", "must be a non-empty string", id="empty-arm-name"
    ),
    pytest.param("arm: cicese\n", "1:6", "arm", "must be a mapping", id="string-for-arm"),
    # the run
    pytest.param(
        "run:\n  duration_s: 5\n  duration_s: 6\n",
        "3:3",
        "",
        "invalid YAML: duplicate key 'duration_s'",
        id="duplicate-key",
    ),
    pytest.param(
        "run:\n  steady_state_from_s: -1\n",
        "2:24",
        "run.steady_state_from_s",
        "must be >= 0",
        id="steady-state-negative",
    ),
    pytest.param(
        "run:\n  log_chunk_rows: 0\n",
        "2:19",
        "run.log_chunk_rows",
        "must be > 0",
        id="zero-chunk-rows",
    ),
    # the file itself (no key path)
    pytest.param(
        "loop:\n  period_s: 0.0025\nplant:\n  initial_q_deg: [45, 90\n",
        "5:1",
        "",
        "invalid YAML: expected ',' or ']'",
        id="bad-yaml-syntax",
    ),
    pytest.param(
        "loop:\n\tperiod_s: 0.0025\n",
        "2:1",
        "",
        "invalid YAML: found character '\\t'",
        id="bad-yaml-tab",
    ),
    pytest.param(
        "loop:\n  period_s: 0.0025\n  period_s: [1\n",
        "4:1",
        "",
        "invalid YAML",
        id="bad-yaml-unclosed-list",
    ),
    pytest.param(
        "arm:\n  name: 2020-13-45\n", "", "", "invalid YAML: month must be in 1..12", id="bad-date"
    ),
    pytest.param(
        "- loop\n- plant\n",
        "",
        "",
        "the top level must be a mapping of sections",
        id="top-level-list",
    ),
    pytest.param(
        "just some text\n",
        "",
        "",
        "the top level must be a mapping of sections",
        id="top-level-str",
    ),
    pytest.param(b"loop:\n  period_s: \xff\n", "", "", "cannot read", id="not-utf8"),
]


def _at(path: Path, place: str) -> str:
    """The source an error names: the file, at `place` (line:column) where the key is."""
    return f"{path}:{place}" if place else str(path)


@pytest.mark.parametrize(("text", "place", "key", "fragment"), BAD_FILES)
def test_bad_file_exits_2_with_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    text: str | bytes,
    place: str,
    key: str,
    fragment: str,
) -> None:
    path = _write(tmp_path, text)
    run_dir = tmp_path / "run"
    rc = _simulate(path, run_dir)
    rest = _error_line(rc, capsys, run_dir, _at(path, place), key)
    assert fragment in rest
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(("text", "place", "key", "fragment"), BAD_FILES)
def test_bad_file_raises_config_error(
    tmp_path: Path, text: str | bytes, place: str, key: str, fragment: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    assert (err.source, err.path) == (_at(path, place), key)
    assert fragment in err.message
    assert str(err) == ": ".join(p for p in (_at(path, place), key, err.message) if p)


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "nowhere" / "missing.yaml"
    run_dir = tmp_path / "run"
    rest = _error_line(_simulate(path, run_dir), capsys, run_dir, str(path), "")
    assert rest == (
        "no such file (a shipped config is named without a directory: "
        f"{', '.join(shipped.names())})"
    )


def test_directory_as_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "configs.yaml"
    path.mkdir()
    run_dir = tmp_path / "run"
    rest = _error_line(_simulate(path, run_dir), capsys, run_dir, str(path), "")
    assert rest.startswith("cannot read: ")
    assert "directory" in rest.lower()


def test_existing_out_dir_is_left_untouched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A mistake writes nothing into an --out that already exists either."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    path = _write(tmp_path, "loop:\n  period_s: 0\n")
    assert _simulate(path, run_dir) == EXIT_USAGE
    assert "loop.period_s: must be > 0" in capsys.readouterr().err
    assert list(run_dir.iterdir()) == []


def test_a_file_s_mistake_names_its_line_and_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """file:line:column of the value at fault, as a compiler writes it: an editor or a
    terminal jumps there."""
    path = _write(tmp_path, "# my arm\nloop:\n  clock: lockstep\n  period_s: 0\n")
    assert _simulate(path, tmp_path / "run") == EXIT_USAGE
    assert capsys.readouterr().err == f"vfc-hil: error: {path}:4:13: loop.period_s: must be > 0\n"


@pytest.mark.parametrize(
    ("text", "sets", "line"),
    [
        ("loop:\n  period_s: 2.5\n", [],
         "FILE:2:13: loop.period_s: (2.5 s) must be shorter than loop.max_gap_s (0.03 s); it is "
         "in seconds: did you mean 0.0025 (2.5 ms)?"),
        ("loop:\n  max_gap_s: 0.002\n", [],
         "FILE:2:14: loop.max_gap_s: (0.002 s) must be longer than loop.period_s (0.0025 s)"),
        ("loop:\n  period_s: 2.5\n", ["loop.max_gap_s=1"],
         "--set: loop.max_gap_s: (1 s) must be longer than loop.period_s (2.5 s)"),
        ("run:\n  duration_s: 0.001\n", [],
         "FILE:2:15: run.duration_s: (0.001 s) is not one cycle of loop.period_s (0.0025 s): the "
         "run would have none"),
        ("run:\n  duration_s: 0.001\n", ["loop.period_s=0.003"],
         "--set: loop.period_s: (0.003 s) is longer than run.duration_s (0.001 s): the run would "
         "have none"),
    ],
)  # fmt: skip
def test_a_check_across_keys_names_the_key_given(
    tmp_path: Path, text: str, sets: list[str], line: str
) -> None:
    """The key set last, else the one the file gives; never one that only the defaults gave."""
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path, sets)
    assert str(info.value) == line.replace("FILE", str(path))


def test_config_error_str() -> None:
    assert str(ConfigError("a.yaml", "loop.period_s", "must be > 0")) == (
        "a.yaml: loop.period_s: must be > 0"
    )
    assert str(ConfigError("a.yaml", "", "no such file")) == "a.yaml: no such file"


# --- --set ------------------------------------------------------------------------------
def test_set_nested_number() -> None:
    cfg = load_config(None, ["loop.period_s=0.001"])
    assert cfg.loop.period_s == 0.001
    assert cfg.cycles == 20_000
    assert cfg.source == "defaults"
    _same(cfg, dataclasses.replace(load_config(None), loop=dataclasses.replace(cfg.loop)))


def test_set_deep_gain() -> None:
    cfg = load_config(None, ["controller.two_loop.k=[[30, 1], [1, 20]]"])
    assert cfg.controller.two_loop.k == (30.0, 1.0, 1.0, 20.0)
    assert cfg.controller.two_loop.kp == (250.0, 0.0, 0.0, 250.0)


def test_set_is_repeatable() -> None:
    cfg = load_config(
        None,
        ["controller.kind=two_loop", "run.duration_s=5", "run.steady_state_from_s=2"],
    )
    assert cfg.controller.kind == "two_loop"
    assert (cfg.run.duration_s, cfg.run.steady_state_from_s) == (5.0, 2.0)


def test_set_last_one_wins() -> None:
    cfg = load_config(None, ["loop.period_s=0.001", "loop.period_s=0.002"])
    assert cfg.loop.period_s == 0.002


def test_set_list_value() -> None:
    cfg = load_config(None, ["plant.initial_q_deg=[40,95]"])
    assert cfg.plant.initial_q_deg == (40.0, 95.0)


def test_set_over_a_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "loop:\n  period_s: 0.005\nplant:\n  substeps: 2\n", "ok.yaml")
    cfg = load_config(path, ["loop.period_s=0.001"])
    assert cfg.loop.period_s == 0.001
    assert cfg.plant.substeps == 2
    assert cfg.source == str(path)


def test_the_bus_takes_python_cans_arguments_beyond_the_defaults(tmp_path: Path) -> None:
    """`bus` is handed to can.Bus as it is: an adapter's bit rate, socketcand's host and port."""
    path = _write(tmp_path, "bus:\n  interface: pcan\n  bitrate: 1000000\n", "bench.yaml")
    assert load_config(path).bus == {"interface": "pcan", "channel": "vfc-hil", "bitrate": 1000000}
    cfg = load_config(None, ["bus={interface: socketcand, channel: vcan0}", "bus.port=29536",
                             "bus.host=127.0.0.1"])  # fmt: skip
    assert cfg.bus == {"interface": "socketcand", "channel": "vcan0", "port": 29536,
                       "host": "127.0.0.1"}  # fmt: skip


def test_set_arm_parameter_keeps_the_preset() -> None:
    cfg = load_config(None, ["arm.mass_kg=[20, 3]"])
    assert cfg.arm.params == dataclasses.replace(CICESE, mass_kg=(20.0, 3.0))


def test_set_arm_preset() -> None:
    assert load_config(None, ["arm.preset=pelican"]).arm.params == PELICAN


def test_set_repeated_on_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Both --set reach the loader: the second one is the mistake reported."""
    run_dir = tmp_path / "run"
    rc = _simulate(None, run_dir, "controller.kind=two_loop", "loop.period_s=0")
    assert _error_line(rc, capsys, run_dir, "--set", "loop.period_s") == "must be > 0"


def test_a_gain_set_below_the_adaptive_weight_names_the_gain_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The adaptive error's weight must stay below Kv: lowering Kv by --set is the mistake, so
    the error is about Kv, not about the weight the user left alone."""
    run_dir = tmp_path / "run"
    rc = _simulate(None, run_dir, "controller.friction_compensation=adaptive",
                   "controller.inverse_dynamics.kv=[20, 12]")  # fmt: skip
    rest = _error_line(rc, capsys, run_dir, "--set", "controller.inverse_dynamics.kv")
    assert rest == (
        "(smallest eigenvalue 12 1/s) must be above "
        "controller.adaptive.inverse_dynamics.integral_weight (15 1/s)"
    )


BAD_SETS = [
    pytest.param("loop.period_s", "loop.period_s", "expected key.path=value", id="no-equals"),
    pytest.param("=0.001", "=0.001", "expected key.path=value", id="no-key"),
    pytest.param("plant.sub_steps=4", "plant.sub_steps", "unknown key", id="unknown-key"),
    pytest.param("bogus.x=1", "bogus", "unknown section", id="unknown-section"),
    pytest.param("loop.period_s.x=1", "loop.period_s", "unknown section", id="key-as-section"),
    pytest.param("arm.masses=[1, 2]", "arm.masses", "unknown key", id="unknown-arm-key"),
    pytest.param(
        "loop.period_s=fast", "loop.period_s", "must be a number, got 'fast'", id="bad-type"
    ),
    pytest.param(
        "plant.coulomb_friction=1",
        "plant.coulomb_friction",
        "must be true or false, got 1",
        id="number-for-bool",
    ),
    pytest.param(
        "plant.initial_q_deg=[40,95,3]",
        "plant.initial_q_deg",
        "must be a list of 2 numbers",
        id="list-of-3",
    ),
    pytest.param(
        "loop.period_s=[1", "loop.period_s", "cannot parse value '[1'", id="bad-yaml-value"
    ),
    pytest.param("loop.period_s=", "loop.period_s", "missing", id="empty-value"),
    pytest.param("loop.period_s=-1", "loop.period_s", "must be > 0", id="period-negative"),
    pytest.param(
        "controller.inverse_dynamics.kp=[[1, 2], [2, 1]]",
        "controller.inverse_dynamics.kp",
        "must be positive definite",
        id="gain-not-positive-definite",
    ),
    pytest.param(
        "controller.kind=pid", "controller.kind", "must be one of", id="bad-controller-kind"
    ),
    pytest.param(
        "arm.preset=[cicese]", "arm.preset", "unknown preset ['cicese']", id="list-for-preset"
    ),
    pytest.param(
        "arm.preset=null",
        "arm.link_length_m",
        "missing (no preset to take it from)",
        id="preset-null",
    ),
]


@pytest.mark.parametrize(("item", "key", "fragment"), BAD_SETS)
def test_bad_set_exits_2_naming_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], item: str, key: str, fragment: str
) -> None:
    # A valid file as well: the mistake must be blamed on --set, not on the file.
    path = _write(tmp_path, "loop:\n  period_s: 0.0025\n", "ok.yaml")
    run_dir = tmp_path / "run"
    rc = _simulate(path, run_dir, item)
    rest = _error_line(rc, capsys, run_dir, "--set", key)
    assert fragment in rest
    assert str(path) not in rest


def test_file_mistake_is_blamed_on_the_file_despite_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, "plant:\n  substeps: 0\n")
    run_dir = tmp_path / "run"
    rc = _simulate(path, run_dir, "loop.period_s=0.001")
    assert _error_line(rc, capsys, run_dir, f"{path}:2:13", "plant.substeps") == "must be > 0"


@pytest.mark.parametrize(
    "args",
    [
        pytest.param(["--set", "run.duration_s=2"], id="set"),
        pytest.param(["--duration", "2"], id="duration-option"),
    ],
)
def test_a_short_run_just_runs_without_steady_state_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str]
) -> None:
    """A run without one whole lap after run.steady_state_from_s (5 s) is no error: its
    steady-state figures are null, and the summary and the printed lines say why."""
    run_dir = tmp_path / "run"
    assert main(["simulate", "--out", str(run_dir), "--no-figures", *args]) == 0
    s = json.loads((run_dir / "summary.json").read_text())
    note = (
        "the run ended at 2.00 s, before one whole lap of the contour (about 12.6 s) from "
        "run.steady_state_from_s (5 s)"
    )
    assert s["steady_state_note"] == note
    assert s["contour_error_m"]["peak_abs_ss"] is None
    assert s["speed_mps"]["mean_ss"] is None
    assert s["contour_error_m"]["initial"] == pytest.approx(-0.25, abs=1e-3)
    assert f"no steady state: {note}" in capsys.readouterr().out


def test_a_run_that_holds_a_whole_lap_has_no_note(tmp_path: Path) -> None:
    """A circle of 5 cm radius is a lap in about 3.1 s: 5 s to 9 s holds one, not two."""
    run_dir = tmp_path / "run"
    args = ["--duration", "9", "--set", "run.steady_state_from_s=5", "--set", "field.radius_m=0.05"]
    assert main(["simulate", "--out", str(run_dir), "--no-figures", *args]) == 0
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["steady_state_note"] is None
    assert s["steady_state_laps"] == 1
    start, end = s["steady_state_window_s"]
    assert start == 5.0
    assert 5.0 + 3.0 < end < 5.0 + 3.5
    assert s["contour_error_m"]["peak_abs_ss"] is not None


@pytest.mark.parametrize(
    ("text", "value"),
    [("1e-3", 0.001), ("2.5E-3", 0.0025), ("+1E-2", 0.01), ("25e-4", 0.0025), ("0.0025", 0.0025)],
)
def test_floats_are_read_as_people_write_them(tmp_path: Path, text: str, value: float) -> None:
    """YAML 1.1 reads `1e-3` as a string; a period written so must be the number it says, in a
    file and in --set alike."""
    path = _write(tmp_path, f"loop:\n  period_s: {text}\n", "floats.yaml")
    assert load_config(path).loop.period_s == value
    assert load_config(None, [f"loop.period_s={text}"]).loop.period_s == value


def test_an_option_that_stands_for_a_key_is_named_in_its_error() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(None, [("--duration", "run.duration_s=-1")])
    assert (info.value.source, info.value.path) == ("--duration", "run.duration_s")


def test_missing_arm_parameter_is_blamed_on_who_chose_no_preset(tmp_path: Path) -> None:
    path = _write(tmp_path, "arm:\n  preset: null\n")
    with pytest.raises(ConfigError) as info:
        load_config(path, ["arm.link_length_m=[0.45, 0.45]"])
    # At the preset's place in the file: the key missing is not there.
    assert (info.value.source, info.value.path) == (f"{path}:2:11", "arm.com_m")


# --- good configurations ------------------------------------------------------------------
def test_there_are_config_files() -> None:
    assert len(CONFIG_FILES) >= 3


@pytest.mark.parametrize("path", CONFIG_FILES, ids=[p.name for p in CONFIG_FILES])
def test_config_file_loads(path: Path) -> None:
    cfg = load_config(path)
    assert cfg.source == str(path)
    assert cfg.cycles == round(cfg.run.duration_s / cfg.loop.period_s)


def test_defaults_are_the_papers_experiment() -> None:
    cfg = load_config(None)
    assert cfg.source == "defaults"
    assert cfg.arm.name == "cicese"
    assert cfg.arm.params == CICESE
    c = cfg.controller
    assert c.kind == "inverse_dynamics"
    assert c.friction_compensation == "viscous"
    assert c.inverse_dynamics.kp == (2000.0, 0.0, 0.0, 2000.0)
    assert c.inverse_dynamics.kv == (20.0, 0.0, 0.0, 20.0)
    assert c.two_loop.kp == (250.0, 0.0, 0.0, 250.0)
    assert c.two_loop.kv == (30.0, 0.0, 0.0, 30.0)
    assert c.two_loop.k == (25.0, 0.0, 0.0, 25.0)
    assert cfg.loop.period_s == 0.0025
    assert cfg.cycles == 8000
    assert cfg.field.center_m == (0.318, 0.318)
    assert cfg.field.radius_m == 0.2
    assert cfg.field.speed_mps == 0.1
    assert cfg.plant.initial_q_deg == (45.0, 90.0)
    assert cfg.run.steady_state_from_s < cfg.run.duration_s


def test_arm_yaml_is_the_defaults() -> None:
    _same(load_config(REPO / "configs" / "arm.yaml"), load_config(None))


def test_pelican_yaml() -> None:
    cfg = load_config(REPO / "configs" / "pelican.yaml")
    assert cfg.arm.name == "pelican"
    assert cfg.arm.params == PELICAN
    # Keys the file leaves out take the defaults.
    assert cfg.controller == load_config(None).controller
    assert cfg.field.direction == "ccw"


def test_numbers_are_floats() -> None:
    cfg = load_config(None)
    assert isinstance(cfg.run.duration_s, float)
    assert all(isinstance(x, float) for x in cfg.controller.inverse_dynamics.kp)
    assert all(isinstance(x, int) for x in cfg.plant.encoder_counts_per_rev)


def test_empty_file_is_the_defaults(tmp_path: Path) -> None:
    path = _write(tmp_path, "# nothing\n", "empty.yaml")
    _same(load_config(path), load_config(None))


def test_sections_merge_key_by_key(tmp_path: Path) -> None:
    path = _write(tmp_path, "field:\n  radius_m: 0.1\n", "ok.yaml")
    cfg = load_config(path)
    assert cfg.field.radius_m == 0.1
    assert cfg.field == dataclasses.replace(load_config(None).field, radius_m=0.1)


def test_full_symmetric_gain_is_row_major(tmp_path: Path) -> None:
    path = _write(tmp_path, "controller:\n  inverse_dynamics:\n    kv: [[30, 1], [1, 20]]\n")
    cfg = load_config(path)
    assert cfg.controller.inverse_dynamics.kv == (30.0, 1.0, 1.0, 20.0)
    assert cfg.controller.inverse_dynamics.kp == (2000.0, 0.0, 0.0, 2000.0)


def test_no_preset_with_every_parameter(tmp_path: Path) -> None:
    cfg = load_config(_write(tmp_path, FULL_ARM, "ok.yaml"))
    assert cfg.arm.name == "custom"
    assert cfg.arm.params == ArmParams(
        link_length_m=(0.4, 0.3),
        com_m=(0.1, 0.05),
        mass_kg=(10.0, 2.0),
        inertia_kgm2=(0.5, 0.05),
        viscous_friction_nms=(1.0, 0.0),
        coulomb_friction_nm=(0.0, 0.5),
        gravity_mps2=9.81,
    )


def test_preset_with_one_override(tmp_path: Path) -> None:
    path = _write(tmp_path, "arm:\n  mass_kg: [20, 3]\n", "ok.yaml")
    assert load_config(path).arm.params == dataclasses.replace(CICESE, mass_kg=(20.0, 3.0))


def test_pelican_preset_with_one_override(tmp_path: Path) -> None:
    text = "arm:\n  name: p\n  preset: pelican\n  gravity_mps2: 9.78\n"
    cfg = load_config(_write(tmp_path, text, "ok.yaml"))
    assert cfg.arm.params == dataclasses.replace(PELICAN, gravity_mps2=9.78)


ROUND_TRIPS = [
    pytest.param(None, [], id="defaults"),
    *[pytest.param(p, [], id=p.name) for p in CONFIG_FILES],
    pytest.param(
        None,
        [
            "controller.kind=two_loop",
            "controller.two_loop.k=[[30, 1], [1, 20]]",
            "controller.friction_compensation=none",
            "field.direction=cw",
            "plant.actuation_delay_cycles=0",
            "arm.mass_kg=[20, 3]",
            "plant.arm.mass_kg=[24, 4.5]",
            "plant.arm.gravity_mps2=9.8",
            "plant.friction.model=stribeck",
            "plant.friction.static_nm=[null, 2.5]",
            "plant.friction.ripple_fraction=0.2",
            "plant.actuation_delay_cycles=3",
        ],
        id="overridden",
    ),
]


@pytest.mark.parametrize(("path", "overrides"), ROUND_TRIPS)
def test_to_dict_round_trip(tmp_path: Path, path: Path | None, overrides: list[str]) -> None:
    cfg = load_config(path, overrides)
    written = _write(tmp_path, yaml.safe_dump(cfg.to_dict(), sort_keys=False), "again.yaml")
    again = load_config(written)
    _same(again, cfg)
    assert again.to_dict() == cfg.to_dict()


def test_to_dict_round_trip_without_preset(tmp_path: Path) -> None:
    cfg = load_config(_write(tmp_path, FULL_ARM, "ok.yaml"))
    data = cfg.to_dict()
    assert data["arm"]["preset"] is None
    assert data["controller"]["inverse_dynamics"]["kp"] == [[2000.0, 0.0], [0.0, 2000.0]]
    again = load_config(_write(tmp_path, yaml.safe_dump(data), "again.yaml"))
    _same(again, cfg)


def test_an_integer_rejects_a_float() -> None:
    with pytest.raises(ConfigError, match=r"plant.actuation_delay_cycles: must be an integer"):
        load_config(None, ["plant.actuation_delay_cycles=1.0"])


def test_arm_is_named_after_its_preset_unless_named(tmp_path: Path) -> None:
    assert load_config(None).arm.name == "cicese"
    assert load_config(None, ["arm.preset=pelican"]).arm.name == "pelican"
    named = _write(tmp_path, "arm:\n  preset: pelican\n  name: bench-2\n")
    assert load_config(named).arm.name == "bench-2"


def test_set_of_a_mapping_merges_into_the_section() -> None:
    cfg = load_config(None, ["field={radius_m: 0.15, speed_mps: 0.05}"])
    assert (cfg.field.radius_m, cfg.field.speed_mps) == (0.15, 0.05)
    assert cfg.field.center_m == (0.318, 0.318)
    with pytest.raises(
        ConfigError, match=r"^--set: field.radius: unknown key \(did you mean 'radius_m'\?\)$"
    ):
        load_config(None, ["field={radius: 0.15}"])


@pytest.mark.parametrize(
    ("text", "overrides", "line"),
    [
        ("drives:\n  rated_torque_nm: [50, 5]\n", [],
         "FILE:2:3: drives.rated_torque_nm: unknown key: it moved to cia402.rated_torque_nm"),
        ("master:\n  node_id: 3\n", [],
         "FILE:1:1: master: unknown key: it moved to cia402.master"),
        ("", ["master.node_id=5"],
         "--set: master.node_id: unknown key: it moved to cia402.master.node_id"),
        ("", ["drives.sdo_timeout_s=1"],
         "--set: drives.sdo_timeout_s: unknown key: it moved to cia402.sdo_timeout_s"),
    ],
)  # fmt: skip
def test_a_key_that_moved_to_its_protocol_s_section_says_where(
    tmp_path: Path, text: str, overrides: list[str], line: str
) -> None:
    """CiA 402's keys left `drives` and `master` for `cia402`: an old file is told where each
    went, not that it is unknown."""
    path = tmp_path / "old.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides)
    assert str(info.value) == line.replace("FILE", str(path))


def test_plant_arm_overrides_the_simulated_arm_only(tmp_path: Path) -> None:
    """The controller is told `arm`; the plant is `arm` with `plant.arm` laid over it."""
    path = _write(tmp_path, "plant:\n  arm:\n    inertia_kgm2: [1.4, 0.1]\n", "ok.yaml")
    cfg = load_config(path, ["plant.arm.coulomb_friction_nm=[3.5, 0.9]", "arm.mass_kg=[20, 3]"])
    assert cfg.plant.arm == {"inertia_kgm2": (1.4, 0.1), "coulomb_friction_nm": (3.5, 0.9)}
    assert cfg.arm.params == dataclasses.replace(CICESE, mass_kg=(20.0, 3.0))
    assert cfg.plant_arm == dataclasses.replace(
        CICESE, mass_kg=(20.0, 3.0), inertia_kgm2=(1.4, 0.1), coulomb_friction_nm=(3.5, 0.9)
    )
    assert load_config(None).plant_arm == CICESE  # empty: the controller's arm


def test_stribeck_static_levels_default_to_a_ratio_of_the_plants_coulomb_level() -> None:
    cfg = load_config(None, ["plant.friction.model=stribeck", "plant.friction.static_nm=[null, 2]",
                             "plant.arm.coulomb_friction_nm=[4, 1]"])  # fmt: skip
    assert cfg.plant.friction.static_levels(cfg.plant_arm.coulomb_friction_nm) == (6.0, 2.0)
    # The check is against the plant's level, not the controller's (7.17, 1.734).
    with pytest.raises(ConfigError, match=r"joint 2's Coulomb level \(2.5 N m, the plant's\) is"):
        load_config(None, ["plant.friction.model=stribeck", "plant.friction.static_nm=[null, 2]",
                           "plant.arm.coulomb_friction_nm=[4, 2.5]"])  # fmt: skip


@pytest.mark.parametrize(
    ("sets", "line"),
    [
        (["plant.friction.model=stribeck", "plant.friction.static_nm=[8, 2]",
          "plant.arm.coulomb_friction_nm=[9, 1]"],
         "--set: plant.arm.coulomb_friction_nm: joint 1's Coulomb level (9 N m, the plant's) is "
         "above its static level (8 N m, plant.friction.static_nm): Stribeck friction falls from "
         "the static level to the Coulomb level"),
        (["plant.friction.model=stribeck", "plant.arm.coulomb_friction_nm=[9, 1]",
          "plant.friction.static_nm=[8, 2]"],
         "--set: plant.friction.static_nm: joint 1's static level (8 N m) is below its Coulomb "
         "level (9 N m, the plant's coulomb_friction_nm): Stribeck friction falls from the static "
         "level to the Coulomb level"),
        (["plant.friction.static_nm=[8, 2]", "plant.arm.coulomb_friction_nm=[9, 1]",
          "plant.friction.model=stribeck"],
         "--set: plant.friction.static_nm: joint 1's static level (8 N m) is below its Coulomb "
         "level (9 N m, the plant's coulomb_friction_nm): Stribeck friction falls from the static "
         "level to the Coulomb level"),
    ],
)  # fmt: skip
def test_a_static_level_below_coulomb_is_blamed_on_the_set_that_made_it(
    sets: list[str], line: str
) -> None:
    """The key set last of those the check compares is named, and the message worded from it;
    the model chosen last names the static level."""
    with pytest.raises(ConfigError) as err:
        load_config(None, sets)
    assert str(err.value) == line


@pytest.mark.parametrize(
    ("sets", "option"),
    [
        (["loop.period_s=0.025"], "observer"),  # 50 rad/s x 0.025 s: unstable, were it used
        (["controller.adaptive.initial_nm=[99, 1]"], "adaptive"),  # above max_nm
        (["controller.inverse_dynamics.kv=[20, 12]"], "adaptive"),  # below its weight, 15
    ],
)
def test_a_compensation_not_in_use_does_not_refuse_the_run(sets: list[str], option: str) -> None:
    """Its settings cannot matter to this run (viscous): refused only once it is chosen."""
    assert load_config(CONFIGS / "arm.yaml", sets).controller.friction_compensation == "viscous"
    with pytest.raises(ConfigError):
        load_config(CONFIGS / "arm.yaml", [*sets, f"controller.friction_compensation={option}"])
