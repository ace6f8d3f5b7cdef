"""The simulated ODrive axes on a virtual bus, driven by hand with raw CANSimple frames.

Inline delivery (the embedded arm's): every frame is handled before its send returns, so that
what the arm answered is waiting on the master's bus when the send returns.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from uuid import uuid4

import can
import pytest

from firmware_sim.odrive_node import SimulatedOdriveArm
from tests.socketcand import firmware_sim_heard
from vfc_hil.config import Config, load_config
from vfc_hil.drives.frames import frame
from vfc_hil.drives.gearing import joint_torque
from vfc_hil.drives.odrive import codec as p
from vfc_hil.drives.odrive.axis import reported_turns
from vfc_hil.drives.odrive.cyclic import remote_frame
from vfc_hil.plant.rigid_body import plant_from_config

GEAR = (20.0, 5.0)
DIRECTION = (1, -1)
PERIOD = 0.0025


class Master:
    """The master's side: raw frames out, everything the axes sent since the last look in."""

    def __init__(self, cfg: Config, channel: str) -> None:
        self.cfg = cfg
        self.bus = can.Bus(interface="vfc-inproc", channel=channel)
        self.arm = SimulatedOdriveArm(cfg, can.Bus(interface="vfc-inproc", channel=channel),
                                      "lockstep", inline=True)  # fmt: skip

    def send(self, node: int, cmd: p.Command, data: bytes = b"") -> None:
        self.bus.send(frame(p.arbitration_id(node, cmd), data))

    def request(self, node: int) -> None:
        self.bus.send(remote_frame(node, p.Command.GET_ENCODER_ESTIMATES))

    def received(self) -> list[tuple[int, int, bytes]]:
        out = []
        while (msg := self.bus.recv(0.0)) is not None:
            node, cmd = p.split_id(msg.arbitration_id)
            out.append((node, cmd, bytes(msg.data)))
        return out

    def estimates(self) -> dict[int, p.EncoderEstimates]:
        return {n: p.decode_encoder_estimates(d) for n, c, d in self.received()
                if c == p.Command.GET_ENCODER_ESTIMATES}  # fmt: skip

    def cycle(self) -> dict[int, p.EncoderEstimates]:
        self.request(1)
        self.request(2)
        return self.estimates()

    def closed_loop(self) -> None:
        mode = p.encode_set_controller_mode(p.ControlMode.TORQUE_CONTROL, p.InputMode.PASSTHROUGH)
        for node in (1, 2):
            self.send(node, p.Command.SET_CONTROLLER_MODE, mode)
            self.send(node, p.Command.SET_AXIS_STATE,
                      p.encode_set_axis_state(p.AxisState.CLOSED_LOOP_CONTROL))  # fmt: skip
        assert all(a.closed_loop for a in self.arm.axes.values())


def config(*overrides: str) -> Config:
    return load_config(None, ["drives.protocol=odrive", f"odrive.gear_ratio=[{GEAR[0]}, "
                              f"{GEAR[1]}]", f"odrive.direction=[{DIRECTION[0]}, "
                              f"{DIRECTION[1]}]", "loop.clock=lockstep", *overrides])  # fmt: skip


@pytest.fixture
def master() -> Iterator[Master]:
    m = Master(config(), f"odrive-sim-{uuid4().hex[:8]}")
    m.arm.start()
    try:
        yield m
    finally:
        m.arm.stop()
        m.bus.shutdown()


def test_an_axis_boots_idle_and_sends_its_heartbeat(master: Master) -> None:
    deadline = time.monotonic() + 2.0
    heard: set[int] = set()
    while heard != {1, 2} and time.monotonic() < deadline:
        msg = master.bus.recv(0.1)
        if msg is not None:
            node, cmd = p.split_id(msg.arbitration_id)
            if cmd == p.Command.HEARTBEAT:
                assert p.decode_heartbeat(msg.data) == p.Heartbeat(0, p.AxisState.IDLE)
                heard.add(node)
    assert heard == {1, 2}


def test_estimates_are_the_plant_in_motor_turns_and_held_while_no_axis_is_in_closed_loop(
    master: Master,
) -> None:
    plant = plant_from_config(master.cfg)
    for _ in range(3):  # the posture check's requests advance nothing
        got = master.cycle()
        for j, node in enumerate((1, 2)):
            want = reported_turns(plant.state[j], GEAR[j], DIRECTION[j])
            assert got[node].pos_turns == want
            assert got[node].vel_turns_s == 0.0
    assert master.arm.arm_time_s is None


def test_lockstep_advances_one_period_per_cycle_and_applies_a_torque_from_the_next(
    master: Master,
) -> None:
    """As the offline plant with its one-period actuation delay: the torque sent after cycle k's
    answers drives the plant over [k + 1, k + 2]."""
    master.closed_loop()
    cfg = master.cfg
    reference = plant_from_config(cfg)  # actuation_delay_cycles: 1, as simulate uses it
    motor = (1.5, -0.25)
    for k in range(4):
        got = master.cycle()
        for j, node in enumerate((1, 2)):
            assert got[node].pos_turns == reported_turns(reference.state[j], GEAR[j], DIRECTION[j])
        assert master.arm.arm_time_s == k * PERIOD
        for node, m in zip((1, 2), motor, strict=True):
            master.send(node, p.Command.SET_INPUT_TORQUE, p.encode_set_input_torque(m))
        reference.command(
            (joint_torque(motor[0], GEAR[0], DIRECTION[0]),
             joint_torque(motor[1], GEAR[1], DIRECTION[1]))
        )  # fmt: skip
        reference.advance(PERIOD)
    assert master.arm.axes[1].torque == 1.5


def test_the_watchdog_disarms_an_axis_not_fed_in_closed_loop(master: Master) -> None:
    master.closed_loop()
    master.received()
    axis = master.arm.axes[2]
    assert axis.fed_s is not None
    master.arm.check_watchdogs(axis.fed_s + master.arm.watchdog.timeout_s / 2)
    assert axis.closed_loop
    master.send(1, p.Command.SET_INPUT_TORQUE, p.encode_set_input_torque(0.0))  # 1 is fed
    fed_1 = master.arm.axes[1].fed_s
    assert fed_1 is not None
    axis.fed_s = fed_1 - 0.01  # axis 2 last fed 10 ms before axis 1
    master.arm.check_watchdogs(axis.fed_s + master.arm.watchdog.timeout_s + 0.005)
    assert not axis.closed_loop
    assert axis.error == p.ODriveError.WATCHDOG_TIMER_EXPIRED
    assert master.arm.axes[1].closed_loop
    beats = [p.decode_heartbeat(d) for n, c, d in master.received()
             if n == 2 and c == p.Command.HEARTBEAT]  # fmt: skip
    assert beats[-1] == p.Heartbeat(int(p.ODriveError.WATCHDOG_TIMER_EXPIRED), p.AxisState.IDLE)
    # Clear_Errors clears it; closed loop again.
    master.send(2, p.Command.CLEAR_ERRORS, p.encode_clear_errors())
    assert axis.error == 0


def test_the_lockstep_watchdog_allows_the_waits_the_service_may_make() -> None:
    cfg = config("loop.lockstep_timeout_s=0.5", "loop.max_missed_cycles=3")
    arm = SimulatedOdriveArm(cfg, can.Bus(interface="vfc-inproc", channel=str(uuid4())), "lockstep")
    assert arm.watchdog.timeout_s == pytest.approx(0.1 + 4 * 0.5)
    arm.stop()


def beats(master: Master) -> list[tuple[int, int]]:
    return [(n, p.decode_heartbeat(d).axis_state) for n, c, d in master.received()
            if c == p.Command.HEARTBEAT]  # fmt: skip


def test_a_state_change_shows_at_the_next_heartbeat_only_and_idle_produces_no_torque(
    master: Master,
) -> None:
    """Firmware 0.6: the heartbeat at its rate carries the new state; none goes out at once."""
    with master.arm._lock:  # the timer thread's heartbeats held back: this test sends them
        for a in master.arm.axes.values():
            a.next_heartbeat_s = math.inf
    master.received()
    master.closed_loop()
    assert beats(master) == []
    for a in master.arm.axes.values():
        a.next_heartbeat_s = 0.0
    master.arm.check_watchdogs(time.perf_counter())
    assert beats(master) == [(1, p.AxisState.CLOSED_LOOP_CONTROL),
                             (2, p.AxisState.CLOSED_LOOP_CONTROL)]  # fmt: skip
    master.send(1, p.Command.SET_INPUT_TORQUE, p.encode_set_input_torque(1.0))
    master.cycle()
    assert master.arm.axes[1].torque == 1.0
    master.send(1, p.Command.SET_AXIS_STATE, p.encode_set_axis_state(p.AxisState.IDLE))
    assert master.arm.axes[1].torque == 0.0
    assert master.arm.plant.brakes == (True, False)  # its brake engaged again
    assert beats(master) == []
    master.arm.axes[1].next_heartbeat_s = 0.0
    master.arm.check_watchdogs(time.perf_counter())
    assert beats(master) == [(1, p.AxisState.IDLE)]


def test_closed_loop_needs_torque_control_and_no_error(master: Master) -> None:
    closed = p.encode_set_axis_state(p.AxisState.CLOSED_LOOP_CONTROL)
    master.send(1, p.Command.SET_AXIS_STATE, closed)  # still in position control
    axis = master.arm.axes[1]
    assert not axis.closed_loop
    assert axis.procedure_result == p.ProcedureResult.DISARMED
    master.send(1, p.Command.ESTOP)
    assert axis.error == p.ODriveError.ESTOP_REQUESTED


@pytest.mark.parametrize(
    ("fault", "check"),
    [
        ("dropped-tpdo:2@0.0025", "no answer from 2"),
        ("silent-drive:2@0.0025", "no answer from 2"),
        ("encoder-glitch:2@0.0025", "glitch"),
        ("drive-fault:2@0.0025", "fault"),
        ("lost-sync:2@0.0025", "deaf"),
    ],
)
def test_injected_faults(fault: str, check: str) -> None:
    m = Master(config(f"simulator.inject=['{fault}']"), f"odrive-sim-{uuid4().hex[:8]}")
    m.arm.start()
    try:
        m.closed_loop()
        first = m.cycle()  # arm time 0
        got = m.cycle()  # arm time T: the fault begins
        axis = m.arm.axes[2]
        if check == "no answer from 2":
            assert set(got) == {1}
        elif check == "glitch":
            jump = 100000 / 655360 * GEAR[1] * DIRECTION[1]  # the defaults' counts, in turns
            assert got[2].pos_turns - first[2].pos_turns == pytest.approx(jump, abs=1e-3)
        elif check == "fault":
            assert axis.error == p.ODriveError.DRV_FAULT
            assert not axis.closed_loop
        else:
            m.send(2, p.Command.SET_INPUT_TORQUE, p.encode_set_input_torque(1.0))
            assert axis.input_torque == 0.0  # not heard
            assert set(got) == {1, 2}  # its estimates still are
    finally:
        m.arm.stop()
        m.bus.shutdown()


@pytest.mark.parametrize("where", ["handler", "timer thread"])
def test_a_bug_disarms_every_axis_and_says_so_in_their_heartbeats(
    master: Master, monkeypatch: pytest.MonkeyPatch, where: str
) -> None:
    """A bug in the frame handler or in the timer thread (ArmEndpoint._internal_error): every
    axis IDLE with SYSTEM_LEVEL, no torque, its next heartbeat saying so."""
    master.closed_loop()
    master.send(1, p.Command.SET_INPUT_TORQUE, p.encode_set_input_torque(1.0))
    master.cycle()
    master.received()

    def broken(*args: object) -> None:
        raise RuntimeError("bug")

    if where == "handler":
        monkeypatch.setattr(master.arm, "_answer", broken)
        master.request(1)
    else:
        monkeypatch.setattr(master.arm, "check_watchdogs", broken)
        deadline = time.monotonic() + 5.0
        while master.arm.stats["errors"] == 0 and time.monotonic() < deadline:
            time.sleep(0.005)
        monkeypatch.undo()  # one bug, one reaction
    assert master.arm.stats["errors"] >= 1
    for axis in master.arm.axes.values():
        assert (axis.state, axis.torque) == (p.AxisState.IDLE, 0.0)
        assert axis.error & p.ODriveError.SYSTEM_LEVEL
    beats: dict[int, p.Heartbeat] = {}
    deadline = time.monotonic() + 2.0
    while set(beats) != {1, 2} and time.monotonic() < deadline:
        beats.update({n: p.decode_heartbeat(d) for n, c, d in master.received()
                      if c == p.Command.HEARTBEAT})  # fmt: skip
        time.sleep(0.005)
    assert set(beats) == {1, 2}
    assert all(b.axis_state == p.AxisState.IDLE and b.axis_error & p.ODriveError.SYSTEM_LEVEL
               for b in beats.values())  # fmt: skip


def test_inline_needs_the_in_process_bus() -> None:
    with pytest.raises(ValueError, match="needs the vfc-inproc bus"):
        SimulatedOdriveArm(config(), object(), "lockstep", inline=True)  # type: ignore[arg-type]


def test_firmware_sim_runs_the_odrive_arm_in_its_own_process() -> None:
    """On a bus that reaches this process: both axes' heartbeats arrive here."""
    heartbeats = {p.arbitration_id(node, p.Command.HEARTBEAT) for node in (1, 2)}
    line, _ = firmware_sim_heard(["--config", "arm-odrive", "--lockstep"],
                                 lambda frames: heartbeats <= {i for i, _ in frames})  # fmt: skip
    assert line == "firmware-sim: drives 1, 2 on socketcand vcan0, lockstep clock; Ctrl-C to stop\n"


def test_turns_are_radians_at_the_motor() -> None:
    assert reported_turns(math.pi, 20.0, -1) == -10.0
