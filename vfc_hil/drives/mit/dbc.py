"""The MIT mini-cheetah protocol as a CAN database (DBC) for a run's actuators, so that its CAN log
decodes in SavvyCAN, PlotJuggler or cantools.

Each field is an unsigned integer over its range, most significant bit first (`mit` codec):
a signal of its width, big endian, scaled by (max - min) / (2^bits - 1) from its range's min,
the ranges each actuator's (`mit.preset`, `mit.ranges`), so that 0 is the min and 2^bits - 1
the max exactly, as the firmware decodes them. The firmware computes in single precision: a
value decoded here, in double, may differ from the firmware's in its float32 rounding (below a
millionth of the range). The command goes to the motor's id; every reply comes on the master's
id with the motor's id in byte 0: one message, multiplexed by that byte, with the position,
velocity and torque signals of each actuator over its own ranges.

What a DBC cannot say: the special frames (FF FF FF FF FF FF FF FC enter motor mode, FD exit
motor mode, FE set zero) are a command's id and length; they decode as a command with every
field near its max (the message's comment says so). A reply's 7th and 8th bytes (some
firmwares': a voltage, a temperature, an error code) are not described.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from cantools.database.can import Message, Signal

from ..dbc import MASTER, big_endian_starts, dbc_text, message, signal
from . import codec as p

PROTOCOL = "MIT mini-cheetah actuators (MIT mode)"
COMMAND_FIELDS = (p.POSITION_BITS, p.VELOCITY_BITS, p.GAIN_BITS, p.GAIN_BITS, p.TORQUE_BITS)
REPLY_FIELDS = (p.MOTOR_ID_BITS, p.POSITION_BITS, p.VELOCITY_BITS, p.TORQUE_BITS)
MOTOR_ID = "Motor_ID"
SPECIALS = (
    "FF FF FF FF FF FF FF FC is enter motor mode, FD exit motor mode, FE set zero (special "
    "frames, not commands)"
)


def motor_node(motor_id: int) -> str:
    return f"Motor{motor_id}"


def _field(name: str, start: int, bits: int, lo: float, hi: float, unit: str,
           receivers: Sequence[str], comment: str | None = None,
           mux: tuple[str, int] | None = None) -> Signal:  # fmt: skip
    """A field over [lo, hi] in single precision, as the firmware holds its ranges."""
    lo32, hi32 = p.uint_to_float(0, lo, hi, bits), p.uint_to_float((1 << bits) - 1, lo, hi, bits)
    return signal(name, start, bits, big_endian=True, scale=(hi32 - lo32) / ((1 << bits) - 1),
                  offset=lo32, unit=unit, minimum=lo32, maximum=hi32, receivers=receivers,
                  comment=comment, multiplexed_by=mux)  # fmt: skip


def _command(motor_id: int, r: p.Ranges, gear_ratio: float, direction: int) -> Message:
    to = [motor_node(motor_id)]
    sp, sv, skp, skd, st = big_endian_starts(COMMAND_FIELDS)
    torque = (
        f"Actuator N m: the joint torque is {direction} * {gear_ratio:g} * T_FF (mit.direction, "
        "mit.gear_ratio of this run); kp = kd = 0 in pure torque control"
    )
    return message(motor_id, f"Command_{motor_node(motor_id)}", p.COMMAND_LENGTH, [
        _field("P_Des", sp, p.POSITION_BITS, r.p_min, r.p_max, "rad", to),
        _field("V_Des", sv, p.VELOCITY_BITS, r.v_min, r.v_max, "rad/s", to),
        _field("Kp", skp, p.GAIN_BITS, p.KP_MIN, r.kp_max, "N m/rad", to),
        _field("Kd", skd, p.GAIN_BITS, p.KD_MIN, r.kd_max, "N m s/rad", to),
        _field("T_FF", st, p.TORQUE_BITS, r.t_min, r.t_max, "N m", to, torque),
    ], senders=[MASTER], comment=SPECIALS)  # fmt: skip


def _reply_signals(motor_id: int, r: p.Ranges, gear_ratio: float, direction: int) -> list[Signal]:
    mux = (MOTOR_ID, motor_id)
    _, sp, sv, st = big_endian_starts(REPLY_FIELDS)
    m = motor_node(motor_id)
    position = (f"Actuator rad, wrapping beyond its range: the joint angle is {direction} * "
                f"P_{m} / {gear_ratio:g} (mit.direction, mit.gear_ratio of this run)")  # fmt: skip
    return [
        _field(f"P_{m}", sp, p.POSITION_BITS, r.p_min, r.p_max, "rad", [MASTER], position, mux),
        _field(f"V_{m}", sv, p.VELOCITY_BITS, r.v_min, r.v_max, "rad/s", [MASTER], None, mux),
        _field(f"T_{m}", st, p.TORQUE_BITS, r.t_min, r.t_max, "N m", [MASTER], None, mux),
    ]


def mit_dbc(
    ranges: Mapping[int, p.Ranges], gear_ratio: Sequence[float], direction: Sequence[int]
) -> str:
    """The DBC of the actuators `ranges` names (motor id to its ranges, in joint order), their
    gearing in the comments."""
    motors = list(ranges)
    joints = list(zip(motors, gear_ratio, direction, strict=True))
    reply = [signal(MOTOR_ID, big_endian_starts(REPLY_FIELDS)[0], p.MOTOR_ID_BITS,
                    big_endian=True, multiplexer=True, receivers=[MASTER])]  # fmt: skip
    for m, g, d in joints:
        reply += _reply_signals(m, ranges[m], g, d)
    messages = [_command(m, ranges[m], g, d) for m, g, d in joints]
    messages.append(message(p.MASTER_ID, "Reply", p.REPLY_LENGTH, reply,
                            senders=list(map(motor_node, motors)),
                            comment="Every actuator's reply, on the master's id: byte 0 names "
                                    "the motor"))  # fmt: skip
    return dbc_text(PROTOCOL, messages, [MASTER, *map(motor_node, motors)])
