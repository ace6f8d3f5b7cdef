"""The simulated arm as two MIT mini-cheetah actuators on the bus, one plant.

The endpoint apart from the plant, as `firmware_sim.node` is for CiA 402 and
`firmware_sim.odrive_node` for ODrive, with the same plant (`vfc_hil.plant.rigid_body`) and the same
injected faults where they apply. What each actuator does is Ben Katz's motorcontrol firmware
([KATZ], github.com/bgkatz/motorcontrol, Core/Src/stm32f4xx_it.c, fsm.c, foc.c):

- it answers every frame addressed to it, special frames included, with one reply on the
  master's id, packed before it acts on the frame: the state from before the frame
  (`vfc_hil.drives.mit.actuator` packs the position);
- enter motor mode (FC) from rest: motor mode, producing what its commands say (zero after an
  exit; in motor mode the frame changes nothing); exit motor mode (FD): rest, its commands
  zeroed (fsm.c fsm_exit_state, zero_commands); set zero (FE) in rest: the present position
  becomes 0 (ignored in motor mode, as update_fsm does);
- a command is kept in any mode (unpack_cmd) and, in motor mode, produced at once: tau = kp
  (p_des - p) + kd (v_des - v) + t_ff, saturated at the torque range, evaluated once a command
  (the service sends kp = kd = 0: tau = t_ff) and held;
- its CAN timeout (fsm.c: in motor mode, `controller.timeout > CAN_TIMEOUT` zeroes the commands;
  only a command resets it, not a special frame): no command for `mit.can_timeout_s` in motor
  mode -> commands zero, no torque, still in motor mode.

Cycles. A frame to the first joint's actuator starts a cycle: the plant advances by the time
since the previous one (exactly `loop.period_s` with the `lockstep` clock), and the replies
report the plant there; the commands that start the cycle then act until the next start (the one
period of actuation delay `plant.actuation_delay_cycles: 1` gives the offline loop).

Holding. An actuator has no brake. While it is at rest its joint is held, as by the rest or
stop the arm lies on before start-up; from the instant it enters motor mode the joint moves
under what it produces (zero until its first command). In real time the plant advances between
cycle starts at each frame that changes what it is driven by (`ArmClock.interim`), so that an
arm enabled with too little torque falls before the first cycle. In lockstep the arm's time
moves by cycles only: the first cycle start of a motor-mode phase advances nothing, so that its
replies report the state at t = 0; nor do frames while no actuator is in motor mode (start-up's
posture poll). The arm's own time, the faults' time base,
is `firmware_sim.arm_clock`'s: 0 at the first cycle start, k * T at the k-th in lockstep.

Faults (`simulator.inject`): silent-drive (sends nothing more, still hears the bus and acts on
it), dropped-tpdo (its replies to commands, the cyclic feedback, are not sent; those to special
frames still are), delayed-tpdo (replies leave `simulator.tpdo_delay_s` after the frame),
encoder-glitch (the position jumps by `simulator.encoder_glitch_counts` of
`plant.encoder_counts_per_rev`, the same joint angle as the CiA 402 arm's), drive-fault (it
leaves motor mode: no torque, its replies go on and report it), lost-sync (it hears nothing
more: no reply, no command, and its CAN timeout zeroes its torque).

Delivery: frames are handled on the thread that sent them, on the project's in-process bus
(`vfc_hil.drives.inproc`) with `inline=True`, else on a python-can Notifier's thread; the CAN
timeout and delayed replies on a thread of their own; one lock guards the actuators and the plant.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Final

import can

from firmware_sim.endpoint import ArmEndpoint, Frames
from firmware_sim.faults import INJECTED_STAT
from vfc_hil.config import Clock, Config
from vfc_hil.config.injection import FaultKind
from vfc_hil.drives.gearing import joint_torque
from vfc_hil.drives.mit import codec as p
from vfc_hil.drives.mit.actuator import actuator_angle
from vfc_hil.drives.mit.settings import settings_of as mit_settings

log = logging.getLogger(__name__)

TWO_PI: Final = 2.0 * math.pi


@dataclasses.dataclass
class SimActuator:
    """One MIT actuator: its mode, its commands, what it produces."""

    node_id: int
    joint: int
    ranges: p.Ranges
    motor_mode: bool = False
    command: p.Command | None = None  # the last command kept (None: zeroed)
    torque: float = 0.0  # actuator N m it produces until the next command or state change
    fed_s: float | None = None  # when its CAN timeout was last reset (perf_counter)
    faults: frozenset[FaultKind] = frozenset()
    offset_rad: float = 0.0  # encoder glitches
    zero_rad: float = 0.0  # set zero: the angle that reads 0

    def produce(self, p_rad: float, v_rad_s: float) -> None:
        """The torque its commands give at this position and velocity, saturated (none out of
        motor mode)."""
        c = self.command
        if not self.motor_mode or c is None:
            self.torque = 0.0
            return
        tau = c.kp * (c.p - p_rad) + c.kd * (c.v - v_rad_s) + c.t_ff
        self.torque = min(max(tau, self.ranges.t_min), self.ranges.t_max)

    def rest(self) -> None:
        """Exit motor mode (or a fault): no torque, commands zeroed."""
        self.motor_mode = False
        self.command = None
        self.torque = 0.0


class SimulatedMitArm(ArmEndpoint):
    """The two MIT actuators of one simulated arm on `bus` (see the module's docstring)."""

    _thread_name = "firmware-sim mit"
    _on_bug = "the actuators rest"

    def __init__(self, cfg: Config, bus: can.BusABC, clock: Clock, *, inline: bool = False) -> None:
        super().__init__(cfg, bus, clock, {"frames": 0}, inline=inline)
        m = mit_settings(cfg)
        self._gear = m.gear_ratio
        self._direction = m.direction
        self.can_timeout_s = self._with_service_pauses(m.can_timeout_s)
        ranges = m.joint_ranges()
        self.actuators = {
            n: SimActuator(n, j, ranges[j]) for j, n in enumerate(cfg.drives.node_ids)
        }
        self.plant.set_brakes((True, True))  # at rest: held (see the module's docstring)

    # --- frames ------------------------------------------------------------------------------
    def _on_frame(self, msg: can.Message) -> None:
        """One frame from the bus; nothing raises into the sender (a bug rests the actuators)."""
        if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
            return
        actuator = self.actuators.get(msg.arbitration_id)
        if actuator is None:
            return
        self._handled(msg, lambda: self._handle(actuator, msg))

    def _handle(self, a: SimActuator, msg: can.Message) -> Frames:
        """Its reply, on the master's id (the motor id in byte 0), unless a fault holds it."""
        if FaultKind.LOST_SYNC in a.faults:
            return []  # it hears nothing
        self.stats["frames"] += 1
        if a.node_id == self._first:
            self._cycle_start(msg.timestamp)
        if FaultKind.LOST_SYNC in a.faults:  # it began at this cycle start
            return []
        reply = self._reply(a)  # the state before the frame ([KATZ] packs it first)
        self.plant.advance(self.arm_clock.interim(msg.timestamp))  # real time: to this frame
        data = bytes(msg.data)
        special: p.Special | None = None
        command: p.Command | None = None
        if len(data) == p.COMMAND_LENGTH:
            special = p.decode_special(data)
            if special is None:
                command = p.decode_command(data, a.ranges)
        else:
            self.stats["ignored"] += 1
        if special is p.Special.ENTER_MOTOR_MODE:
            a.motor_mode = True
        elif special is p.Special.EXIT_MOTOR_MODE:
            a.rest()
        elif special is p.Special.SET_ZERO and not a.motor_mode:
            a.zero_rad = self._angle(a) + a.zero_rad
        elif command is not None:
            a.command = command
            a.fed_s = time.perf_counter()
        q = self.plant.state
        g, d = self._gear[a.joint], self._direction[a.joint]
        a.produce(self._angle(a), d * q[2 + a.joint] * g)
        self._command_plant()
        if command is not None and FaultKind.DROPPED_TPDO in a.faults:
            return []
        if FaultKind.DELAYED_TPDO in a.faults:
            due = time.perf_counter() + self._cfg.simulator.tpdo_delay_s
            self._send_later(due, [(p.MASTER_ID, reply)])
            return []
        return [(p.MASTER_ID, reply)]

    def _angle(self, a: SimActuator) -> float:
        """The position it reports now, rad (before the wrap of the reply)."""
        q = self.plant.state[a.joint]
        angle = actuator_angle(q, self._gear[a.joint], self._direction[a.joint])
        return angle + a.offset_rad - a.zero_rad

    def _reply(self, a: SimActuator) -> bytes:
        q = self.plant.state
        g, d = self._gear[a.joint], self._direction[a.joint]
        return p.encode_reply(a.node_id, self._angle(a), d * q[2 + a.joint] * g, a.torque,
                              a.ranges)  # fmt: skip

    def _command_plant(self) -> None:
        """The plant under what the actuators produce, each joint held while its actuator rests."""
        a1, a2 = self.actuators.values()
        self.plant.set_brakes((not a1.motor_mode, not a2.motor_mode))
        t1, t2 = (joint_torque(a.torque, self._gear[a.joint], self._direction[a.joint])
                  for a in (a1, a2))  # fmt: skip
        self.plant.command((t1, t2))

    def _cycle_start(self, timestamp: float) -> None:
        """Advance the plant under the torques held since the last cycle start, and bring the
        faults to the arm's time (see the module's docstring)."""
        self.stats["cycle_starts"] += 1
        actuators = list(self.actuators.values())
        if not any(a.motor_mode for a in actuators):
            self.arm_clock.hold()  # held until a motor-mode phase begins
            return
        dt = self.arm_clock.step(timestamp)
        self.plant.advance(dt)
        self.plant.note_tip(timestamp)
        self._advance_faults(actuators, dt)
        if self.truth is not None:
            self.truth.record(self.arm_clock.steps, self.plant.state)

    def _advance_faults(self, actuators: list[SimActuator], dt: float) -> None:
        before, now = self.arm_clock.advance(dt)
        sim = self._cfg.simulator
        for activation in self._schedule.activations(before, now):
            a = self.actuators[activation.node_id]
            kind = activation.spec.kind
            self.stats[INJECTED_STAT[kind]] += 1
            log.info("actuator %d: injected fault %s begins at arm time %.6f s: '%s'",
                     a.node_id, kind.value, now, activation.spec)  # fmt: skip
            if kind is FaultKind.SILENT_DRIVE:
                self._silent.add(a.node_id)
            elif kind is FaultKind.ENCODER_GLITCH:
                j = a.joint
                joint_rad = (
                    TWO_PI * sim.encoder_glitch_counts / self._cfg.plant.encoder_counts_per_rev[j]
                )
                a.offset_rad += actuator_angle(joint_rad, self._gear[j], self._direction[j])
            elif kind is FaultKind.DRIVE_FAULT:
                a.rest()
                self._command_plant()
        for a in actuators:
            a.faults = self._schedule.active(a.node_id, now)

    # --- CAN timeouts, delayed replies -------------------------------------------------------
    def _poll(self, now: float) -> None:
        self.check_timeouts(now)

    def check_timeouts(self, now: float) -> None:
        """The actuators' CAN timeouts at `now` (perf_counter seconds): no command for
        `can_timeout_s` in motor mode zeroes the commands (it stays in motor mode)."""
        with self._lock:
            for a in self.actuators.values():
                fed = a.fed_s
                if a.motor_mode and fed is not None and now - fed > self.can_timeout_s:
                    self.stats["watchdog_expired"] += 1
                    log.info("actuator %d: CAN timeout (no command for %.0f ms): commands zeroed",
                             a.node_id, (now - fed) * 1e3)  # fmt: skip
                    self.plant.advance(self.arm_clock.interim(time.time()))
                    a.command = None
                    a.torque = 0.0
                    a.fed_s = None  # zeroed until the next command
                    self._command_plant()

    def _sender(self, can_id: int, data: bytes) -> int:
        return data[0]  # every reply is on the master's id, the motor id in byte 0

    def _rest_all(self) -> Frames:
        for a in self.actuators.values():
            a.rest()
        self._command_plant()
        return []
