"""Bad command lines: each exits 2 with one line that says what is wrong, no traceback, and
leaves no run directory behind."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import CONFIGS
from vfc_hil.cli.main import main
from vfc_hil.config import shipped

ARM = str(CONFIGS / "arm.yaml")
# The shipped names (configs/*.yaml), as `vfc-hil configs list` has them (test_shipped_configs
# checks that list against configs/ itself).
SHIPPED = ", ".join(shipped.names())
QUICK = ("--lockstep", "--no-telemetry", "--duration", "0.1", "--set", "run.steady_state_from_s=0")
# The hint where the kernel has no CAN, the same from vfc-hil and firmware-sim.
NO_SOCKETCAN = (
    "; this kernel has no SocketCAN: run the command inside tools/uml-vcan (user-mode Linux with "
    "vcan0 up), or the simulated arm embedded in vfc-hil run, simulator.embedded: true "
    "(bus.interface: vfc-inproc)"
)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "vfc-hil: error: the following arguments are required: COMMAND"),
        (["frob"], "vfc-hil: error: argument COMMAND: invalid choice: 'frob' (choose from "
                   "'simulate', 'run', 'monitor', 'record', 'stop', 'view', 'report', "
                   "'export', 'configs', 'sweep', 'completion')"),
        (["completion", "fish"], "vfc-hil completion: error: argument SHELL: invalid choice: "
         "'fish' (choose from 'bash')"),
        (["run", "--bogus"], "vfc-hil run: error: unrecognized arguments: --bogus"),
        (["configs", "show", "arm", "-x"],
         "vfc-hil configs show: error: unrecognized arguments: -x"),
        (["sweep", "--grid", "controller.kind=two_loop", "--duration", "-1"],
         "vfc-hil: error: --duration: run.duration_s: must be > 0, got -1"),
        (["simulate", "--duration", "1e-9"], "vfc-hil: error: --duration: run.duration_s: "
         "(1e-09 s) is not one cycle of loop.period_s (0.0025 s): the run would have none"),
        (["run", "--controller", "pid"], "vfc-hil run: error: argument --controller: invalid "
         "choice: 'pid' (choose from 'inverse_dynamics', 'two_loop', 'passive')"),
        (["simulate", "--duration", "abc"],
         "vfc-hil simulate: error: argument --duration: invalid float value: 'abc'"),
        (["run", "--duration", "-1"], "vfc-hil: error: --duration: run.duration_s: must be > 0"),
        (["simulate", "--duration", "nan"],
         "vfc-hil: error: --duration: run.duration_s: must be a number, got 'nan'"),
        (["run", "--set", "loop.max_gap_s=0.001"], "vfc-hil: error: --set: loop.max_gap_s: "
         "(0.001 s) must be longer than loop.period_s (0.0025 s)"),
        (["run", "--set", "limits.torque_step_nm=[5, 0]"],
         "vfc-hil: error: --set: limits.torque_step_nm: must be > 0"),
        (["run", "--set", "cia402.torque_actual_tolerance_permille=-1"],
         "vfc-hil: error: --set: cia402.torque_actual_tolerance_permille: must be >= 0"),
        (["run", "--set", "nokey"], "vfc-hil: error: --set: nokey: expected key.path=value"),
        (["run", "--set", "loop.nope=1"], "vfc-hil: error: --set: loop.nope: unknown key"),
        (["simulate", "--set", "loop.perod_s=1"],
         "vfc-hil: error: --set: loop.perod_s: unknown key (did you mean 'period_s'?)"),
        (["simulate", "--set", "loop.period_s=0"],
         "vfc-hil: error: --set: loop.period_s: must be > 0"),
        # A section's typo is told the nearest section, as a key's is.
        (["simulate", "--set", "controler.kind=two_loop"],
         "vfc-hil: error: --set: controler: unknown section (did you mean 'controller'?)"),
        (["simulate", "--set", "loop.period_s.ms=2"],
         "vfc-hil: error: --set: loop.period_s: unknown section: a key, not a section"),
        # A check across keys names the key set, and says what is wrong with it.
        (["simulate", "--set", "loop.period_s=2.5"],
         "vfc-hil: error: --set: loop.period_s: (2.5 s) must be shorter than loop.max_gap_s "
         "(0.03 s); it is in seconds: did you mean 0.0025 (2.5 ms)?"),
        (["simulate", "--set", "loop.period_s=0.05"],
         "vfc-hil: error: --set: loop.period_s: (0.05 s) must be shorter than loop.max_gap_s "
         "(0.03 s)"),
        (["simulate", "--set", "loop.max_gap_s=0.1", "--set", "loop.period_s=0.1"],
         "vfc-hil: error: --set: loop.period_s: (0.1 s) must be shorter than loop.max_gap_s "
         "(0.1 s)"),
        (["run", "-c", "/nonexistent.yaml"], "vfc-hil: error: /nonexistent.yaml: no such file "
         f"(a shipped config is named without a directory: {SHIPPED})"),
        # Where the README's configs/arm.yaml is not (outside the checkout): the name works.
        (["run", "-c", "configs/arm.yaml"], "vfc-hil: error: configs/arm.yaml: no such file "
         f"(a shipped config is named without a directory: {SHIPPED})"),
        (["simulate", "-c", "./arm.yaml"], "vfc-hil: error: ./arm.yaml: no such file "
         f"(a shipped config is named without a directory: {SHIPPED})"),
        (["run", "-c", "arm2"], "vfc-hil: error: arm2: no such file, nor a shipped config "
         f"({SHIPPED}: vfc-hil configs list)"),
        (["stop", "-c", "arm.yml"], "vfc-hil: error: arm.yml: no such file, nor a shipped config "
         f"({SHIPPED}: vfc-hil configs list)"),
        (["simulate", "-c", "robustness"],
         "vfc-hil: error: robustness: a sweep's suite, not a config: vfc-hil sweep --suite "
         "robustness"),
        (["simulate", "-c", ""], f"vfc-hil: error: --config: empty: a file or a shipped name "
         f"({SHIPPED})"),
        (["run", "-c", "arm", *QUICK, "--set", "bus.interface=nonesuch"],
         "vfc-hil: error: --set: bus.interface: 'nonesuch' is not an in-process bus "
         "(bus.interface: vfc-inproc, or virtual), which the embedded simulated arm needs "
         "(simulator.embedded); run `firmware-sim --config FILE` beside the service"),
        (["run", "-c", "arm-socketcan", *QUICK, "--set", "simulator.embedded=true"],
         "vfc-hil: error: --set: simulator.embedded: the embedded simulated arm needs an "
         "in-process bus (bus.interface: vfc-inproc, or virtual), not 'socketcan'; run "
         "`firmware-sim --config FILE` beside the service"),
        (["configs", "show", "nope"], f"vfc-hil: error: no shipped config 'nope' (shipped: "
         f"{SHIPPED})"),
        (["configs", "copy", "configs/arm.yaml"], "vfc-hil: error: no shipped config "
         f"'configs/arm.yaml' (shipped: {SHIPPED})"),
        (["configs", "copy", "arm", "/nonexistent/arm.yaml"],
         "vfc-hil: error: cannot write /nonexistent/arm.yaml: No such file or directory"),
        (["configs", "schema", "--out", "/nonexistent/config.schema.json"],
         "vfc-hil: error: cannot write /nonexistent/config.schema.json: No such file or "
         "directory"),
        (["configs", "schema", "arm"],
         "vfc-hil configs schema: error: unrecognized arguments: arm"),
        (["configs", "show"], "vfc-hil configs show: error: the following arguments are "
         "required: NAME"),
        (["configs", "frob"], "vfc-hil configs: error: argument ACTION: invalid choice: 'frob' "
         "(choose from 'list', 'show', 'copy', 'schema')"),
        (["run", "-c", ARM, "--out", "/proc/vfc-hil-run"], "vfc-hil: error: cannot write the run "
         "directory /proc/vfc-hil-run: No such file or directory"),
        (["run", "-c", ARM, *QUICK, "--can-log", "/nonexistent/x.log"],
         "vfc-hil: error: cannot write the CAN log /nonexistent/x.log: No such file or directory"),
        (["run", "-c", ARM, *QUICK, "--can-log", "bus.foo"], "vfc-hil: error: cannot write the "
         "CAN log bus.foo: No write support for unknown log format \".foo\""),
        (["run", "-c", ARM, "--no-telemetry", "--set", "loop.period_s=0.001"],
         "vfc-hil: error: --set: loop.period_s: (0.001 s) must be longer than "
         "loop.feedback_timeout_s (0.002 s), or a late TPDO would pass for the next cycle's; "
         "lower the timeout with the period"),
        (["run", "-c", ARM, "--no-telemetry", "--set", "loop.period_s=0.0005", "--set",
          "loop.feedback_timeout_s=0.0004"],
         "vfc-hil: error: --set: loop.feedback_timeout_s: (0.0004 s) must be at least "
         "loop.sync_send_tolerance_s (0.0005 s): a SYNC that took so long to send is no cycle "
         "start to take a sample on; a fifth of loop.period_s keeps an Euler velocity within "
         "20 %"),
        (["monitor", "--zenoh-connect", "tcp/10.0.0.1:7447"], "vfc-hil: error: --zenoh-connect: "
         "zenoh.connect: endpoint 'tcp/10.0.0.1:7447' is not tcp/127.0.0.1:PORT: only loopback "
         "TCP is allowed here"),
        (["record"], "vfc-hil record: error: the following arguments are required: --out"),
        (["report", "/nonexistent-run"], "vfc-hil: error: /nonexistent-run: not a run directory"),
    ],
)  # fmt: skip
def test_bad_command_line(
    argv: list[str],
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)  # a default run directory would appear under ./runs
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code  # type: ignore[assignment]
    assert code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == message
    assert not (tmp_path / "runs").exists()


def test_firmware_sim_has_a_version(capsys: pytest.CaptureFixture[str]) -> None:
    from firmware_sim.cli import main as firmware_sim
    from vfc_hil import __version__

    with pytest.raises(SystemExit) as exit_info:
        firmware_sim(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"firmware-sim {__version__}"


@pytest.mark.parametrize(
    ("command", "codes"),
    [
        ("run", "70 a bug"),
        ("simulate", "70 a bug"),
        ("report", "2 usage"),
        ("monitor", "0 ended by Ctrl-C, whether or not a service was heard"),
        ("record", "1 no telemetry arrived"),
        ("stop", "1 no service listened within --wait"),
        ("configs", "2 usage error (no shipped config of that name"),
    ],
)
def test_every_subcommand_lists_its_exit_codes(
    capsys: pytest.CaptureFixture[str], command: str, codes: str
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps the epilog
    assert "Exit codes: 0 " in text
    assert codes in text


def test_a_kernel_without_socketcan_is_pointed_to_uml(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """What python-can raises for `socketcan` where the kernel has no CAN (this machine, CI)."""
    import can

    def no_can(**kwargs: object) -> can.BusABC:
        raise OSError(97, "Address family not supported by protocol")

    monkeypatch.setattr(can, "Bus", no_can)
    argv = ["run", "-c", ARM, *QUICK, "--out", str(tmp_path / "run"),
            "--set", "simulator.embedded=false", "--set", "bus.interface=socketcan",
            "--set", "bus.channel=vcan0"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == (
        "vfc-hil: error: cannot open CAN bus (interface=socketcan, channel=vcan0): [Errno 97] "
        f"Address family not supported by protocol{NO_SOCKETCAN}"
    )
    assert not (tmp_path / "run").exists()


def test_firmware_sim_on_a_kernel_without_socketcan_gets_the_same_hint(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import can

    from firmware_sim.cli import main as firmware_sim

    def no_can(**kwargs: object) -> can.BusABC:
        raise OSError(97, "Address family not supported by protocol")

    monkeypatch.setattr(can, "Bus", no_can)
    assert firmware_sim(["--config", "arm-socketcan"]) == 2
    assert capsys.readouterr().err == (
        "firmware-sim: error: cannot open the CAN bus (socketcan vcan0): [Errno 97] Address "
        f"family not supported by protocol{NO_SOCKETCAN}\n"
    )


# What serves drives in another process instead of an in-process bus, said by both commands.
INSTEAD = ("use a SocketCAN bus such as vcan0 (--config arm-socketcan; run inside tools/uml-vcan "
           "where the kernel has no CAN)")  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["vfc-hil", "run", "--set", "simulator.embedded=false"],
         "vfc-hil: error: --set: simulator.embedded: false, so the drives must answer from "
         "outside this process, and bus.interface 'vfc-inproc' is a bus inside it alone: "
         f"{INSTEAD}, or simulator.embedded: true (bus.interface: vfc-inproc)"),
        (["vfc-hil", "run", "-c", "arm-socketcan", "--lockstep", "--set", "bus.interface=virtual"],
         "vfc-hil: error: --set: bus.interface: 'virtual' is a bus inside this process alone, and "
         "with simulator.embedded false the drives must answer from outside it: "
         f"{INSTEAD}, or simulator.embedded: true (bus.interface: vfc-inproc)"),
        (["firmware-sim"],
         "firmware-sim: error: defaults: bus.interface: 'vfc-inproc' is a bus inside this process "
         "alone: no service in another process reaches the drives on it; "
         f"{INSTEAD}, or no firmware-sim: vfc-hil run with simulator.embedded: true "
         "(bus.interface: vfc-inproc)"),
        (["firmware-sim", "-c", "arm-socketcan", "--set", "bus.interface=virtual"],
         "firmware-sim: error: --set: bus.interface: 'virtual' is a bus inside this process "
         f"alone: no service in another process reaches the drives on it; {INSTEAD}, or no "
         "firmware-sim: vfc-hil run with simulator.embedded: true (bus.interface: vfc-inproc)"),
    ],
    ids=["run-inproc", "run-virtual", "firmware-sim-inproc", "firmware-sim-virtual"],
)  # fmt: skip
def test_drives_in_another_process_on_an_in_process_bus_are_refused_at_once(
    argv: list[str],
    line: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """No bus opened, nothing created: the boot-up that no drive can send is not waited for."""
    import can

    from firmware_sim.cli import main as firmware_sim

    def no_bus(**kwargs: object) -> can.BusABC:
        raise AssertionError("a bus was opened")

    monkeypatch.setattr(can, "Bus", no_bus)
    monkeypatch.chdir(tmp_path)  # a run directory would appear under ./runs
    command = {"vfc-hil": main, "firmware-sim": firmware_sim}[argv[0]]
    assert command(argv[1:]) == 2
    assert capsys.readouterr() == ("", line + "\n")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["record", "--out", "rec", "--duration", "-5"],
         "--duration: must be a number of seconds > 0, got -5"),
        (["record", "--out", "rec", "--duration", "0"],
         "--duration: must be a number of seconds > 0, got 0"),
        (["record", "--out", "rec", "--duration", "nan"],
         "--duration: must be a number of seconds > 0, got nan"),
        (["record", "--out", "rec", "--duration", "inf"],
         "--duration: must be a number of seconds > 0, got inf"),
        (["stop", "--wait", "-1"], "--wait: must be a number of seconds > 0, got -1"),
        (["stop", "--wait", "0"], "--wait: must be a number of seconds > 0, got 0"),
        (["stop", "--wait", "inf"], "--wait: must be a number of seconds > 0, got inf"),
        (["record", "--out", "afile"], "--out: afile exists and is not a directory"),
        (["record", "--out", "afile/rec"], "--out: cannot create afile/rec: {tmp}/afile is not "
         "a directory"),
        (["record", "--out", "done"], "--out: done/recording.json exists: record into a new "
         "directory"),
    ],
)  # fmt: skip
def test_record_and_stop_refuse_bad_values_before_any_session(
    argv: list[str],
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """One line, exit 2, no Zenoh session opened and nothing created: no empty recording."""
    from vfc_hil.telemetry import session

    def no_session(*args: object) -> None:
        raise AssertionError("a Zenoh session was opened")

    monkeypatch.setattr(session, "open_session", no_session)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "done").mkdir()
    (tmp_path / "done" / "recording.json").write_text("{}")
    before = sorted(tmp_path.rglob("*"))
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert (out, err) == ("", f"vfc-hil: error: {message.format(tmp=tmp_path)}\n")
    assert sorted(tmp_path.rglob("*")) == before


def test_record_into_a_place_it_cannot_write_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """/proc takes no directory (not even root's, whom os.access lets through): the mkdir's
    error, in one line, exit 2."""
    from tests.test_telemetry import free_port

    argv = ["record", "--out", "/proc/vfc-hil-rec", "--duration", "0.1",
            "--zenoh-connect", f"tcp/127.0.0.1:{free_port()}"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1
    assert err.startswith("vfc-hil: error: --out: cannot write into /proc")
    assert not Path("/proc/vfc-hil-rec").exists()
