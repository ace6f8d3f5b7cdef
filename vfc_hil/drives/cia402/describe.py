"""What a CiA 402 frame of a run means (CiA 301's predefined connection set: NMT, SYNC, PDOs,
EMCY, heartbeat, SDO), one line and the values, over the protocol's own codec, so that a log is
read as the service and the drives read it (vfc_hil.drives.framedesc).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import can

from ..framedesc import FrameContext, g, malformed, result, unknown_frame
from . import codec as cia402
from .pdo import (
    OD_HIGH_RESOLUTION_TIME_STAMP,
    OD_VELOCITY_ACTUAL,
    SIMULATED_DRIVE_LAYOUT,
    PdoLayout,
    PdoMap,
)

NMT_COMMANDS: Final = {
    cia402.NmtCommand.START: "start",
    cia402.NmtCommand.STOP: "stop",
    cia402.NmtCommand.ENTER_PRE_OPERATIONAL: "enter pre-operational",
    cia402.NmtCommand.RESET_NODE: "reset node",
    cia402.NmtCommand.RESET_COMMUNICATION: "reset communication",
}
NMT_STATES: Final = {
    cia402.NmtState.BOOT_UP: "boot-up",
    cia402.NmtState.STOPPED: "stopped",
    cia402.NmtState.OPERATIONAL: "operational",
    cia402.NmtState.PRE_OPERATIONAL: "pre-operational",
}
SDO_LENGTH: Final = 8
# SDO command specifiers (CiA 301 7.2.4.3): the client's (request) and the server's (response).
SDO_CLIENT: Final = {0: "download segment", 1: "write", 2: "read", 3: "upload segment", 4: "abort"}
SDO_SERVER: Final = {0: "upload segment", 1: "download segment", 2: "read", 3: "written",
                     4: "abort"}  # fmt: skip
SDO_EXPEDITED, SDO_SIZE_INDICATED = 0x02, 0x01
_SDO_HEAD: Final = struct.Struct("<BHB")
_U32: Final = struct.Struct("<I")


@dataclass(frozen=True)
class Cia402Frames:
    """What a CiA 402 frame's description needs of the run (FrameContext.own): each drive's
    rated torque by node, for the torques in N m, and the PDO mapping start-up wrote, which
    the PDOs' bytes follow (None: the simulated drive's)."""

    rated_torque_nm: Mapping[int, float] = field(default_factory=dict)
    pdo_layout: PdoLayout | None = None


def describe(ctx: FrameContext, msg: can.Message) -> dict[str, Any]:
    own = ctx.own if isinstance(ctx.own, Cia402Frames) else Cia402Frames()
    cob, data = msg.arbitration_id, bytes(msg.data)
    if msg.is_remote_frame:
        return unknown_frame(msg)
    base, node = cob & 0x780, cob & 0x07F
    if cob == cia402.NMT_ID:
        return _nmt(data)
    if cob == cia402.SYNC_ID:
        return _sync(data)
    if node == 0:
        return unknown_frame(msg)
    who = f"node {node}"
    layout = SIMULATED_DRIVE_LAYOUT if own.pdo_layout is None else own.pdo_layout
    mapped = _pdo_of(layout, base)
    if mapped is not None:
        if len(data) != mapped.length:
            why = f"{mapped.name} has {mapped.length} bytes, got {len(data)}"
            return malformed(mapped.name, node, who, why)
        if mapped.transmit:
            return _tpdo(node, mapped, data)
        return _rpdo(own, node, mapped, data)
    try:
        if base == cia402.EMCY_BASE:
            emcy = cia402.Emergency.decode(data)
            values = {"error_code": emcy.error_code, "error_register": emcy.error_register,
                      "vendor": emcy.vendor.hex()}  # fmt: skip
            what = "error reset" if emcy.is_reset else f"0x{emcy.error_code:04X}"
            meaning = f"EMCY {who}: {what} (error register 0x{emcy.error_register:02X})"
            return result("EMCY", node, meaning, values)
        if base == cia402.HEARTBEAT_BASE:
            return _heartbeat(node, data)
    except ValueError as exc:
        kinds = {cia402.EMCY_BASE: "EMCY", cia402.HEARTBEAT_BASE: "heartbeat"}
        return malformed(kinds[base], node, who, str(exc))
    if base in (cia402.SDO_RX_BASE, cia402.SDO_TX_BASE):
        return _sdo(node, data, request=base == cia402.SDO_RX_BASE)
    return unknown_frame(msg)


def _nmt(data: bytes) -> dict[str, Any]:
    if len(data) != 2:
        return malformed("NMT", None, "command", f"{len(data)} bytes, not 2")
    command, node = data[0], data[1]
    try:
        name = NMT_COMMANDS[cia402.NmtCommand(command)]
    except ValueError:
        name = f"command 0x{command:02X}"
    whom = "all nodes" if node == 0 else f"node {node}"
    return result("NMT", node or None, f"NMT {name} {whom}", {"command": command, "node": node})


def _sync(data: bytes) -> dict[str, Any]:
    try:
        counter = cia402.decode_sync(data)
    except ValueError as exc:
        return malformed("SYNC", None, "", str(exc))
    meaning = "SYNC" if counter is None else f"SYNC counter {counter}"
    return result("SYNC", None, meaning, {"counter": counter})


def _pdo_of(layout: PdoLayout, base: int) -> PdoMap | None:
    """The layout's PDO on COB-ID base `base` (0x180, 0x280, ... / 0x200, ...), if any."""
    for mapped in (*layout.tpdos, *layout.rpdos):
        if mapped.cob_id(0) == base:
            return mapped
    return None


def _tpdo(node: int, mapped: PdoMap, data: bytes) -> dict[str, Any]:
    objects = dict(zip(mapped.objects, mapped.format.unpack(data), strict=True))
    values: dict[str, Any] = {}
    parts = []
    sw = objects.get(cia402.OD_STATUSWORD)
    if sw is not None:
        try:
            state: str | None = cia402.decode_state(sw).value
        except ValueError:
            state = None
        values.update(statusword=sw, state=state, sync_echo=cia402.echoed_counter(sw))
        parts.append(f"statusword 0x{sw:04X} ({state or 'no state'})")
    for index, key, text, unit in TPDO_FIELDS:
        if index in objects:
            values[key] = objects[index]
            parts.append(f"{text} {objects[index]}{unit}")
    return result(mapped.name, node, f"{mapped.name} node {node}: {', '.join(parts)}", values)


def _rpdo(own: Cia402Frames, node: int, mapped: PdoMap, data: bytes) -> dict[str, Any]:
    objects = dict(zip(mapped.objects, mapped.format.unpack(data), strict=True))
    cw, torque = objects[cia402.OD_CONTROLWORD], objects[cia402.OD_TARGET_TORQUE]
    try:
        command: str | None = cia402.decode_command(cw).name.lower().replace("_", " ")
    except ValueError:
        command = None
    values: dict[str, Any] = {"controlword": cw, "command": command,
                              "target_torque_permille": torque}  # fmt: skip
    rated = own.rated_torque_nm.get(node)
    nm = ""
    if rated is not None:
        values["target_torque_nm"] = cia402.permille_to_torque(torque, rated)
        nm = f" ({g(values['target_torque_nm'])} N m)"
    meaning = (
        f"{mapped.name} node {node}: controlword 0x{cw:04X} ({command or 'no command'}), target "
        f"torque {torque} permille{nm}"
    )
    return result(mapped.name, node, meaning, values)


# A TPDO's objects besides the statusword: (index, key in `values`, words and unit in
# `meaning`).
TPDO_FIELDS: Final = (
    (cia402.OD_POSITION_ACTUAL, "position_increments", "position", ""),
    (cia402.OD_TORQUE_ACTUAL, "torque_actual_permille", "torque actual", " permille"),
    (OD_VELOCITY_ACTUAL, "velocity_increments_per_s", "velocity", " increments/s"),
    (OD_HIGH_RESOLUTION_TIME_STAMP, "time_stamp_us", "time stamp", " us"),
)


def _heartbeat(node: int, data: bytes) -> dict[str, Any]:
    state = cia402.decode_heartbeat(data)
    name = NMT_STATES[state]
    return result("heartbeat", node, f"heartbeat node {node}: {name}", {"state": name})


def _sdo(node: int, data: bytes, request: bool) -> dict[str, Any]:
    kind = "SDO request" if request else "SDO response"
    who = f"node {node}"
    if len(data) != SDO_LENGTH:
        return malformed(kind, node, who, f"{len(data)} bytes, not {SDO_LENGTH}")
    head, index, sub = _SDO_HEAD.unpack_from(data)
    specifier = head >> 5
    names = SDO_CLIENT if request else SDO_SERVER
    name = names.get(specifier, f"command specifier {specifier}")
    values: dict[str, Any] = {"command": name}
    if name in ("download segment", "upload segment"):
        return result(kind, node, f"{kind} {who}: {name}", values)
    values.update(index=index, subindex=sub)
    where = f"0x{index:04X}:{sub:02X}"
    text = f"{kind} {who}: {name} {where}"
    carries = (request and name == "write") or (not request and name == "read")
    if name == "abort":
        (code,) = _U32.unpack_from(data, 4)
        values["abort_code"] = code
        text += f": abort code 0x{code:08X}"
    elif carries and head & SDO_EXPEDITED:
        size = 4 - (head >> 2 & 3) if head & SDO_SIZE_INDICATED else 4
        value = int.from_bytes(data[4 : 4 + size], "little")
        values["value"] = value
        text += f" = 0x{value:0{2 * size}X}"
    elif carries:
        values["segmented"] = True
        text += " (segmented)"
    return result(kind, node, text, values)


# --- ODrive CANSimple --------------------------------------------------------------------------
# CANSimple's own message names (the ODrive manual's), where the enum's do not give them.
