"""`vfc-hil run` end to end: the service and the embedded simulated arm on an in-process bus."""

from __future__ import annotations

import json
import os
import signal
import time
import uuid
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from firmware_sim.node import SimulatedArm
from tests.conftest import CONFIGS, REAL_TIME_TOLERANCE, tolerant
from tests.socketcand import SocketcandSink
from vfc_hil.cli.main import main
from vfc_hil.config import load_config
from vfc_hil.drives.cia402 import codec as p
from vfc_hil.drives.cia402.settings import settings_of as cia402_settings
from vfc_hil.rundir.samples import read_samples
from vfc_hil.rundir.truth import REAL_TIME_NOTE

SHORT = ("--duration", "2", "--set", "run.steady_state_from_s=1")


def run_cli(tmp_path: Path, *args: str, expect: int = 0, out: str = "run") -> dict[str, Any]:
    """`vfc-hil run` in-process on a channel of its own; returns summary.json."""
    out_dir = tmp_path / out
    channel = f"vfc-test-{uuid.uuid4().hex[:8]}"
    argv = ["run", "--config", str(CONFIGS / "arm.yaml"), "--out", str(out_dir), "--no-figures",
            "--no-telemetry", "--set", f"bus.channel={channel}", *tolerant(), *args]  # fmt: skip
    assert main(argv) == expect
    summary: dict[str, Any] = json.loads((out_dir / "summary.json").read_text())
    summary["_run_dir"] = str(out_dir)
    return summary


# Timing only, not the samples: a loaded machine must not stop a lockstep run on a late heartbeat.
PATIENT = ("--set", "cia402.master.drive_consumer_timeout_ms=2000",
           "--set", "drives.heartbeat_timeout_ms=3000")  # fmt: skip


def assert_lockstep_equals_simulate(tmp_path: Path, *args: str) -> tuple[Path, Path]:
    """A lockstep run over the bus and `simulate` of the same settings give the same samples and
    estimates.csv, bit for bit; returns both run directories (bus, offline)."""
    from vfc_hil.rundir.estimates import FILENAME as ESTIMATES

    run = run_cli(tmp_path, "--lockstep", *args, *PATIENT, out="can")
    sim_dir = tmp_path / "offline"
    sim_args = ["simulate", "-c", str(CONFIGS / "arm.yaml"), "--out", str(sim_dir), "--no-figures"]
    assert main([*sim_args, *args]) == 0
    can_dir = Path(run["_run_dir"])
    a, b = read_samples(can_dir / "samples.csv"), read_samples(sim_dir / "samples.csv")
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert (can_dir / ESTIMATES).read_bytes() == (sim_dir / ESTIMATES).read_bytes()
    return can_dir, sim_dir


@pytest.mark.parametrize("controller", ["inverse_dynamics", "two_loop"])
def test_lockstep_run_reproduces_the_paper(tmp_path: Path, controller: str) -> None:
    s = run_cli(tmp_path, "--lockstep", "--controller", controller)
    assert (s["command"], s["mode"], s["outcome"]) == ("run", "lockstep", "completed")
    assert s["cycles"] == 8000
    assert s["contour_error_m"]["initial"] == pytest.approx(-0.25, abs=1e-6)
    assert 0.003 <= s["contour_error_m"]["peak_abs_ss"] <= 0.006
    # The drives were stopped and disabled at the end.
    assert {d["state"] for d in s["drives"].values()} == {p.State.SWITCH_ON_DISABLED.value}


@pytest.mark.parametrize("controller", ["inverse_dynamics", "two_loop"])
def test_lockstep_run_equals_the_offline_simulation(tmp_path: Path, controller: str) -> None:
    """The bus adds nothing but what the protocol defines: same samples, bit for bit."""
    args = ("--controller", controller, *SHORT)
    run = run_cli(tmp_path, "--lockstep", *args, out="can")
    sim_dir = tmp_path / "offline"
    sim_args = ["simulate", "-c", str(CONFIGS / "arm.yaml"), "--out", str(sim_dir), "--no-figures"]
    assert main([*sim_args, *args]) == 0
    a = read_samples(Path(run["_run_dir"]) / "samples.csv")
    b = read_samples(sim_dir / "samples.csv")
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_lockstep_run_on_python_cans_virtual_bus_equals_the_in_process_one(
    tmp_path: Path, arms: list[SimulatedArm]
) -> None:
    """python-can's own virtual interface still carries the embedded arm, on canopen's receive
    thread rather than inline: the same samples, bit for bit."""
    inproc = run_cli(tmp_path, "--lockstep", *SHORT, out="inproc")
    virtual = run_cli(tmp_path, "--lockstep", *SHORT, "--set", "bus.interface=virtual",
                      out="virtual")  # fmt: skip
    assert [arm.network.notifier is None for arm in arms] == [True, False]  # inline, thread
    assert (inproc["outcome"], virtual["outcome"]) == ("completed", "completed")
    a = read_samples(Path(inproc["_run_dir"]) / "samples.csv")
    b = read_samples(Path(virtual["_run_dir"]) / "samples.csv")
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_run_summary_has_timing_and_drive_states(tmp_path: Path) -> None:
    s = run_cli(tmp_path, "--lockstep", *SHORT)
    timing = s["timing"]
    assert set(timing) == {
        "lateness_us", "deadline_misses", "feedback_misses", "uncertain_syncs",
        "implausible_samples", "ambiguous_answers", "skipped_cycles",
        "compute_us",
        "feedback_us", "loop_s", "cpu_s", "thread_cpu_s", "spun_s", "spin_us", "spin_widened",
    }  # fmt: skip
    assert timing["deadline_misses"] == timing["feedback_misses"] == 0
    # Lockstep: no deadline, so no spin; the CPU of its cycles is counted all the same.
    assert (timing["spun_s"], timing["spin_us"], timing["spin_widened"]) == (0.0, None, 0)
    assert 0.0 < timing["thread_cpu_s"] <= timing["cpu_s"]
    assert set(timing["lateness_us"]) == {"p50", "p99", "max"}
    assert set(timing["compute_us"]) == {"p50", "p99"}
    assert timing["compute_us"]["p50"] > 0
    assert set(s["drives"]) == {"1", "2"}
    assert s["realtime"] == {
        "scheduler": "normal (lockstep: no deadlines)",
        "cpu_affinity": None,
        "gc": "freeze",
        "memory_locked": False,  # lockstep never locks it
    }
    assert "timing_warning" not in s  # lockstep has no deadlines to miss
    # The embedded arm answers inside the loop's sends: its share of the time is measured.
    assert 0.0 < s["simulator_busy_s"] < s["wall_s"]
    # The drives' last states, protocol-neutral: the protocol, the state's name, the raw word.
    for d in s["drives"].values():
        assert set(d) == {"protocol", "state", "word", "answered_stop"}
        assert (d["protocol"], d["state"], d["answered_stop"]) == (
            "cia402", "switch on disabled", True
        )  # fmt: skip
        assert p.decode_state(d["word"]) is p.State.SWITCH_ON_DISABLED


def test_realtime_run_keeps_its_period(tmp_path: Path) -> None:
    s = run_cli(tmp_path, "--duration", "1", "--set", "run.steady_state_from_s=0.5")
    assert (s["mode"], s["outcome"]) == ("realtime", "completed")
    # The arm advanced on the wall clock: its state is not the samples' truth.
    assert (s["truth"], s["truth_note"]) == (None, REAL_TIME_NOTE)
    assert not (Path(s["_run_dir"]) / "truth.csv").exists()
    timing = s["timing"]
    # Every one of the 400 deadlines is a sample, or a cycle counted as missed or skipped.
    lost = (
        timing["feedback_misses"] + timing["uncertain_syncs"] + timing["implausible_samples"]
        + timing["skipped_cycles"]
    )  # fmt: skip
    assert s["cycles"] + lost == 400
    log = read_samples(Path(s["_run_dir"]) / "samples.csv")
    # SYNC times follow absolute deadlines: no drift over the run. Cycle k's SYNC leaves at
    # k periods plus its lateness, never before, however late an earlier one was.
    late = log["t"] - log["cycle"] * 0.0025
    assert late.min() >= -1e-9
    assert late.max() <= timing["lateness_us"]["max"] / 1e6 + 1e-6
    assert s["timing"]["lateness_us"]["p50"] is not None
    # Jitter of the SYNC times does not leak into the control: the controller spans the
    # intervals that really passed, the arm integrates them, and the run stays on the offline one.
    offline = tmp_path / "offline"
    sim = ["simulate", "-c", str(CONFIGS / "arm.yaml"), "--out", str(offline), "--no-figures"]
    assert main([*sim, "--duration", "1", "--set", "run.steady_state_from_s=0.5"]) == 0
    a = read_samples(Path(s["_run_dir"]) / "samples.csv")
    b = read_samples(offline / "samples.csv")
    at = a["cycle"].astype(int)
    # On a quiet machine the run stays within 0.3 mm and 2 N m of the offline one; jitter of
    # milliseconds (a busy machine) samples the arm at other instants, which makes another
    # discrete system: up to 1 mm measured. A cycle without a control update holds the torque
    # a period longer, which the offline run never does: allowed 0.03 mm each. The torques,
    # stepping fast in the first second, differ more at other instants (up to 5.4 N m seen);
    # while they ramp at the slew limit (limits.torque_step_nm), each cycle held delays the ramp
    # by one step (16.5 N m seen with 14 cycles lost on a loaded machine).
    step = load_config(CONFIGS / "arm.yaml").limits.torque_step_nm[0]
    assert np.max(np.abs(a["e_c"] - b["e_c"][at])) < 1.5e-3 + 3e-5 * lost
    assert np.max(np.abs(a["tau1"] - b["tau1"][at])) < 8.0 + step * lost


def test_a_refused_sched_fifo_is_one_warning_and_the_run_goes_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The default asks for SCHED_FIFO 50; where the process may not, the run says so once,
    runs, and its summary says what it ran with, beside its timing."""

    def refuse(*_: object) -> None:
        raise PermissionError("Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    s = run_cli(tmp_path, "--duration", "0.5", "--set", "run.steady_state_from_s=0",
                "--set", "loop.lock_memory=false")  # fmt: skip
    assert s["outcome"] == "completed"
    assert s["realtime"]["scheduler"] == "normal (SCHED_FIFO 50 refused)"
    [refusal] = s["warnings"]
    assert refusal.startswith(
        "SCHED_FIFO priority 50 refused (Operation not permitted; RLIMIT_RTPRIO is "
    )
    assert "an rtprio limit in /etc/security/limits.d/" in refusal  # not root: docs/realtime.md
    assert "timing_warning" in s  # None, or why the timing changed the figures
    out, err = capsys.readouterr()
    assert err.splitlines()[0] == f"vfc-hil: warning: {refusal}"
    timing = next(line for line in out.splitlines() if line.startswith("  timing"))
    assert timing.endswith("; normal (SCHED_FIFO 50 refused), memory not locked")


def test_can_log_records_every_frame(tmp_path: Path) -> None:
    log = tmp_path / "bus.log"
    s = run_cli(tmp_path, "--lockstep", "--duration", "0.5", "--set", "run.steady_state_from_s=0",
                "--can-log", str(log))  # fmt: skip
    frames = list(can.LogReader(log))
    ids = [m.arbitration_id for m in frames]
    proof = cia402_settings(load_config(CONFIGS / "arm.yaml")).proof_syncs  # start-up's own SYNCs
    assert ids.count(p.SYNC_ID) >= s["cycles"] + proof
    assert ids.count(p.TPDO1_BASE + 1) >= s["cycles"] + proof
    rpdos = [bytes(m.data) for m in frames if m.arbitration_id == p.RPDO1_BASE + 2]
    assert len(rpdos) >= s["cycles"] + proof - 1
    assert all(len(d) == 4 for d in rpdos)
    # Start-up's zero-torque RPDOs (disable voltage) after each proof SYNC but the last, then
    # enable operation in the cyclic phase, the quick stop at the end.
    assert rpdos[: proof - 1] == [bytes(4)] * (proof - 1)
    assert rpdos[proof - 1][:2] == b"\x0f\x00"
    assert any(d[:2] == b"\x02\x00" for d in rpdos)
    boot = [m for m in frames if m.arbitration_id == p.HEARTBEAT_BASE + 1 and m.data == b"\x00"]
    assert boot


def test_no_drive_on_the_bus_is_a_safe_stop_said_in_one_line(tmp_path: Path) -> None:
    """A bus another process reaches, with no drive on it: `vfc-hil run` in a process of its own,
    where no logging is configured (so that a library's log record would reach stderr)."""
    import subprocess
    import sys

    out = tmp_path / "run"
    with SocketcandSink() as wire:
        argv = [sys.executable, "-m", "vfc_hil", "run", "-c", str(CONFIGS / "arm.yaml"),
                "--out", str(out), "--no-figures", "--no-telemetry", "--lockstep",
                "--set", "simulator.embedded=false", *wire.set_bus(),
                "--set", "drives.boot_timeout_s=0.2"]  # fmt: skip
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 3, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    reason = ("drive 1 sent no boot-up within 0.2 s of an NMT reset communication (is it "
              "powered and on this bus?)")  # fmt: skip
    assert (s["outcome"], s["stop_reason"], s["cycles"]) == ("stopped", reason, 0)
    bus = f"interface=socketcand, channel=vcan0, host=127.0.0.1, port={wire.port}"
    # What the service waits for, and where, said at once, not after the timeout; then the
    # stop's one line: nothing of canopen's, nor the disable the silent drive left unanswered.
    assert proc.stderr.splitlines() == [
        f"vfc-hil: waiting up to 0.2 s for drive 1's boot-up (0x701) on the bus ({bus}) after "
        "an NMT reset communication",
        f"vfc-hil: stopped: {reason}",
    ]
    # The reset; the disable all the same (an SDO download of 0 to 0x6040:0) and, unanswered,
    # its abort (0x05040000, SDO protocol timed out); the NMT stop.
    assert wire.frames() == [
        (p.NMT_ID, bytes([p.NmtCommand.RESET_COMMUNICATION, 1])),
        (p.SDO_RX_BASE + 1, bytes([0x2B, 0x40, 0x60, 0x00, 0x00, 0x00, 0x00, 0x00])),
        (p.SDO_RX_BASE + 1, bytes([0x80, 0x00, 0x00, 0x00, 0x00, 0x00, 0x04, 0x05])),
        (p.NMT_ID, bytes([p.NmtCommand.STOP, 1])),
    ]


def test_embedded_simulator_needs_an_in_process_bus(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["run", "-c", str(CONFIGS / "arm.yaml"), "--out", str(tmp_path / "r"),
            "--set", "bus.interface=socketcan", "--set", "bus.channel=vcan0"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("vfc-hil: error: ")
    assert "simulator.embedded" in err
    assert not (tmp_path / "r").exists()


def test_a_bus_that_cannot_open_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["run", "-c", str(CONFIGS / "arm.yaml"), "--out", str(tmp_path / "r"),
            "--set", "bus.interface=no-such-interface",
            "--set", "simulator.embedded=false"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("vfc-hil: error: cannot open CAN bus")
    assert not (tmp_path / "r").exists()


def test_a_stalled_loop_skips_the_deadlines_it_missed(tmp_path: Path) -> None:
    """A 30 ms stall at 400 Hz, with loop.max_gap_s raised past it: the loop skips the ~12
    deadlines it overran instead of sending a burst of SYNCs with no time left for feedback,
    and the run goes on to its end."""
    from vfc_hil.rundir.samples import SampleLog
    from vfc_hil.runtime.service import run_over_can

    cfg = load_config(CONFIGS / "arm.yaml", [f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}",
                                             "run.duration_s=1", "run.steady_state_from_s=0.5",
                                             "loop.status_interval_s=0.25",
                                             "zenoh.enabled=false", *REAL_TIME_TOLERANCE,
                                             "loop.max_gap_s=1"])  # fmt: skip
    calls: list[float] = []

    def stall_once(t: float, *_: object) -> None:
        calls.append(t)
        if len(calls) == 2:
            time.sleep(0.03)

    with SampleLog(tmp_path / "samples.csv", 100) as log:
        outcome = run_over_can(cfg, log, lockstep=False, status=stall_once)
    r = outcome.result
    assert r.outcome == "completed"
    assert r.timing.skipped_cycles >= 10
    assert r.timing.deadline_misses >= r.timing.skipped_cycles
    cycles = read_samples(tmp_path / "samples.csv")["cycle"]
    lost = r.timing.feedback_misses + r.timing.uncertain_syncs + r.timing.implausible_samples
    assert cycles[-1] >= 399 - lost  # the run kept to its schedule
    assert np.max(np.diff(cycles)) >= 11  # and the stall is a gap in the log
    assert len(cycles) == 400 - r.timing.skipped_cycles - lost


def test_a_late_sync_is_not_followed_by_one_a_fraction_of_a_period_later(tmp_path: Path) -> None:
    """Stalls of 1.6 periods: each next SYNC leaves late, nearly on the deadline after it, which
    is skipped, so that no two SYNCs (and no two samples) are less than half a period apart."""
    from vfc_hil.rundir.samples import SampleLog
    from vfc_hil.runtime.service import run_over_can

    cfg = load_config(CONFIGS / "arm.yaml", [f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}",
                                             "run.duration_s=1", "run.steady_state_from_s=0.5",
                                             "loop.status_interval_s=0.1", "zenoh.enabled=false",
                                             *REAL_TIME_TOLERANCE])  # fmt: skip
    period = cfg.loop.period_s

    def stall(t: float, *_: object) -> None:
        time.sleep(1.6 * period)

    with SampleLog(tmp_path / "samples.csv", 100) as log:
        outcome = run_over_can(cfg, log, lockstep=False, status=stall)
    r = outcome.result
    assert r.outcome == "completed"
    assert r.timing.skipped_cycles >= 5  # about one per stall (every 0.1 s)
    t = read_samples(tmp_path / "samples.csv")["t"]
    assert np.min(np.diff(t)) >= 0.5 * period


def test_sigterm_stops_the_drives_and_keeps_the_log(tmp_path: Path) -> None:
    """SIGTERM mid-run: quick stop and disable, exit 130, the summary says why, no sample lost."""
    import subprocess
    import sys

    out = tmp_path / "run"
    argv = [
        sys.executable,
        "-m",
        "vfc_hil",
        "run",
        "-c",
        str(CONFIGS / "arm.yaml"),
        "--out",
        str(out),
        "--no-figures",
        "--no-telemetry",
        *tolerant(),
        "--set",
        f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}",
    ]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        samples = out / "samples.csv"
        # Wait until the loop runs: the log has its first flushed chunk.
        while not (samples.exists() and samples.stat().st_size > 10_000):
            assert time.monotonic() < deadline, "the run did not start"
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == "vfc-hil: stopped: terminated (SIGTERM)"
    s = json.loads((out / "summary.json").read_text())
    assert (s["outcome"], s["stop_reason"]) == ("interrupted", "terminated (SIGTERM)")
    assert {d["state"] for d in s["drives"].values()} == {p.State.SWITCH_ON_DISABLED.value}
    rows = read_samples(out / "samples.csv")
    assert len(rows["t"]) == s["cycles"] >= 400  # at least the chunk seen before the signal
    # Its events kept too: the signal's stop last, when it was decided.
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    messages = [e["message"] for e in events]
    assert messages[:2] == ["starting: drives being configured", "running inverse_dynamics"]
    assert messages[-1] == "terminated (SIGTERM)"
    # Between them only what a loaded machine makes the loop tolerate.
    assert all(m.startswith("tolerated: ") for m in messages[2:-1])
    assert (events[-1]["kind"], events[-1]["t"], events[-1]["cycle"]) == (
        "stop", s["stop_t_s"], s["stop_cycle"]
    )  # fmt: skip


def test_a_terminal_sees_the_live_status_line(tmp_path: Path) -> None:
    """On a terminal, a real-time run redraws one status line: time, e_C, speed, lateness."""
    import os
    import pty
    import subprocess
    import sys

    primary, secondary = pty.openpty()
    argv = [
        sys.executable,
        "-m",
        "vfc_hil",
        "run",
        "-c",
        str(CONFIGS / "arm.yaml"),
        "--out",
        str(tmp_path / "run"),
        "--no-figures",
        "--no-telemetry",
        "--duration",
        "1",
        "--set",
        "run.steady_state_from_s=0.5",
        *tolerant(),
        "--set",
        f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}",
    ]
    try:
        try:
            proc = subprocess.run(argv, stderr=secondary, stdout=subprocess.DEVNULL, timeout=60,
                                  check=False)  # fmt: skip
        finally:
            os.close(secondary)
        chunks = []
        while True:
            try:
                chunk = os.read(primary, 65536)
            except OSError:  # the terminal closed: everything was read
                break
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(primary)
    assert proc.returncode == 0
    screen = b"".join(chunks).decode()
    lines = [part for part in screen.split("\r") if part.strip().startswith("t ")]
    assert len(lines) >= 2  # redrawn in place, a few times a second
    assert all(word in lines[-1] for word in ("e_C", "mm", "speed", "m/s", "lateness", "us"))


@pytest.mark.parametrize(
    ("signum", "reason"),
    [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "terminated (SIGTERM)")],
)
def test_a_signal_in_the_middle_of_an_sdo_write_waits_for_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, signum: int, reason: str
) -> None:
    """A signal during start-up, while an SDO write is on its way (the embedded arm answers it
    inside the send), is not raised there: the write completes, and start-up stops at its next
    step with the signal's reason, the drives disabled again."""
    from vfc_hil.drives.cia402.master import DriveMaster
    from vfc_hil.rundir.samples import SampleLog
    from vfc_hil.runtime.service import run_over_can

    download = DriveMaster._download
    completed: list[str] = []
    seen: dict[int, p.State] = {}
    nmt_stop = DriveMaster.nmt_stop

    def download_signalled(self: DriveMaster, *args: Any) -> None:
        if not completed:
            signal.raise_signal(signum)
        download(self, *args)
        completed.append(args[-1])  # the write's name: reached only if nothing raised

    def look_then_nmt_stop(self: DriveMaster, *args: Any) -> list[str]:
        seen.update({node: self.state(node) for node in self.nodes})
        return nmt_stop(self, *args)

    monkeypatch.setattr(DriveMaster, "_download", download_signalled)
    monkeypatch.setattr(DriveMaster, "nmt_stop", look_then_nmt_stop)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    cfg = load_config(CONFIGS / "arm.yaml", [f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}",
                                             "zenoh.enabled=false"])  # fmt: skip
    with SampleLog(tmp_path / "samples.csv", 100) as log:
        outcome = run_over_can(cfg, log, lockstep=True)
    assert (outcome.result.outcome, outcome.result.stop_reason) == ("interrupted", reason)
    assert completed[0] == "target torque"  # the first write, signalled, went through whole
    assert seen == {1: p.State.SWITCH_ON_DISABLED, 2: p.State.SWITCH_ON_DISABLED}
    assert {s: signal.getsignal(s) for s in handlers} == handlers


def test_an_interrupt_during_start_up_disables_the_drives(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGTERM after the drives were enabled but before the loop: they are disabled again, the
    outcome says so, and nothing is left half-written."""
    from vfc_hil.drives.cia402.master import DriveMaster
    from vfc_hil.rundir.samples import SampleLog
    from vfc_hil.runtime.service import run_over_can
    from vfc_hil.runtime.signals import Terminated

    seen: dict[int, p.State] = {}
    enable = DriveMaster.enable
    nmt_stop = DriveMaster.nmt_stop

    def enable_then_terminated(self: DriveMaster, hold_nm: tuple[float, float]) -> None:
        enable(self, hold_nm)
        raise Terminated()

    def look_then_nmt_stop(self: DriveMaster, *args: Any) -> list[str]:
        # The drives' state once disabled, read while SDO still answers (before NMT stop).
        seen.update({node: self.state(node) for node in self.nodes})
        return nmt_stop(self, *args)

    monkeypatch.setattr(DriveMaster, "enable", enable_then_terminated)
    monkeypatch.setattr(DriveMaster, "nmt_stop", look_then_nmt_stop)
    cfg = load_config(CONFIGS / "arm.yaml", [f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}",
                                             "zenoh.enabled=false"])  # fmt: skip
    with SampleLog(tmp_path / "samples.csv", 100) as log:
        outcome = run_over_can(cfg, log, lockstep=True)
    assert (outcome.result.outcome, outcome.result.stop_reason) == (
        "interrupted", "terminated (SIGTERM)"
    )  # fmt: skip
    assert seen == {1: p.State.SWITCH_ON_DISABLED, 2: p.State.SWITCH_ON_DISABLED}


@pytest.mark.parametrize("delay", [0, 2])
def test_run_takes_only_the_drives_own_actuation_delay(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], delay: int
) -> None:
    """simulate takes any delay; over CAN the drives give one period, and another is refused
    before anything is opened or written."""
    out = tmp_path / "run"
    argv = ["run", "--config", str(CONFIGS / "arm.yaml"), "--out", str(out), "--lockstep",
            "--no-telemetry", "--set", f"plant.actuation_delay_cycles={delay}"]  # fmt: skip
    assert main(argv) == 2
    assert capsys.readouterr().err.splitlines() == [
        "vfc-hil: error: --set: plant.actuation_delay_cycles: must be 1 for a run over "
        f"CAN, got {delay}: the drives' own delay (a synchronous RPDO acts at the next SYNC); "
        "other delays are for simulate"
    ]
    assert not out.exists()
