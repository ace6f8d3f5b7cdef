"""The configurations shipped with the package: --config by name, and `vfc-hil configs`.

A --config that is an existing file is that file; otherwise a bare name (`arm`, `arm.yaml`)
is the shipped config; a run records which it used. The mistakes are in test_cli_errors.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from firmware_sim.cli import main as firmware_sim
from tests.conftest import CONFIGS, config_files
from vfc_hil.cli.main import main
from vfc_hil.config import load_config, shipped

QUICK = ("--duration", "0.05", "--no-figures", "--set", "run.steady_state_from_s=0")
FIRST_LINES = [
    ("arm", "The paper's experiment, CICESE arm, simulated arm embedded on an in-process CAN bus"),
    ("arm-2khz", "The paper's experiment at 2 kHz: arm.yaml with a period of 0.5 ms"),
    ("arm-adaptive", "The paper's experiment with adaptive Coulomb friction compensation, the "
     "level not told"),
    ("arm-mit", "The paper's experiment on two MIT mini-cheetah actuators, simulated actuators "
     "on an in-process CAN bus"),
    ("arm-mit-stock", "arm-mit.yaml with the stock actuator firmware's ranges (position +-12.5 "
     "rad), not narrowed"),
    ("arm-observer", "The paper's experiment with a momentum observer compensating friction, the "
     "level not told"),
    ("arm-odrive", "The paper's experiment on two ODrive axes over CANSimple, simulated axes on "
     "an in-process CAN bus"),
    ("arm-passive", "The paper's experiment with passive velocity field control (Li & Horowitz), "
     "viscous compensation"),
    ("arm-passive-observer", "The paper's experiment with passive velocity field control and a "
     "momentum observer"),
    ("arm-robust", "The paper's experiment made robust: for an arm that is not the model"),
    ("arm-robust-2khz", "arm-robust.yaml at 2 kHz with a stiffer velocity loop: for an arm whose "
     "friction sticks and slips"),
    ("arm-socketcan", "arm.yaml over SocketCAN (vcan0), the simulated arm in its own process "
     "(firmware-sim)"),
    ("ellipse", "The paper's task on an ellipse turned 30 degrees, CICESE arm on an in-process "
     "CAN bus"),
    ("ideal", "The paper's experiment with an ideal plant: no Coulomb friction, the "
     "controller's model"),
    ("pelican", "The paper's task scaled to the smaller Pelican arm (reach 0.52 m)"),
    ("spline", "The paper's task on a closed spline through 9 waypoints, CICESE arm"),
    ("superellipse", "The paper's task on a rounded rectangle (superellipse), slowing in its "
     "corners"),
]  # fmt: skip
NAME_WIDTH = max(len(name) for name, _ in FIRST_LINES) + 2  # the names' column, padded
SUITES = [("robustness", "The robustness suite: the paper's experiment with the simulated arm "
           "made to differ from it"),
          ("robustness-box", "The box of plants: the controller's model kept, the plant anywhere "
           "in a box about it")]  # fmt: skip
LISTING = [
    *(f"{name:<{NAME_WIDTH}}{line}" for name, line in FIRST_LINES),
    "",
    "sweep suites, not configs (vfc-hil sweep --suite NAME):",
    *(f"{name:<{NAME_WIDTH}}{line}" for name, line in SUITES),
]


def test_the_shipped_configs_are_the_repository_configs() -> None:
    """One source: what the package ships is configs/, file for file, byte for byte."""
    files = config_files()
    assert shipped.names() == sorted(f.stem for f in files)
    for f in files:
        found = shipped.find(f.name)
        assert found is not None
        assert found.read_bytes() == f.read_bytes()
        assert shipped.find(f.stem) == found


@pytest.mark.parametrize("name", [f.stem for f in config_files()])
def test_a_shipped_name_loads_that_config(name: str) -> None:
    by_name = load_config(name)
    assert by_name == load_config(CONFIGS / f"{name}.yaml")
    assert by_name.source == f"{name}.yaml (shipped)"
    assert load_config(f"{name}.yaml").source == by_name.source


def test_a_name_with_a_directory_is_never_a_shipped_config() -> None:
    assert shipped.find("./arm.yaml") is None
    assert shipped.find("configs/arm") is None
    assert shipped.find("arm/") is None
    assert shipped.find("") is None


def _summary(run_dir: Path) -> dict[str, object]:
    summary: dict[str, object] = json.loads((run_dir / "summary.json").read_text())
    return summary


def test_a_file_wins_over_the_shipped_name_and_the_run_says_which(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    local = (CONFIGS / "arm.yaml").read_text().replace("name: cicese", "name: local-arm")
    Path("arm.yaml").write_text(local)

    assert main(["simulate", "--config", "arm.yaml", "--out", "file", *QUICK]) == 0
    assert main(["simulate", "--config", "arm", "--out", "name", *QUICK]) == 0
    out = capsys.readouterr().out
    assert "  configuration  arm.yaml\n" in out
    assert "  configuration  arm.yaml (shipped)\n" in out

    assert _summary(Path("file"))["arm"] == "local-arm"
    assert _summary(Path("file"))["config_source"] == "arm.yaml"
    assert _summary(Path("name"))["arm"] == "cicese"  # `arm` is no file here: the shipped one
    assert _summary(Path("name"))["config_source"] == "arm.yaml (shipped)"
    header = Path("name/config.yaml").read_text().splitlines()[:2]
    assert header == [
        "# The configuration of this run, resolved from arm.yaml (shipped) and the command line.",
        "# `vfc-hil simulate --config` this file repeats the run.",
    ]


def test_configs_list_names_each_with_its_first_comment_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["configs", "list"]) == 0
    assert capsys.readouterr().out.splitlines() == LISTING
    assert main(["configs"]) == 0  # the default action
    assert capsys.readouterr().out.splitlines() == LISTING


@pytest.mark.parametrize("name", ["ideal", "ideal.yaml"])
def test_configs_show_prints_the_file_as_it_is(
    name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["configs", "show", name]) == 0
    assert capsys.readouterr().out == (CONFIGS / "ideal.yaml").read_text()


def test_configs_copy_writes_a_copy_to_edit_and_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["configs", "copy", "arm"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "wrote arm.yaml, a copy of the shipped arm.yaml",
        "edit it, then: vfc-hil run --config arm.yaml",
    ]
    assert Path("arm.yaml").read_bytes() == (CONFIGS / "arm.yaml").read_bytes()

    # The copy, edited, is what --config arm.yaml now runs.
    edited = Path("arm.yaml").read_text().replace("name: cicese", "name: my-arm")
    Path("arm.yaml").write_text(edited)
    assert main(["simulate", "--config", "arm.yaml", "--out", "run", *QUICK]) == 0
    assert _summary(Path("run"))["arm"] == "my-arm"
    capsys.readouterr()

    # A second copy leaves the edited file alone, unless --force.
    assert main(["configs", "copy", "arm.yaml"]) == 2
    err = capsys.readouterr().err
    assert err == "vfc-hil: error: arm.yaml exists: --force overwrites it\n"
    assert Path("arm.yaml").read_text() == edited
    assert main(["configs", "copy", "arm", "arm.yaml", "--force"]) == 0
    assert Path("arm.yaml").read_bytes() == (CONFIGS / "arm.yaml").read_bytes()
    capsys.readouterr()


def test_configs_copy_into_a_directory_or_a_named_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("my configs").mkdir()
    assert main(["configs", "copy", "pelican.yaml", "my configs"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "wrote my configs/pelican.yaml, a copy of the shipped pelican.yaml",
        "edit it, then: vfc-hil run --config 'my configs/pelican.yaml'",
    ]
    assert Path("my configs/pelican.yaml").read_bytes() == (CONFIGS / "pelican.yaml").read_bytes()
    assert main(["configs", "copy", "ideal", "bench.yaml"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == (
        "edit it, then: vfc-hil run --config bench.yaml"
    )
    assert Path("bench.yaml").read_bytes() == (CONFIGS / "ideal.yaml").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.yaml", "my configs"]


def test_firmware_sim_takes_the_same_names(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert firmware_sim(["--config", "arm-socketcan2"]) == 2
    assert capsys.readouterr().err == (
        "firmware-sim: error: arm-socketcan2: no such file, nor a shipped config "
        f"({', '.join(shipped.names())}: vfc-hil configs list)\n"
    )
    # A shipped name is found (the bus, vcan0, is where this one stops without SocketCAN).
    assert firmware_sim(["--config", "arm-socketcan", "--set", "bus.interface=nonesuch"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("firmware-sim: error: cannot open the CAN bus (nonesuch vcan0): ")
