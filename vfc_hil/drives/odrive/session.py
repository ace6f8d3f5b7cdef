"""Start-up and shut-down of ODrive axes over CANSimple, the lifecycle's steps beside the loop.

Configure = communication up: each axis's heartbeat heard (it is on the bus, in which state),
its errors cleared, torque control with input mode passthrough set; then, given
`odrive.encoder_msg_rate_endpoint`, its cyclic estimates turned off: 0 written to
`axis0.config.can.encoder_msg_rate_ms` over RxSdo on each axis and read back (TxSdo). A cyclic
Get_Encoder_Estimates has the id and payload of the answer to a remote frame (ODrive's CAN
protocol page: a Get_ message is cyclic or requested), so the loop could not tell the two apart:
from here its requests must be the only source of estimates, and an axis that still sends them
unrequested is refused. Activate = power up: each
axis's hold torque (the model's gravity at the posture the axes report, as motor torque), then
closed loop control, both axes' requests back to back, then both confirmations awaited: an axis
produces its input torque, and releases its brake if it has one, as it enters closed loop, so
that the arm is held, not left to fall, from that instant until the loop's first torque acts.
Firmware 0.6 shows the new state only in the next heartbeat, up to a heartbeat period later:
awaiting the axes one after the other left the first hanging on its torque that long. The
cyclic exchange is the loop's (`protocols.odrive_cyclic`). The session reads the bus itself, on
the caller's thread, and only while one of its steps waits, so that `release_bus` has nothing
to stop.

While it waits for the confirmations, it feeds the watchdog of each axis it asked for closed
loop with that axis's hold torque (an axis reports its state only once per heartbeat period).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

import can

from ...config import Config
from ..frames import frame
from ..gearing import motor_torque
from ..session import POLL_S, BusSession, DriveError, DriveInfo
from . import codec as p
from .cyclic import describe_error, remote_frame, state_name
from .settings import settings_of

ENCODER_MSG_RATE_OFF: Final = 0  # axis0.config.can.encoder_msg_rate_ms: no cyclic estimates
FEEDS_PER_WATCHDOG: Final = 4  # zero torques sent to a closed-loop axis per watchdog timeout
NO_RATED_TORQUE: Final = float("nan")  # an ODrive takes torques in N m: no rated torque


@dataclass
class _Heard:
    """The last of each kind of frame an axis sent, and when (the session's clock)."""

    heartbeat: p.Heartbeat | None = None
    heartbeat_at: float = -1.0
    estimates: p.EncoderEstimates | None = None
    estimates_at: float = -1.0
    sdo_value: int | None = None  # the encoder_msg_rate_ms of its last TxSdo for that endpoint
    sdo_at: float = -1.0


class OdriveSession(BusSession):
    """The service's side of start-up and shut-down, for the ODrive axes of one arm."""

    def __init__(
        self,
        cfg: Config,
        bus: can.BusABC,
        interrupted: Callable[[], None] = lambda: None,
        waiting: Callable[[str], None] = lambda message: None,
    ) -> None:
        super().__init__(cfg, bus, interrupted, waiting)
        self.settings = settings_of(cfg)
        self._heard = {n: _Heard() for n in self.node_ids}
        self._requested: dict[int, float] = {}  # node -> when its estimates were last requested
        self._closed_loop: set[int] = set()  # axes asked for closed loop: fed while waiting
        self._hold: dict[int, bytes] = {}  # node -> its Set_Input_Torque of the hold torque
        self._last_feed = 0.0
        self._endpoint = self.settings.encoder_msg_rate_endpoint  # 0: not given
        self._cyclic_allowed = self._endpoint != 0  # until the read-back shows them off
        self._feed_s = self.settings.watchdog_timeout_s / FEEDS_PER_WATCHDOG

    # --- configure ---------------------------------------------------------------------------
    def configure(self) -> list[DriveInfo]:
        """Each axis's heartbeat, then Clear_Errors and Set_Controller_Mode (torque control,
        passthrough). The controller counts motor turns: counts per revolution = gear ratio."""
        mode = p.encode_set_controller_mode(p.ControlMode.TORQUE_CONTROL, p.InputMode.PASSTHROUGH)
        infos = []
        for node in self.node_ids:
            self._interrupted()
            self._wait_heartbeat(node)
            self.touched.add(node)
            self._send(node, p.Command.CLEAR_ERRORS, p.encode_clear_errors(), "Clear_Errors")
            self._send(node, p.Command.SET_CONTROLLER_MODE, mode, "Set_Controller_Mode")
            infos.append(
                DriveInfo(node, NO_RATED_TORQUE, self.settings.gear_ratio[self._joint[node]])
            )
        if self._endpoint:
            self._stop_cyclic_estimates()
        return infos

    def _stop_cyclic_estimates(self) -> None:
        """0 to encoder_msg_rate_ms on every axis (RxSdo write), the bus read for
        sdo_write_settle_s (a 0.6.11+ firmware's confirmation of the write is not the read's
        answer), then each axis's value read back (RxSdo read, TxSdo answer) within
        state_timeout_s: it must be 0. Cyclic estimates heard until then are dropped."""
        o = self.settings
        write = p.encode_rx_sdo_write_u32(self._endpoint, ENCODER_MSG_RATE_OFF)
        what = f"encoder_msg_rate_ms (endpoint {self._endpoint})"
        for node in self.node_ids:
            self._interrupted()
            self._send(node, p.Command.RX_SDO, write, f"RxSdo write of {what}")
        self._wait(lambda: False, o.sdo_write_settle_s)
        read = p.encode_rx_sdo_read(self._endpoint)
        for node in self.node_ids:
            self._interrupted()
            heard = self._heard[node]
            sent = time.monotonic()
            self._send(node, p.Command.RX_SDO, read, f"RxSdo read of {what}")

            def answered(h: _Heard = heard, s: float = sent) -> bool:
                return h.sdo_at >= s

            if not self._wait(answered, o.state_timeout_s):
                raise DriveError(
                    f"drive {node} did not answer the RxSdo read of "
                    f"odrive.encoder_msg_rate_endpoint {self._endpoint} within "
                    f"{o.state_timeout_s:g} s (is it the id of "
                    "axis0.config.can.encoder_msg_rate_ms in the flat_endpoints.json of its "
                    "firmware?)"
                )
            if heard.sdo_value != ENCODER_MSG_RATE_OFF:
                raise DriveError(
                    f"drive {node}: {what} reads {heard.sdo_value} after 0 was written: its "
                    "cyclic estimates are still on"
                )
        self._cyclic_allowed = False

    def positions(self) -> list[float]:
        """Each axis's position in the controller's counts (direction * motor turns), asked for
        by a remote frame: where the arm is before any axis is in closed loop."""
        out = []
        timeout = self.settings.state_timeout_s
        for node in self.node_ids:
            self._interrupted()
            sent = time.monotonic()
            self._send_frame(remote_frame(node, p.Command.GET_ENCODER_ESTIMATES),
                             f"Get_Encoder_Estimates request to drive {node}")  # fmt: skip
            self._requested[node] = sent
            heard = self._heard[node]

            def answered(h: _Heard = heard, s: float = sent) -> bool:
                return h.estimates_at >= s

            if not self._wait(answered, timeout):
                raise DriveError(
                    f"drive {node} did not answer a Get_Encoder_Estimates request within "
                    f"{timeout:g} s"
                )
            assert heard.estimates is not None
            out.append(self.settings.direction[self._joint[node]] * heard.estimates.pos_turns)
        return out

    # --- activate / deactivate ---------------------------------------------------------------
    def enable(self, hold_nm: tuple[float, float]) -> None:
        """Each axis's hold torque (`hold_nm`, N m at the joint, as motor torque), then closed
        loop control, both back to back; then a heartbeat of each, sent after the requests,
        showing closed loop without an axis error, all within state_timeout_s."""
        o = self.settings
        self._interrupted()
        for node in self.node_ids:
            j = self._joint[node]
            motor = motor_torque(hold_nm[j], o.gear_ratio[j], o.direction[j])
            self._hold[node] = p.encode_set_input_torque(motor)
        for node in self.node_ids:
            self.touched.add(node)
            self._send(node, p.Command.SET_INPUT_TORQUE, self._hold[node], "Set_Input_Torque")
        closed = p.encode_set_axis_state(p.AxisState.CLOSED_LOOP_CONTROL)
        sent = time.monotonic()
        for node in self.node_ids:
            self._send(node, p.Command.SET_AXIS_STATE, closed, "Set_Axis_State")
            self._closed_loop.add(node)
        self._last_feed = sent

        def confirmed(h: _Heard) -> bool:
            hb = h.heartbeat
            return h.heartbeat_at >= sent and hb is not None and (hb.in_closed_loop
                                                                  or hb.has_error)  # fmt: skip

        def settled() -> bool:
            heard = [self._heard[n] for n in self.node_ids]
            return all(confirmed(h) for h in heard) or any(
                confirmed(h) and not _running(h.heartbeat) for h in heard
            )

        self._wait(settled, o.state_timeout_s)
        for node in self.node_ids:
            heard = self._heard[node]
            if not (confirmed(heard) and _running(heard.heartbeat)):
                raise DriveError(
                    f"drive {node} did not enter closed loop control within "
                    f"{o.state_timeout_s:g} s: {self._describe(heard)}"
                )

    def disable_all(self) -> list[str]:
        """Best effort, for a start-up cut short: zero torque and IDLE to every axis start-up
        touched; returns what failed, one line each. Nothing here raises."""
        failed = []
        zero = p.encode_set_input_torque(0.0)
        idle = p.encode_set_axis_state(p.AxisState.IDLE)
        self._closed_loop.clear()
        for node in sorted(self.touched):
            steps = ((p.Command.SET_INPUT_TORQUE, zero, "Set_Input_Torque"),
                     (p.Command.SET_AXIS_STATE, idle, "Set_Axis_State IDLE"))  # fmt: skip
            for cmd, data, name in steps:
                try:
                    self._send(node, cmd, data, name)
                except DriveError as exc:
                    failed.append(str(exc))
        return failed

    def deactivate(self, node_ids: list[int] | None = None) -> list[str]:
        """The lifecycle's deactivate: IDLE again to every axis (or to `node_ids`), best
        effort, once the loop's stop is done; returns the sends that failed, one line each."""
        failed = []
        idle = p.encode_set_axis_state(p.AxisState.IDLE)
        for node in self.node_ids if node_ids is None else node_ids:
            try:
                self._send(node, p.Command.SET_AXIS_STATE, idle, "Set_Axis_State IDLE")
            except DriveError as exc:
                failed.append(str(exc))
        return failed

    # --- the bus -----------------------------------------------------------------------------
    def _send(self, node: int, cmd: p.Command, data: bytes, name: str) -> None:
        self._send_frame(frame(p.arbitration_id(node, cmd), data), f"{name} to drive {node}")

    def _wait_heartbeat(self, node: int) -> None:
        """Up to drives.boot_timeout_s for a heartbeat of `node`, saying what it waits for
        once the axis did not answer at once."""
        timeout = self.cfg.drives.boot_timeout_s
        heard = self._heard[node]
        if self._wait(lambda: heard.heartbeat is not None, POLL_S):
            return
        bus = ", ".join(f"{k}={v}" for k, v in self.cfg.bus.items())
        hb_id = p.arbitration_id(node, p.Command.HEARTBEAT)
        self._waiting(f"waiting up to {timeout:g} s for drive {node}'s heartbeat (0x{hb_id:03X}) "
                      f"on the bus ({bus})")  # fmt: skip
        if not self._wait(lambda: heard.heartbeat is not None, timeout - POLL_S):
            raise DriveError(
                f"drive {node} sent no heartbeat within {timeout:g} s (is it powered, on this "
                "bus, with this node id and a heartbeat rate?)"
            )

    def _on_poll(self, now: float) -> None:
        """Axes in closed loop are fed (their watchdog) while start-up waits."""
        if self._closed_loop and now - self._last_feed >= self._feed_s:
            self._last_feed = now
            for node in sorted(self._closed_loop):
                self._send(node, p.Command.SET_INPUT_TORQUE, self._hold[node], "Set_Input_Torque")

    def _take(self, msg: can.Message) -> None:
        """Note an axis's heartbeat, estimates or TxSdo; refuse an axis that sends its estimates
        unrequested (cyclic), unless start-up is still turning them off: the loop could not tell
        them from its answers."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        try:
            node, cmd = p.split_id(msg.arbitration_id)
        except p.OdriveFrameError:
            return
        heard = self._heard.get(node)
        if heard is None:
            return
        now = time.monotonic()
        try:
            if cmd == p.Command.HEARTBEAT:
                heard.heartbeat, heard.heartbeat_at = p.decode_heartbeat(msg.data), now
            elif cmd == p.Command.GET_ENCODER_ESTIMATES:
                if node not in self._requested:
                    if self._cyclic_allowed:
                        return
                    raise DriveError(self._unrequested(node))
                del self._requested[node]
                heard.estimates, heard.estimates_at = p.decode_encoder_estimates(msg.data), now
            elif cmd == p.Command.TX_SDO:
                endpoint, value = p.decode_tx_sdo_u32(msg.data)
                if self._endpoint and endpoint == self._endpoint:
                    heard.sdo_value, heard.sdo_at = value, now
        except p.OdriveFrameError:
            return

    def _unrequested(self, node: int) -> str:
        """The refusal of an axis seen sending cyclic estimates: what to do about it."""
        head = (f"drive {node} sends Get_Encoder_Estimates unrequested (cyclic): the loop could "
                "not tell them from its answers; ")  # fmt: skip
        if self._endpoint:
            return head + (
                f"its encoder_msg_rate_ms read 0 at odrive.encoder_msg_rate_endpoint "
                f"{self._endpoint}: is that the id of axis0.config.can.encoder_msg_rate_ms in the "
                "flat_endpoints.json of its firmware?"
            )
        return head + (
            "set odrive.encoder_msg_rate_endpoint to the id of "
            "axis0.config.can.encoder_msg_rate_ms in the flat_endpoints.json of its firmware, or "
            "set axis0.config.can.encoder_msg_rate_ms = 0 with odrivetool and save the "
            "configuration"
        )

    def _describe(self, heard: _Heard) -> str:
        hb = heard.heartbeat
        if hb is None:
            return "no heartbeat"
        state = state_name(hb.axis_state) or f"unknown state {hb.axis_state}"
        error = f", axis error {describe_error(hb)}" if hb.has_error else ""
        try:
            result = p.ProcedureResult(hb.procedure_result).name
        except ValueError:
            result = str(hb.procedure_result)
        return f"its last heartbeat shows axis state {state}{error}, procedure result {result}"


def _running(hb: p.Heartbeat | None) -> bool:
    return hb is not None and hb.in_closed_loop and not hb.has_error
