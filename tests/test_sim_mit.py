"""The simulated MIT actuators on a virtual bus, driven by hand with raw frames.

What they do is Ben Katz's motorcontrol firmware (github.com/bgkatz/motorcontrol): a reply to
every frame, packed before the frame is acted on (Core/Src/stm32f4xx_it.c), exit motor mode
zeroing the commands (fsm.c fsm_exit_state, foc.c zero_commands), set zero only at rest (fsm.c
update_fsm), the CAN timeout zeroing the commands in motor mode, reset by commands only (fsm.c
MOTOR_MODE, stm32f4xx_it.c). Inline delivery: every frame is handled before its send returns.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from uuid import uuid4

import can
import pytest

from firmware_sim.mit_node import SimulatedMitArm
from tests.socketcand import firmware_sim_heard
from vfc_hil.config import Config, load_config
from vfc_hil.drives.frames import frame
from vfc_hil.drives.gearing import joint_torque
from vfc_hil.drives.mit import codec as p
from vfc_hil.drives.mit.actuator import reported_position
from vfc_hil.drives.mit.settings import settings_of as mit_settings
from vfc_hil.plant.rigid_body import plant_from_config

GEAR = (1.0, 2.0)
DIRECTION = (1, -1)
PERIOD = 0.0025
ENTER, EXIT, ZERO = p.ENTER_MOTOR_MODE, p.EXIT_MOTOR_MODE, p.SET_ZERO


class Master:
    """The master's side: raw frames out, every reply since the last look in."""

    def __init__(self, cfg: Config, channel: str) -> None:
        self.cfg = cfg
        self.ranges = mit_settings(cfg).joint_ranges()
        self.bus = can.Bus(interface="vfc-inproc", channel=channel)
        self.arm = SimulatedMitArm(cfg, can.Bus(interface="vfc-inproc", channel=channel),
                                   "lockstep", inline=True)  # fmt: skip

    def send(self, node: int, data: bytes) -> None:
        self.bus.send(frame(node, data))

    def torque(self, node: int, t_nm: float) -> None:
        self.send(node, p.torque_command(t_nm, self.ranges[node - 1]))

    def replies(self) -> dict[int, p.Reply]:
        out = {}
        while (msg := self.bus.recv(0.0)) is not None:
            assert msg.arbitration_id == p.MASTER_ID
            node = p.reply_motor_id(msg.data)
            out[node] = p.decode_reply(msg.data, self.ranges[node - 1])  # its last
        return out

    def both(self, data: bytes) -> dict[int, p.Reply]:
        self.send(1, data)
        self.send(2, data)
        return self.replies()


def config(*overrides: str) -> Config:
    return load_config(None, ["drives.protocol=mit", "mit.preset=[ak10_9, ak80_9]",
                              "limits.torque_nm=[65, 15]", f"mit.gear_ratio=[{GEAR[0]}, "
                              f"{GEAR[1]}]", f"mit.direction=[{DIRECTION[0]}, {DIRECTION[1]}]",
                              "limits.joint_deg=[[-170, 170], [-170, 170]]",
                              "loop.clock=lockstep", *overrides])  # fmt: skip


@pytest.fixture
def master() -> Iterator[Master]:
    m = Master(config(), f"mit-sim-{uuid4().hex[:8]}")
    m.arm.start()
    try:
        yield m
    finally:
        m.arm.stop()
        m.bus.shutdown()


def expected_position(m: Master, q: tuple[float, ...], joint: int) -> float:
    return reported_position(q[joint], GEAR[joint], DIRECTION[joint], m.ranges[joint])


def test_every_frame_is_answered_at_rest_and_nothing_advances(master: Master) -> None:
    plant = plant_from_config(master.cfg)
    for data in (EXIT, EXIT, p.torque_command(1.0, master.ranges[0]), bytes(3)):
        got = master.both(data)
        assert set(got) == {1, 2}
        for j, node in enumerate((1, 2)):
            assert got[node].p == expected_position(master, plant.state, j)
            assert got[node].t == p.quantise_torque(0.0, master.ranges[j])  # none produced
    assert master.arm.arm_time_s is None
    assert not any(a.motor_mode for a in master.arm.actuators.values())


def test_lockstep_advances_one_period_per_cycle_and_a_command_acts_until_the_next(
    master: Master,
) -> None:
    """As the offline plant with its one-period actuation delay: the commands that start cycle
    k + 1 carry cycle k's torque and drive the plant over [k + 1, k + 2]; each reply reports the
    state from before its command."""
    master.both(EXIT)
    master.both(ENTER)
    assert all(a.motor_mode and a.torque == 0.0 for a in master.arm.actuators.values())
    reference = plant_from_config(master.cfg)  # actuation_delay_cycles: 1, as simulate uses it
    actuator = (20.0, -1.5)
    got = master.both(ENTER)  # cycle 0: the enter frame again, a poll
    assert master.arm.arm_time_s == 0.0
    for k in range(1, 5):
        reference.command(
            (joint_torque(p.quantise_torque(actuator[0], master.ranges[0]), GEAR[0], 1),
             joint_torque(p.quantise_torque(actuator[1], master.ranges[1]), GEAR[1], -1))
        )  # fmt: skip
        reference.advance(PERIOD)
        master.torque(1, actuator[0])
        master.torque(2, actuator[1])
        got = master.replies()
        assert master.arm.arm_time_s == pytest.approx(k * PERIOD)
        for j, node in enumerate((1, 2)):
            assert got[node].p == expected_position(master, reference.state, j)
            # The torque before this command: none in cycle 1, then the command's.
            before = 0.0 if k == 1 else p.quantise_torque(actuator[j], master.ranges[j])
            assert got[node].t == p.quantise_torque(before, master.ranges[j])
    assert master.arm.actuators[1].torque == p.quantise_torque(20.0, master.ranges[0])


def test_exit_zeroes_the_commands_and_a_command_kept_at_rest_acts_on_entering(
    master: Master,
) -> None:
    a = master.arm.actuators[1]
    master.torque(1, 5.0)  # at rest: kept, not produced ([KATZ] unpacks in every mode)
    assert (a.motor_mode, a.torque) == (False, 0.0)
    master.send(1, ENTER)
    assert a.torque == p.quantise_torque(5.0, master.ranges[0])
    master.send(1, ENTER)  # in motor mode: changes nothing
    assert a.motor_mode
    assert a.torque == p.quantise_torque(5.0, master.ranges[0])
    master.send(1, EXIT)
    assert (a.motor_mode, a.command, a.torque) == (False, None, 0.0)
    master.send(1, ENTER)
    assert a.torque == 0.0  # exactly: the exit zeroed the commands
    master.replies()


def test_the_torque_saturates_at_the_range(master: Master) -> None:
    master.send(2, ENTER)
    # kp at its maximum, p_des far off: 500 N m/rad * 2 rad would be far beyond +-18 N m.
    master.send(2, p.encode_command(2.0, 0.0, 500.0, 0.0, 0.0, master.ranges[1]))
    assert master.arm.actuators[2].torque == 18.0
    master.replies()


def test_set_zero_at_rest_makes_the_present_position_zero_and_is_ignored_in_motor_mode(
    master: Master,
) -> None:
    before = master.both(EXIT)
    assert before[1].p != 0.0
    master.send(1, ZERO)
    master.replies()
    after = master.both(EXIT)
    assert abs(after[1].p) <= master.ranges[0].position_resolution
    assert after[2].p == before[2].p
    master.send(2, ENTER)
    master.send(2, ZERO)
    assert master.both(ENTER)[2].p == before[2].p


def test_the_can_timeout_zeroes_the_commands_in_motor_mode_and_only_commands_feed_it(
    master: Master,
) -> None:
    master.both(ENTER)
    master.torque(1, 10.0)
    master.torque(2, 1.0)
    a1, a2 = master.arm.actuators[1], master.arm.actuators[2]
    assert a1.fed_s is not None
    assert a2.fed_s is not None
    master.send(2, ENTER)  # a special frame does not reset it
    master.arm.check_timeouts(a1.fed_s + master.arm.can_timeout_s / 2)
    assert a1.torque != 0.0
    master.arm.check_timeouts(a2.fed_s + master.arm.can_timeout_s + 0.001)
    assert (a2.motor_mode, a2.command, a2.torque) == (True, None, 0.0)  # still in motor mode
    assert master.arm.stats["watchdog_expired"] >= 1
    master.replies()


def test_the_lockstep_can_timeout_allows_the_waits_the_service_may_make() -> None:
    cfg = config("loop.lockstep_timeout_s=0.5", "loop.max_missed_cycles=3")
    arm = SimulatedMitArm(cfg, can.Bus(interface="vfc-inproc", channel=str(uuid4())), "lockstep")
    assert arm.can_timeout_s == pytest.approx(0.1 + 4 * 0.5)
    arm.stop()
    real = SimulatedMitArm(cfg, can.Bus(interface="vfc-inproc", channel=str(uuid4())), "realtime")
    assert real.can_timeout_s == 0.1
    real.stop()


@pytest.mark.parametrize(
    "fault", ["dropped-tpdo", "silent-drive", "encoder-glitch", "drive-fault", "lost-sync"]
)
def test_injected_faults(fault: str) -> None:
    m = Master(config(f"simulator.inject=['{fault}:2@0.005']"), f"mit-sim-{uuid4().hex[:8]}")
    m.arm.start()
    try:
        m.both(ENTER)
        first = m.both(ENTER)  # cycle 0: arm time 0
        m.torque(1, 10.0)
        m.torque(2, 1.0)  # cycle 1: arm time T
        m.replies()
        m.torque(1, 10.0)
        m.torque(2, 1.0)  # cycle 2: arm time 2 T, the fault begins
        got = m.replies()
        a = m.arm.actuators[2]
        if fault == "dropped-tpdo":
            assert set(got) == {1}
            assert set(m.both(EXIT)) == {1, 2}  # special frames are still answered
        elif fault == "silent-drive":
            assert set(got) == {1}
            assert set(m.both(EXIT)) == {1}
            assert not a.motor_mode  # it still hears
        elif fault == "encoder-glitch":
            # The defaults' 100000 of 655360 counts, a joint angle, at the actuator.
            jump = 2 * 3.141592653589793 * 100000 / 655360 * GEAR[1] * DIRECTION[1]
            assert got[2].p - first[2].p == pytest.approx(jump, abs=1e-2)
        elif fault == "drive-fault":
            assert (a.motor_mode, a.torque) == (False, 0.0)
            assert got[2].t == p.quantise_torque(0.0, m.ranges[1])  # its reply says so
        else:
            assert set(got) == {1}
            m.torque(2, -3.0)
            assert a.command is not None
            assert a.command.t_ff != -3.0
            assert m.replies() == {}
    finally:
        m.arm.stop()
        m.bus.shutdown()


def test_inline_needs_the_in_process_bus() -> None:
    with pytest.raises(ValueError, match="needs the vfc-inproc bus"):
        SimulatedMitArm(config(), object(), "lockstep", inline=True)  # type: ignore[arg-type]


def test_a_bug_in_the_handler_rests_the_actuators(
    master: Master, monkeypatch: pytest.MonkeyPatch
) -> None:
    master.both(ENTER)

    def broken(*args: object) -> None:
        raise RuntimeError("bug")

    monkeypatch.setattr(master.arm, "_reply", broken)
    master.send(1, ENTER)
    assert not any(a.motor_mode for a in master.arm.actuators.values())
    assert master.arm.stats["errors"] == 1


def test_a_bug_in_the_timer_thread_rests_the_actuators(
    master: Master, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The CAN-timeout thread's bug (ArmEndpoint._internal_error) rests every actuator too."""
    master.both(ENTER)

    def broken(*args: object) -> None:
        raise RuntimeError("bug")

    monkeypatch.setattr(master.arm, "check_timeouts", broken)
    deadline = time.monotonic() + 5.0
    while master.arm.stats["errors"] == 0 and time.monotonic() < deadline:
        time.sleep(0.005)
    monkeypatch.undo()
    assert master.arm.stats["errors"] >= 1
    assert {(a.motor_mode, a.torque) for a in master.arm.actuators.values()} == {(False, 0.0)}


def test_firmware_sim_runs_the_mit_arm_in_its_own_process() -> None:
    """On a bus that reaches this process; MIT actuators speak only when spoken to: nothing."""
    line, frames = firmware_sim_heard(["--config", "arm-mit", "--lockstep"], lambda f: True)
    assert line == "firmware-sim: drives 1, 2 on socketcand vcan0, lockstep clock; Ctrl-C to stop\n"
    assert frames == []
