"""The simulated arm as two ODrive axes on the bus, CANSimple (firmware 0.6), one plant.

The endpoint apart from the plant, as `firmware_sim.node` is for CiA 402, with the same plant
(`vfc_hil.plant.rigid_body`) and the same injected faults where they apply. Each axis answers a
remote frame for Get_Encoder_Estimates with the plant's position (motor turns, float32:
`vfc_hil.drives.odrive.axis`), takes Set_Axis_State (IDLE, CLOSED_LOOP_CONTROL),
Set_Controller_Mode, Set_Input_Torque, Clear_Errors and Estop, sends its heartbeat every
`odrive.heartbeat_period_ms`, and disarms on its watchdog: no Set_Input_Torque for
`odrive.watchdog_timeout_s` in closed loop -> IDLE with WATCHDOG_TIMER_EXPIRED.

Cycles. The request to the first joint's axis starts a cycle: the plant advances by the time
since the previous one (exactly `loop.period_s` with the `lockstep` clock), then each axis in
closed loop produces the torque it was last sent, held until the next cycle start. That is one
period of actuation delay, the one `plant.actuation_delay_cycles: 1` gives the offline loop (a
real ODrive applies a torque within its 8 kHz control loop; the delay here is its bound). The
arm's own time, the faults' time base, is `firmware_sim.arm_clock`'s: 0 at the first cycle
start, k * T at the k-th in lockstep.

Brakes. Each joint has a brake that holds it while its axis is not in closed loop (an ODrive's
mechanical brake is engaged in IDLE and released as the axis enters closed loop). An axis
entering closed loop produces at once the torque it was last sent (Set_Input_Torque before
Set_Axis_State: the hold torque start-up sends), and from that instant its joint moves under it:
in real time the plant advances between cycle starts at each such change (`ArmClock.interim`),
so that an arm enabled with too little torque falls before the first cycle, as a real one does.
In lockstep the arm's time moves by cycles only: the first cycle start of a closed-loop phase
advances nothing, so that its answers report the state at t = 0; so do requests while no axis
is in closed loop (start-up's posture check).

Heartbeats. Each axis sends its heartbeat every `odrive.heartbeat_period_ms` and at no other
time: a change of state or error shows at the next one, as firmware 0.6 does. In real time the
period is the wall clock's; in lockstep it is the axes' own clock, a period per cycle start
whether the brakes hold the arm or not (a fault then shows at a cycle a test can name, and a
stop's IDLE within the stop's cycles), and the wall clock's when no heartbeat went out for a
period of it (the service's pauses, start-up).

Cyclic estimates. Each axis also sends its Get_Encoder_Estimates unrequested every
`encoder_msg_rate_ms` (`simulator.odrive_encoder_msg_rate_ms` at power-on, 10 as the firmware's
default; 0: never): the same id and payload as an answer, as on a real ODrive. In lockstep they
follow the arm's clock (one per that many ms of cycle starts) and, while no cycle starts, the
wall clock, as the heartbeats do; in real time the wall clock. The property is an endpoint, id
`simulator.odrive_encoder_msg_rate_endpoint`, that RxSdo (0x04) writes (a uint32) and reads,
answered by TxSdo (0x05); RxSdo to any other endpoint id, or with an opcode other than read or
write, is ignored (counted, no answer). A write takes effect at once and is not confirmed (the
firmware before 0.6.11; later ones confirm it with a TxSdo).

Faults (`simulator.inject`): silent-drive (sends nothing more, still hears the bus),
dropped-tpdo (its estimates are not sent; heartbeats still are), delayed-tpdo (they leave
`simulator.tpdo_delay_s` after the request), encoder-glitch (the position jumps by
`simulator.encoder_glitch_counts` of `plant.encoder_counts_per_rev`, the same joint angle as
the CiA 402 arm's), drive-fault (axis error DRV_FAULT: IDLE), lost-sync (the axis no longer
hears the commands: the torque stream is lost, and its watchdog disarms it).

Delivery: frames are handled on the thread that sent them, on the project's in-process bus
(`vfc_hil.drives.inproc`) with `inline=True`, else on a python-can Notifier's thread; heartbeats,
the watchdog and delayed frames on a thread of their own; one lock guards the axes and the plant.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Final

import can

from firmware_sim.endpoint import ArmEndpoint, Frames
from firmware_sim.faults import INJECTED_STAT
from vfc_hil.config import Clock, Config
from vfc_hil.config.injection import FaultKind
from vfc_hil.drives.gearing import joint_torque
from vfc_hil.drives.odrive import codec as p
from vfc_hil.drives.odrive.axis import reported_turns
from vfc_hil.drives.odrive.settings import settings_of as odrive_settings

log = logging.getLogger(__name__)

MS_PER_S: Final = 1000.0
DRIVE_FAULT_ERROR: Final = p.ODriveError.DRV_FAULT


@dataclasses.dataclass
class SimAxis:
    """One ODrive axis: its state machine as CANSimple shows it."""

    node_id: int
    joint: int
    state: int = p.AxisState.IDLE
    error: int = 0  # ODriveError bits
    procedure_result: int = p.ProcedureResult.SUCCESS
    control_mode: int = p.ControlMode.POSITION_CONTROL  # an ODrive's default
    input_mode: int = p.InputMode.PASSTHROUGH
    input_torque: float = 0.0  # motor N m of the last Set_Input_Torque
    torque: float = 0.0  # motor N m it produces until the next cycle start
    fed_s: float | None = None  # when the watchdog was last fed (perf_counter)
    faults: frozenset[FaultKind] = frozenset()
    offset_turns: float = 0.0  # encoder glitches, motor turns
    next_heartbeat_s: float = 0.0
    encoder_msg_rate_ms: int = 0  # axis0.config.can.encoder_msg_rate_ms: cyclic estimates, 0 none
    next_estimates_s: float = 0.0  # when its next cyclic estimates are due (perf_counter)

    @property
    def closed_loop(self) -> bool:
        return self.state == p.AxisState.CLOSED_LOOP_CONTROL

    def heartbeat(self) -> bytes:
        return p.encode_heartbeat(p.Heartbeat(self.error, self.state, self.procedure_result))

    def disarm(self, error: int) -> None:
        """An error: IDLE, no torque."""
        self.error |= error
        self.state = p.AxisState.IDLE
        self.torque = 0.0


class SimulatedOdriveArm(ArmEndpoint):
    """The two ODrive axes of one simulated arm on `bus` (see the module's docstring)."""

    _thread_name = "firmware-sim odrive"
    _on_bug = "the axes disarm"

    def __init__(self, cfg: Config, bus: can.BusABC, clock: Clock, *, inline: bool = False) -> None:
        super().__init__(cfg, bus, clock, {"malformed": 0}, inline=inline)
        o = odrive_settings(cfg)
        self._gear = o.gear_ratio
        self._direction = o.direction
        self._heartbeat_s = o.heartbeat_period_ms / MS_PER_S
        self.watchdog = p.AxisWatchdog(self._with_service_pauses(o.watchdog_timeout_s))
        sim = cfg.simulator
        self._rate_endpoint = sim.odrive_encoder_msg_rate_endpoint
        self.axes = {n: SimAxis(n, j, encoder_msg_rate_ms=sim.odrive_encoder_msg_rate_ms)
                     for j, n in enumerate(cfg.drives.node_ids)}  # fmt: skip
        self._period_s = cfg.loop.period_s
        self.plant.set_brakes((True, True))  # every axis boots IDLE, its brake engaged
        # Lockstep: a heartbeat at every this many cycles of the arm's clock.
        self._heartbeat_cycles = max(1, round(self._heartbeat_s / cfg.loop.period_s))

    # --- frames ------------------------------------------------------------------------------
    def _on_frame(self, msg: can.Message) -> None:
        """One frame from the bus; nothing raises into the sender (a bug faults the axes)."""
        if msg.is_error_frame or msg.is_extended_id:
            return
        try:
            node, cmd = p.split_id(msg.arbitration_id)
        except p.OdriveFrameError:
            return
        axis = self.axes.get(node)
        if axis is None:
            return
        self._handled(msg, lambda: self._handle(axis, cmd, msg))

    def _handle(self, axis: SimAxis, cmd: int, msg: can.Message) -> Frames:
        data = msg.data
        if cmd == p.Command.GET_ENCODER_ESTIMATES and p.is_request(msg.is_remote_frame, data):
            frames = self._cycle_start(msg.timestamp) if axis.node_id == self._first else []
            return frames + self._answer(axis)
        if msg.is_remote_frame:
            self.stats["ignored"] += 1
            return []
        if FaultKind.LOST_SYNC in axis.faults:
            return []  # it hears no command
        before = axis.closed_loop
        try:
            if cmd == p.Command.SET_INPUT_TORQUE:
                axis.input_torque = p.decode_set_input_torque(data)
                axis.fed_s = time.perf_counter()
            elif cmd == p.Command.SET_AXIS_STATE:
                self._request_state(axis, p.decode_set_axis_state(data))
            elif cmd == p.Command.SET_CONTROLLER_MODE:
                axis.control_mode, axis.input_mode = p.decode_set_controller_mode(data)
            elif cmd == p.Command.CLEAR_ERRORS:
                p.decode_clear_errors(data)
                axis.error = 0
                axis.procedure_result = p.ProcedureResult.SUCCESS
            elif cmd == p.Command.ESTOP:
                p.decode_estop(data)
                axis.disarm(p.ODriveError.ESTOP_REQUESTED)
            elif cmd == p.Command.RX_SDO:
                return self._sdo(axis, p.decode_rx_sdo_u32(data))
            else:
                self.stats["ignored"] += 1
        except p.OdriveFrameError:
            self.stats["malformed"] += 1
        if axis.closed_loop != before:
            self._brakes_follow(msg.timestamp)
        return []

    def _sdo(self, axis: SimAxis, request: p.SdoRequest) -> Frames:
        """RxSdo to the one endpoint simulated, encoder_msg_rate_ms: a write sets the rate (the
        next cyclic estimates one new period later), a read is answered by TxSdo."""
        if request.endpoint_id != self._rate_endpoint:
            self.stats["ignored"] += 1
            return []
        if request.opcode == p.SdoOpcode.WRITE and request.value is not None:
            axis.encoder_msg_rate_ms = request.value
            axis.next_estimates_s = time.perf_counter() + request.value / MS_PER_S
            return []
        if request.opcode == p.SdoOpcode.READ:
            tx = p.encode_tx_sdo_u32(self._rate_endpoint, axis.encoder_msg_rate_ms)
            return [(p.arbitration_id(axis.node_id, p.Command.TX_SDO), tx)]
        self.stats["ignored"] += 1
        return []

    def _request_state(self, axis: SimAxis, state: p.AxisState) -> None:
        if state == p.AxisState.IDLE:
            axis.state = p.AxisState.IDLE
            axis.torque = 0.0
        elif state == p.AxisState.CLOSED_LOOP_CONTROL:
            if axis.error or axis.control_mode != p.ControlMode.TORQUE_CONTROL:
                axis.procedure_result = p.ProcedureResult.DISARMED  # refused: stays as it is
                return
            axis.state = p.AxisState.CLOSED_LOOP_CONTROL
            axis.torque = axis.input_torque  # produced at once, its brake released
            axis.procedure_result = p.ProcedureResult.SUCCESS
            axis.fed_s = time.perf_counter()  # entering closed loop arms the watchdog afresh
        else:  # calibrations and the like: not simulated
            axis.procedure_result = p.ProcedureResult.INVALID_STATE

    def _brakes_follow(self, timestamp: float) -> None:
        """An axis entered or left closed loop at `timestamp`: the plant advances to it (real
        time), then each joint's brake follows its axis and each axis in closed loop produces
        its last input torque (see the module's docstring)."""
        self.plant.advance(self.arm_clock.interim(timestamp))
        axes = list(self.axes.values())
        self.plant.set_brakes((not axes[0].closed_loop, not axes[1].closed_loop))
        self._command_plant()
        if not any(a.closed_loop for a in axes):
            self.arm_clock.hold()

    def _command_plant(self) -> None:
        t1, t2 = (joint_torque(a.torque, self._gear[a.joint], self._direction[a.joint])
                  for a in self.axes.values())  # fmt: skip
        self.plant.command((t1, t2))

    def _heartbeat(self, axis: SimAxis) -> tuple[int, bytes]:
        axis.next_heartbeat_s = time.perf_counter() + self._heartbeat_s
        return p.arbitration_id(axis.node_id, p.Command.HEARTBEAT), axis.heartbeat()

    def _estimates(self, axis: SimAxis) -> tuple[int, bytes]:
        """Get_Encoder_Estimates of the plant now: an answer and a cyclic one alike."""
        q = self.plant.state
        g, d = self._gear[axis.joint], self._direction[axis.joint]
        estimates = p.EncoderEstimates(
            reported_turns(q[axis.joint], g, d) + axis.offset_turns,
            p.rad_to_turns(q[2 + axis.joint], g, d),
        )
        return (p.arbitration_id(axis.node_id, p.Command.GET_ENCODER_ESTIMATES),
                p.encode_encoder_estimates(estimates))  # fmt: skip

    def _cyclic(self, axis: SimAxis) -> Frames:
        """The axis's cyclic estimates, the next due one period later (dropped-tpdo: none)."""
        axis.next_estimates_s = time.perf_counter() + axis.encoder_msg_rate_ms / MS_PER_S
        return [] if FaultKind.DROPPED_TPDO in axis.faults else [self._estimates(axis)]

    def _answer(self, axis: SimAxis) -> Frames:
        """The axis's estimates now, unless a fault keeps them back (delayed: sent later)."""
        if FaultKind.DROPPED_TPDO in axis.faults:
            return []
        out = self._estimates(axis)
        if FaultKind.DELAYED_TPDO in axis.faults:
            self._send_later(time.perf_counter() + self._cfg.simulator.tpdo_delay_s, [out])
            return []
        return [out]

    def _cycle_start(self, timestamp: float) -> Frames:
        """Advance the plant, bring the faults to the arm's time, apply the torques sent since
        the last cycle start (see the module's docstring)."""
        self.stats["cycle_starts"] += 1
        axes = list(self.axes.values())
        frames: Frames = []
        if any(a.closed_loop for a in axes):
            dt = self.arm_clock.step(timestamp)
            self.plant.advance(dt)
            self.plant.note_tip(timestamp)
            frames = self._advance_faults(axes, dt)
            if self.truth is not None:
                self.truth.record(self.arm_clock.steps, self.plant.state)
            for a in axes:
                a.torque = a.input_torque if a.closed_loop else 0.0
            self._command_plant()
        else:
            self.arm_clock.hold()  # held until a closed-loop phase begins
        # Lockstep: the axes' own clock is a period per cycle start, brakes on or off, so that
        # the heartbeat showing a stop's IDLE comes within the stop's cycles, as in real time.
        if self._clock == "lockstep" and self.stats["cycle_starts"] % self._heartbeat_cycles == 0:
            frames.extend(self._heartbeat(a) for a in axes)
        if self._clock == "lockstep":  # cyclic estimates: the arm's clock too
            for a in axes:
                if a.encoder_msg_rate_ms and self.stats["cycle_starts"] % self._cycles(a) == 0:
                    frames.extend(self._cyclic(a))
        return frames

    def _cycles(self, axis: SimAxis) -> int:
        """Lockstep: the cycle starts per cyclic estimates of `axis` (at least 1)."""
        return max(1, round(axis.encoder_msg_rate_ms / MS_PER_S / self._period_s))

    def _advance_faults(self, axes: list[SimAxis], dt: float) -> Frames:
        before, now = self.arm_clock.advance(dt)
        frames: Frames = []
        sim = self._cfg.simulator
        for activation in self._schedule.activations(before, now):
            axis = self.axes[activation.node_id]
            kind = activation.spec.kind
            self.stats[INJECTED_STAT[kind]] += 1
            log.info("axis %d: injected fault %s begins at arm time %.6f s: '%s'",
                     axis.node_id, kind.value, now, activation.spec)  # fmt: skip
            if kind is FaultKind.SILENT_DRIVE:
                self._silent.add(axis.node_id)
            elif kind is FaultKind.ENCODER_GLITCH:
                j = axis.joint
                joint_turns = sim.encoder_glitch_counts / self._cfg.plant.encoder_counts_per_rev[j]
                axis.offset_turns += self._direction[j] * joint_turns * self._gear[j]
            elif kind is FaultKind.DRIVE_FAULT:
                axis.disarm(DRIVE_FAULT_ERROR)
                self._brakes_follow(time.time())
        for axis in axes:
            axis.faults = self._schedule.active(axis.node_id, now)
        return frames

    # --- heartbeats, watchdog, delayed frames ------------------------------------------------
    def _poll(self, now: float) -> None:
        self.check_watchdogs(now)

    def check_watchdogs(self, now: float) -> None:
        """Heartbeats due by `now` (perf_counter seconds), and the axes' watchdogs."""
        frames: Frames = []
        with self._lock:
            for axis in self.axes.values():
                fed = axis.fed_s
                if axis.closed_loop and fed is not None and self.watchdog.expired(now - fed):
                    self.stats["watchdog_expired"] += 1
                    log.info("axis %d: watchdog expired (no Set_Input_Torque for %.0f ms)",
                             axis.node_id, (now - fed) * MS_PER_S)  # fmt: skip
                    axis.disarm(p.ODriveError.WATCHDOG_TIMER_EXPIRED)
                    self._brakes_follow(time.time())
                if now >= axis.next_heartbeat_s:
                    frames.append(self._heartbeat(axis))
                if axis.encoder_msg_rate_ms and now >= axis.next_estimates_s:
                    frames.extend(self._cyclic(axis))
        self._send(frames)

    def _sender(self, can_id: int, data: bytes) -> int:
        return can_id >> p.CMD_ID_BITS

    def _rest_all(self) -> Frames:
        frames: Frames = []
        for axis in self.axes.values():
            axis.disarm(p.ODriveError.SYSTEM_LEVEL)
        self._brakes_follow(time.time())
        return frames
