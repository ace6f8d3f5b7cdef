"""CiA 402 over CiA 301 as a CAN database (DBC) for a run's drives, so that its CAN log decodes
in SavvyCAN, PlotJuggler or cantools.

The PDOs are those of the mapping start-up writes (`cia402.pdo`, a `PdoLayout`): each RPDO and
TPDO of each drive on its COB-ID, one signal per mapped object at its place in the PDO, little
endian, of the object's type. A torque (target 0x6071, actual 0x6077) travels in per mille of
the drive's rated torque 0x6076: where the run names it (`cia402.rated_torque_nm`, the drive's
own is what applies) the signal is scaled to N m, its raw value the per mille; else it is the
per mille. Positions and velocities are the drive's encoder increments (0x608F per
revolution), the time stamp 0x1013 microseconds. Beside them the rest of the predefined
connection set: NMT, SYNC (with the counter when `cia402.feedback` is sync-echo), each drive's
EMCY and heartbeat, the master's heartbeat, and each drive's SDO request and response.

What a DBC cannot say: the statusword and controlword are bit fields (no value table holds
them: the comments name the bits); an SDO's bytes 1-7 are an index, a sub-index and the data of
an expedited transfer only, a segment's are data (its command byte tells: 0x00-0x1F, 0x60-0x7F).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from cantools.database.can import Message, Signal

from ..dbc import MASTER, dbc_text, little_endian_starts, message, signal
from . import codec as p
from .describe import NMT_COMMANDS, NMT_STATES, SDO_LENGTH
from .pdo import (
    MAPPABLE,
    OD_HIGH_RESOLUTION_TIME_STAMP,
    OD_VELOCITY_ACTUAL,
    PdoLayout,
    PdoMap,
)

PROTOCOL = "CANopen CiA 402 (CiA 301 predefined connection set)"
U8, U16, U32 = 8, 16, 32  # field widths, bits
NMT_LENGTH = 2  # command, node id
EMCY_LENGTH = 8  # error code, error register, 5 bytes of the manufacturer's
EMCY_VENDOR_BITS = 40
EMCY = little_endian_starts((U16, U8, EMCY_VENDOR_BITS))
SDO = little_endian_starts((U8, U16, U8, U32))  # command, index, sub-index, data
HEARTBEAT_LENGTH = 1  # the NMT state
TORQUES = frozenset({p.OD_TARGET_TORQUE, p.OD_TORQUE_ACTUAL})
UNITS = {
    p.OD_POSITION_ACTUAL: "increments",
    OD_VELOCITY_ACTUAL: "increments/s",
    OD_HIGH_RESOLUTION_TIME_STAMP: "us",
}
# The EMCY error codes the service and the simulated drive know (vfc_hil.drives.cia402.codec).
EMCY_CODES = {
    p.EMCY_NO_ERROR: "error reset or no error",
    p.EMCY_GENERIC: "generic error",
    p.EMCY_DEVICE_HARDWARE: "device hardware",
    p.EMCY_HEARTBEAT: "life guard or heartbeat error",
    p.EMCY_SYNC_LOST: "SYNC error",
    p.EMCY_OVER_TORQUE: "excess torque",
}
HEARTBEAT_STATE_BITS = 7  # bit 7 is node guarding's toggle bit, not the state
SDO_COMMENT = (
    "Expedited transfers: the command byte (bits 5-7 the command specifier), the index, the "
    "sub-index and up to 4 bytes of data; a segment (command 0x00-0x1F, 0x60-0x7F) carries 7 "
    "bytes of data instead"
)
STATUSWORD_COMMENT = (
    "CiA 402 statusword (0x6041): bits 0-3, 5, 6 the state (0x0027 operation enabled, 0x0040 "
    "switch on disabled, 0x0008 fault), 4 voltage enabled, 7 warning, 9 remote; with "
    "cia402.feedback sync-echo bits 8, 14, 15 echo the SYNC counter's bits 0-2"
)
CONTROLWORD_COMMENT = (
    "CiA 402 controlword (0x6040): 0x0006 shutdown, 0x0007 switch on, 0x000F enable operation, "
    "0x0002 quick stop, 0x0000 disable voltage, 0x0080 fault reset"
)


def signal_name(index: int) -> str:
    """An object's signal name: "Target_Torque" (MAPPABLE's name of 0x6071)."""
    return MAPPABLE[index].name.title().replace(" ", "_").replace("-", "_")


def drive_node(node_id: int) -> str:
    return f"Drive{node_id}"


def _pdo_signals(pdo: PdoMap, node: str, rated_nm: float | None) -> list[Signal]:
    receivers = [MASTER] if pdo.transmit else [node]
    out = []
    starts = little_endian_starts([MAPPABLE[i].bits for i in pdo.objects])
    for index, start in zip(pdo.objects, starts, strict=True):
        kind = MAPPABLE[index]
        scale, unit, comment = 1.0, UNITS.get(index), None
        if index in TORQUES:
            if rated_nm is None:
                unit = "per mille"
                comment = "per mille of the drive's rated torque (0x6076)"
            else:
                scale, unit = rated_nm / p.PER_MILLE, "N m"
                comment = (f"per mille of the rated torque (0x6076), {rated_nm:g} N m "
                           "(cia402.rated_torque_nm of this run), scaled to N m")  # fmt: skip
        elif index == p.OD_STATUSWORD:
            comment = STATUSWORD_COMMENT
        elif index == p.OD_CONTROLWORD:
            comment = CONTROLWORD_COMMENT
        out.append(signal(signal_name(index), start, kind.bits, signed=kind.code.islower(),
                          scale=scale, unit=unit, comment=comment,
                          receivers=receivers))  # fmt: skip
    return out


def _drive_messages(
    node_id: int, layout: PdoLayout, rated_nm: float | None, heartbeat_ms: int
) -> list[Message]:
    node = drive_node(node_id)
    code, register, vendor = EMCY
    msgs = [
        message(pdo.cob_id(node_id), f"{pdo.name}_{node}", pdo.length,
                _pdo_signals(pdo, node, rated_nm), senders=[node if pdo.transmit else MASTER],
                comment=f"{pdo.name} of drive {node_id} (synchronous: every SYNC)")
        for pdo in (*layout.rpdos, *layout.tpdos)
    ]  # fmt: skip
    msgs += [
        message(p.EMCY_BASE + node_id, f"EMCY_{node}", EMCY_LENGTH, [
            signal("Error_Code", code, U16, choices=EMCY_CODES, receivers=[MASTER]),
            signal("Error_Register", register, U8, receivers=[MASTER],
                   comment="0x1001: bit 0 generic, bit 4 communication"),
            signal("Vendor", vendor, EMCY_VENDOR_BITS, receivers=[MASTER],
                   comment="manufacturer-specific error field"),
        ], senders=[node]),
        _heartbeat(node_id, node, heartbeat_ms),
        message(p.SDO_RX_BASE + node_id, f"SDO_Request_{node}", SDO_LENGTH,
                _sdo_signals([node]), senders=[MASTER], comment=SDO_COMMENT),
        message(p.SDO_TX_BASE + node_id, f"SDO_Response_{node}", SDO_LENGTH,
                _sdo_signals([MASTER]), senders=[node], comment=SDO_COMMENT),
    ]  # fmt: skip
    return msgs


def _sdo_signals(receivers: Sequence[str]) -> list[Signal]:
    command, index, sub, data = SDO
    return [
        signal("Command", command, U8, receivers=receivers),
        signal("Index", index, U16, receivers=receivers),
        signal("Subindex", sub, U8, receivers=receivers),
        signal("Data", data, U32, receivers=receivers),
    ]


def _heartbeat(node_id: int, node: str, period_ms: int) -> Message:
    states = {int(s): name for s, name in NMT_STATES.items()}
    return message(p.HEARTBEAT_BASE + node_id, f"Heartbeat_{node}", HEARTBEAT_LENGTH, [
        signal("NMT_State", 0, HEARTBEAT_STATE_BITS, choices=states),
    ], senders=[node], cycle_time_ms=period_ms)  # fmt: skip


def cia402_dbc(
    node_ids: Sequence[int],
    layout: PdoLayout,
    rated_torque_nm: Mapping[int, float],
    *,
    sync_counter: bool,
    drive_heartbeat_ms: int,
    master_node_id: int,
    master_heartbeat_ms: int,
) -> str:
    """The DBC of the drives `node_ids` under `layout`; `rated_torque_nm` by node id (a drive
    not in it: its torques in per mille), `sync_counter` whether the SYNC carries one."""
    nmt = {int(c): name for c, name in NMT_COMMANDS.items()}
    counter = [signal("Counter", 0, U8, comment="1..0x1019 (cia402.feedback sync-echo)")]
    messages = [
        message(p.NMT_ID, "NMT", NMT_LENGTH, [
            signal("Command", 0, U8, choices=nmt),
            signal("Node_ID", U8, U8, choices={0: "all nodes"}),
        ], senders=[MASTER]),
        message(p.SYNC_ID, "SYNC", len(p.encode_sync(1)) if sync_counter else 0,
                counter if sync_counter else [], senders=[MASTER]),
        _heartbeat(master_node_id, MASTER, master_heartbeat_ms),
    ]  # fmt: skip
    for node_id in node_ids:
        messages += _drive_messages(node_id, layout, rated_torque_nm.get(node_id),
                                    drive_heartbeat_ms)  # fmt: skip
    return dbc_text(PROTOCOL, messages, [MASTER, *map(drive_node, node_ids)])
