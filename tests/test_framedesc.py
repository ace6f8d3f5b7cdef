"""describe_frame: each protocol's frames, from their exact bytes, to their kind, node, meaning
and values; whatever else is on a bus is "unknown" or "malformed", never an error."""

from __future__ import annotations

from typing import Any

import can
import pytest

from tests.conftest import CONFIGS
from vfc_hil.config import load_config
from vfc_hil.drives.cia402.describe import Cia402Frames
from vfc_hil.drives.framedesc import FrameContext, describe_frame
from vfc_hil.drives.mit import codec as mit
from vfc_hil.drives.mit.describe import MitFrames
from vfc_hil.drives.mit.settings import settings_of as mit_settings
from vfc_hil.drives.odrive import codec as odrive
from vfc_hil.drives.odrive.describe import odrive_name

CIA = FrameContext(node_ids=(1, 2), own=Cia402Frames(rated_torque_nm={1: 50.0, 2: 20.0}))
MINI = mit.PRESETS["mini_cheetah"]
MIT = FrameContext(node_ids=(1, 2), own=MitFrames({1: MINI, 2: MINI}))


def frame(cob: int, hexdata: str = "", **kw: Any) -> can.Message:
    return can.Message(arbitration_id=cob, data=bytes.fromhex(hexdata), is_extended_id=False,
                       **kw)  # fmt: skip


def d(kind: str, node: int | None, meaning: str, /, **values: Any) -> dict[str, Any]:
    return {"kind": kind, "node": node, "meaning": meaning, "values": values}


CIA402_FRAMES = [
    (frame(0x080, "03"), d("SYNC", None, "SYNC counter 3", counter=3)),
    (frame(0x080), d("SYNC", None, "SYNC", counter=None)),
    (frame(0x000, "0101"), d("NMT", 1, "NMT start node 1", command=1, node=1)),
    (frame(0x000, "0200"), d("NMT", None, "NMT stop all nodes", command=2, node=0)),
    (frame(0x000, "8202"), d("NMT", 2, "NMT reset communication node 2", command=0x82, node=2)),
    (frame(0x000, "3301"), d("NMT", 1, "NMT command 0x33 node 1", command=0x33, node=1)),
    (frame(0x201, "0f000c00"),
     d("RPDO1", 1, "RPDO1 node 1: controlword 0x000F (enable operation), target torque 12 "
       "permille (0.6 N m)", controlword=15, command="enable operation",
       target_torque_permille=12, target_torque_nm=0.6)),
    (frame(0x202, "0200f4ff"),
     d("RPDO1", 2, "RPDO1 node 2: controlword 0x0002 (quick stop), target torque -12 permille "
       "(-0.24 N m)", controlword=2, command="quick stop", target_torque_permille=-12,
       target_torque_nm=-0.24)),
    (frame(0x203, "02000000"),  # not a drive of the run: no rated torque
     d("RPDO1", 3, "RPDO1 node 3: controlword 0x0002 (quick stop), target torque 0 permille",
       controlword=2, command="quick stop", target_torque_permille=0)),
    (frame(0x182, "37c3fbffffff0c00"),  # the SYNC counter's echo in bits 8, 14, 15: 7
     d("TPDO1", 2, "TPDO1 node 2: statusword 0xC337 (operation enabled), position -5, torque "
       "actual 12 permille", statusword=0xC337, state="operation enabled", sync_echo=7,
       position_increments=-5, torque_actual_permille=12)),
    (frame(0x181, "5002000000000000"),
     d("TPDO1", 1, "TPDO1 node 1: statusword 0x0250 (switch on disabled), position 0, torque "
       "actual 0 permille", statusword=0x0250, state="switch on disabled", sync_echo=0,
       position_increments=0, torque_actual_permille=0)),
    (frame(0x082, "0050010000000000"),
     d("EMCY", 2, "EMCY node 2: 0x5000 (error register 0x01)", error_code=0x5000,
       error_register=1, vendor="0000000000")),
    (frame(0x081, "0000000000000000"),
     d("EMCY", 1, "EMCY node 1: error reset (error register 0x00)", error_code=0,
       error_register=0, vendor="0000000000")),
    (frame(0x701, "05"), d("heartbeat", 1, "heartbeat node 1: operational", state="operational")),
    (frame(0x702, "7f"),
     d("heartbeat", 2, "heartbeat node 2: pre-operational", state="pre-operational")),
    (frame(0x701, "00"), d("heartbeat", 1, "heartbeat node 1: boot-up", state="boot-up")),
    (frame(0x601, "2b71600000000000"),
     d("SDO request", 1, "SDO request node 1: write 0x6071:00 = 0x0000", command="write",
       index=0x6071, subindex=0, value=0)),
    (frame(0x601, "23161001c8006400"),
     d("SDO request", 1, "SDO request node 1: write 0x1016:01 = 0x006400C8", command="write",
       index=0x1016, subindex=1, value=0x006400C8)),
    (frame(0x601, "4041600000000000"),
     d("SDO request", 1, "SDO request node 1: read 0x6041:00", command="read", index=0x6041,
       subindex=0)),
    (frame(0x581, "6071600000000000"),
     d("SDO response", 1, "SDO response node 1: written 0x6071:00", command="written",
       index=0x6071, subindex=0)),
    (frame(0x581, "4376600050c30000"),
     d("SDO response", 1, "SDO response node 1: read 0x6076:00 = 0x0000C350", command="read",
       index=0x6076, subindex=0, value=50000)),
    (frame(0x582, "4f6160000a000000"),
     d("SDO response", 2, "SDO response node 2: read 0x6061:00 = 0x0A", command="read",
       index=0x6061, subindex=0, value=10)),
    (frame(0x581, "8071600011000906"),
     d("SDO response", 1, "SDO response node 1: abort 0x6071:00: abort code 0x06090011",
       command="abort", index=0x6071, subindex=0, abort_code=0x06090011)),
    (frame(0x581, "4118100004000000"),
     d("SDO response", 1, "SDO response node 1: read 0x1018:00 (segmented)", command="read",
       index=0x1018, subindex=0, segmented=True)),
    (frame(0x581, "0000000000000000"),
     d("SDO response", 1, "SDO response node 1: upload segment", command="upload segment")),
    # Malformed: the protocol's id, the wrong length.
    (frame(0x181, "3706"),
     d("malformed", 1, "TPDO1 node 1: malformed (TPDO1 has 8 bytes, got 2)", expected="TPDO1")),
    (frame(0x201, "0f00"),
     d("malformed", 1, "RPDO1 node 1: malformed (RPDO1 has 4 bytes, got 2)", expected="RPDO1")),
    (frame(0x701, "0505"),
     d("malformed", 1, "heartbeat node 1: malformed (heartbeat has 1 byte, got 2)",
       expected="heartbeat")),
    (frame(0x701, "33"),
     d("malformed", 1, "heartbeat node 1: malformed (unknown NMT state 0x33 in heartbeat)",
       expected="heartbeat")),
    (frame(0x080, "0000"),
     d("malformed", None, "SYNC : malformed (SYNC has no data or a counter of 1..240, got "
       "0000)", expected="SYNC")),
    (frame(0x601, "2b71"),
     d("malformed", 1, "SDO request node 1: malformed (2 bytes, not 8)", expected="SDO request")),
    # Not CiA 402's: another PDO, a remote frame, an extended id.
    (frame(0x281, "00"), d("unknown", None, "unknown frame 0x281")),
    (frame(0x701, is_remote_frame=True), d("unknown", None, "unknown remote frame 0x701")),
    (can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=True),
     d("unknown", None, "unknown frame 0x181")),
    (can.Message(is_error_frame=True), d("error frame", None, "error frame")),
]  # fmt: skip


@pytest.mark.parametrize(("msg", "want"), CIA402_FRAMES, ids=lambda x: getattr(x, "kind", None))
def test_cia402(msg: can.Message, want: dict[str, Any]) -> None:
    assert describe_frame("cia402", CIA, msg) == want


ODRIVE_FRAMES = [
    (frame(0x029, is_remote_frame=True, dlc=8),
     d("Get_Encoder_Estimates request", 1, "Get_Encoder_Estimates request node 1")),
    (frame(0x049),  # a data frame without payload asks too
     d("Get_Encoder_Estimates request", 2, "Get_Encoder_Estimates request node 2")),
    (frame(0x029, "0000a03f000000bf"),
     d("Get_Encoder_Estimates", 1, "Get_Encoder_Estimates node 1: pos 1.25 turns, vel -0.5 "
       "turns/s", pos_turns=1.25, vel_turns_s=-0.5)),
    (frame(0x02E, "0000003e"),
     d("Set_Input_Torque", 1, "Set_Input_Torque node 1: 0.125 N m", input_torque_nm=0.125)),
    (frame(0x047, "08000000"),
     d("Set_Axis_State", 2, "Set_Axis_State node 2: CLOSED_LOOP_CONTROL",
       axis_state="CLOSED_LOOP_CONTROL")),
    (frame(0x02B, "0100000001000000"),
     d("Set_Controller_Mode", 1, "Set_Controller_Mode node 1: TORQUE_CONTROL, PASSTHROUGH",
       control_mode="TORQUE_CONTROL", input_mode="PASSTHROUGH")),
    (frame(0x038, "00"), d("Clear_Errors", 1, "Clear_Errors node 1", identify=False)),
    (frame(0x058, "01"), d("Clear_Errors", 2, "Clear_Errors node 2, identify", identify=True)),
    (frame(0x022), d("Estop", 1, "Estop node 1")),
    (frame(0x021, "0000000008000000"),
     d("Heartbeat", 1, "Heartbeat node 1: CLOSED_LOOP_CONTROL, axis error none, procedure "
       "SUCCESS", axis_error=0, axis_state="CLOSED_LOOP_CONTROL", procedure_result="SUCCESS",
       trajectory_done=False)),
    (frame(0x041, "0000000101030100"),
     d("Heartbeat", 2, "Heartbeat node 2: IDLE, axis error 0x01000000 (WATCHDOG_TIMER_EXPIRED), "
       "procedure DISARMED", axis_error=0x01000000, axis_state="IDLE",
       procedure_result="DISARMED", trajectory_done=True)),
    (frame(0x023, "2000000000000001"),
     d("Get_Error", 1, "Get_Error node 1: active errors 0x00000020 (DRV_FAULT), disarm reason "
       "0x01000000 (WATCHDOG_TIMER_EXPIRED)", active_errors=0x20, disarm_reason=0x01000000)),
    (frame(0x036, "01020304"),
     d("Reboot", 1, "Reboot node 1: 01020304", data="01020304")),
    (frame(0x02E, "0000"),
     d("malformed", 1, "Set_Input_Torque node 1: malformed (Set_Input_Torque has 4 or 8 bytes, "
       "got 2)", expected="Set_Input_Torque")),
    (frame(0x029, "0000c07f"),
     d("malformed", 1, "Get_Encoder_Estimates node 1: malformed (Get_Encoder_Estimates has 8 "
       "bytes, got 4)", expected="Get_Encoder_Estimates")),
    (frame(0x028, "00"), d("unknown", None, "unknown frame 0x028")),  # 0x08: unused
    (frame(0x02E, is_remote_frame=True), d("unknown", None, "unknown remote frame 0x02E")),
    (can.Message(is_error_frame=True), d("error frame", None, "error frame")),
]  # fmt: skip


@pytest.mark.parametrize(("msg", "want"), ODRIVE_FRAMES)
def test_odrive(msg: can.Message, want: dict[str, Any]) -> None:
    got = describe_frame("odrive", FrameContext(), msg)
    assert got == want


def test_odrive_an_estimate_that_is_not_a_number_is_shown_as_it_is() -> None:
    got = describe_frame("odrive", FrameContext(), frame(0x029, "0000c07f00000000"))
    assert got["meaning"] == "Get_Encoder_Estimates node 1: pos nan turns, vel 0 turns/s"
    assert got["values"]["pos_turns"] != got["values"]["pos_turns"]  # NaN


def test_odrive_names_are_cansimples() -> None:
    C = odrive.Command
    commands = (C.SET_INPUT_TORQUE, C.GET_ENCODER_ESTIMATES, C.RX_SDO, C.GET_IQ, C.ENTER_DFU_MODE)
    names = ["Set_Input_Torque", "Get_Encoder_Estimates", "RxSdo", "Get_Iq", "Enter_DFU_Mode"]
    assert [odrive_name(c) for c in commands] == names


MIT_FRAMES = [
    (frame(0x001, "fffffffffffffffc"), d("enter motor mode", 1, "enter motor mode motor 1")),
    (frame(0x002, "fffffffffffffffd"), d("exit motor mode", 2, "exit motor mode motor 2")),
    (frame(0x002, "fffffffffffffffe"), d("set zero", 2, "set zero motor 2")),
    (frame(0x001, "7fff7ff0000008aa"),
     d("command", 1, "command motor 1: t_ff 1.4989 N m, p -0.000190735 rad, v -0.0158768 "
       "rad/s, kp 0, kd 0", p_rad=-0.00019073486328125, v_rad_s=-0.01587677001953125, kp=0.0,
       kd=0.0, t_ff_nm=1.4989013671875)),
    (frame(0x000, "01851e7e08e3"),
     d("reply", 1, "reply motor 1: p 0.499924 rad, v -1 rad/s, t 2 N m",
       p_rad=0.4999237060546875, v_rad_s=-1.0, t_nm=2.0)),
    (frame(0x000, "01851e7e08e3aa"),  # a 7-byte reply: the voltage byte ignored
     d("reply", 1, "reply motor 1: p 0.499924 rad, v -1 rad/s, t 2 N m",
       p_rad=0.4999237060546875, v_rad_s=-1.0, t_nm=2.0)),
    (frame(0x000, "05851e7e08e3"),
     d("reply", 5, "reply motor 5: 05851e7e08e3 (not a drive of the run)", data="05851e7e08e3")),
    (frame(0x005, "7fff7ff0000008aa"),
     d("command", 5, "command motor 5: 7fff7ff0000008aa (not a drive of the run)",
       data="7fff7ff0000008aa")),
    (frame(0x005, "fffffffffffffffc"), d("enter motor mode", 5, "enter motor mode motor 5")),
    (frame(0x001, "7fff"), d("unknown", None, "unknown frame 0x001")),
    (frame(0x000, "0185"), d("unknown", None, "unknown frame 0x000")),
    (frame(0x100, "fffffffffffffffc"), d("unknown", None, "unknown frame 0x100")),
    (frame(0x001, is_remote_frame=True), d("unknown", None, "unknown remote frame 0x001")),
]  # fmt: skip


@pytest.mark.parametrize(("msg", "want"), MIT_FRAMES)
def test_mit(msg: can.Message, want: dict[str, Any]) -> None:
    assert describe_frame("mit", MIT, msg) == want


def test_an_unknown_protocol_describes_nothing() -> None:
    assert describe_frame("canopen-fd", CIA, frame(0x080, "01")) == d(
        "unknown", None, "unknown frame 0x080"
    )


def test_the_context_of_a_configuration() -> None:
    """Each drive's rated torque and MIT ranges, by node id in joint order."""
    cia = FrameContext.from_config(load_config(CONFIGS / "arm.yaml"))
    assert cia.node_ids == (1, 2)
    assert isinstance(cia.own, Cia402Frames)
    assert cia.own.rated_torque_nm == {1: 50.0, 2: 5.0}
    mcfg = load_config(CONFIGS / "arm-mit.yaml")
    ctx = FrameContext.from_config(mcfg)
    assert isinstance(ctx.own, MitFrames)
    assert dict(ctx.own.ranges) == dict(zip(mcfg.drives.node_ids, mit_settings(mcfg).joint_ranges(),
                                            strict=True))  # fmt: skip


def test_cia402_pdos_follow_the_mapping_start_up_wrote() -> None:
    """A layout over two TPDOs, the time stamp in the second, the RPDO's torque first."""
    from vfc_hil.drives.cia402.pdo import PdoLayout

    layout = PdoLayout.from_lists([[0x6071, 0x6040]], [[0x6041, 0x6064], [0x6077, 0x1013]])
    own = Cia402Frames(rated_torque_nm={1: 50.0, 2: 20.0}, pdo_layout=layout)
    ctx = FrameContext(node_ids=(1, 2), own=own)
    assert describe_frame("cia402", ctx, frame(0x181, "374200f40100")) == d(
        "TPDO1", 1, "TPDO1 node 1: statusword 0x4237 (operation enabled), position 128000",
        statusword=0x4237, state="operation enabled", sync_echo=2, position_increments=128_000,
    )  # fmt: skip
    assert describe_frame("cia402", ctx, frame(0x282, "d6ff40e20100")) == d(
        "TPDO2", 2, "TPDO2 node 2: torque actual -42 permille, time stamp 123456 us",
        torque_actual_permille=-42, time_stamp_us=123456,
    )  # fmt: skip
    assert describe_frame("cia402", ctx, frame(0x201, "0c000f00"))["values"] == {
        "controlword": 15, "command": "enable operation", "target_torque_permille": 12,
        "target_torque_nm": 0.6,
    }  # fmt: skip
    assert describe_frame("cia402", ctx, frame(0x181, "3742"))["meaning"] == (
        "TPDO1 node 1: malformed (TPDO1 has 6 bytes, got 2)"
    )
