"""What a CAN frame of a run means, in its drives' protocol: one line for a person and the values.

Each protocol describes its own frames (its package's describe.py, over its codec), asked here
by name (vfc_hil.registry), so that a frame is read as the service and the drives read
it; what they share is here. For the MCAP export of a run's CAN log (`vfc_hil.rundir.mcap`,
/can/frames), and for anyone reading a log by hand:

    describe_frame("cia402", FrameContext(), msg)["meaning"]
    -> "RPDO1 node 1: controlword 0x000F (enable operation), target torque 12 permille"

A frame the protocol does not define, or one of the wrong length, is described as such
("unknown", "malformed"), never refused: a log holds whatever was on the bus.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final

import can

from .. import registry

if TYPE_CHECKING:
    from ..config import Config

UNKNOWN: Final = "unknown"
MALFORMED: Final = "malformed"
ERROR_FRAME: Final = "error frame"


@dataclass(frozen=True)
class FrameContext:
    """What a run's configuration says that a frame does not: which nodes are its drives, in
    which joint order, and what the protocol itself needs (its plugin's `frame_context`: a CiA
    402 drive's rated torque, an MIT actuator's ranges), typed in its package; None: what it
    assumes without a configuration."""

    node_ids: tuple[int, ...] = ()
    own: Any = None

    @classmethod
    def from_config(cls, cfg: Config) -> FrameContext:
        own = registry.plugin(cfg.drives.protocol).frame_context(cfg)
        return cls(node_ids=tuple(cfg.drives.node_ids), own=own)


def g(x: float) -> str:
    """A number as a frame's description writes it."""
    return f"{x:.6g}"


def result(
    kind: str, node: int | None, meaning: str, values: dict[str, Any] | None = None
) -> dict[str, Any]:
    return {"kind": kind, "node": node, "meaning": meaning, "values": values or {}}


def unknown_frame(msg: can.Message) -> dict[str, Any]:
    what = "remote frame" if msg.is_remote_frame else "frame"
    return result(UNKNOWN, None, f"unknown {what} 0x{msg.arbitration_id:03X}")


def malformed(kind: str, node: int | None, who: str, why: str) -> dict[str, Any]:
    return result(MALFORMED, node, f"{kind} {who}: malformed ({why})", {"expected": kind})


def describe_frame(protocol: str, ctx: FrameContext, msg: can.Message) -> dict[str, Any]:
    """The frame's kind ("SYNC", "RPDO1", "Set_Input_Torque", ..., "unknown"), the node it is
    from or for (None: the bus's, or not known), one line `meaning` and the decoded `values`."""
    if msg.is_error_frame:
        return result(ERROR_FRAME, None, ERROR_FRAME)
    if msg.is_extended_id:
        return unknown_frame(msg)
    try:
        described = registry.plugin(protocol).describe
    except registry.UnknownProtocol:
        return unknown_frame(msg)
    return described(ctx, msg)


Described = dict[str, Any]


def starts_after_arming(
    described: Sequence[Described],
    nodes: Collection[int],
    *,
    starts_cycle: Callable[[Described], bool],
    arms: Callable[[Described], bool],
    need_armed: bool,
) -> list[int]:
    """The indexes of a CAN log's cycle starts, as every protocol finds them: the first frame
    that `starts_cycle` once a frame that `arms` was sent to each of `nodes` (start-up put its
    drive in its cyclic mode), and every such frame after it. `need_armed`: a log whose
    context names no drive still needs one armed before its first cycle."""
    armed: set[int] = set()
    starts: list[int] = []
    for i, d in enumerate(described):
        start = starts_cycle(d)
        if starts or (start and armed >= set(nodes) and (bool(armed) or not need_armed)):
            if start:
                starts.append(i)
        elif arms(d):
            armed.add(d["node"])
    return starts
