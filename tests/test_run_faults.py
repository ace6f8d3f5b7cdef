"""Faults in `vfc-hil run --lockstep` against the embedded simulated arm: each one detected at
its cycle, the drives quick-stopped with zero torque from then on (read back from the CAN log),
the reason in one line, exit 3, and the log complete up to the stop."""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

import firmware_sim.node
from tests.conftest import CONFIGS
from tests.stops import assert_stop_rpdos, rpdos_in
from vfc_hil.cli.main import main
from vfc_hil.drives.cia402 import codec as p
from vfc_hil.rundir.samples import read_samples

NODES = (1, 2)
PERIOD = 0.0025
EXIT_FAULT = 3
# A drive's state heard after the stop: switched off, faulted, or in quick stop active, where
# a drive whose answers lag is last heard on its way to switch on disabled (the stop's done
# test takes any state but OPERATION ENABLED; assert_drives_stopped takes this one too, with
# the drive's torque zero).
STOPPED_STATES = {
    p.State.SWITCH_ON_DISABLED.value,
    p.State.QUICK_STOP_ACTIVE.value,
    p.State.FAULT.value,
}
FAULT_AT = "@0.5"
FAULT_CYCLE = 200  # 0.5 s at 400 Hz: the arm's SYNC 200 is the first to show the fault
MAX_MISSED = 4  # loop.max_missed_cycles of the defaults
SHORT = ("--duration", "1", "--set", "run.steady_state_from_s=0")
# A lockstep loop waits this long for a TPDO (not the default 1 s, a stalled process): the
# drives' own SYNC watchdog (simulator.sync_timeout_ms, 100 ms) must not fire first.
# 20 ms: a stall of the VM shorter than that is no spurious miss, and five misses (100 ms) come
# well before a silent drive's heartbeat is seen missing (drives.heartbeat_timeout_ms, 300 ms,
# less one heartbeat period at most).
QUICK_TIMEOUT = ("--set", "loop.lockstep_timeout_s=0.02")


def run_faulty(
    tmp_path: Path, *args: str, expect: int = EXIT_FAULT, out: str = "run"
) -> tuple[dict[str, Any], list[can.Message]]:
    """A lockstep run with its CAN log; returns summary.json and every frame on the bus."""
    out_dir = tmp_path / out
    can_log = tmp_path / f"{out}.log"
    argv = ["run", "--config", str(CONFIGS / "arm.yaml"), "--lockstep", "--out", str(out_dir),
            "--no-figures", "--no-telemetry", "--can-log", str(can_log),
            "--set", f"bus.channel=vfc-fault-{uuid.uuid4().hex[:8]}", *args]  # fmt: skip
    assert main(argv) == expect
    summary: dict[str, Any] = json.loads((out_dir / "summary.json").read_text())
    summary["_run_dir"] = str(out_dir)
    return summary, list(can.LogReader(can_log))


def assert_safe_stop(
    s: dict[str, Any], frames: list[can.Message], cycle: int, err: str, reason: str
) -> None:
    """Stopped for `reason` (the one line on stderr too) at `cycle`; zero torque from then on;
    both drives switched off; the log holds every sample before the stop, in order."""
    assert (s["outcome"], s["stop_reason"]) == ("stopped", reason)
    assert err.strip().splitlines()[-1] == f"vfc-hil: stopped: {reason}"
    assert s["stop_cycle"] == cycle
    assert s["stop_t_s"] == pytest.approx(cycle * PERIOD)
    assert_stop_rpdos(rpdos_in(frames, NODES), cycle, len(NODES))
    heard = [d for d in s["drives"].values() if d["answered_stop"]]
    assert {d["state"] for d in heard} <= STOPPED_STATES
    cycles = read_samples(Path(s["_run_dir"]) / "samples.csv")["cycle"]
    assert cycles[-1] <= cycle
    assert np.all(np.diff(cycles) >= 1)


# A limit the circle itself leaves is refused before the run starts (vfc_hil.runtime.precheck):
# these are limits the contour keeps but the arm does not. Coulomb friction, which the controller
# does not compensate, takes the tip outside the circle for a while after each joint reverses: by
# 0.16 mm at its top (x2 = 0.518 m on the circle, up to 0.51816 m in the run) and 0.29 mm where
# it passes nearest the shoulder (|sin q2| = 0.53314 on the circle, down to 0.53257). Joint 1 is
# not checked along the contour beforehand (its turn depends on how the arm gets there).
@pytest.mark.parametrize(
    "limit",
    [
        "limits.workspace_m=[[0.0, 0.75], [-0.1, 0.5181]]",  # 0.1 mm above the circle's top
        "limits.joint_deg=[[-170, 100], [-170, 170]]",  # q1 reaches 102.8 deg
        "limits.joint_speed_rad_s=[0.3, 6.28]",  # qd1 reaches -0.42 rad/s
        "limits.min_abs_sin_q2=0.5331",  # 0.53314 on the circle, 0.53257 in the run
        "limits.torque_nm=[30, 15]",  # tau1 needs up to 46 N m: saturated for 0.5 s
    ],
)
def test_a_limit_stops_the_run_at_the_same_cycle_as_offline(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], limit: str
) -> None:
    """The safety limits act on the sample, so the loop over CAN stops exactly where the
    offline loop does, with the same samples up to and including the one that stopped it."""
    bound = ("--duration", "12", "--set", limit)
    sim_dir = tmp_path / "offline"
    argv = ["simulate", "-c", str(CONFIGS / "arm.yaml"), "--out", str(sim_dir), "--no-figures"]
    assert main([*argv, *bound]) == EXIT_FAULT
    offline = json.loads((sim_dir / "summary.json").read_text())
    capsys.readouterr()
    s, frames = run_faulty(tmp_path, *bound)
    k = offline["stop_cycle"]
    assert k > 0
    assert s["stop_reason"] == offline["stop_reason"]
    assert_safe_stop(s, frames, k, capsys.readouterr().err, offline["stop_reason"])
    a = read_samples(Path(s["_run_dir"]) / "samples.csv")
    b = read_samples(sim_dir / "samples.csv")
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def assert_drives_stopped(arms: list[firmware_sim.node.SimulatedArm], faulted: int | None) -> None:
    """What the simulated drives themselves ended in: no torque; FAULT only where injected."""
    (arm,) = arms
    for node, drive in arm.drives.items():
        assert drive.torque_nm == 0.0
        if node == faulted:
            assert drive.state is p.State.FAULT
        else:
            assert drive.state in (p.State.SWITCH_ON_DISABLED, p.State.QUICK_STOP_ACTIVE)


MISSING_TPDO = "no TPDO from drive {node} at cycle {cycle} ({n} consecutive cycles)"


@pytest.mark.parametrize(
    ("fault", "extra"),
    [
        ("silent-drive:1", ()),
        ("dropped-tpdo:1", ()),
        ("lost-sync:1", ()),
        # Later than the loop waits, and than the five cycles it tolerates together.
        ("delayed-tpdo:1", ("--set", "simulator.tpdo_delay_s=0.2")),
    ],
)
def test_feedback_lost_from_one_drive_stops_after_the_tolerated_cycles(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    arms: list[firmware_sim.node.SimulatedArm],
    fault: str,
    extra: tuple[str, ...],
) -> None:
    s, frames = run_faulty(tmp_path, *SHORT, *QUICK_TIMEOUT, *extra, "--inject", fault + FAULT_AT)
    stop = FAULT_CYCLE + MAX_MISSED
    reason = MISSING_TPDO.format(node=1, cycle=stop, n=MAX_MISSED + 1)
    assert_safe_stop(s, frames, stop, capsys.readouterr().err, reason)
    samples = read_samples(Path(s["_run_dir"]) / "samples.csv")
    assert list(samples["cycle"]) == list(range(FAULT_CYCLE))  # every sample before the fault
    assert s["timing"]["feedback_misses"] == MAX_MISSED + 1
    assert (s["drives"]["1"]["answered_stop"], s["drives"]["2"]["answered_stop"]) == (
        False, True
    )  # fmt: skip
    assert_drives_stopped(arms, None)  # drive 1 too: it heard the stop, or stopped itself


def test_a_constant_lag_is_never_taken_for_fresh_feedback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """From 0.5 s on, drive 2 answers every SYNC 50 ms late: about two SYNCs later in a lockstep
    loop that waits 20 ms for each. A loop that took those answers for the later SYNCs' would
    run on stale positions; under sync-echo they echo the counter of the SYNC they answer, so
    each is dropped and counted, and once drive 2 has left more SYNCs unanswered than the 3-bit
    echo can tell apart, the run stops, however many misses loop.max_missed_cycles would
    tolerate."""
    delay = ("--set", "simulator.tpdo_delay_s=0.05")
    s, frames = run_faulty(
        tmp_path, *SHORT, *QUICK_TIMEOUT, *delay, "--inject", "delayed-tpdo:2" + FAULT_AT,
        "--set", "loop.max_missed_cycles=1000", "--set", "loop.max_gap_s=10",
        "--set", "cia402.feedback=sync-echo",
    )  # fmt: skip
    unanswered = p.MAX_UNANSWERED_SYNCS + 1
    stop = FAULT_CYCLE + unanswered - 1
    reason = (
        f"drive 2 answered none of {unanswered} SYNCs in a row (cycle {stop}): its next answer "
        "could pass for a later SYNC's"
    )
    assert_safe_stop(s, frames, stop, capsys.readouterr().err, reason)
    assert s["frames"]["late_tpdos"] >= 1
    assert s["timing"]["feedback_misses"] == unanswered - 1
    samples = read_samples(Path(s["_run_dir"]) / "samples.csv")
    assert list(samples["cycle"]) == list(range(FAULT_CYCLE))  # nothing after the lag began


def test_a_constant_lag_without_a_tag_leaves_every_answer_ambiguous(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """The same lag with answers that carry no tag (cia402.feedback window, the default): each
    answer comes while earlier SYNCs of drive 2 are open, may be theirs, and is not used (nor
    taken for a stranger's when two bunch up in one cycle); the run stops after the tolerated
    misses, with no sample after the lag began."""
    delay = ("--set", "simulator.tpdo_delay_s=0.05")
    s, frames = run_faulty(
        tmp_path, *SHORT, *QUICK_TIMEOUT, *delay, "--inject", "delayed-tpdo:2" + FAULT_AT,
    )  # fmt: skip
    stop = FAULT_CYCLE + MAX_MISSED
    # The stop's cycle found no answer, or one that may be an earlier SYNC's.
    reasons = [f"no TPDO from drive 2 at cycle {stop} ({MAX_MISSED + 1} consecutive cycles)",
               f"an answer of cycle {stop} may answer an earlier SYNC: one was still unanswered, "
               f"and the answers carry no tag ({MAX_MISSED + 1} consecutive cycles)"]  # fmt: skip
    assert s["stop_reason"] in reasons
    assert_safe_stop(s, frames, stop, capsys.readouterr().err, s["stop_reason"])
    assert s["timing"]["ambiguous_answers"] >= 1
    samples = read_samples(Path(s["_run_dir"]) / "samples.csv")
    assert list(samples["cycle"]) == list(range(FAULT_CYCLE))  # nothing after the lag began


def test_a_drive_fault_stops_the_run_in_its_cycle(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    s, frames = run_faulty(tmp_path, *SHORT, "--inject", "drive-fault:2" + FAULT_AT)
    reason = f"drive 2: EMCY 0x{p.EMCY_DEVICE_HARDWARE:04X} (error register 0x01)"
    assert_safe_stop(s, frames, FAULT_CYCLE, capsys.readouterr().err, reason)
    assert s["drives"]["2"]["state"] == p.State.FAULT.value
    samples = read_samples(Path(s["_run_dir"]) / "samples.csv")
    assert list(samples["cycle"]) == list(range(FAULT_CYCLE))
    assert_drives_stopped(arms, faulted=2)


def test_an_encoder_glitch_is_an_implausible_sample_never_used(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """The position jumps by 0.61 rad and stays offset: every sample from then on implies an
    acceleration the arm cannot make, none is used (no torque computed from it), and the run
    stops once more than loop.max_missed_cycles of them came in a row."""
    s, frames = run_faulty(tmp_path, *SHORT, "--inject", "encoder-glitch:1" + FAULT_AT)
    stop = FAULT_CYCLE + MAX_MISSED
    assert s["stop_reason"].startswith("joint 1: implausible sample, it implies ")
    assert s["stop_reason"].endswith(f"at cycle {stop} ({MAX_MISSED + 1} consecutive cycles)")
    assert s["timing"]["implausible_samples"] == MAX_MISSED + 1
    assert_safe_stop(s, frames, stop, capsys.readouterr().err, s["stop_reason"])
    samples = read_samples(Path(s["_run_dir"]) / "samples.csv")
    assert list(samples["cycle"]) == list(range(FAULT_CYCLE))  # none of the glitched ones
    assert_drives_stopped(arms, None)
