"""The stop categories of IEC 60204-1: where the feedback is still trusted the arm is brought to
rest under control, lowered to its rest posture, and only then is the torque turned off
(category 1); where it is not, torque off at once (category 0). Measured on the simulated arm's
own state (its tip's true speed, kept by the plant at every SYNC), which keeps its physics after
the torque goes off: a CICESE joint without a brake falls.

The law alone on the plant, then `vfc-hil run` with the embedded arm, one test per row of the
docs/faults.md's fault table that calls for category 1, and the ways a controlled stop is cut short.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import sys
import uuid
from pathlib import Path
from typing import Any

import can
import pytest

import firmware_sim.node
import vfc_hil.control.controllers
import vfc_hil.runtime.stopping
from tests.conftest import CONFIGS
from tests.faulty_bus import Flood, flooding
from tests.stops import ENABLE, assert_stop_rpdos, rpdos_in
from tests.test_run import run_cli
from tests.test_run_faults import assert_drives_stopped
from vfc_hil.cli.main import main
from vfc_hil.config import load_config
from vfc_hil.config.build import build_field
from vfc_hil.control.model import ArmModel, inv2, mulv2
from vfc_hil.drives.cia402 import codec as p
from vfc_hil.exitcodes import EXIT_BUG, EXIT_FAULT, EXIT_INTERRUPTED
from vfc_hil.plant.rigid_body import plant_from_config
from vfc_hil.runtime.stopping import (
    ControlledStop,
    Phase,
    StopSettings,
    lowering_duration,
    path_timing,
)

pytestmark = pytest.mark.controlled_stop

TARGET_MPS = 0.15  # the bound on the tip's speed in a category 1 stop
TASK_MPS = 0.1  # the paper's speed along the circle
OFF = p.State.SWITCH_ON_DISABLED.value
# A real-time run's rest posture near where it starts (x(0) = (0.636, 0) m): its stop lowers
# the arm for a second, not half a minute.
NEAR_REST = ("--set", "stop.rest_q_deg=[40, 95]")
FLOOD_FROM_S = 5.0  # on the circle by then (settled by 3 s)
STARVED_SWITCH_S = 0.01  # the interpreter's thread switch interval while the loop is starved
NODES = (1, 2)
PERIOD_S = 0.0025  # loop.period_s of configs/arm.yaml
CAN_LOG = "can.log"


def lockstep_run(tmp_path: Path, *args: str, expect: int = 0) -> dict[str, Any]:
    """`vfc-hil run --lockstep` with the embedded arm and its CAN log; summary.json."""
    log = str(tmp_path / CAN_LOG)
    return run_cli(tmp_path, "--lockstep", "--can-log", log, *args, expect=expect)


def assert_torque_off_on_the_wire(tmp_path: Path, s: dict[str, Any]) -> None:
    """From the CAN log: torque went out (the controller's, then the hold law's) until the
    cycle at which summary.json's stop says it went off (`duration_s` after the decision, to
    the cycle that decided a cut short: within two), and none after it: zero torque and
    quick stop, then disable voltage."""
    decided = s["cycles"] if s["stop_cycle"] is None else s["stop_cycle"]
    off = decided + round(s["stop"]["duration_s"] / PERIOD_S)
    rpdos = rpdos_in(can.LogReader(tmp_path / CAN_LOG), NODES)
    assert_stop_rpdos(rpdos, off + 1, len(NODES))
    last_torque = max(sync for sync, _, cw, _ in rpdos if cw == ENABLE)
    assert off - 2 <= last_torque <= off


def arm_config() -> Any:
    return load_config(CONFIGS / "arm.yaml")


def on_the_circle(cfg: Any, theta: float) -> tuple[float, float, float, float]:
    """(q1, q2, qd1, qd2) with the tip at angle `theta` of the paper's circle, moving along it
    at the task's speed (the elbow up, as the run has it)."""
    model = ArmModel(cfg.arm.params)
    field = build_field(cfg)
    x1 = cfg.field.center_m[0] + cfg.field.radius_m * math.cos(theta)
    x2 = cfg.field.center_m[1] + cfg.field.radius_m * math.sin(theta)
    l1, l2 = cfg.arm.params.link_length_m
    c2 = (x1 * x1 + x2 * x2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    q2 = math.acos(c2)
    q1 = math.atan2(x1, -x2) - math.atan2(l2 * math.sin(q2), l1 + l2 * c2)
    v, _ = field.evaluate(x1, x2)
    qd = mulv2(inv2(model.jacobian(q1, q2)), v)
    return q1, q2, qd[0], qd[1]


# --- the law on the plant, no bus ----------------------------------------------------------
@pytest.mark.parametrize("theta_deg", [0, 60, 120, 180, 240, 300])
def test_the_law_brings_the_arm_to_rest_and_lowers_it_from_anywhere_on_the_circle(
    theta_deg: float,
) -> None:
    """The plant (Coulomb friction, the drives' one-period delay) under the law alone, from a
    posture on the circle at the task's speed: the tip never reaches 0.15 m/s, the arm ends at
    rest at the rest posture, within the stop's bound."""
    cfg = arm_config()
    q1, q2, w1, w2 = on_the_circle(cfg, math.radians(theta_deg))
    plant = plant_from_config(cfg)
    plant.state = (q1, q2, w1, w2)
    period = cfg.loop.period_s
    settings = StopSettings.from_config(cfg)
    model = ArmModel(cfg.arm.params)
    law = ControlledStop(model, settings, cfg.plant.encoder_counts_per_rev, period)
    first = law.step(plant.encoder_counts())  # the decision's sample: no velocity yet
    law.begin(first._replace(qd=(w1, w2), xd=mulv2(model.jacobian(q1, q2), (w1, w2))))
    plant.command(first.tau)
    peak = 0.0
    cycles = 0
    while not law.done:
        assert law.overdue() is None, (law.phase, law.elapsed_s)
        plant.advance(period)
        peak = max(peak, plant.tip_speed())
        plant.command(law.step(plant.encoder_counts()).tau)
        cycles += 1
        assert cycles * period <= settings.max_s
    assert peak < TARGET_MPS
    rest = settings.rest_q
    q = plant.state
    assert abs(q[0] - rest[0]) <= settings.arrive_tolerance_rad
    assert abs(q[1] - rest[1]) <= settings.arrive_tolerance_rad
    assert plant.tip_speed() < 0.01


def test_the_lowering_path_keeps_the_tip_and_each_joint_under_their_bounds() -> None:
    """Along the path the reference's own tip speed |J(q_ref) dq_ref/dt| and joint speeds stay
    within stop.lower_tip_speed_mps and stop.lower_joint_speed_rad_s, and reach them (the
    duration is not longer than it needs)."""
    cfg = arm_config()
    s = StopSettings.from_config(cfg)
    model = ArmModel(cfg.arm.params)
    q0 = on_the_circle(cfg, math.radians(100))[:2]
    duration = lowering_duration(model, s, q0)
    d = (s.rest_q[0] - q0[0], s.rest_q[1] - q0[1])
    tip_most = joint_most = 0.0
    n = 2000
    for k in range(n + 1):
        shape, slope = path_timing(k / n)
        q = (q0[0] + shape * d[0], q0[1] + shape * d[1])
        qd = (slope / duration * d[0], slope / duration * d[1])
        tip_most = max(tip_most, math.hypot(*mulv2(model.jacobian(*q), qd)))
        joint_most = max(joint_most, abs(qd[0]), abs(qd[1]))
    tight = max(tip_most / s.lower_tip_speed_mps, joint_most / s.lower_joint_speed_rad_s)
    assert tip_most <= s.lower_tip_speed_mps * 1.001
    assert joint_most <= s.lower_joint_speed_rad_s * 1.001
    assert tight > 0.99
    assert path_timing(0.0) == (0.0, 0.0)
    assert path_timing(1.0) == (1.0, 0.0)


def test_a_phase_past_its_bound_is_overdue() -> None:
    cfg = arm_config()
    s = dataclasses.replace(StopSettings.from_config(cfg), rest_within_s=0.01)
    law = ControlledStop(ArmModel(cfg.arm.params), s, (1024000.0, 655360.0), 0.0025)
    law.step((0.0, 0.0))
    for k in range(1, 6):  # moving: never at rest
        law.step((1000.0 * k, 0.0))
    assert law.phase is Phase.BRAKING
    assert law.overdue() == "the arm did not come to rest within stop.rest_within_s (0.01 s)"


# --- over CAN, the embedded arm: the rows of category 1 ------------------------------------
def assert_controlled(s: dict[str, Any]) -> dict[str, Any]:
    """A category 1 stop that ended at the rest posture, the tip under the target throughout
    (the plant's own speed), the drives switched off and saying so."""
    stop: dict[str, Any] = s["stop"]
    assert (stop["category"], stop["escalated"], stop["phase"]) == (1, None, "done"), stop
    assert stop["true_peak_tip_speed_mps"] < TARGET_MPS
    assert stop["peak_tip_speed_mps"] < TARGET_MPS
    for d in s["drives"].values():
        assert (d["state"], d["answered_stop"]) == (OFF, True)
    return stop


@pytest.mark.parametrize("duration_s", [6.0, 9.2, 12.4, 15.6])
def test_the_end_of_a_run_is_a_controlled_stop_from_anywhere_on_the_circle(
    tmp_path: Path, duration_s: float, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """Lockstep runs that end at four points of a lap (12.6 s): each stop lowers the arm to the
    hanging posture (stop.rest_q_deg (0, 0)), its tip under 0.15 m/s all the way."""
    s = lockstep_run(tmp_path, "--duration", str(duration_s))
    assert s["outcome"] == "completed"
    stop = assert_controlled(s)
    assert_torque_off_on_the_wire(tmp_path, s)
    assert_drives_stopped(arms, None)
    assert stop["why"] == "the run completed: the feedback is trusted"
    assert all(abs(q) <= 3.0 for q in stop["final_q_deg"])  # stop.arrive_tolerance_deg
    assert 1.0 < stop["duration_s"] < 40.0  # on the arm's clock, within stop.max_s


@pytest.mark.parametrize(("config", "off"), [("arm-odrive.yaml", "idle"), ("arm-mit.yaml", "rest")])
def test_every_drive_protocol_stops_under_control(tmp_path: Path, config: str, off: str) -> None:
    """The hold law goes through the protocol's torque commands: ODrive's and MIT's arms are
    lowered alike (MIT's 16-bit positions: at rest is judged by displacement, not by a one-cycle
    Euler velocity that quantises at 0.15 rad/s)."""
    out = tmp_path / "run"
    argv = ["run", "--config", str(CONFIGS / config), "--out", str(out), "--no-figures",
            "--no-telemetry", "--lockstep", "--duration", "8",
            "--set", f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}"]  # fmt: skip
    assert main(argv) == 0
    s = json.loads((out / "summary.json").read_text())
    stop = s["stop"]
    assert (stop["category"], stop["phase"]) == (1, "done"), stop
    assert stop["true_peak_tip_speed_mps"] < TARGET_MPS
    assert all(abs(q) <= 3.0 for q in stop["final_q_deg"])
    assert {d["state"] for d in s["drives"].values()} == {off}


def signal_at(monkeypatch: pytest.MonkeyPatch, run_cycles: int, stop_cycles: int | None) -> None:
    """SIGINT to this process at the controller's `run_cycles`-th step and, if given, again at
    the controlled stop's `stop_cycles`-th: inside the run, where the service notes it."""
    steps = {"run": 0, "stop": 0}
    controller_step = vfc_hil.control.controllers.InverseDynamicsVFC.step
    hold_step = vfc_hil.runtime.stopping.ControlledStop.step

    def counted(kind: str, at: int | None, original: Any) -> Any:
        def step(self: Any, *args: Any, **kwargs: Any) -> Any:
            steps[kind] += 1
            if steps[kind] == at:
                os.kill(os.getpid(), signal.SIGINT)
            return original(self, *args, **kwargs)

        return step

    monkeypatch.setattr(vfc_hil.control.controllers.InverseDynamicsVFC, "step",
                        counted("run", run_cycles, controller_step))  # fmt: skip
    monkeypatch.setattr(vfc_hil.runtime.stopping.ControlledStop, "step",
                        counted("stop", stop_cycles, hold_step))  # fmt: skip


def test_ctrl_c_is_a_controlled_stop(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    signal_at(monkeypatch, 3000, None)  # 7.5 s in: on the circle
    s = lockstep_run(tmp_path, "--duration", "20", expect=EXIT_INTERRUPTED)
    assert (s["outcome"], s["stop_reason"]) == ("interrupted", "interrupted")
    assert abs(s["stop_cycle"] - 3000) <= 1
    assert assert_controlled(s)["why"] == "the feedback is still trusted"
    assert_torque_off_on_the_wire(tmp_path, s)
    assert_drives_stopped(arms, None)


def test_a_second_ctrl_c_cuts_the_controlled_stop_short(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """Category 0 at once: the drives are off within the cycle the second signal came in."""
    signal_at(monkeypatch, 3000, 400)  # a second one a second into the controlled stop
    s = lockstep_run(tmp_path, "--duration", "20", expect=EXIT_INTERRUPTED)
    assert (s["outcome"], s["stop_reason"]) == ("interrupted", "interrupted")
    assert_torque_off_on_the_wire(tmp_path, s)
    assert_drives_stopped(arms, None)
    stop = s["stop"]
    assert stop["category"] == 0
    assert stop["escalated"].startswith("a second Ctrl-C (controlled stop ")
    assert 1.0 <= stop["duration_s"] <= 1.01  # 400 cycles of the stop, and the one it came in
    for d in s["drives"].values():
        assert (d["state"], d["answered_stop"]) == (OFF, True)


def test_a_bug_in_the_controlled_stop_is_torque_off_at_once(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    arms: list[firmware_sim.node.SimulatedArm],
) -> None:
    """The hold law raises in its 200th cycle: category 0 there and then (no torque after it
    on the wire), the drives switched off, then the bug's traceback and exit 70."""
    hold_step = vfc_hil.runtime.stopping.ControlledStop.step
    calls = [0]

    def buggy(self: ControlledStop, *args: Any, **kwargs: Any) -> Any:
        calls[0] += 1
        if calls[0] == 200:
            raise RuntimeError("a bug in the hold law")
        return hold_step(self, *args, **kwargs)

    monkeypatch.setattr(vfc_hil.runtime.stopping.ControlledStop, "step", buggy)
    s = lockstep_run(tmp_path, "--duration", "8", expect=EXIT_BUG)
    assert s["outcome"] == "error"
    assert s["stop_reason"] == "internal error: RuntimeError: a bug in the hold law"
    stop = s["stop"]
    assert stop["category"] == 0
    assert stop["escalated"].startswith("internal error: RuntimeError: a bug in the hold law")
    assert stop["duration_s"] == pytest.approx(200 * PERIOD_S)  # its 200th cycle sent none
    assert_torque_off_on_the_wire(tmp_path, s)
    assert_drives_stopped(arms, None)
    assert "Traceback" in capsys.readouterr().err


def test_a_limit_breached_by_a_plausible_sample_is_a_controlled_stop(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """Joint 1's upper limit inside the circle's range of q1 (42 to 102 deg; the contour check
    leaves joint 1 to the loop): the arm reaches it on the circle, at the task's speed, and is
    brought to rest, then lowered to the hanging posture inside its limits."""
    limits = "limits.joint_deg=[[-170, 95], [-170, 170]]"
    s = lockstep_run(tmp_path, "--duration", "20", "--set", limits, expect=EXIT_FAULT)
    assert s["stop_reason"].startswith("joint 1 at 95.0 deg, outside its limits"), s["stop_reason"]
    assert s["stop_t_s"] > 3.0  # on the circle
    assert_controlled(s)
    assert_torque_off_on_the_wire(tmp_path, s)
    assert_drives_stopped(arms, None)


def test_a_controlled_stop_past_its_bound_is_category_0(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    s = lockstep_run(tmp_path, "--duration", "8", "--set", "stop.rest_within_s=0.01",
                     expect=EXIT_FAULT)  # fmt: skip
    assert_torque_off_on_the_wire(tmp_path, s)
    assert_drives_stopped(arms, None)
    assert s["outcome"] == "stopped"  # the run completed; its stop did not
    assert s["stop_reason"] == "the arm did not come to rest within stop.rest_within_s (0.01 s)"
    stop = s["stop"]
    assert stop["category"] == 0
    assert stop["escalated"].startswith(s["stop_reason"] + " (controlled stop braking, ")


# --- category 0 rows: torque off at once ---------------------------------------------------
@pytest.mark.parametrize(
    ("inject", "reason"),
    [
        ("silent-drive:1@7.5", ("no TPDO from drive 1 at cycle", "drive 1: heartbeat lost")),
        ("drive-fault@7.5", ("drive 1: EMCY", "drive 2: EMCY")),  # both: nothing holds the arm
    ],
)
def test_feedback_that_cannot_be_trusted_is_torque_off_at_once(
    tmp_path: Path, inject: str, reason: tuple[str, ...]
) -> None:
    s = lockstep_run(tmp_path, "--duration", "10", "--inject", inject, expect=EXIT_FAULT)
    assert_torque_off_on_the_wire(tmp_path, s)
    assert s["stop_reason"].startswith(reason), s["stop_reason"]
    stop = s["stop"]
    if inject.startswith("silent"):
        assert (stop["category"], stop["phase"], stop["duration_s"]) == (0, None, 0.0)
        assert stop["why"] == "the feedback, the drives or the bus cannot be trusted"
    else:  # the first EMCY began a controlled stop; the second one, in its first cycle, ended it
        assert stop["category"] == 0
        assert stop["duration_s"] <= 0.0025  # loop.period_s
        assert stop["escalated"].startswith("drive ")


def test_a_fault_of_one_drive_is_a_controlled_stop_of_the_other(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """Drive 2's own fault (EMCY 0x5000) on the circle, joint 2 braked as its drive faults
    (simulator.brakes): drive 1 brings the arm to rest and lowers joint 1 to hanging under
    control, on drive 2's positions still; joint 2 stays where its brake holds it."""
    s = lockstep_run(tmp_path, "--duration", "10", "--inject", "drive-fault:2@7.5",
                     "--set", "simulator.brakes=[false, true]", expect=EXIT_FAULT)  # fmt: skip
    assert_torque_off_on_the_wire(tmp_path, s)
    assert_drives_stopped(arms, 2)
    assert s["stop_reason"] == "drive 2: EMCY 0x5000 (error register 0x01)"
    stop = s["stop"]
    assert (stop["category"], stop["escalated"], stop["phase"]) == (1, None, "done"), stop
    assert stop["why"].startswith("a drive's own fault")
    assert stop["true_peak_tip_speed_mps"] < TARGET_MPS
    q1, q2 = stop["final_q_deg"]
    assert abs(q1) <= 3.0
    assert 60.0 < q2 < 150.0  # the elbow where its brake caught it, on the circle
    drives = s["drives"]
    assert (drives["1"]["state"], drives["1"]["answered_stop"]) == (OFF, True)
    assert (drives["2"]["state"], drives["2"]["answered_stop"]) == (p.State.FAULT.value, True)


def test_an_emcy_of_a_sensor_leaves_no_feedback_to_stop_with() -> None:
    """The drive's own fault is category 1 for the others; a sensor's (0x73xx, an encoder)
    makes its positions unsound: category 0. Exact EMCY bytes, through the protocol."""
    import can

    from vfc_hil.drives.base import Verdict
    from vfc_hil.drives.cia402.cyclic import ECHO, Cia402Cyclic
    from vfc_hil.drives.cia402.pdo import SIMULATED_DRIVE_LAYOUT

    pr = Cia402Cyclic([1, 2], [50.0, 5.0], 100, 0.05, None, SIMULATED_DRIVE_LAYOUT, ECHO)
    device = can.Message(arbitration_id=0x82, data=bytes.fromhex("0050010000000000"),
                         is_extended_id=False)  # fmt: skip
    sensor = can.Message(arbitration_id=0x81, data=bytes.fromhex("0573810000000000"),
                         is_extended_id=False)  # fmt: skip
    fault = pr.other_frame(device)
    assert (fault.verdict, fault.joint) == (Verdict.FAULT, 1)
    assert fault.reason == "drive 2: EMCY 0x5000 (error register 0x01)"
    stop = pr.other_frame(sensor)
    assert stop.verdict is Verdict.STOP
    assert stop.reason == "drive 1: EMCY 0x7305 (error register 0x81)"


def test_a_configuration_without_the_controlled_stop_is_category_0(tmp_path: Path) -> None:
    s = run_cli(tmp_path, "--lockstep", "--duration", "2", "--set", "stop.controlled=false")
    assert (s["stop"]["category"], s["stop"]["why"]) == (0, "stop.controlled is false")


# --- real time: a starved loop, a remote stop ---------------------------------------------
def test_a_starved_loop_stops_before_the_tip_runs_away(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """A thread of the service's process floods the bus as fast as it can once the arm is on
    the circle: the loop gets a fraction of its cycles (the GIL), every gap under
    loop.max_gap_s. The miss rate over loop.miss_window_s stops it, under control, before the
    tip reaches twice the task's speed."""
    channel = f"vfc-starve-{uuid.uuid4().hex[:8]}"
    # Bursts of frames with a pause between, the GIL handed over every 10 ms rather than 5: a
    # fraction of the cycles left to the loop, as a busy thread of the probe did, on an
    # idle machine as on a loaded one (at 5 ms an idle one left the loop nearly all); longer
    # bursts pass loop.max_gap_s, a category 0 stop.
    flood = Flood(after_s=FLOOD_FROM_S, for_s=3.0, burst=500, pause_s=0.003, most=2_000_000)
    switch = sys.getswitchinterval()
    sys.setswitchinterval(STARVED_SWITCH_S)
    try:
        with flooding(channel, flood, lambda k: (0x7F0, b"\x55")):
            # loop.max_gap_s 0.3 s: a host loaded by other work puts a gap of the flood's past
            # the suite's 0.1 s, a category 0 stop that is not this test's.
            s = run_cli(tmp_path, "--duration", "8", "--set", f"bus.channel={channel}",
                        "--set", "loop.max_miss_fraction=0.25", "--set", "loop.max_gap_s=0.3",
                        *NEAR_REST, expect=EXIT_FAULT)  # fmt: skip
    finally:
        sys.setswitchinterval(switch)
    assert s["stop_reason"].startswith("the loop missed "), s["stop_reason"]
    stop = s["stop"]
    assert s["stop_t_s"] < FLOOD_FROM_S + 1.0  # start-up's time counts towards the sleep
    assert stop["category"] == 1, stop
    assert stop["true_peak_tip_speed_mps"] < 2 * TASK_MPS, stop
    assert_drives_stopped(arms, None)


def test_a_remote_stop_is_a_controlled_stop(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm]
) -> None:
    """Real time with telemetry: `vfc-hil stop` from a subscriber; the arm is lowered to a rest
    posture near its start (a short stop), the tip under 0.15 m/s."""
    from tests.test_run_events import remote_stopper, run_argv
    from tests.test_run_telemetry import WAIT_S, Subscriber
    from tests.test_telemetry import free_port
    from vfc_hil.telemetry.session import Keys, close_quietly

    port = free_port()
    arm = f"arm-{uuid.uuid4().hex[:6]}"
    listen = f"zenoh.listen=['tcp/127.0.0.1:{port}']"
    subs: list[Subscriber] = []
    stopped: list[int] = []
    stopper = remote_stopper(port, Keys("vfc", arm), "bench says stop", subs, stopped, 0.5)
    out = tmp_path / "run"
    try:
        code = main(run_argv(out, "--duration", "10", "--set", listen, "--set", f"arm.name={arm}",
                             *NEAR_REST))  # fmt: skip
    finally:
        stopper.join(WAIT_S)
        for sub in subs:
            close_quietly(sub.session)
    assert (code, stopped) == (EXIT_FAULT, [0])
    s = json.loads((out / "summary.json").read_text())
    assert s["stop_reason"] == "remote stop (bench says stop)"
    assert_controlled(s)
    assert_drives_stopped(arms, None)


# --- checked before motion -------------------------------------------------------------------
@pytest.mark.parametrize(
    ("overrides", "key", "message"),
    [
        (["stop.rest_q_deg=[0, 175]"], "stop.rest_q_deg",
         "q = (0, 175) deg is outside limits.joint_deg: joint 2 -170 to 170 deg"),
        (["stop.rest_q_deg=[90, 0]", "limits.torque_nm=[30, 15]"], "limits.torque_nm",
         "holding the arm at q = (90, 0) deg takes 40.29 N m at joint 1, beyond "
         "limits.torque_nm (30 N m): choose a posture where gravity needs little"),
        (["stop.lower_joint_speed_rad_s=7"], "stop.lower_joint_speed_rad_s",
         "(7 rad/s) must be below limits.joint_speed_rad_s (6.28 rad/s), which the lowering is "
         "checked against"),
        (["stop.max_s=10"], "stop.max_s", "a controlled stop from the start posture, q = (45, "
         "90) deg, may take 20.67 s (to rest within stop.rest_within_s, lowered to "
         "stop.rest_q_deg at stop.lower_tip_speed_mps, settled within stop.settle_within_s), "
         "longer than stop.max_s (10 s)"),
    ],
)  # fmt: skip
def test_the_stop_is_checked_before_motion(overrides: list[str], key: str, message: str) -> None:
    from vfc_hil.config import ConfigError
    from vfc_hil.runtime.precheck import check_before_motion

    cfg = load_config(CONFIGS / "arm.yaml", overrides)
    with pytest.raises(ConfigError) as refused:
        check_before_motion(cfg)
    assert str(refused.value) == f"--set: {key}: {message}"
