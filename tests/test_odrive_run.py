"""`vfc-hil run` over ODrive CANSimple axes, end to end, against the embedded simulated ODrive.

Lockstep equals `simulate` bit for bit, the paper's figure holds, a real-time run completes;
each fault the ODrive protocol can show stops the run safely: zero torque to both axes before
anything else, then IDLE, read from the CAN log frame by frame; the simulated axes end IDLE with
zero torque commanded. A start-up cut short idles every axis it touched.
"""

from __future__ import annotations

import json
import math
import struct
import time
import uuid
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

import firmware_sim.odrive_node
from firmware_sim.odrive_node import SimAxis, SimulatedOdriveArm
from tests.conftest import CONFIGS
from vfc_hil.cli.main import main
from vfc_hil.config import load_config
from vfc_hil.control.model import ArmModel
from vfc_hil.drives.gearing import motor_torque
from vfc_hil.drives.odrive import codec as p
from vfc_hil.drives.odrive.axis import controller_counts
from vfc_hil.drives.odrive.session import OdriveSession
from vfc_hil.drives.odrive.settings import settings_of as odrive_settings
from vfc_hil.exitcodes import EXIT_FAULT
from vfc_hil.rundir.samples import read_samples
from vfc_hil.runtime.lifecycle import DriveLifecycle

CONFIG = str(CONFIGS / "arm-odrive.yaml")
NODES = (1, 2)
AT = 100  # the cycle a fault is placed at, in lockstep
AT_S = f"{AT * 0.0025:g}"
SHORT = ("--duration", "1", "--set", "run.steady_state_from_s=0")
IDLE = p.AxisState.IDLE
TORQUE, STATE = p.Command.SET_INPUT_TORQUE, p.Command.SET_AXIS_STATE
ESTIMATES = p.Command.GET_ENCODER_ESTIMATES

Sent = tuple[str, int, float]  # ("request" | "torque" | "state", node, value)


class Run:
    """One `vfc-hil run --config arm-odrive` in this process, on a channel of its own."""

    def __init__(self, tmp_path: Path, name: str = "run") -> None:
        self.channel = f"vfc-odrive-{uuid.uuid4().hex[:8]}"
        self.out = tmp_path / name
        self.can_log = tmp_path / f"{name}.log"

    def __call__(self, *args: str, lockstep: bool = True, config: str = CONFIG) -> int:
        argv = ["run", "--config", config, "--out", str(self.out), "--no-figures",
                "--no-telemetry", "--can-log", str(self.can_log), "--set",
                f"bus.channel={self.channel}", *args]  # fmt: skip
        if lockstep:
            argv.append("--lockstep")
        return main(argv)

    def summary(self) -> dict[str, Any]:
        s: dict[str, Any] = json.loads((self.out / "summary.json").read_text())
        return s

    def sent(self) -> list[tuple[int, Sent]]:
        """The service's frames in bus order, each tagged with its cycle: the requests to the
        first axis up to it, less the posture check's (start-up: -1 and before)."""
        cycle = -2
        out: list[tuple[int, Sent]] = []
        for msg in can.LogReader(self.can_log):
            node, cmd = p.split_id(msg.arbitration_id)
            if cmd == ESTIMATES and msg.is_remote_frame:
                cycle += node == NODES[0]
                out.append((cycle, ("request", node, 0.0)))
            elif cmd == TORQUE:
                out.append((cycle, ("torque", node, p.decode_set_input_torque(msg.data))))
            elif cmd == STATE:
                out.append((cycle, ("state", node, float(p.decode_set_axis_state(msg.data)))))
        return out


@pytest.fixture
def arms(monkeypatch: pytest.MonkeyPatch) -> list[SimulatedOdriveArm]:
    """The simulated ODrive arms the runs of a test create, to look at their axes after."""
    made: list[SimulatedOdriveArm] = []
    original = SimulatedOdriveArm.__init__

    def keep(self: SimulatedOdriveArm, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(SimulatedOdriveArm, "__init__", keep)
    return made


def assert_idle_with_zero_torque(arms: list[SimulatedOdriveArm]) -> None:
    (arm,) = arms
    assert {(a.state, a.input_torque, a.torque) for a in arm.axes.values()} == {(IDLE, 0.0, 0.0)}


def assert_safe_stop(run: Run, cycle: int) -> None:
    """No torque for `cycle` or after: zero torque to both axes first, before any other frame,
    then IDLE to both; every torque after is zero, and the service's last frames are IDLE."""
    sent = run.sent()
    first = next(i for i, (c, f) in enumerate(sent) if c >= 0 and f == ("torque", 1, 0.0))
    running, stopping = sent[:first], [f for _, f in sent[first:]]
    assert all(c < cycle for c, f in running if f[0] == "torque"), "torque sent in the stop's cycle"
    assert stopping[:2] == [("torque", 1, 0.0), ("torque", 2, 0.0)]
    assert stopping[2:4] == [("request", 1, 0.0), ("request", 2, 0.0)]
    assert stopping[4:6] == [("state", 1, IDLE), ("state", 2, IDLE)]
    assert {f[2] for f in stopping if f[0] == "torque"} == {0.0}
    assert stopping[-2:] == [("state", 1, IDLE), ("state", 2, IDLE)]


def stopped(run: Run, reason: str, cycle: int | None) -> dict[str, Any]:
    s = run.summary()
    assert (s["outcome"], s["stop_reason"]) == ("stopped", reason)
    if cycle is not None:
        assert s["stop_cycle"] == cycle
        assert_safe_stop(run, cycle)
    return s


# --- the paper's experiment ------------------------------------------------------------------
@pytest.mark.parametrize("controller", ["inverse_dynamics", "two_loop"])
def test_lockstep_run_equals_the_offline_simulation(tmp_path: Path, controller: str) -> None:
    """Float32 turns and motor torques through gear ratio and direction: the same samples."""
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


@pytest.mark.parametrize("controller", ["inverse_dynamics", "two_loop"])
def test_lockstep_run_reproduces_the_paper(tmp_path: Path, controller: str) -> None:
    run = Run(tmp_path)
    assert run("--controller", controller) == 0
    s = run.summary()
    assert (s["mode"], s["outcome"], s["cycles"]) == ("lockstep", "completed", 8000)
    assert 0.003 <= s["contour_error_m"]["peak_abs_ss"] <= 0.006  # as over CiA 402
    # The stop's IDLE shows only in the next heartbeat (firmware 0.6): the stop waits a
    # heartbeat period for it, and the service ends knowing the axes idle.
    assert {d["state"] for d in s["drives"].values()} == {"idle"}
    assert s["frames"]["malformed"] == s["frames"]["unexpected"] == 0


def test_realtime_run_completes(tmp_path: Path, arms: list[SimulatedOdriveArm]) -> None:
    run = Run(tmp_path)
    # What this proves is the protocol in real time, not the machine's timing: a loaded machine
    # (the whole suite beside other work) stalls the process for a tenth of a second at times.
    tolerant = (
        "--set", "loop.max_missed_cycles=50", "--set", "loop.max_gap_s=0.5",
        "--set", "loop.stall_timeout_s=2", "--set", "odrive.watchdog_timeout_s=1",
    )  # fmt: skip
    code = run(*SHORT, *tolerant, lockstep=False)
    s = run.summary()
    assert code == 0, s["stop_reason"]
    assert (s["mode"], s["outcome"]) == ("realtime", "completed")
    assert s["cycles"] > 300
    assert_idle_with_zero_torque(arms)
    (arm,) = arms
    assert arm.stats["watchdog_expired"] == 0


# --- faults ----------------------------------------------------------------------------------
def test_a_drive_fault_in_a_heartbeat_is_a_safe_stop_at_its_cycle(
    tmp_path: Path, arms: list[SimulatedOdriveArm]
) -> None:
    """The fault shows in the axis's next heartbeat (firmware 0.6 sends none at once): in
    lockstep every heartbeat period of arm time (40 cycles), or earlier if the wall clock's
    period passed first (a loaded machine)."""
    run = Run(tmp_path)
    assert run(*SHORT, "--inject", f"drive-fault:2@{AT_S}") == EXIT_FAULT
    s = run.summary()
    seen = (AT // 40 + 1) * 40
    assert AT <= s["stop_cycle"] <= seen
    stopped(run, "drive 2: its heartbeat reports axis error 0x00000020 (DRV_FAULT), axis state "
            "idle", s["stop_cycle"])  # fmt: skip
    assert max(read_samples(run.out / "samples.csv")["cycle"]) == s["stop_cycle"] - 1
    assert_idle_with_zero_torque(arms)
    assert run.summary()["drives"]["2"] == {
        "protocol": "odrive", "word": 1, "state": "idle", "answered_stop": True
    }  # fmt: skip


def test_a_silent_axis_is_a_safe_stop(tmp_path: Path, arms: list[SimulatedOdriveArm]) -> None:
    """Its answers stop, then its heartbeat: lost after drives.heartbeat_timeout_ms, while the
    lockstep loop waits for the answer (loop.lockstep_timeout_s, 1 s)."""
    run = Run(tmp_path)
    assert run(*SHORT, "--inject", f"silent-drive:2@{AT_S}") == EXIT_FAULT
    s = run.summary()
    assert s["outcome"] == "stopped"
    assert s["stop_reason"].startswith("drive 2: heartbeat lost (none for ")
    assert s["stop_cycle"] == AT + 1  # seen at the housekeeping after cycle AT's wait
    assert_safe_stop(run, AT + 1)
    assert s["drives"]["2"]["answered_stop"] is False
    assert_idle_with_zero_torque(arms)  # it still hears the bus


def test_dropped_estimates_beyond_max_missed_cycles_are_a_safe_stop(
    tmp_path: Path, arms: list[SimulatedOdriveArm]
) -> None:
    run = Run(tmp_path)
    # Each missing answer is waited for; the axes' watchdog is patient, so that a loaded machine
    # does not let it disarm them before the service stops.
    fast = ("--set", "loop.lockstep_timeout_s=0.05", "--set", "odrive.watchdog_timeout_s=1")
    assert run(*SHORT, *fast, "--inject", f"dropped-tpdo:1@{AT_S}") == EXIT_FAULT
    stopped(run, f"no Get_Encoder_Estimates from drive 1 at cycle {AT + 4} (5 consecutive "
            "cycles)", AT + 4)  # fmt: skip
    s = run.summary()
    assert s["timing"]["feedback_misses"] == 5
    assert_idle_with_zero_torque(arms)
    (arm,) = arms
    assert arm.stats["watchdog_expired"] == 0  # the service stopped them, not their watchdog


def test_a_third_party_s_set_input_torque_is_a_safe_stop_before_the_axis_applies_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, arms: list[SimulatedOdriveArm]
) -> None:
    """Sent after the service's torques of cycle AT: seen before cycle AT + 1's request, the
    forged torque is replaced by the zero torque before the axis applies it (at that request)."""
    run = Run(tmp_path)
    forged = p.encode_set_input_torque(2.0)
    intruder = can.Bus(interface="vfc-inproc", channel=run.channel)
    applied: list[float] = []
    original = firmware_sim.odrive_node.SimulatedOdriveArm._cycle_start
    requests = [0]
    sent_forged: list[bool] = []

    def spy(self: SimulatedOdriveArm, timestamp: float) -> list[tuple[int, bytes]]:
        frames = original(self, timestamp)
        applied.append(self.axes[1].torque)
        requests[0] += 1
        return frames

    def on_torque(self: SimulatedOdriveArm, axis: SimAxis, cmd: int, msg: can.Message) -> Any:
        out = handle(self, axis, cmd, msg)
        # Cycle AT's torques follow its request, the (AT + 2)-th: the posture check's first.
        if cmd == TORQUE and axis.node_id == 2 and requests[0] == AT + 2 and not sent_forged:
            sent_forged.append(True)
            intruder.send(can.Message(arbitration_id=p.arbitration_id(1, TORQUE), data=forged,
                                      is_extended_id=False))  # fmt: skip
        return out

    handle = firmware_sim.odrive_node.SimulatedOdriveArm._handle
    monkeypatch.setattr(firmware_sim.odrive_node.SimulatedOdriveArm, "_cycle_start", spy)
    monkeypatch.setattr(firmware_sim.odrive_node.SimulatedOdriveArm, "_handle", on_torque)
    try:
        assert run(*SHORT) == EXIT_FAULT
    finally:
        intruder.shutdown()
    stopped(run, "CAN bus: a Set_Input_Torque to drive 1 that the service did not send "
            f"({forged.hex()}): another node commands the drive", AT + 1)  # fmt: skip
    assert 2.0 not in applied  # never produced
    assert_idle_with_zero_torque(arms)


def test_an_axis_that_never_enters_closed_loop_idles_the_others(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, arms: list[SimulatedOdriveArm]
) -> None:
    original = firmware_sim.odrive_node.SimulatedOdriveArm._request_state

    def refuse(self: SimulatedOdriveArm, axis: SimAxis, state: p.AxisState) -> None:
        if axis.node_id == 2 and state == p.AxisState.CLOSED_LOOP_CONTROL:
            return  # as a real axis might, silently
        original(self, axis, state)

    monkeypatch.setattr(firmware_sim.odrive_node.SimulatedOdriveArm, "_request_state", refuse)
    run = Run(tmp_path)
    assert run(*SHORT, "--set", "odrive.state_timeout_s=0.3") == EXIT_FAULT
    s = run.summary()
    assert (s["outcome"], s["stop_reason"]) == (
        "stopped", "drive 2 did not enter closed loop control within 0.3 s: its last heartbeat "
        "shows axis state idle, procedure result SUCCESS",
    )  # fmt: skip
    frames = [f for _, f in run.sent()]
    closed = float(p.AxisState.CLOSED_LOOP_CONTROL)
    hold1, hold2 = hold_motor_torques()
    i = frames.index(("state", 1, closed))
    # Both hold torques, then both closed-loop requests, back to back.
    assert frames[i - 2 : i + 2] == [("torque", 1, hold1), ("torque", 2, hold2),
                                     ("state", 1, closed), ("state", 2, closed)]  # fmt: skip
    after = frames[i + 2 :]
    # Both, in closed loop or asked for it, fed their hold torque while awaited; then idled.
    assert {f for f in after if f[0] == "torque"} <= {
        ("torque", 1, hold1), ("torque", 2, hold2), ("torque", 1, 0.0), ("torque", 2, 0.0)
    }  # fmt: skip
    assert after[-4:] == [("torque", 1, 0.0), ("state", 1, IDLE), ("torque", 2, 0.0),
                          ("state", 2, IDLE)]  # fmt: skip
    assert_idle_with_zero_torque(arms)


def hold_motor_torques(config: str = CONFIG) -> tuple[float, float]:
    """Each axis's hold torque as start-up computes it: the model's gravity at the posture the
    axes report (float32 motor turns), as float32 motor torque."""
    cfg = load_config(config, [])
    gear, direction = odrive_settings(cfg).gear_ratio, odrive_settings(cfg).direction
    q = tuple(math.radians(d) for d in cfg.plant.initial_q_deg)
    counts = controller_counts((q[0], q[1]), gear, direction)
    deg = [c * 360.0 / g for c, g in zip(counts, gear, strict=True)]
    tau = ArmModel(cfg.arm.params).gravity(math.radians(deg[0]), math.radians(deg[1]))
    m1, m2 = (p.quantise_torque(motor_torque(t, g, d))
              for t, g, d in zip(tau, gear, direction, strict=True))  # fmt: skip
    return m1, m2


def test_the_hold_torque_goes_out_before_closed_loop_to_both_axes_back_to_back(
    tmp_path: Path,
) -> None:
    """Start-up's first Set_Input_Torque to each axis is its gravity torque (float32, little
    endian), and both precede both Set_Axis_State CLOSED_LOOP_CONTROL, back to back."""
    run = Run(tmp_path)
    assert run(*SHORT) == 0
    wanted = [struct.pack("<f", t) for t in hold_motor_torques()]
    assert all(abs(t) > 0.1 for t in hold_motor_torques())  # the arm's gravity, not zero
    frames = [(p.split_id(m.arbitration_id), bytes(m.data)) for m in can.LogReader(run.can_log)
              if not m.is_remote_frame]  # fmt: skip
    closed = p.encode_set_axis_state(p.AxisState.CLOSED_LOOP_CONTROL)
    i = frames.index(((1, STATE), closed))
    assert frames[i - 2 : i + 2] == [((1, TORQUE), wanted[0]), ((2, TORQUE), wanted[1]),
                                     ((1, STATE), closed), ((2, STATE), closed)]  # fmt: skip
    assert not any(cmd == TORQUE for (_, cmd), _ in frames[: i - 2])  # nothing before them


# --- the fall between enable and the first cycle ---------------------------------------------
@pytest.mark.parametrize("hold", ["gravity", "zero"])
def test_in_real_time_the_arm_falls_from_its_enable_unless_held(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, hold: str
) -> None:
    """The simulated brakes release as the axes enter closed loop: from then on the arm moves
    under gravity minus the axes' torque. Start-up's wait for the heartbeats that confirm it is
    up to a heartbeat period; here it is that worst case, slept after the confirmation. Enabled
    with the gravity torque the arm stays where it was and the run completes; with zero (a
    test-only override of the hold) it has fallen by the first cycle and the run stops."""
    original = DriveLifecycle._check_posture

    def override(self: DriveLifecycle, infos: Any) -> None:
        original(self, infos)
        if hold == "zero":
            self.hold_nm = (0.0, 0.0)

    enable = OdriveSession.enable

    def slow(self: OdriveSession, hold_nm: tuple[float, float]) -> None:
        enable(self, hold_nm)
        time.sleep(odrive_settings(self.cfg).heartbeat_period_ms / 1e3)

    monkeypatch.setattr(DriveLifecycle, "_check_posture", override)
    monkeypatch.setattr(OdriveSession, "enable", slow)
    run = Run(tmp_path)
    tolerant = (
        "--set", "loop.max_missed_cycles=50", "--set", "loop.max_gap_s=0.5",
        "--set", "loop.stall_timeout_s=2", "--set", "odrive.watchdog_timeout_s=1",
    )  # fmt: skip
    code = run(*SHORT, *tolerant, lockstep=False)
    s = run.summary()
    first = read_samples(run.out / "samples.csv")
    q0 = load_config(CONFIG, []).plant.initial_q_deg
    moved_deg = abs(math.degrees(first["q1"][0]) - q0[0])
    if hold == "gravity":
        assert code == 0, s["stop_reason"]
        assert moved_deg < 0.1
    else:
        assert code == EXIT_FAULT
        assert s["outcome"] == "stopped"
        assert moved_deg > 1.0
