"""What an MIT mini-cheetah frame of a run means, one line and the values, over the protocol's
own codec, so that a log is read as the service and the drives read it (vfc_hil.drives.framedesc).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import can

from ..framedesc import FrameContext, g, result, unknown_frame
from . import codec as mit

MIT_SPECIALS: Final = {
    mit.Special.ENTER_MOTOR_MODE: "enter motor mode",
    mit.Special.EXIT_MOTOR_MODE: "exit motor mode",
    mit.Special.SET_ZERO: "set zero",
}


@dataclass(frozen=True)
class MitFrames:
    """What an MIT frame's description needs of the run (FrameContext.own): each actuator's
    ranges by motor id, over which its fields are packed (none: a frame is shown as bytes)."""

    ranges: Mapping[int, mit.Ranges] = field(default_factory=dict)


def describe(ctx: FrameContext, msg: can.Message) -> dict[str, Any]:
    own = ctx.own if isinstance(ctx.own, MitFrames) else MitFrames()
    if msg.is_remote_frame:
        return unknown_frame(msg)
    cob, data = msg.arbitration_id, bytes(msg.data)
    if cob == mit.MASTER_ID and len(data) in mit.REPLY_LENGTHS:
        motor = data[0]
        ranges = own.ranges.get(motor)
        who = f"motor {motor}"
        if ranges is None:
            return result("reply", motor, f"reply {who}: {data.hex()} (not a drive of the run)",
                           {"data": data.hex()})  # fmt: skip
        r = mit.decode_reply(data, ranges)
        values = {"p_rad": r.p, "v_rad_s": r.v, "t_nm": r.t}
        meaning = f"reply {who}: p {g(r.p)} rad, v {g(r.v)} rad/s, t {g(r.t)} N m"
        return result("reply", motor, meaning, values)
    if len(data) != mit.COMMAND_LENGTH or cob > mit.MAX_MOTOR_ID or cob == mit.MASTER_ID:
        return unknown_frame(msg)
    special = mit.decode_special(data)
    who = f"motor {cob}"
    if special is not None:
        text = MIT_SPECIALS[special]
        return result(text, cob, f"{text} {who}")
    ranges = own.ranges.get(cob)
    if ranges is None:
        return result("command", cob, f"command {who}: {data.hex()} (not a drive of the run)",
                       {"data": data.hex()})  # fmt: skip
    c = mit.decode_command(data, ranges)
    values = {"p_rad": c.p, "v_rad_s": c.v, "kp": c.kp, "kd": c.kd, "t_ff_nm": c.t_ff}
    meaning = (f"command {who}: t_ff {g(c.t_ff)} N m, p {g(c.p)} rad, v {g(c.v)} rad/s, "
               f"kp {g(c.kp)}, kd {g(c.kd)}")  # fmt: skip
    return result("command", cob, meaning, values)
