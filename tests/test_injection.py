"""Fault injection specs: the `FAULT[:NODE]@SECONDS` syntax, the configuration that holds them,
and `--inject` on `firmware-sim` and `vfc-hil run` (one line and exit 2 on every mistake)."""

from __future__ import annotations

import json
import math
import re
import uuid
from pathlib import Path

import pytest
import yaml

from firmware_sim.cli import main as firmware_sim_main
from tests.conftest import CONFIGS
from vfc_hil.cli.main import main as vfc_hil_main
from vfc_hil.config import ConfigError, load_config, with_injection
from vfc_hil.config.injection import FAULT_NAMES, FaultKind, FaultSpec, parse_fault
from vfc_hil.drives.cia402.settings import settings_of as cia402_settings
from vfc_hil.rundir.samples import read_samples

K = FaultKind

GOOD = [
    ("silent-drive@0", FaultSpec(K.SILENT_DRIVE, None, 0.0)),
    ("dropped-tpdo:1@0.5", FaultSpec(K.DROPPED_TPDO, 1, 0.5)),
    ("delayed-tpdo:2@1e-1", FaultSpec(K.DELAYED_TPDO, 2, 0.1)),
    ("encoder-glitch:2@3", FaultSpec(K.ENCODER_GLITCH, 2, 3.0)),
    (" drive-fault : 1 @ 2.5 ", FaultSpec(K.DRIVE_FAULT, 1, 2.5)),
    ("lost-sync@-0", FaultSpec(K.LOST_SYNC, None, 0.0)),
    ("drive-fault:007@1", FaultSpec(K.DRIVE_FAULT, 7, 1.0)),  # a node id; config checks it
]
SYNTAX_ERROR = "expected FAULT[:NODE]@SECONDS, got {!r}"
BAD = [
    ("bogus", SYNTAX_ERROR.format("bogus")),
    ("", SYNTAX_ERROR.format("")),
    ("drive-fault", SYNTAX_ERROR.format("drive-fault")),
    ("@1", SYNTAX_ERROR.format("@1")),
    ("drive-fault:@1", SYNTAX_ERROR.format("drive-fault:@1")),
    ("drive-fault@1@2", SYNTAX_ERROR.format("drive-fault@1@2")),
    ("bogus@1", f"unknown fault 'bogus' (one of: {FAULT_NAMES})"),
    ("Drive-Fault@1", f"unknown fault 'Drive-Fault' (one of: {FAULT_NAMES})"),
    ("drive-fault:x@1", "NODE is a drive's node id, got 'x' in 'drive-fault:x@1'"),
    ("drive-fault:-1@1", "NODE is a drive's node id, got '-1' in 'drive-fault:-1@1'"),
    ("drive-fault:1:2@1", "NODE is a drive's node id, got '1:2' in 'drive-fault:1:2@1'"),
    ("drive-fault@soon", "SECONDS is a finite number >= 0, got 'soon' in 'drive-fault@soon'"),
    ("drive-fault@", "SECONDS is a finite number >= 0, got '' in 'drive-fault@'"),
    ("drive-fault@-1", "SECONDS is a finite number >= 0, got '-1' in 'drive-fault@-1'"),
    ("drive-fault@nan", "SECONDS is a finite number >= 0, got 'nan' in 'drive-fault@nan'"),
    ("drive-fault@inf", "SECONDS is a finite number >= 0, got 'inf' in 'drive-fault@inf'"),
]


# --- the syntax ------------------------------------------------------------------------------
def test_fault_names() -> None:
    assert FAULT_NAMES == (
        "silent-drive, dropped-tpdo, delayed-tpdo, encoder-glitch, drive-fault, lost-sync"
    )


@pytest.mark.parametrize(("text", "spec"), GOOD, ids=[t for t, _ in GOOD])
def test_good_specs(text: str, spec: FaultSpec) -> None:
    parsed = parse_fault(text)
    assert parsed == spec
    assert math.copysign(1.0, parsed.at_s) == 1.0  # -0 is written back as 0
    assert parse_fault(str(parsed)) == parsed  # str() is the spec as written


@pytest.mark.parametrize(("text", "message"), BAD, ids=[t or "empty" for t, _ in BAD])
def test_bad_specs_say_why_in_one_line(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        parse_fault(text)


def test_spec_text_and_nodes() -> None:
    every = parse_fault("lost-sync@0.25")
    one = parse_fault("lost-sync:2@0.25")
    assert (str(every), str(one)) == ("lost-sync@0.25", "lost-sync:2@0.25")
    assert [every.applies_to(n) for n in (1, 2)] == [True, True]
    assert [one.applies_to(n) for n in (1, 2)] == [False, True]


# --- the configuration -------------------------------------------------------------------------
def test_simulator_defaults() -> None:
    sim = load_config(None).simulator
    assert sim.inject == ()
    assert sim.tpdo_delay_s == 0.005
    assert sim.encoder_glitch_counts == 100_000
    assert sim.sync_timeout_ms == 100
    assert sim.fault_torque_permille == (3200, 3200)
    # Above the service's own saturation, so that a saturated command never faults a drive.
    cfg = load_config(None)
    for joint in (0, 1):
        saturation = (
            cfg.limits.torque_nm[joint] / cia402_settings(cfg).rated_torque_nm[joint] * 1000
        )
        assert sim.fault_torque_permille[joint] > saturation


def test_config_file_holds_specs(tmp_path: Path) -> None:
    path = tmp_path / "faults.yaml"
    path.write_text("simulator:\n  inject: ['drive-fault:2@1.5', 'lost-sync@3']\n")
    cfg = load_config(path)
    assert cfg.simulator.inject == (
        FaultSpec(K.DRIVE_FAULT, 2, 1.5),
        FaultSpec(K.LOST_SYNC, None, 3.0),
    )
    assert cfg.simulator.embedded  # the rest of the section keeps its defaults
    again = tmp_path / "again.yaml"
    again.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    assert cfg.to_dict()["simulator"]["inject"] == ["drive-fault:2@1.5", "lost-sync@3.0"]
    assert load_config(again) == cfg


CONFIG_ERRORS = [
    (
        ["simulator.inject=['silent-drive:3@1']"],
        "--set: simulator.inject: node 3 of 'silent-drive:3@1.0' is not a drive "
        "(drives.node_ids: 1, 2)",
    ),
    (
        ["drives.node_ids=[4, 5]", "simulator.inject=['silent-drive:1@1']"],
        "--set: simulator.inject: node 1 of 'silent-drive:1@1.0' is not a drive "
        "(drives.node_ids: 4, 5)",
    ),
    (
        ["simulator.inject=['x@1']"],
        f"--set: simulator.inject: unknown fault 'x' (one of: {FAULT_NAMES})",
    ),
    (
        ["simulator.inject=[1]"],
        "--set: simulator.inject: each fault is a string FAULT[:NODE]@SECONDS, got 1",
    ),
    (["simulator.inject=drive-fault@1"], "--set: simulator.inject: must be a list, got"),
    (["simulator.tpdo_delay_s=0"], "--set: simulator.tpdo_delay_s: must be > 0"),
    (["simulator.sync_timeout_ms=0"], "--set: simulator.sync_timeout_ms: must be > 0"),
    (
        ["simulator.encoder_glitch_counts=2147483648"],
        "--set: simulator.encoder_glitch_counts: must fit an INTEGER32 (encoder increments)",
    ),
    (
        ["simulator.fault_torque_permille=[3200, 40000]"],
        "--set: simulator.fault_torque_permille: must be 1..32767 (per mille of the rated "
        "torque, INTEGER16)",
    ),
]


@pytest.mark.parametrize(("overrides", "message"), CONFIG_ERRORS)
def test_config_errors_name_the_key(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(None, overrides)
    assert str(info.value).startswith(message)


def test_unknown_node_in_a_file_is_blamed_on_the_file(tmp_path: Path) -> None:
    path = tmp_path / "faults.yaml"
    path.write_text("simulator:\n  inject: ['encoder-glitch:9@0']\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value) == (
        f"{path}:2:11: simulator.inject: node 9 of 'encoder-glitch:9@0.0' is not a drive "
        "(drives.node_ids: 1, 2)"
    )


def test_with_injection_appends_to_the_config() -> None:
    cfg = load_config(None, ["simulator.inject=['lost-sync@3']"])
    more = with_injection(cfg, ["drive-fault:2@1.5", "silent-drive@0"])
    assert [str(s) for s in more.simulator.inject] == [
        "lost-sync@3.0",
        "drive-fault:2@1.5",
        "silent-drive@0.0",
    ]
    assert with_injection(cfg, []) == cfg
    with pytest.raises(ConfigError) as info:
        with_injection(cfg, ["drive-fault:3@1"])
    assert str(info.value) == (
        "--inject: node 3 of 'drive-fault:3@1.0' is not a drive (drives.node_ids: 1, 2)"
    )


# --- the command lines -------------------------------------------------------------------------
def _one_line(err: str) -> str:
    assert "Traceback" not in err
    assert err.endswith("\n"), err
    assert err.count("\n") == 1, err
    return err.rstrip("\n")


def test_firmware_sim_bad_inject_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert firmware_sim_main(["--inject", "bogus"]) == 2
    assert _one_line(capsys.readouterr().err) == (
        "firmware-sim: error: --inject: expected FAULT[:NODE]@SECONDS, got 'bogus'"
    )
    assert firmware_sim_main(["--inject", "drive-fault:5@1"]) == 2
    assert _one_line(capsys.readouterr().err) == (
        "firmware-sim: error: --inject: node 5 of 'drive-fault:5@1.0' is not a drive "
        "(drives.node_ids: 1, 2)"
    )


def test_vfc_hil_run_bad_inject_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    argv = ["run", "--out", str(out), "--no-telemetry", "--lockstep"]
    assert vfc_hil_main([*argv, "--inject", "bogus"]) == 2
    assert _one_line(capsys.readouterr().err) == (
        "vfc-hil: error: --inject: expected FAULT[:NODE]@SECONDS, got 'bogus'"
    )
    assert vfc_hil_main([*argv, "--inject", "lost-sync@1", "--inject", "x@1"]) == 2
    assert _one_line(capsys.readouterr().err) == (
        f"vfc-hil: error: --inject: unknown fault 'x' (one of: {FAULT_NAMES})"
    )
    assert not out.exists()  # refused before the run directory


def test_vfc_hil_run_inject_needs_the_embedded_arm(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    argv = ["run", "--out", str(out), "--no-telemetry", "--set", "simulator.embedded=false"]
    assert vfc_hil_main([*argv, "--inject", "drive-fault@1"]) == 2
    assert _one_line(capsys.readouterr().err) == (
        "vfc-hil: error: --inject needs the embedded simulated arm (simulator.embedded: true); "
        "for a firmware-sim process, give it --inject instead"
    )
    assert not out.exists()


@pytest.mark.parametrize("argv", [["run", "--help"], ["--help"]], ids=["vfc-hil", "firmware-sim"])
def test_help_lists_the_faults(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    main = vfc_hil_main if argv[0] == "run" else firmware_sim_main
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert "--inject FAULT[:NODE]@SECONDS" in text
    for kind in FaultKind:
        assert kind.value in text.replace("- ", "-")  # wrapped at a hyphen


def test_vfc_hil_run_with_an_injected_drive_fault_stops_at_its_cycle(tmp_path: Path) -> None:
    """End to end in lockstep: drive 2 faults at 0.5 s (SYNC 200 at 400 Hz); the service stops
    on its EMCY with exit code 3, and the log holds cycles 0..199."""
    out = tmp_path / "run"
    argv = ["run", "--config", str(CONFIGS / "arm.yaml"), "--out", str(out), "--no-figures",
            "--no-telemetry", "--lockstep", "--duration", "1",
            "--set", "run.steady_state_from_s=0.5",
            "--set", f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}",
            "--inject", "drive-fault:2@0.5"]  # fmt: skip
    assert vfc_hil_main(argv) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "drive 2: EMCY 0x5000 (error register 0x01)"
    cycles = read_samples(out / "samples.csv")["cycle"]
    assert (cycles[0], cycles[-1], len(cycles)) == (0, 199, 200)
    written = yaml.safe_load((out / "config.yaml").read_text())
    assert written["simulator"]["inject"] == ["drive-fault:2@0.5"]


def test_node_ids_changed_on_the_command_line_are_blamed(tmp_path: Path) -> None:
    """The node ids set are the mistake, not the file's fault that names the old ones."""
    path = tmp_path / "faults.yaml"
    path.write_text("simulator:\n  inject: ['encoder-glitch:2@0']\n")
    with pytest.raises(ConfigError) as info:
        load_config(path, ["drives.node_ids=[3, 4]"])
    assert str(info.value) == (
        "--set: drives.node_ids: (3, 4) leave 'encoder-glitch:2@0.0' of simulator.inject without "
        "its drive"
    )
