"""Every way out of a run stops the drives first: a bus that errors or blocks, a full disk, a
failing start-up, a bug, forged and foreign frames, error frames, a stall, a flood, a constant
feedback lag in real time. Each test asserts the exit code, the one-line reason, the drives'
final states (the embedded simulated arm's own) and zero torque on the wire after the decision
(from the CAN log), as each row of docs/faults.md's fault table promises.

Lockstep wherever the fault can be placed at an exact cycle (`tests.faulty_bus` hooks the
service's own sends); real time where the fault is about time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

import firmware_sim.node
from tests.conftest import CONFIGS, REPO
from tests.faulty_bus import FaultyBus, Flood, Intruder, flooding, install, is_sync
from tests.pipes import lines_until
from tests.stops import DISABLE_VOLTAGE, ENABLE, QUICK_STOP, assert_stop_rpdos, rpdos_in
from tests.test_run_faults import assert_drives_stopped
from vfc_hil.cli.main import main
from vfc_hil.drives.cia402 import codec as p
from vfc_hil.drives.cia402.master import DriveMaster
from vfc_hil.drives.session import DriveError
from vfc_hil.exitcodes import EXIT_BUG, EXIT_FAULT, EXIT_INTERRUPTED
from vfc_hil.rundir.samples import SampleLog, read_samples

NODES = (1, 2)
PERIOD = 0.0025
AT = 100  # the cycle a fault is placed at, in lockstep
MAX_MISSED = 4  # loop.max_missed_cycles of the defaults
SHORT = ("--duration", "1", "--set", "run.steady_state_from_s=0")
STOPPED = {p.State.SWITCH_ON_DISABLED, p.State.QUICK_STOP_ACTIVE}
ENOBUFS = "Failed to transmit: [Errno 105] No buffer space available"
# A small file system for --out: config.yaml fits, the first chunk of samples.csv does not.
TMPFS_SIZE = "48k"
LOG_CHUNK_ROWS = 400  # run.log_chunk_rows of the defaults
# SIGINT and SIGTERM end the process within this, whatever the bus does: the stop within 0.8 s
# of the signal (the hard exit's bound, tested below), then the run directory and the
# interpreter's exit. Measured 0.6-1.05 s on a loaded 2-core machine; a hang is forever, and a
# send blocked once (BLOCK_ONCE_S) twice this.
SIGNAL_EXIT_S = 5.0
PROCESS_TIMEOUT_S = 60.0
BLOCK_ONCE_S = 10.0  # a send blocked once: far longer than the watchdog's bound
# Real-time tests here are about one fault each: a SYNC send slowed by a busy machine (the CAN
# log's thread shares this process) must not stop them first, five in a row, as it may.
CALM = ("--set", "loop.sync_send_tolerance_s=0.002")
FLOOD_STOPS = ("no sample used for ", "no TPDO from drive", "drive 1: EMCY 0x8240",
               "drive 2: EMCY 0x8240", "drive 1: heartbeat lost", "drive 2: heartbeat lost",
               "SYNC of cycle", "the loop missed ")  # fmt: skip
STOPPED_FOR_S = 0.06  # longer than loop.max_gap_s, shorter than the drives' SYNC watchdog
# A late answer is not used: it is missing from its SYNC's window, or it comes while an earlier
# SYNC of the drive is unanswered and may be that one's.
NOT_USED = ("no TPDO from drive 1 at cycle", "an answer of cycle")


class Run:
    """One `vfc-hil run` in this process, on a channel of its own, with its CAN log."""

    def __init__(self, tmp_path: Path, name: str = "run") -> None:
        self.channel = f"vfc-stop-{uuid.uuid4().hex[:8]}"
        self.out = tmp_path / name
        self.can_log = tmp_path / f"{name}.log"

    def __call__(self, *args: str, lockstep: bool = True, out: Path | None = None) -> int:
        argv = ["run", "--config", str(CONFIGS / "arm.yaml"), "--out", str(out or self.out),
                "--no-figures", "--no-telemetry", "--can-log", str(self.can_log),
                "--set", f"bus.channel={self.channel}", *SHORT, *args]  # fmt: skip
        if lockstep:
            argv.append("--lockstep")
        return main(argv)

    def summary(self) -> dict[str, Any]:
        s: dict[str, Any] = json.loads((self.out / "summary.json").read_text())
        return s

    def frames(self) -> list[can.Message]:
        return list(can.LogReader(self.can_log))

    def cycles(self) -> list[int]:
        return [int(c) for c in read_samples(self.out / "samples.csv")["cycle"]]


def stopped_at(
    run: Run, err: str, cycle: int | None, reason: str, outcome: str = "stopped"
) -> dict[str, Any]:
    """The summary says `outcome` for `reason` at `cycle`, stderr's last line says it too, and
    no torque went out for that cycle or after it."""
    s = run.summary()
    assert (s["outcome"], s["stop_reason"]) == (outcome, reason)
    assert f"vfc-hil: stopped: {reason}" in err.splitlines()
    if cycle is not None:
        assert s["stop_cycle"] == cycle
        assert_stop_rpdos(rpdos_in(run.frames(), NODES), cycle, len(NODES))
        assert max(run.cycles()) < cycle  # the log holds every sample up to the stop
    return s


def nmt_stopped(arms: list[firmware_sim.node.SimulatedArm]) -> None:
    (arm,) = arms
    assert {arm.nmt_state(n) for n in NODES} == {p.NmtState.STOPPED}


# --- the bus refuses a send ------------------------------------------------------------------
@pytest.mark.parametrize(
    ("what", "fails", "reason"),
    [
        ("SYNC", is_sync, f"CAN bus: the SYNC could not be sent: {ENOBUFS}"),
        (
            "RPDO",
            lambda m: m.arbitration_id == p.RPDO1_BASE + 1,
            f"CAN bus: the RPDO to drive 1 could not be sent: {ENOBUFS}",
        ),
    ],
)
def test_a_send_that_fails_once_is_a_safe_stop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm], what: str, fails: Any, reason: str,
) -> None:  # fmt: skip
    """ENOBUFS once, as SocketCAN raises it under load: the run stops in that cycle, the rest of
    the stop goes out, the drives end switched off and NMT stopped, summary.json says why."""
    done: list[can.Message] = []

    def before(bus: FaultyBus, msg: can.Message) -> None:
        if bus.syncs == AT + (what == "RPDO") and fails(msg) and not done:
            done.append(msg)
            raise can.CanOperationError(ENOBUFS)

    install(monkeypatch, before=before)
    run = Run(tmp_path)
    assert run() == EXIT_FAULT
    stopped_at(run, capsys.readouterr().err, AT, reason)
    assert_drives_stopped(arms, None)
    nmt_stopped(arms)


def test_a_limit_s_stop_goes_out_before_the_sample_that_breached_it_is_logged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """A limit's stop comes first: the breaching sample's row (its torque zero: none went out)
    is written after the quick stop's RPDOs, since a log's write may wait on the disk."""
    quick_stops: list[can.Message] = []
    rows: list[tuple[int, tuple[float, float], int]] = []  # cycle, torque, quick stops sent

    def after(bus: FaultyBus, msg: can.Message) -> None:
        node = msg.arbitration_id - p.RPDO1_BASE
        if node in NODES and p.decode_rpdo(msg.data)[0] == QUICK_STOP:
            quick_stops.append(msg)

    original = SampleLog.append

    def append(self: SampleLog, t: float, cycle: int, step: Any, e_c: float, speed: float) -> None:
        rows.append((cycle, step.tau, len(quick_stops)))
        original(self, t, cycle, step, e_c, speed)

    install(monkeypatch, after=after)
    monkeypatch.setattr(SampleLog, "append", append)
    run = Run(tmp_path)
    limit = "limits.workspace_m=[[0.0, 0.75], [-0.1, 0.5181]]"  # the tip leaves it (run_faults)
    assert run("--duration", "12", "--set", limit) == EXIT_FAULT
    s = run.summary()
    assert s["stop_reason"].startswith("tip x2 = 0.518 m outside the workspace")
    cycle, tau, stops_before = rows[-1]
    assert (cycle, tau) == (s["stop_cycle"], (0.0, 0.0))
    assert stops_before == len(NODES)  # the stop's first RPDOs were out
    assert all(n == 0 for _, _, n in rows[:-1])
    assert_drives_stopped(arms, None)
    capsys.readouterr()


def test_a_stop_sync_that_fails_is_sent_again_so_that_the_quick_stop_takes_effect(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """ENOBUFS on cycle AT's RPDO to drive 1, then on the stop's first SYNC: the quick stop's
    RPDOs act only at a SYNC, so the stop sends the SYNC again before it disables the drives."""
    failed: list[str] = []

    def before(bus: FaultyBus, msg: can.Message) -> None:
        rpdo = msg.arbitration_id == p.RPDO1_BASE + 1 and bus.syncs == AT + 1
        if (rpdo and not failed) or (is_sync(msg) and failed == ["RPDO"]):
            failed.append("RPDO" if rpdo else "SYNC")
            raise can.CanOperationError(ENOBUFS)

    install(monkeypatch, before=before)
    run = Run(tmp_path)
    assert run() == EXIT_FAULT
    s = stopped_at(run, capsys.readouterr().err, AT,
                   f"CAN bus: the RPDO to drive 1 could not be sent: {ENOBUFS}")  # fmt: skip
    assert failed == ["RPDO", "SYNC"]
    assert f"stop: SYNC of the stop: {ENOBUFS}" in s["warnings"]
    stopping = [r for r in rpdos_in(run.frames(), NODES) if r[2] != ENABLE]
    quick = [sync for sync, _, cw, _ in stopping if cw == QUICK_STOP]
    disable = [sync for sync, _, cw, _ in stopping if cw == DISABLE_VOLTAGE]
    assert quick
    assert disable
    assert min(disable) > max(quick)  # a SYNC between: the quick stop was applied
    assert_drives_stopped(arms, None)
    nmt_stopped(arms)


def test_a_drive_whose_every_frame_fails_does_not_keep_the_other_from_its_stop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """From cycle 100 on no RPDO to drive 1 can be sent, the stop's neither: drive 2 still gets
    its quick stop and disable, the failures are warnings in summary.json, and drive 1 stops on
    the NMT stop (a drive producing torque quick-stops when it leaves OPERATIONAL)."""

    def before(bus: FaultyBus, msg: can.Message) -> None:
        if bus.syncs > AT and msg.arbitration_id == p.RPDO1_BASE + 1:
            raise can.CanOperationError(ENOBUFS)

    install(monkeypatch, before=before)
    run = Run(tmp_path)
    assert run() == EXIT_FAULT
    s = stopped_at(run, capsys.readouterr().err, AT,
                   f"CAN bus: the RPDO to drive 1 could not be sent: {ENOBUFS}")  # fmt: skip
    stop_rpdos = [r for r in rpdos_in(run.frames(), NODES) if r[0] >= AT]
    assert {r[1] for r in stop_rpdos} == {2}
    assert [r[2] for r in stop_rpdos][-1] == p.CONTROLWORD[p.Command.DISABLE_VOLTAGE]
    assert any(w.startswith("stop: RPDO to drive 1: ") for w in s["warnings"])
    assert_drives_stopped(arms, None)
    nmt_stopped(arms)


def test_a_bus_out_of_error_active_is_a_safe_stop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    def after(bus: FaultyBus, msg: can.Message) -> None:
        if is_sync(msg) and bus.syncs == AT:
            bus.forced_state = can.BusState.PASSIVE

    install(monkeypatch, after=after)
    run = Run(tmp_path)
    assert run() == EXIT_FAULT
    stopped_at(run, capsys.readouterr().err, AT + 1, "CAN bus: the controller is error passive")
    assert_drives_stopped(arms, None)


# --- the disk ------------------------------------------------------------------------------
@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A tmpfs of TMPFS_SIZE (as root, like CI), unmounted after."""
    mount = tmp_path / "small-disk"
    mount.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={TMPFS_SIZE}", "tmpfs", str(mount)],
                   check=True, capture_output=True)  # fmt: skip
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def test_a_full_disk_is_a_safe_stop_with_the_log_kept_as_far_as_it_went(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], small_disk: Path,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """--out on a file system that fills up: the first chunk of samples.csv cannot be written.
    The drives are stopped, the reason is the one line on stderr, what is on disk reads back."""
    run = Run(tmp_path)
    out = small_disk / "run"
    assert run(out=out) == EXIT_FAULT
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"vfc-hil: stopped: the sample log {out / 'samples.csv'} cannot be ")
    assert last.endswith("No space left on device")
    assert f"vfc-hil: error: {out}/summary.json cannot be written: No space left on device" in err
    rpdos = rpdos_in(run.frames(), NODES)
    # A cycle's sample is written after its RPDOs: the cycle whose write failed had sent its
    # torque, and none went out after it.
    stop = next(r[0] for r in rpdos if r[2] != p.CONTROLWORD[p.Command.ENABLE_OPERATION])
    assert stop == LOG_CHUNK_ROWS - 1  # the first flush of samples.csv
    assert_stop_rpdos(rpdos, stop + 1, len(NODES))
    assert_drives_stopped(arms, None)
    nmt_stopped(arms)


def test_simulate_on_a_full_disk_stops_with_one_line_and_keeps_what_it_wrote(
    capsys: pytest.CaptureFixture[str], small_disk: Path
) -> None:
    """No drives, but the same failure as `run`'s: exit 3 and the one line, not a traceback."""
    out = small_disk / "sim"
    assert main(["simulate", "--duration", "2", "--no-figures", "--out", str(out)]) == EXIT_FAULT
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        f"vfc-hil: stopped: the sample log {out / 'samples.csv'} cannot be written: "
        "[Errno 28] No space left on device"
    )
    kept = read_samples(out / "samples.csv")["cycle"]
    assert kept.size > 0
    assert kept.tolist() == list(range(kept.size))


def test_rows_lost_at_the_close_stop_a_completed_run_and_warn_on_a_stopped_one(
    tmp_path: Path,
) -> None:
    from vfc_hil.runs.ending import log_kept as _log_kept

    log = SampleLog(tmp_path / "samples.csv", LOG_CHUNK_ROWS)
    log.close()
    warnings: list[str] = []
    assert _log_kept(log, "completed", None, warnings) == ("completed", None)
    full = OSError(28, "No space left on device")
    log.failed = full
    lost = f"the sample log {tmp_path / 'samples.csv'} could not be completed: {full}"
    assert _log_kept(log, "completed", None, warnings) == ("stopped", lost)
    assert warnings == []
    assert _log_kept(log, "stopped", "a limit", warnings) == ("stopped", "a limit")
    assert warnings == [lost]
    warnings.clear()
    mid_run = log.cannot_write(full)  # the failure that stopped it: said once, as the reason
    assert _log_kept(log, "stopped", mid_run, warnings) == ("stopped", mid_run)
    assert warnings == []


class _FullFile:
    """A file on a full disk: every write fails as a full tmpfs does."""

    def write(self, text: str) -> int:
        raise OSError(28, "No space left on device")

    def flush(self) -> None:
        return None

    def close(self) -> None:
        return None


def test_an_estimates_log_that_cannot_be_written_is_a_safe_stop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """estimates.csv is written with samples.csv, on the loop's flush: its full disk stops the
    run as samples.csv's does, the stop's RPDOs first and no torque after."""
    from vfc_hil.rundir.samples import SampleLog

    opened = SampleLog.__init__

    def on_a_full_disk(self: SampleLog, *args: Any, **kwargs: Any) -> None:
        opened(self, *args, **kwargs)
        assert self._est_file is not None  # an adaptive run writes its estimates
        self._est_file.close()
        full = _FullFile()
        self._est_file = full  # type: ignore[assignment]
        self._files[-1] = (full, self._files[-1][1])  # type: ignore[assignment]

    monkeypatch.setattr(SampleLog, "__init__", on_a_full_disk)
    run = Run(tmp_path)
    assert run("--set", "controller.friction_compensation=adaptive") == EXIT_FAULT
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith(f"vfc-hil: stopped: the sample log {run.out / 'estimates.csv'} cannot ")
    assert last.endswith("No space left on device")
    rpdos = rpdos_in(run.frames(), NODES)
    stop = next(r[0] for r in rpdos if r[2] != p.CONTROLWORD[p.Command.ENABLE_OPERATION])
    assert stop == LOG_CHUNK_ROWS - 1  # the first flush
    assert_stop_rpdos(rpdos, stop + 1, len(NODES))
    assert_drives_stopped(arms, None)


# --- start-up ------------------------------------------------------------------------------
def test_a_failing_enable_disables_every_drive_start_up_touched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """Drive 1 is OPERATION ENABLED when drive 2's enable fails: drive 1 is disabled again and
    both are NMT stopped; the run ends at start-up with the drive's reason, exit 3."""
    download = DriveMaster._download
    enable = p.CONTROLWORD[p.Command.ENABLE_OPERATION]
    states: dict[int, p.State] = {}

    def failing(self: DriveMaster, node_id: int, index: int, sub: int, fmt: str, value: int,
                name: str) -> None:  # fmt: skip
        if (node_id, index, value) == (2, p.OD_CONTROLWORD, enable):
            (arm,) = arms
            states.update({n: d.state for n, d in arm.drives.items()})
            raise DriveError("drive 2: SDO write of controlword (0x6040:0) failed: timed out")
        download(self, node_id, index, sub, fmt, value, name)

    monkeypatch.setattr(DriveMaster, "_download", failing)
    run = Run(tmp_path)
    assert run() == EXIT_FAULT
    reason = "drive 2: SDO write of controlword (0x6040:0) failed: timed out"
    stopped_at(run, capsys.readouterr().err, None, reason)
    assert states[1] is p.State.OPERATION_ENABLED  # what the failure found
    (arm,) = arms
    assert {d.state for d in arm.drives.values()} == {p.State.SWITCH_ON_DISABLED}
    nmt_stopped(arms)


def test_a_drive_that_fell_silent_does_not_hold_up_the_others_disable(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """Drive 1 falls silent once it is enabled; Ctrl-C comes as drive 2 is enabled. Drive 2,
    which answered last, is disabled first: drive 1's SDO, waiting out its timeout, would
    otherwise come first (with a long cia402.sdo_timeout_s the hard exit, 0.8 s after the
    signal, would cut drive 2's disable off). Drive 1 stops on the NMT stop after."""
    download, upload = DriveMaster._download, DriveMaster._upload
    enable = p.CONTROLWORD[p.Command.ENABLE_OPERATION]
    silent: set[int] = set()
    disables: list[int] = []

    def timed_out(node_id: int) -> DriveError:
        return DriveError(f"drive {node_id}: SDO to it failed: timed out")

    def writing(self: DriveMaster, node_id: int, index: int, sub: int, fmt: str, value: int,
                name: str) -> None:  # fmt: skip
        if index == p.OD_CONTROLWORD and value == p.CONTROLWORD[p.Command.DISABLE_VOLTAGE]:
            disables.append(node_id)
        if node_id in silent:
            raise timed_out(node_id)
        download(self, node_id, index, sub, fmt, value, name)
        if (node_id, index, value) == (2, p.OD_CONTROLWORD, enable):
            silent.add(1)  # enabled, and gone quiet since
            os.kill(os.getpid(), signal.SIGINT)  # noted: raised at start-up's next check

    def reading(self: DriveMaster, node_id: int, index: int, sub: int, fmt: str,
                name: str) -> int:  # fmt: skip
        if node_id in silent:
            raise timed_out(node_id)
        return upload(self, node_id, index, sub, fmt, name)

    monkeypatch.setattr(DriveMaster, "_download", writing)
    monkeypatch.setattr(DriveMaster, "_upload", reading)
    run = Run(tmp_path)
    assert run() == EXIT_INTERRUPTED
    capsys.readouterr()
    assert disables == [2, 1]
    (arm,) = arms
    assert arm.drives[2].state is p.State.SWITCH_ON_DISABLED
    assert_drives_stopped(arms, None)  # drive 1 too, by the NMT stop
    nmt_stopped(arms)


# --- a bug ---------------------------------------------------------------------------------
def test_a_bug_in_the_cycle_stops_the_drives_then_shows_its_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    import vfc_hil.runtime.safety

    check = vfc_hil.runtime.safety.SafetyMonitor.check
    calls = []

    def buggy(self: vfc_hil.runtime.safety.SafetyMonitor, step: Any) -> str | None:
        calls.append(step)
        if len(calls) > AT:
            raise RuntimeError("a bug in the safety check")
        return check(self, step)

    monkeypatch.setattr(vfc_hil.runtime.safety.SafetyMonitor, "check", buggy)
    run = Run(tmp_path)
    assert run() == EXIT_BUG
    err = capsys.readouterr().err
    reason = "internal error: RuntimeError: a bug in the safety check"
    stopped_at(run, err, AT, reason, outcome="error")
    notice = "vfc-hil: internal error; the drives were stopped first. Traceback:"
    assert err.index(f"vfc-hil: stopped: {reason}") < err.index(notice)
    assert err.rstrip().endswith("RuntimeError: a bug in the safety check")
    assert_drives_stopped(arms, None)
    nmt_stopped(arms)


# --- a third party on the bus ----------------------------------------------------------------
def forge_tpdos(run: Run, arms: list[firmware_sim.node.SimulatedArm], offset_counts: int) -> Any:
    """A hook that, just before the SYNC of cycle AT, puts on the bus a TPDO pair that answers
    it: the right counter, the drives' drive_words, the torque the service commanded, and the
    positions the drives report now, joint 1's moved by `offset_counts`. It reaches the service
    ahead of the drives' own answers."""
    intruder = Intruder(run.channel)

    def before(bus: FaultyBus, msg: can.Message) -> None:
        if not (is_sync(msg) and bus.syncs == AT):
            return
        (arm,) = arms
        counts = arm.plant.encoder_counts()
        counter = AT % p.SYNC_COUNTER_OVERFLOW + 1
        for i, node in enumerate(NODES):
            sw = p.with_sync_echo(arm.drives[node].statusword, counter)
            pos = counts[i] + (offset_counts if i == 0 else 0)
            intruder.send(p.TPDO1_BASE + node, p.encode_tpdo(sw, pos, bus.rpdo_torque[node]))

    return before


@pytest.mark.parametrize(
    ("offset", "used"),
    [(0, True), (1630, False)],  # 0 rad and 0.01 rad on joint 1
)
def test_a_forged_tpdo_pair_moves_the_torque_by_the_slew_bound_at_most_then_stops_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm], offset: int, used: bool,
) -> None:  # fmt: skip
    """A third party answers SYNC 100 before the drives. A plausible forgery is used once, its
    torque bounded by limits.torque_step_nm; one 0.01 rad off implies an acceleration the arm
    cannot make and is not used at all. Either way the drives' own answers are then a second
    answer to one SYNC: the run stops at the next cycle, naming the bus."""
    run = Run(tmp_path)
    install(monkeypatch, before=forge_tpdos(run, arms, offset))
    assert run() == EXIT_FAULT
    reason = ("drive 1: a second TPDO for one SYNC (no counter): another node on the bus sends "
              "as the drive")  # fmt: skip
    s = stopped_at(run, capsys.readouterr().err, AT + 1, reason)
    samples = read_samples(run.out / "samples.csv")
    assert (AT in samples["cycle"]) is used
    assert s["timing"]["implausible_samples"] == (0 if used else 1)
    steps = np.abs(np.diff(samples["tau1"]))
    assert steps.max() <= 5.0 + 1e-9  # limits.torque_step_nm of joint 1, never more
    assert_drives_stopped(arms, None)


def intrude_after_rpdos(run: Run, cob_id: int, data: bytes = b"", every: bool = False,
                        **kwargs: Any) -> Any:  # fmt: skip
    """A hook sending one frame from a third party right after the service's RPDOs of cycle AT
    (or of every cycle from AT on): what it commands is what the drives would apply next."""
    intruder = Intruder(run.channel)
    last_rpdo = p.RPDO1_BASE + NODES[-1]
    enable = p.CONTROLWORD[p.Command.ENABLE_OPERATION]
    sent: list[int] = []

    def after(bus: FaultyBus, msg: can.Message) -> None:
        cycle = bus.syncs - 1  # the RPDOs of cycle k follow its SYNC
        if msg.arbitration_id != last_rpdo or p.decode_rpdo(msg.data)[0] != enable:
            return  # the stop's RPDOs are not the cycle's
        if (cycle == AT and not sent) or (every and cycle > AT):
            sent.append(cycle)
            intruder.send(cob_id, data, **kwargs)

    return after


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (
            (p.SYNC_ID, b"\x01"),
            "CAN bus: a SYNC the service did not send: another SYNC producer on the bus",
        ),
        (
            (p.RPDO1_BASE + 1, p.encode_rpdo(p.CONTROLWORD[p.Command.ENABLE_OPERATION], 3000)),
            "CAN bus: an RPDO to drive 1 that the service did not send (0f00b80b): another node "
            "commands the drive",
        ),
    ],
)
def test_traffic_only_a_third_party_could_send_stops_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm], frame: tuple[int, bytes], reason: str,
) -> None:  # fmt: skip
    """A second SYNC producer, an RPDO at 3000 per mille from someone else after the service's
    own: seen at the next cycle's start, before its SYNC, so the foreign RPDO is replaced by
    the quick stop before the drive applies it: no TPDO reports more than the paper's torques."""
    run = Run(tmp_path)
    install(monkeypatch, after=intrude_after_rpdos(run, *frame))
    assert run() == EXIT_FAULT
    stopped_at(run, capsys.readouterr().err, AT + 1, reason)
    torques = [p.decode_tpdo(m.data)[2] for m in run.frames()
               if m.arbitration_id - p.TPDO1_BASE in NODES]  # fmt: skip
    assert max(abs(t) for t in torques) < 1000  # 46 N m of 50 at most, never the 3000
    assert_drives_stopped(arms, None)


def test_error_frames_that_keep_coming_stop_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    tolerated = 4  # loop.max_error_frame_cycles of the defaults
    run = Run(tmp_path)
    hook = intrude_after_rpdos(run, 0x20000004, bytes(8), every=True, is_error_frame=True)
    install(monkeypatch, after=hook)
    assert run() == EXIT_FAULT
    n = tolerated + 1
    stopped_at(run, capsys.readouterr().err, AT + n,
               f"CAN bus: error frames in {n} consecutive cycles ({n} in all)")  # fmt: skip
    assert_drives_stopped(arms, None)


# --- time: stalls, floods, a constant lag ---------------------------------------------------
@pytest.mark.parametrize("where", ["in the cycle", "in the wait for the deadline"])
def test_a_stall_longer_than_max_gap_is_a_safe_stop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm], where: str,
) -> None:  # fmt: skip
    """Real time: the loop's thread is held 60 ms once (what a stalled process or machine does
    to it), after a SYNC or while it waits for the next deadline (where a SIGSTOP mostly lands:
    the loop sleeps most of a period): more than loop.max_gap_s (30 ms) without a used sample
    stops the run, and no torque is computed over the gap."""
    import vfc_hil.runtime.loop

    stall_s = 0.06
    held: list[str] = []

    def after(bus: FaultyBus, msg: can.Message) -> None:
        if is_sync(msg) and bus.syncs == AT and not held:
            held.append(where)
            time.sleep(stall_s)

    wait_until = vfc_hil.runtime.loop.wait_until
    waits: list[float] = []  # one wait per cycle, before its SYNC

    def stalled_wait(
        clock: Callable[[], float], deadline: float, spin_s: float, before_spin: Any = None
    ) -> None:
        wait_until(clock, deadline, spin_s, before_spin)
        waits.append(deadline)
        if len(waits) > AT and not held:
            held.append(where)
            time.sleep(stall_s)  # after the deadline: the SYNC leaves 60 ms late

    if where == "in the cycle":
        install(monkeypatch, after=after)
    else:
        monkeypatch.setattr(vfc_hil.runtime.loop, "wait_until", stalled_wait)
    run = Run(tmp_path)
    assert run(*CALM, lockstep=False) == EXIT_FAULT
    s = run.summary()
    assert held == [where]
    assert s["stop_reason"].startswith("no sample used for "), s["stop_reason"]
    assert "loop.max_gap_s 30 ms" in s["stop_reason"]
    assert_stop_rpdos(rpdos_in(run.frames(), NODES), s["stop_cycle"], len(NODES))
    samples = read_samples(run.out / "samples.csv")
    assert np.max(np.diff(samples["t"])) < 0.03  # no sample spans the stall
    assert_drives_stopped(arms, None)
    capsys.readouterr()


def test_a_flood_of_foreign_frames_is_counted_and_never_moves_the_torque_beyond_its_bounds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """Real time, frames 0x001-0x07F flooding the bus from a thread of this process for 1 s
    (bounded in count and time): the loop reads through them, counts them, skips the deadlines
    it overran; it completes, or stops on its gap bound, and its torque never leaves the band of
    the paper's run."""
    run = Run(tmp_path)
    flood = Flood(after_s=0.2, for_s=1.0, burst=100, pause_s=0.0005, most=100_000)
    with flooding(run.channel, flood, lambda k: (1 + k % 0x7F, b"\xaa")):
        code = run("--duration", "1.5", *CALM, lockstep=False)
    s = run.summary()
    assert code in (0, EXIT_FAULT), s["stop_reason"]
    if code == EXIT_FAULT:  # the time it costs, seen by the loop or by the drives' watchdogs
        assert s["stop_reason"].startswith(FLOOD_STOPS), s["stop_reason"]
    assert s["frames"]["unexpected"] > 0
    tau = read_samples(run.out / "samples.csv")
    # The paper's run peaks at 46.3 and 3.9 N m; the issue saw 96 N m under such a flood.
    peaks = (np.max(np.abs(tau["tau1"])), np.max(np.abs(tau["tau2"])))
    assert peaks[0] < 60.0, (peaks, s["stop_reason"])
    assert peaks[1] < 6.0, (peaks, s["stop_reason"])
    assert_drives_stopped(arms, None)
    capsys.readouterr()


def test_a_tpdo_delayed_in_real_time_is_never_used_and_stops_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """Real time, drive 1's TPDOs 5 ms late from 0.5 s on: each lands about on a later SYNC,
    where a loop that took the last TPDO for fresh used it (99 % of cycles). Here none is used
    (outside its SYNC's window, or while an earlier SYNC of drive 1 is open), and the run stops
    within loop.max_missed_cycles + 2 cycles of the fault."""
    run = Run(tmp_path)
    code = run("--inject", "delayed-tpdo:1@0.5", *CALM, lockstep=False)
    s = run.summary()
    assert code == EXIT_FAULT, s["stop_reason"]
    fault_cycle = round(0.5 / PERIOD)  # on the arm's clock: a cycle or two either way
    first_missing = max(run.cycles()) + 1  # no sample from drive 1's late answers
    assert fault_cycle - 2 <= first_missing <= fault_cycle + 2, s["stop_reason"]
    assert s["stop_cycle"] - first_missing <= MAX_MISSED + 2
    assert s["stop_reason"].startswith(NOT_USED), s["stop_reason"]
    # Dropped by the drive itself (they would leave after its synchronous window), or by the
    # service.
    (arm,) = arms
    dropped = arm.stats["outside_sync_window"]
    assert dropped + s["frames"]["late_tpdos"] + s["timing"]["ambiguous_answers"] >= 1
    assert_stop_rpdos(rpdos_in(run.frames(), NODES), s["stop_cycle"], len(NODES))
    assert_drives_stopped(arms, None)
    capsys.readouterr()


# --- a bus that blocks, signals: in a process of their own ---------------------------------
def faulty_service(tmp_path: Path, *vfc_args: str) -> subprocess.Popen[str]:
    argv = [sys.executable, "-m", "tests.faulty_bus", "block-sync-at", str(AT), "--",
            "run", "--config", str(CONFIGS / "arm.yaml"), "--out", str(tmp_path / "run"),
            "--no-figures", "--no-telemetry", "--lockstep", *SHORT,
            "--set", f"bus.channel=vfc-block-{uuid.uuid4().hex[:8]}", *vfc_args]  # fmt: skip
    # This checkout first; the rest of the caller's path kept (where python-can may find the
    # vfc-inproc entry point's metadata, for a checkout that is not the installed one).
    path = [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    return subprocess.Popen(argv, cwd=REPO, env=env, stderr=subprocess.PIPE, text=True)


def wait_blocked(proc: subprocess.Popen[str]) -> list[str]:
    """stderr up to the line saying the bus blocked."""
    assert proc.stderr is not None
    return lines_until(proc.stderr, lambda line: line.startswith("faulty_bus: blocking"),
                       PROCESS_TIMEOUT_S)  # fmt: skip


def finish(proc: subprocess.Popen[str], lines: list[str]) -> tuple[int, str]:
    try:
        rest = proc.communicate(timeout=PROCESS_TIMEOUT_S)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, "".join(lines) + rest


def test_a_send_that_blocks_is_interrupted_and_the_run_stops(tmp_path: Path) -> None:
    """A bus whose send never returns (a full queue nobody reads): the watchdog interrupts it
    after loop.stall_timeout_s, the stop's own first send blocks too and is given up, and the run
    ends with exit 3, its run directory written, the reason in one line."""
    proc = faulty_service(tmp_path)
    lines = wait_blocked(proc)
    code, err = finish(proc, lines)
    assert code == EXIT_FAULT, err
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["stop_reason"].startswith("the service made no progress for ")
    assert s["stop_cycle"] == AT
    assert any(w.startswith("stop: ") and "blocked" in w for w in s["warnings"])
    assert "NMT stop not sent: the CAN bus blocked" in s["warnings"]


@pytest.mark.parametrize(
    ("signum", "reason", "stall_s"),
    [
        (signal.SIGTERM, "terminated (SIGTERM)", None),  # the stop's blocked send given up
        (signal.SIGINT, "interrupted", None),
        (signal.SIGTERM, "terminated (SIGTERM)", "30"),  # the stop blocks: the hard exit
    ],
)
def test_a_signal_ends_the_process_promptly_while_the_bus_blocks(
    tmp_path: Path, signum: int, reason: str, stall_s: str | None
) -> None:
    """SIGTERM or SIGINT while the loop is stuck in a send that never returns: the signal is
    raised in the send, the stop's first send blocks too and is given up after
    loop.stall_timeout_s; where that is longer, the process exits anyway (0.8 s after the
    signal). Either way promptly, with the signal's exit code."""
    extra = () if stall_s is None else ("--set", f"loop.stall_timeout_s={stall_s}")
    proc = faulty_service(tmp_path, *extra)
    lines = wait_blocked(proc)
    time.sleep(0.05)
    sent = time.monotonic()
    proc.send_signal(signum)
    code, err = finish(proc, lines)
    took = time.monotonic() - sent
    assert code == EXIT_INTERRUPTED, err
    assert took < SIGNAL_EXIT_S, err
    if stall_s is None:
        assert err.strip().splitlines()[-1] == f"vfc-hil: stopped: {reason}"
        s = json.loads((tmp_path / "run" / "summary.json").read_text())
        assert (s["outcome"], s["stop_reason"]) == ("interrupted", reason)
    else:
        # The signal's stop is the controlled one (the default): stuck in its first send, it
        # makes no progress, and the process exits as promptly as the signal's own bound.
        assert "vfc-hil: the controlled stop made no progress for 0.8 s; exiting." in err


def test_a_process_stopped_and_continued_stops_its_run(tmp_path: Path) -> None:
    """SIGSTOP, 60 ms, SIGCONT (a real stall of the process, as a VM or a debugger makes):
    more than loop.max_gap_s without a used sample, exit 3 with the reason."""
    out = tmp_path / "run"
    can_log = tmp_path / "run.log"
    argv = [sys.executable, "-m", "vfc_hil", "run", "-c", str(CONFIGS / "arm.yaml"),
            "--out", str(out), "--no-figures", "--no-telemetry", "--duration", "10",
            "--set", "run.steady_state_from_s=0", "--can-log", str(can_log), *CALM,
            "--set", f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}"]  # fmt: skip
    proc = subprocess.Popen(argv, cwd=REPO, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + PROCESS_TIMEOUT_S
        samples = out / "samples.csv"
        while not (samples.exists() and samples.stat().st_size > 10_000):  # the first chunk
            assert time.monotonic() < deadline, "the run did not start"
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(STOPPED_FOR_S)
        proc.send_signal(signal.SIGCONT)
        _, err = proc.communicate(timeout=PROCESS_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == EXIT_FAULT, err
    s = json.loads((out / "summary.json").read_text())
    # The embedded arm stopped with the process: its drives' SYNC watchdog (100 ms) may see
    # the silence first if the stop lasted longer than asked; a drive that handled its SYNC
    # after its synchronous window dropped the TPDO, and the untagged answers after it may be
    # that SYNC's (cia402.feedback window): not used.
    assert s["stop_reason"].startswith(("no sample used for ", "drive 1: EMCY 0x8240",
                                        "drive 2: EMCY 0x8240", "an answer of cycle"))  # fmt: skip
    assert {d["state"] for d in s["drives"].values()} <= {st.value for st in STOPPED}
    assert_stop_rpdos(rpdos_in(can.LogReader(can_log), NODES), s["stop_cycle"], len(NODES))


def test_a_send_blocked_once_is_interrupted_and_the_stop_reaches_the_wire(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """The SYNC of cycle 100 blocks (this process's own watchdog must break it), then the bus
    carries frames again: the stop that follows goes out whole, after the blocked SYNC."""
    blocked: list[int] = []

    def before(bus: FaultyBus, msg: can.Message) -> None:
        if is_sync(msg) and bus.syncs == AT and not blocked:
            blocked.append(bus.syncs)
            threading.Event().wait(BLOCK_ONCE_S)  # a signal raised in it ends the wait

    install(monkeypatch, before=before)
    run = Run(tmp_path)
    started = time.monotonic()
    assert run("--set", "loop.stall_timeout_s=0.1") == EXIT_FAULT
    assert time.monotonic() - started < BLOCK_ONCE_S  # the watchdog, not the wait, ended it
    s = run.summary()
    assert s["stop_reason"].startswith("the service made no progress for ")
    assert s["stop_cycle"] == AT
    assert blocked == [AT]
    assert_stop_rpdos(rpdos_in(run.frames(), NODES), AT, len(NODES))
    assert_drives_stopped(arms, None)
    nmt_stopped(arms)
    capsys.readouterr()


def test_a_failure_of_the_real_time_settings_enables_no_drive(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """The loop's process settings raise (a bug): they come before the enable, so no drive was
    enabled, every drive start-up touched is disabled, and the bug's traceback follows."""
    import contextlib

    import vfc_hil.runtime.lifecycle

    @contextlib.contextmanager
    def broken(*args: object, **kwargs: object) -> Iterator[None]:
        raise RuntimeError("realtime settings broke")
        yield

    enabled: list[int] = []
    enable = DriveMaster.enable

    def watched(self: DriveMaster, hold_nm: tuple[float, float]) -> None:
        enabled.append(1)
        enable(self, hold_nm)

    monkeypatch.setattr(vfc_hil.runtime.lifecycle, "realtime_settings", broken)
    monkeypatch.setattr(DriveMaster, "enable", watched)
    run = Run(tmp_path)
    assert run() == EXIT_BUG
    err = capsys.readouterr().err
    assert "RuntimeError: realtime settings broke" in err
    assert run.summary()["stop_reason"] == (
        "internal error during start-up: RuntimeError: realtime settings broke"
    )
    assert enabled == []
    assert all(cw != ENABLE for _, _, cw, _ in rpdos_in(run.frames(), NODES))
    assert_drives_stopped(arms, None)
    nmt_stopped(arms)


def test_a_failure_between_enable_and_the_loop_disables_the_drives(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """The drives are OPERATION ENABLED and saying "running" raises (a bug): it is start-up's
    failure, so every drive is disabled, and the bug's traceback follows."""
    from vfc_hil.telemetry.events import EventLog

    said = EventLog.event

    def event(self: EventLog, kind: str, message: str, **kw: Any) -> None:
        if message.startswith("running"):
            raise RuntimeError("saying running broke")
        said(self, kind, message, **kw)

    monkeypatch.setattr(EventLog, "event", event)
    run = Run(tmp_path)
    assert run() == EXIT_BUG
    err = capsys.readouterr().err
    assert "RuntimeError: saying running broke" in err
    assert run.summary()["stop_reason"] == (
        "internal error during start-up: RuntimeError: saying running broke"
    )
    assert len((run.out / "samples.csv").read_text().splitlines()) == 1  # no cycle ran
    assert_drives_stopped(arms, None)


def test_a_start_up_send_that_blocks_disables_the_drives(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:  # fmt: skip
    """An SDO request to drive 2 blocks once during start-up: the watchdog breaks it, and the
    drives start-up touched are disabled and NMT stopped (the bus carries frames again)."""
    blocked: list[int] = []

    def before(bus: FaultyBus, msg: can.Message) -> None:
        if msg.arbitration_id == p.SDO_RX_BASE + 2 and not blocked:
            blocked.append(msg.arbitration_id)
            threading.Event().wait(BLOCK_ONCE_S)

    install(monkeypatch, before=before)
    run = Run(tmp_path)
    fast = ("--set", "loop.stall_timeout_s=0.1", "--set", "cia402.sdo_timeout_s=0.1")
    assert run(*fast) == EXIT_FAULT
    s = run.summary()
    assert s["stop_reason"].startswith("the service made no progress for ")
    assert blocked
    (arm,) = arms
    assert {d.state for d in arm.drives.values()} == {p.State.SWITCH_ON_DISABLED}
    nmt_stopped(arms)
    assert not [r for r in rpdos_in(run.frames(), NODES) if r[3] != 0]  # never any torque
    capsys.readouterr()


# --- the stop's answers: only those that are really the stop's tell the drives' end state ----
def test_a_lagging_drive_s_stale_answers_are_not_taken_for_the_stop_s(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """Real time, the SYNC-counter echo, drive 1's TPDOs 8 SYNCs late from 0.5 s on: the
    3-bit echo of a stale answer matches a SYNC of the stop once in eight. An answer that
    still shows OPERATION ENABLED confirms nothing: summary.json never says a drive is enabled
    after the stop, and a drive it says answered it shows the stop taken."""
    run = Run(tmp_path)
    lag = ("--set", f"simulator.tpdo_delay_s={8 * PERIOD}", "--set", "cia402.feedback=sync-echo")
    code = run("--inject", "delayed-tpdo:1@0.5", *lag, *CALM, lockstep=False)
    s = run.summary()
    # A lag of exactly 8 SYNCs passes the echo: whether the run stops on it (the torque actual,
    # a late answer) depends on the moment; its stop's answers are judged alike either way.
    assert code in (0, EXIT_FAULT), s["stop_reason"]
    for node, d in s["drives"].items():
        assert d["state"] != p.State.OPERATION_ENABLED.value, (node, d)
        if d["answered_stop"]:
            assert p.State(d["state"]) in STOPPED, (node, d)
        else:
            assert d["state"] is None, (node, d)
    assert s["drives"]["2"]["answered_stop"]  # the prompt one is confirmed
    assert_drives_stopped(arms, None)


def test_error_frames_queued_before_the_stop_s_answers_do_not_hide_them(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """Real time, a flood of error frames from 0.3 s on stops the run; the stop's answers queue
    behind them. The stop reads through the flood within its bound (loop.stop_wait_s), and
    summary.json has each drive as its answers to the stop showed it, or unknown: never the
    state from before the stop (the probe of issue 20 read "operation enabled" beside
    answered_stop false, while the wire showed the drives switched off)."""
    run = Run(tmp_path)
    flood = Flood(after_s=0.3, for_s=1.0, burst=3000, pause_s=0.001, most=600_000)
    with flooding(run.channel, flood, lambda k: (0x20000004, bytes(8)), is_error_frame=True):
        code = run(*CALM, lockstep=False)
    s = run.summary()
    assert code == EXIT_FAULT, s["stop_reason"]
    assert s["frames"]["error_frames"] > 0
    for node, d in s["drives"].items():
        if d["answered_stop"]:
            assert p.State(d["state"]) in STOPPED, (node, d)
        else:  # its answers, if any, were dropped by the starved drive or lost in the flood
            assert d["state"] is None, (node, d)
    assert any(d["answered_stop"] for d in s["drives"].values())
    assert_drives_stopped(arms, None)
