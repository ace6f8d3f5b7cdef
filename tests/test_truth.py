"""Ground truth: the plant's own state at each sample (truth.csv), beside what was measured."""

from __future__ import annotations

import json
import math
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import CONFIGS
from tests.socketcand import SocketcandSink
from vfc_hil.cli.main import main
from vfc_hil.config import load_config
from vfc_hil.plant.rigid_body import ArmPlant, TruthRecorder
from vfc_hil.rundir.samples import read_samples
from vfc_hil.rundir.summary import contour_error_stats, speed_stats, whole_laps
from vfc_hil.rundir.truth import COLUMNS, FILENAME, read_truth

SHORT = ("--duration", "1", "--set", "run.steady_state_from_s=0")
LAP = ("--duration", "15", "--set", "run.steady_state_from_s=2")  # one whole lap from 2 s
CPR = (1_024_000, 655_360)  # configs/arm.yaml's encoders
L1 = L2 = 0.45


def _simulate(out: Path, *args: str, config: str = "arm.yaml") -> dict[str, Any]:
    argv = ["simulate", "-c", str(CONFIGS / config), "--out", str(out), "--no-figures", *args]
    assert main(argv) == 0
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return summary


def _lockstep(out: Path, *args: str, config: str = "arm.yaml", expect: int = 0) -> dict[str, Any]:
    channel = f"vfc-truth-{uuid.uuid4().hex[:8]}"
    argv = ["run", "-c", str(CONFIGS / config), "--out", str(out), "--no-figures",
            "--no-telemetry", "--lockstep", "--set", f"bus.channel={channel}", *args]  # fmt: skip
    assert main(argv) == expect
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return summary


def test_the_recorder_keeps_each_cycle_once_within_its_capacity() -> None:
    r = TruthRecorder(3)
    r.record(0, (1.0, 2.0, 3.0, 4.0))
    r.record(2, (9.0, 9.0, 9.0, 9.0))  # past a gap: not kept
    r.record(1, (5.0, 6.0, 7.0, 8.0))
    r.record(1, (5.5, 6.5, 7.5, 8.5))  # again (a phase resumed without advancing): replaced
    r.record(2, (0.1, 0.2, 0.3, 0.4))
    r.record(3, (1.0, 1.0, 1.0, 1.0))  # beyond the run's cycles
    assert len(r) == 3
    assert [r.state(k) for k in range(3)] == [
        (1.0, 2.0, 3.0, 4.0), (5.5, 6.5, 7.5, 8.5), (0.1, 0.2, 0.3, 0.4)
    ]  # fmt: skip


def test_truth_is_the_state_the_encoders_were_read_from(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Row k is the plant's state when cycle k read its encoders, exactly; the measured angle
    is that state floored to whole counts, less than one count below it. Start-up reads them
    once before cycle 0 (the posture the gravity hold torque is computed at), of the same
    state."""
    read: list[tuple[float, ...]] = []
    original = ArmPlant.encoder_counts

    def spy(self: ArmPlant) -> tuple[int, int]:
        read.append(self.state)
        return original(self)

    monkeypatch.setattr(ArmPlant, "encoder_counts", spy)
    _simulate(tmp_path / "run", *SHORT)
    truth = read_truth(tmp_path / "run" / FILENAME)
    measured = read_samples(tmp_path / "run" / "samples.csv")
    start, *read = read
    assert start == read[0]
    assert len(read) == truth["t"].size == measured["t"].size == 400
    state = np.array(read)
    for i, name in enumerate(("q1", "q2", "qd1", "qd2")):
        np.testing.assert_array_equal(truth[name], state[:, i], err_msg=name)
    np.testing.assert_array_equal(truth["t"], measured["t"])
    np.testing.assert_array_equal(truth["cycle"], np.arange(400))
    for j, name in enumerate(("q1", "q2")):
        count = 2 * math.pi / CPR[j]
        below = truth[name] - measured[name]
        assert np.all(below >= -1e-12 * count), name
        assert np.all(below < count * (1 + 1e-9)), name
        # The counts the controller got are those of the true angle.
        np.testing.assert_array_equal(
            np.floor(truth[name] * (CPR[j] / (2 * math.pi))), np.round(measured[name] / count)
        )
    # The tip: within what one count of each joint moves it.
    bound = (L1 + L2) * 2 * math.pi / CPR[0] + L2 * 2 * math.pi / CPR[1]
    for name in ("x1", "x2"):
        assert np.max(np.abs(truth[name] - measured[name])) <= bound, name
    assert np.max(np.abs(truth["e_c"] - measured["e_c"])) <= bound


def test_truth_columns_are_the_plants_kinematics_against_the_field(tmp_path: Path) -> None:
    """x by the plant's arm (here longer than the controller is told), xd = J(q) qd, e_C and
    speed against the configured circle."""
    _simulate(tmp_path / "run", *SHORT, "--set", "plant.arm.link_length_m=[0.46, 0.45]")
    truth = read_truth(tmp_path / "run" / FILENAME)
    assert (tmp_path / "run" / FILENAME).read_text().splitlines()[0] == ",".join(COLUMNS)
    q1, q2, w1, w2 = truth["q1"], truth["q2"], truth["qd1"], truth["qd2"]
    x1 = 0.46 * np.sin(q1) + 0.45 * np.sin(q1 + q2)
    x2 = -0.46 * np.cos(q1) - 0.45 * np.cos(q1 + q2)
    np.testing.assert_allclose(truth["x1"], x1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(truth["x2"], x2, rtol=0, atol=1e-15)
    xd1 = (0.46 * np.cos(q1) + 0.45 * np.cos(q1 + q2)) * w1 + 0.45 * np.cos(q1 + q2) * w2
    np.testing.assert_allclose(truth["xd1"], xd1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(truth["speed"], np.hypot(truth["xd1"], truth["xd2"]), rtol=1e-15)
    e_c = 0.2 - np.hypot(truth["x1"] - 0.318, truth["x2"] - 0.318)
    np.testing.assert_allclose(truth["e_c"], e_c, rtol=0, atol=1e-15)
    # The controller, told 0.45 m, sees the tip elsewhere: about 1 cm at the start.
    measured = read_samples(tmp_path / "run" / "samples.csv")
    assert abs(truth["x1"][0] - measured["x1"][0]) > 5e-3


def test_summary_truth_has_the_measured_figures_over_the_same_laps(tmp_path: Path) -> None:
    s = _simulate(tmp_path / "run", *LAP)
    truth = read_truth(tmp_path / "run" / FILENAME)
    measured = read_samples(tmp_path / "run" / "samples.csv")
    t = s["truth"]
    assert s["truth_note"] is None
    assert t["file"] == FILENAME
    assert set(t) == {"file", "contour_error_m", "speed_mps"}
    assert set(t["contour_error_m"]) == set(s["contour_error_m"])
    assert set(t["speed_mps"]) == set(s["speed_mps"]) == {"mean_ss", "min_ss", "max_ss", "std_ss"}
    # The window is the measured one's whole laps, row for row.
    from vfc_hil.config.build import build_field

    field = build_field(load_config(CONFIGS / "arm.yaml"))
    window = whole_laps(measured["t"], field.phase(measured["x1"], measured["x2"]), 2.0)
    assert window is not None
    assert window.laps == 1
    ss = slice(window.start, window.stop)
    assert t["contour_error_m"] == contour_error_stats(truth["e_c"], ss)
    assert t["speed_mps"] == speed_stats(truth["speed"], ss)
    assert s["speed_mps"] == speed_stats(measured["speed"], ss)
    # Euler's velocity adds ripple to the measured speed; the true one has less.
    assert 0 < t["speed_mps"]["std_ss"] < s["speed_mps"]["std_ss"]


def test_without_coulomb_friction_the_true_speed_hardly_ripples(tmp_path: Path) -> None:
    """Issue 14's claim: the speed's ripple is the friction's (stick-slip), not Euler's."""
    dry = _simulate(tmp_path / "dry", *LAP)
    smooth = _simulate(tmp_path / "smooth", *LAP, "--set", "plant.coulomb_friction=false")
    assert smooth["truth"]["speed_mps"]["std_ss"] < 2e-4  # 0.08 mm/s
    assert dry["truth"]["speed_mps"]["std_ss"] > 2e-3  # 4 mm/s
    # What the controller measures ripples more than the truth either way (Euler, counts).
    assert smooth["speed_mps"]["std_ss"] > 5 * smooth["truth"]["speed_mps"]["std_ss"]


def test_a_stopped_run_has_the_truth_of_every_sample(tmp_path: Path) -> None:
    """The sample that stopped the run included: the truth is row for row the samples'."""
    out = tmp_path / "run"
    argv = ["simulate", "-c", str(CONFIGS / "arm.yaml"), "--out", str(out), "--no-figures",
            *SHORT, "--set", "limits.joint_speed_rad_s=[6.28, 0.3]"]  # fmt: skip
    assert main(argv) == 3
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "stopped"
    truth = read_truth(out / FILENAME)
    measured = read_samples(out / "samples.csv")
    assert 1 < truth["t"].size == measured["t"].size < 400
    np.testing.assert_array_equal(truth["cycle"], measured["cycle"])


@pytest.mark.parametrize("config", ["arm.yaml", "arm-odrive.yaml", "arm-mit.yaml"])
def test_lockstep_truth_equals_the_offline_truth_byte_for_byte(tmp_path: Path, config: str) -> None:
    """The embedded arm of each protocol keeps the plant's state per cycle as simulate does."""
    args = ("--duration", "0.5", "--set", "run.steady_state_from_s=0")
    run = _lockstep(tmp_path / "run", *args, config=config)
    sim = _simulate(tmp_path / "sim", *args, config=config)
    assert (tmp_path / "run" / FILENAME).read_bytes() == (tmp_path / "sim" / FILENAME).read_bytes()
    assert run["truth"] == sim["truth"]
    assert run["truth_note"] is None


def test_lockstep_truth_follows_the_plant_apart_from_the_model(tmp_path: Path) -> None:
    """plant.arm and plant.friction reach the embedded arm too: still simulate's numbers."""
    args = ("--duration", "0.5", "--set", "run.steady_state_from_s=0",
            "--set", "plant.arm.mass_kg=[25, 4.5]", "--set", "plant.friction.model=stribeck",
            "--set", "plant.friction.ripple_fraction=0.2")  # fmt: skip
    _lockstep(tmp_path / "run", *args)
    _simulate(tmp_path / "sim", *args)
    for name in ("samples.csv", FILENAME):
        assert (tmp_path / "run" / name).read_bytes() == (tmp_path / "sim" / name).read_bytes()
    _simulate(tmp_path / "default", "--duration", "0.5", "--set", "run.steady_state_from_s=0")
    assert (tmp_path / "default" / FILENAME).read_bytes() != (
        tmp_path / "sim" / FILENAME
    ).read_bytes()


def test_an_arm_in_another_process_gives_no_truth_and_says_why(tmp_path: Path) -> None:
    with SocketcandSink() as wire:  # a bus another process reaches, with no drive on it
        s = _lockstep(tmp_path / "run", "--set", "simulator.embedded=false", *wire.set_bus(),
                      "--set", "drives.boot_timeout_s=0.2", expect=3)  # fmt: skip
    assert s["truth"] is None
    assert "simulator.embedded: false" in s["truth_note"]
    assert not (tmp_path / "run" / FILENAME).exists()


def test_the_printed_summary_has_the_true_figures_beside_the_measured(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    s = _simulate(tmp_path / "run", *LAP)
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("  true (plant)")]
    t, e = s["truth"], s["contour_error_m"]
    std = t["speed_mps"]["std_ss"] * 1e3
    te = t["contour_error_m"]
    assert lines == [
        f"  true (plant)   peak |e_C| {te['peak_abs_ss'] * 1e3:.3g} mm "
        f"(measured {e['peak_abs_ss'] * 1e3:.3g} mm), rms {te['rms_ss'] * 1e3:.3g}"
        f" mm ({e['rms_ss'] * 1e3:.3g} mm), speed std {std:.3g} mm/s "
        f"({s['speed_mps']['std_ss'] * 1e3:.3g} mm/s)"
    ]


def test_lockstep_truth_is_each_samples_cycle_when_samples_are_lost(tmp_path: Path) -> None:
    """Drive 1 falls silent at 0.5 s: the cycles without a sample have no truth row either, and
    every row is still its sample's state (the angle a count at most above the measured)."""
    s = _lockstep(tmp_path / "run", "--duration", "2", "--set", "run.steady_state_from_s=0",
                  "--inject", "dropped-tpdo:1@0.5", expect=3)  # fmt: skip
    assert s["outcome"] == "stopped"
    truth = read_truth(tmp_path / "run" / FILENAME)
    measured = read_samples(tmp_path / "run" / "samples.csv")
    np.testing.assert_array_equal(truth["cycle"], measured["cycle"])
    assert truth["cycle"][-1] < 200 < s["stop_cycle"]  # samples lost before the stop
    count = 2 * math.pi / CPR[0]
    assert np.all((truth["q1"] - measured["q1"] >= 0) & (truth["q1"] - measured["q1"] < count))
