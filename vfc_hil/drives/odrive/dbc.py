"""ODrive CANSimple (firmware 0.6) as a CAN database (DBC) for a run's node ids, so that its CAN
log decodes in SavvyCAN, PlotJuggler or cantools.

Built from the codec (its command ids, its frames' lengths, its enums for the value tables),
with the bit positions of the codec's frames; it says of each message what ODrive's own DBC of
firmware 0.6.10 says (tests/test_dbc.py holds the two side by side: the same ids and names,
signals, scaling, units and value names, and frames of the codec decoded by both), but for:

- a message per node id the run configures (ODrive's names Axis0..Axis7: node ids 0-7 only);
- Set_Axis_State and Set_Input_Torque of 4 bytes, as the service sends them (and ODrive's own
  master code does); ODrive's declares 8, which a strict decoder refuses for a 4-byte frame;
- the messages the service and the simulated axis send only: the codec's.

What no DBC says: a remote frame asks for a Get_ message (the service's Get_Encoder_Estimates
request of every cycle): it has no data, and the tools show it by its id alone. RxSdo reading
an endpoint is its 4-byte header, without the Value.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence

from cantools.database.can import Message, Signal

from ..dbc import MASTER, dbc_text, little_endian_starts, message, signal
from . import codec as p

PROTOCOL = "ODrive CANSimple (firmware 0.6)"
# ODrive's units, as its DBC gives them.
TURNS, TURNS_PER_S, NM = "rev", "rev/s", "Nm"
U8, U16, U32, F32 = 8, 16, 32, 32  # field widths, bits
FLAG = p.TRAJECTORY_DONE_BIT.bit_length()  # Trajectory_Done_Flag: bit 0 of byte 6
# Where each frame's fields start, packed back to back as the codec's structs pack them.
HEARTBEAT = little_endian_starts((U32, U8, U8, FLAG))
TWO_WORDS = little_endian_starts((U32, U32))
SDO = little_endian_starts((U8, U16, U8, U32))


def _choices(kind: type[enum.IntEnum] | type[enum.IntFlag]) -> dict[int, str]:
    return {int(v): str(v.name) for v in kind if v.name is not None}


def axis_node(node_id: int) -> str:
    """The DBC node of an axis, as ODrive's DBC names it."""
    return f"ODrive_Axis{node_id}"


def message_name(node_id: int, cmd: p.Command) -> str:
    """ODrive's DBC name of command `cmd` to or from node `node_id`: "Axis1_Set_Input_Torque"."""
    return f"Axis{node_id}_{NAMES[cmd]}"


NAMES = {
    p.Command.HEARTBEAT: "Heartbeat",
    p.Command.ESTOP: "Estop",
    p.Command.GET_ERROR: "Get_Error",
    p.Command.RX_SDO: "RxSdo",
    p.Command.TX_SDO: "TxSdo",
    p.Command.SET_AXIS_STATE: "Set_Axis_State",
    p.Command.GET_ENCODER_ESTIMATES: "Get_Encoder_Estimates",
    p.Command.SET_CONTROLLER_MODE: "Set_Controller_Mode",
    p.Command.SET_INPUT_TORQUE: "Set_Input_Torque",
    p.Command.CLEAR_ERRORS: "Clear_Errors",
}


def _node_messages(
    node: int, heartbeat_period_ms: int, gear_ratio: float, direction: int
) -> list[Message]:
    axis = axis_node(node)
    errors, states = _choices(p.ODriveError), _choices(p.AxisState)
    to_axis, to_master = [axis], [MASTER]
    C = p.Command

    def msg(cmd: p.Command, length: int, signals: Sequence[Signal], comment: str | None = None,
            cycle_time_ms: int | None = None) -> Message:  # fmt: skip
        sender = MASTER if cmd in FROM_MASTER else axis
        return message(p.arbitration_id(node, cmd), message_name(node, cmd), length, signals,
                       senders=[sender], comment=comment, cycle_time_ms=cycle_time_ms)  # fmt: skip

    joint = (
        f"Motor turns: the joint angle is {direction} * Pos_Estimate * 2 pi / {gear_ratio:g} "
        "rad (odrive.direction, odrive.gear_ratio of this run)"
    )
    torque = (
        f"Motor N m: the joint torque is {direction} * {gear_ratio:g} * Input_Torque (odrive."
        "direction, odrive.gear_ratio of this run)"
    )
    e_err, e_state, e_result, e_done = HEARTBEAT
    first, second = TWO_WORDS
    s_op, s_id, s_res, s_val = SDO
    return [
        msg(C.HEARTBEAT, p.HEARTBEAT_LENGTH, [
            signal("Axis_Error", e_err, U32, choices=errors, receivers=to_master),
            signal("Axis_State", e_state, U8, choices=states, receivers=to_master),
            signal("Procedure_Result", e_result, U8, choices=_choices(p.ProcedureResult),
                   receivers=to_master),
            signal("Trajectory_Done_Flag", e_done, FLAG, receivers=to_master),
        ], cycle_time_ms=heartbeat_period_ms),
        msg(C.ESTOP, p.ESTOP_LENGTH, []),
        msg(C.GET_ERROR, p.GET_ERROR_LENGTH, [
            signal("Active_Errors", first, U32, choices=errors, receivers=to_master),
            signal("Disarm_Reason", second, U32, choices=errors, receivers=to_master),
        ]),
        msg(C.RX_SDO, p.SDO_U32_LENGTH, [
            signal("Opcode", s_op, U8, choices=_choices(p.SdoOpcode), receivers=to_axis),
            signal("Endpoint_ID", s_id, U16, receivers=to_axis,
                   comment="the endpoint's id in the firmware's flat_endpoints.json"),
            signal("Reserved", s_res, U8, receivers=to_axis),
            signal("Value", s_val, U32, receivers=to_axis,
                   comment="a write's value (a read is the 4-byte header alone)"),
        ]),
        msg(C.TX_SDO, p.SDO_U32_LENGTH, [
            signal("Reserved0", s_op, U8, receivers=to_master),
            signal("Endpoint_ID", s_id, U16, receivers=to_master),
            signal("Reserved1", s_res, U8, receivers=to_master),
            signal("Value", s_val, U32, receivers=to_master),
        ]),
        msg(C.SET_AXIS_STATE, p.SET_AXIS_STATE_LENGTHS[0], [
            signal("Axis_Requested_State", first, U32, choices=states, receivers=to_axis),
        ]),
        msg(C.GET_ENCODER_ESTIMATES, p.ENCODER_ESTIMATES_LENGTH, [
            signal("Pos_Estimate", first, F32, is_float=True, unit=TURNS, receivers=to_master,
                   comment=joint),
            signal("Vel_Estimate", second, F32, is_float=True, unit=TURNS_PER_S,
                   receivers=to_master),
        ], comment="The answer to the service's remote frame of every cycle (its request: no "
                   "data)"),
        msg(C.SET_CONTROLLER_MODE, p.SET_CONTROLLER_MODE_LENGTH, [
            signal("Control_Mode", first, U32, choices=_choices(p.ControlMode),
                   receivers=to_axis),
            signal("Input_Mode", second, U32, choices=_choices(p.InputMode), receivers=to_axis),
        ]),
        msg(C.SET_INPUT_TORQUE, p.SET_INPUT_TORQUE_LENGTHS[0], [
            signal("Input_Torque", first, F32, is_float=True, unit=NM, receivers=to_axis,
                   comment=torque),
        ]),
        msg(C.CLEAR_ERRORS, p.CLEAR_ERRORS_LENGTH, [
            signal("Identify", first, U8, receivers=to_axis),
        ]),
    ]  # fmt: skip


# The messages a master sends an axis (the rest the axis sends).
FROM_MASTER = frozenset({p.Command.ESTOP, p.Command.RX_SDO, p.Command.SET_AXIS_STATE,
                         p.Command.SET_CONTROLLER_MODE, p.Command.SET_INPUT_TORQUE,
                         p.Command.CLEAR_ERRORS})  # fmt: skip


def odrive_dbc(
    node_ids: Sequence[int],
    heartbeat_period_ms: int,
    gear_ratio: Sequence[float],
    direction: Sequence[int],
) -> str:
    """The DBC of the axes `node_ids` (joint order), each heartbeat's cycle time the
    configuration's, the joints' gearing in the comments."""
    messages = [
        m
        for node, g, d in zip(node_ids, gear_ratio, direction, strict=True)
        for m in _node_messages(node, heartbeat_period_ms, g, d)
    ]
    return dbc_text(PROTOCOL, messages, [MASTER, *map(axis_node, node_ids)])
