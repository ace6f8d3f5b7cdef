"""`vfc-hil run` over MIT mini-cheetah actuators, end to end, against the embedded simulated ones.

Lockstep equals `simulate` bit for bit, the paper's figure holds, a real-time run completes;
each fault the MIT protocol can show stops the run safely: read from the CAN log frame by frame,
the stop's first frames are a zero-torque command to each actuator, then exit motor mode to
each; the simulated actuators end at rest with no torque. A start-up cut short exits every
actuator's motor mode.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

import firmware_sim.mit_node
from firmware_sim.mit_node import SimActuator, SimulatedMitArm
from tests.conftest import CONFIGS
from tests.socketcand import SocketcandSink
from vfc_hil.cli.main import main
from vfc_hil.config import load_config
from vfc_hil.drives.gearing import motor_torque
from vfc_hil.drives.mit import codec as p
from vfc_hil.drives.mit.settings import settings_of as mit_settings
from vfc_hil.exitcodes import EXIT_FAULT
from vfc_hil.plant.rigid_body import plant_from_config
from vfc_hil.rundir.samples import read_samples
from vfc_hil.runs.offline import hold_torque

CONFIG = str(CONFIGS / "arm-mit.yaml")
NODES = (1, 2)
AT = 100  # the cycle a fault is placed at, in lockstep
AT_S = f"{AT * 0.0025:g}"
SHORT = ("--duration", "1", "--set", "run.steady_state_from_s=0")
FAST = ("--set", "loop.lockstep_timeout_s=0.05")  # each missing reply is waited for this long
STARTUP_FRAMES_TO_1 = 3  # exit (configure), exit (posture), enter (enable)
RANGES = mit_settings(load_config(CONFIG)).joint_ranges()
ZERO = tuple(p.torque_command(0.0, r) for r in RANGES)

Sent = tuple[str, int, float]  # ("enter" | "exit" | "zero" | "torque", node, actuator N m)


class Run:
    """One `vfc-hil run --config arm-mit` in this process, on a channel of its own."""

    def __init__(self, tmp_path: Path, name: str = "run") -> None:
        self.channel = f"vfc-mit-{uuid.uuid4().hex[:8]}"
        self.out = tmp_path / name
        self.can_log = tmp_path / f"{name}.log"

    def __call__(self, *args: str, lockstep: bool = True) -> int:
        argv = ["run", "--config", CONFIG, "--out", str(self.out), "--no-figures",
                "--no-telemetry", "--can-log", str(self.can_log), "--set",
                f"bus.channel={self.channel}", *args]  # fmt: skip
        if lockstep:
            argv.append("--lockstep")
        return main(argv)

    def summary(self) -> dict[str, Any]:
        s: dict[str, Any] = json.loads((self.out / "summary.json").read_text())
        return s

    def sent(self, foreign: bytes | None = None) -> list[tuple[int, Sent]]:
        """The frames to the actuators in bus order, each tagged with its cycle: the service's
        frames to the first actuator start one (start-up's are -3 to -1); `foreign`, another
        node's frame, is tagged "foreign"."""
        cycle = -STARTUP_FRAMES_TO_1 - 1
        out: list[tuple[int, Sent]] = []
        for msg in can.LogReader(self.can_log):
            node = msg.arbitration_id
            if node not in NODES:
                continue
            data = bytes(msg.data)
            if data == foreign:
                out.append((cycle, ("foreign", node, 0.0)))
                continue
            cycle += node == NODES[0]
            special = p.decode_special(data)
            if special is p.Special.ENTER_MOTOR_MODE:
                out.append((cycle, ("enter", node, 0.0)))
            elif special is p.Special.EXIT_MOTOR_MODE:
                out.append((cycle, ("exit", node, 0.0)))
            elif data == ZERO[node - 1]:
                out.append((cycle, ("zero", node, 0.0)))
            else:
                t = p.decode_command(data, RANGES[node - 1]).t_ff
                out.append((cycle, ("torque", node, t)))
        return out


@pytest.fixture
def arms(monkeypatch: pytest.MonkeyPatch) -> list[SimulatedMitArm]:
    """The simulated MIT arms the runs of a test create, to look at their actuators after."""
    made: list[SimulatedMitArm] = []
    original = SimulatedMitArm.__init__

    def keep(self: SimulatedMitArm, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(SimulatedMitArm, "__init__", keep)
    return made


def assert_at_rest(arms: list[SimulatedMitArm]) -> None:
    (arm,) = arms
    assert {(a.motor_mode, a.torque, a.command) for a in arm.actuators.values()} == {
        (False, 0.0, None)
    }


def assert_safe_stop(run: Run, cycle: int, foreign: bytes | None = None) -> None:
    """No torque for `cycle` or after: the commands that start cycles up to `cycle` carry the
    torques of the cycles before it; then a zero-torque command to each actuator, then exit
    motor mode to each, and the service's last frames are exits (deactivate)."""
    sent = run.sent(foreign)
    first = next(i for i, (c, f) in enumerate(sent) if c >= 0 and f == ("zero", 1, 0.0))
    running, stopping = sent[:first], [f for _, f in sent[first:]]
    assert all(c <= cycle for c, f in running if f[0] == "torque"), "torque of the stop's cycle"
    assert stopping[:4] == [("zero", 1, 0.0), ("zero", 2, 0.0), ("exit", 1, 0.0),
                            ("exit", 2, 0.0)]  # fmt: skip
    assert {f[0] for f in stopping} <= {"zero", "exit"}
    assert stopping[-2:] == [("exit", 1, 0.0), ("exit", 2, 0.0)]


def stopped(run: Run, reason: str, cycle: int, foreign: bytes | None = None) -> dict[str, Any]:
    s = run.summary()
    assert (s["outcome"], s["stop_reason"], s["stop_cycle"]) == ("stopped", reason, cycle)
    assert_safe_stop(run, cycle, foreign)
    return s


# --- the paper's experiment ------------------------------------------------------------------
@pytest.mark.parametrize("controller", ["inverse_dynamics", "two_loop"])
def test_lockstep_run_equals_the_offline_simulation(tmp_path: Path, controller: str) -> None:
    """16-bit positions unwrapped, 12-bit truncated torques, the first period's hold torque:
    the same samples."""
    args = ("--controller", controller, "--duration", "2", "--set", "run.steady_state_from_s=1")
    run = Run(tmp_path, "can")
    assert run(*args) == 0
    sim_dir = tmp_path / "offline"
    assert main(["simulate", "-c", CONFIG, "--out", str(sim_dir), "--no-figures", *args]) == 0
    a = read_samples(run.out / "samples.csv")
    b = read_samples(sim_dir / "samples.csv")
    assert a["cycle"].size == 800
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    # Start-up enters motor mode on both back to back; the first cycle's start is each
    # actuator's first command since, the hold torque: the model's gravity at the posture the
    # actuators reported, to the byte; the second carries cycle 0's torque.
    sent = run.sent()
    assert [f for c, f in sent if c == -1] == [("enter", 1, 0.0), ("enter", 2, 0.0)]
    cfg = load_config(CONFIG, [])
    hold = hold_torque(cfg, plant_from_config(cfg))
    assert abs(hold[0]) > 1.0  # the arm's gravity, not zero
    m, ranges = mit_settings(cfg), mit_settings(cfg).joint_ranges()
    wanted = [p.torque_command(motor_torque(hold[j], m.gear_ratio[j], m.direction[j]),
                               ranges[j]) for j in (0, 1)]  # fmt: skip
    starts = [bytes(msg.data) for msg in can.LogReader(run.can_log) if msg.arbitration_id in NODES]
    i = starts.index(p.ENTER_MOTOR_MODE)
    assert starts[i : i + 4] == [p.ENTER_MOTOR_MODE, p.ENTER_MOTOR_MODE, *wanted]
    first = [f for c, f in sent if c == 1]
    assert first[0][2] == a["tau1"][0]  # direct drive, direction +1
    assert first[1][2] == -a["tau2"][0]  # the elbow's direction -1


@pytest.mark.parametrize("controller", ["inverse_dynamics", "two_loop"])
def test_lockstep_run_reproduces_the_paper(tmp_path: Path, controller: str) -> None:
    """The 16-bit position over +-pi (a 0.038 rad/s Euler velocity step) and the 12-bit torque
    leave the peak error where the uncompensated Coulomb friction puts it, as over CiA 402."""
    run = Run(tmp_path)
    assert run("--controller", controller) == 0
    s = run.summary()
    assert (s["mode"], s["outcome"], s["cycles"]) == ("lockstep", "completed", 8000)
    assert 0.003 <= s["contour_error_m"]["peak_abs_ss"] <= 0.006
    assert {d["state"] for d in s["drives"].values()} == {"rest"}
    assert s["frames"]["malformed"] == s["frames"]["unexpected"] == 0


def test_realtime_run_completes(tmp_path: Path, arms: list[SimulatedMitArm]) -> None:
    run = Run(tmp_path)
    tolerant = ("--set", "loop.max_missed_cycles=10", "--set", "loop.max_gap_s=0.08")
    assert run(*SHORT, *tolerant, lockstep=False) == 0
    s = run.summary()
    assert (s["mode"], s["outcome"]) == ("realtime", "completed")
    assert s["cycles"] > 300
    assert_at_rest(arms)
    (arm,) = arms
    assert arm.stats["watchdog_expired"] == 0


# --- faults ----------------------------------------------------------------------------------
def test_a_silent_actuator_is_a_safe_stop(tmp_path: Path, arms: list[SimulatedMitArm]) -> None:
    """No heartbeat to lose: its missing replies, beyond loop.max_missed_cycles."""
    run = Run(tmp_path)
    assert run(*SHORT, *FAST, "--inject", f"silent-drive:2@{AT_S}") == EXIT_FAULT
    s = stopped(run, f"no reply from drive 2 at cycle {AT + 4} (5 consecutive cycles)", AT + 4)
    assert s["drives"]["2"]["answered_stop"] is False
    assert_at_rest(arms)  # it still hears the bus


def test_dropped_replies_beyond_max_missed_cycles_are_a_safe_stop(
    tmp_path: Path, arms: list[SimulatedMitArm]
) -> None:
    run = Run(tmp_path)
    assert run(*SHORT, *FAST, "--inject", f"dropped-tpdo:1@{AT_S}") == EXIT_FAULT
    s = stopped(run, f"no reply from drive 1 at cycle {AT + 4} (5 consecutive cycles)", AT + 4)
    assert s["timing"]["feedback_misses"] == 5
    # Its reply to the exit is not a command's: it is sent, and the service knows it at rest.
    assert s["drives"]["1"] == {"protocol": "mit", "word": 0, "state": "rest",
                                "answered_stop": True}  # fmt: skip
    assert_at_rest(arms)


def test_a_drive_fault_is_seen_in_the_torque_its_reply_reports(
    tmp_path: Path, arms: list[SimulatedMitArm]
) -> None:
    """The reply carries no state: an actuator out of motor mode reports no torque where the
    service commanded some."""
    run = Run(tmp_path)
    assert run(*SHORT, "--inject", f"drive-fault:2@{AT_S}") == EXIT_FAULT
    s = run.summary()
    assert s["stop_reason"].startswith("drive 2: its reply reports -0.0044 N m, ")
    assert s["stop_reason"].endswith(
        f"N m commanded, at cycle {AT}: out of motor mode (a fault), its CAN timeout, or another "
        "node commands it"
    )
    stopped(run, s["stop_reason"], AT)
    assert max(read_samples(run.out / "samples.csv")["cycle"]) == AT - 1
    assert_at_rest(arms)


def test_an_encoder_glitch_is_an_implausible_sample_never_used(
    tmp_path: Path, arms: list[SimulatedMitArm]
) -> None:
    run = Run(tmp_path)
    assert run(*SHORT, "--inject", f"encoder-glitch:1@{AT_S}") == EXIT_FAULT
    s = run.summary()
    assert s["stop_reason"].startswith("joint 1: implausible sample, it implies ")
    assert s["stop_reason"].endswith(f"at cycle {AT + 4} (5 consecutive cycles)")
    stopped(run, s["stop_reason"], AT + 4)
    assert max(read_samples(run.out / "samples.csv")["cycle"]) == AT - 1
    assert_at_rest(arms)


def test_a_lost_command_stream_is_a_safe_stop_and_the_actuator_s_can_timeout_zeroes_it(
    tmp_path: Path, arms: list[SimulatedMitArm]
) -> None:
    """The actuator hears nothing more: no reply, and the stop's frames do not reach it; its
    own CAN timeout zeroes its commands (it stays in motor mode, as the firmware does)."""
    run = Run(tmp_path)
    assert run(*SHORT, *FAST, "--inject", f"lost-sync:2@{AT_S}") == EXIT_FAULT
    s = stopped(run, f"no reply from drive 2 at cycle {AT + 4} (5 consecutive cycles)", AT + 4)
    assert s["drives"]["2"]["answered_stop"] is False
    (arm,) = arms
    deaf = arm.actuators[2]
    if deaf.fed_s is not None:  # its CAN timeout has not expired yet: at the time it would
        arm.check_timeouts(deaf.fed_s + arm.can_timeout_s + 0.001)
    assert (deaf.motor_mode, deaf.command, deaf.torque) == (True, None, 0.0)
    assert arm.stats["watchdog_expired"] == 1
    assert not arm.actuators[1].motor_mode


def test_a_third_party_s_command_is_a_safe_stop_at_the_next_cycle_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, arms: list[SimulatedMitArm]
) -> None:
    """Sent right after the commands that start cycle AT, it is seen among that cycle's
    replies: the stop comes in cycle AT, before its torque is computed. An actuator produces a
    command at once: the forged torque acts until the service's next frame to it, the stop's
    zero torque."""
    run = Run(tmp_path)
    forged = p.torque_command(30.0, RANGES[0])
    intruder = can.Bus(interface="vfc-inproc", channel=run.channel)
    produced: list[float] = []
    sent_forged: list[bool] = []
    handle = firmware_sim.mit_node.SimulatedMitArm._handle

    def on_frame(self: SimulatedMitArm, a: SimActuator, msg: can.Message) -> Any:
        out = handle(self, a, msg)
        produced.append(self.actuators[1].torque)
        # Cycle AT's start is the (AT + 1 + 3)-th frame to actuator 1 (start-up sent three).
        starts = self.stats["cycle_starts"]
        if a.node_id == 2 and starts == AT + 1 + STARTUP_FRAMES_TO_1 and not sent_forged:
            sent_forged.append(True)
            intruder.send(can.Message(arbitration_id=1, data=forged, is_extended_id=False))
        return out

    monkeypatch.setattr(firmware_sim.mit_node.SimulatedMitArm, "_handle", on_frame)
    try:
        assert run(*SHORT) == EXIT_FAULT
    finally:
        intruder.shutdown()
    stopped(run, f"CAN bus: a command to drive 1 that the service did not send ({forged.hex()}): "
            "another node commands the drive", AT, forged)  # fmt: skip
    t_forged = p.quantise_torque(30.0, RANGES[0])
    assert produced.count(t_forged) == 1  # produced, and replaced by the very next frame
    frames = [f for _, f in run.sent(forged)]
    forged_at = frames.index(("foreign", 1, 0.0))
    assert frames[forged_at + 1 : forged_at + 3] == [("zero", 1, 0.0), ("zero", 2, 0.0)]
    assert_at_rest(arms)


def test_an_actuator_that_never_answers_the_enter_exits_the_others_motor_mode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, arms: list[SimulatedMitArm]
) -> None:
    handle = firmware_sim.mit_node.SimulatedMitArm._handle

    def deaf_to_enter(self: SimulatedMitArm, a: SimActuator, msg: can.Message) -> Any:
        if a.node_id == 2 and bytes(msg.data) == p.ENTER_MOTOR_MODE:
            return []  # as if it never heard it
        return handle(self, a, msg)

    monkeypatch.setattr(firmware_sim.mit_node.SimulatedMitArm, "_handle", deaf_to_enter)
    run = Run(tmp_path)
    assert run(*SHORT, "--set", "mit.state_timeout_s=0.3") == EXIT_FAULT
    s = run.summary()
    assert (s["outcome"], s["stop_reason"]) == (
        "stopped", "drive 2 did not answer an enter motor mode frame within 0.3 s"
    )  # fmt: skip
    frames = [f for _, f in run.sent()]
    assert frames == [("exit", 1, 0.0), ("exit", 2, 0.0), ("exit", 1, 0.0), ("exit", 2, 0.0),
                      ("enter", 1, 0.0), ("enter", 2, 0.0), ("exit", 1, 0.0),
                      ("exit", 2, 0.0)]  # fmt: skip
    assert_at_rest(arms)


def test_an_actuator_that_never_answers_at_all_stops_start_up(tmp_path: Path) -> None:
    run = Run(tmp_path)
    with SocketcandSink() as wire:  # a bus another process reaches, with no actuator on it
        assert run(*SHORT, "--set", "simulator.embedded=false", *wire.set_bus(), "--set",
                   "drives.boot_timeout_s=0.2") == EXIT_FAULT  # fmt: skip
    assert run.summary()["stop_reason"] == (
        "drive 1 did not answer an exit motor mode frame within 0.2 s (is it powered, on this "
        "bus, with this motor id?)"
    )
