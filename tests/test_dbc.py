"""The CAN databases (DBC) of the drive protocols, with which the field's tools decode a run's CAN
log (docs/can-logs.md): cantools loads each; frames the codecs encode decode with it to the
codec's values; ODrive's is held to ODrive's own DBC of firmware 0.6.10; a short lockstep run
writes it beside its CAN log, and every frame of that log decodes with it, the commanded torques
and the positions to what samples.csv logged; `vfc-hil export RUN --dbc` writes the same file
for a run directory written before.
"""

from __future__ import annotations

import itertools
import json
import math
import shutil
import struct
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools
import odrive_can
import pytest
from cantools.database.can import Database

from tests.conftest import CONFIGS
from vfc_hil.cli.main import main
from vfc_hil.config import Config, load_config
from vfc_hil.drives.cia402 import codec as cia402
from vfc_hil.drives.cia402.dbc import cia402_dbc
from vfc_hil.drives.cia402.pdo import PdoLayout
from vfc_hil.drives.framedesc import FrameContext, describe_frame
from vfc_hil.drives.mit import codec as mit
from vfc_hil.drives.mit.dbc import mit_dbc
from vfc_hil.drives.mit.settings import settings_of as mit_settings
from vfc_hil.drives.odrive import codec as odrive
from vfc_hil.drives.odrive.dbc import odrive_dbc
from vfc_hil.drives.odrive.settings import settings_of as odrive_settings
from vfc_hil.rundir.canlog import cycle_starts, read_can_log
from vfc_hil.rundir.dbc import dbc_of
from vfc_hil.rundir.samples import read_samples

# ODrive's own DBC, which odrive-can ships: Axis0..Axis7 (node ids 0-7), firmware 0.6.10.
ODRIVES_DBC = "odrive-cansimple-0.6.10"
ODRIVES_NODES = range(8)
# The two messages whose length ours gives as the service sends them (4), ODrive's as 8.
SHORTER = {"Set_Axis_State": (4, 8), "Set_Input_Torque": (4, 8)}
CONFIG = {"cia402": "arm.yaml", "odrive": "arm-odrive.yaml", "mit": "arm-mit.yaml"}
# The CiA 402 run maps every object the cyclic path can carry, over three TPDOs, and echoes
# the SYNC counter: its DBC follows that mapping, not the simulated drive's power-on one.
RICH_TPDOS = "[[0x6041, 0x6064], [0x6077, 0x1013], [0x606C]]"
CIA402_SETS = (f"cia402.pdo.tpdo={RICH_TPDOS}", "cia402.feedback=sync-echo")
DURATION_S = "0.25"  # 100 cycles
US_PER_S = 1e6
# The MIT firmware computes in single precision, the DBC's tools in double: a value differs in
# the float32 rounding of the arithmetic, a few steps of 2^-23 of the range's magnitude.
FLOAT32_STEPS = 4 * 2.0**-23


def load(text: str) -> Database:
    db = cantools.database.load_string(text, database_format="dbc")
    assert isinstance(db, Database)
    return db


def decode(db: Database, msg: can.Message | tuple[int, bytes], **kw: Any) -> dict[str, Any]:
    """The raw or scaled values (decode_choices=False unless `kw` says otherwise)."""
    frame_id, data = (msg.arbitration_id, msg.data) if isinstance(msg, can.Message) else msg
    got = db.decode_message(frame_id, bytes(data), **{"decode_choices": False, **kw})
    assert isinstance(got, dict)
    return got


def named(db: Database, frame: tuple[int, bytes], signal: str) -> str:
    """A signal's value as its value table names it."""
    return str(decode(db, frame, decode_choices=True)[signal])


def shipped(protocol: str, *sets: str) -> Config:
    return load_config(str(CONFIGS / CONFIG[protocol]), list(sets))


# --- each protocol's DBC loads, and says the bus the configuration has --------------------
def test_each_protocols_dbc_loads_with_its_messages_on_their_ids() -> None:
    ids = {
        p: {(m.name, m.frame_id, m.length) for m in load(dbc_of(shipped(p))).messages}
        for p in CONFIG
    }
    assert ids["cia402"] == {
        ("NMT", 0x000, 2), ("SYNC", 0x080, 0), ("Heartbeat_Master", 0x764, 1),
        ("RPDO1_Drive1", 0x201, 4), ("TPDO1_Drive1", 0x181, 8), ("EMCY_Drive1", 0x081, 8),
        ("Heartbeat_Drive1", 0x701, 1), ("SDO_Request_Drive1", 0x601, 8),
        ("SDO_Response_Drive1", 0x581, 8),
        ("RPDO1_Drive2", 0x202, 4), ("TPDO1_Drive2", 0x182, 8), ("EMCY_Drive2", 0x082, 8),
        ("Heartbeat_Drive2", 0x702, 1), ("SDO_Request_Drive2", 0x602, 8),
        ("SDO_Response_Drive2", 0x582, 8),
    }  # fmt: skip
    per_axis = {("Heartbeat", 0x01, 8), ("Estop", 0x02, 0), ("Get_Error", 0x03, 8),
                ("RxSdo", 0x04, 8), ("TxSdo", 0x05, 8), ("Set_Axis_State", 0x07, 4),
                ("Get_Encoder_Estimates", 0x09, 8), ("Set_Controller_Mode", 0x0B, 8),
                ("Set_Input_Torque", 0x0E, 4), ("Clear_Errors", 0x18, 1)}  # fmt: skip
    assert ids["odrive"] == {
        (f"Axis{n}_{name}", n << 5 | cmd, length) for n in (1, 2) for name, cmd, length in per_axis
    }
    assert ids["mit"] == {("Command_Motor1", 1, 8), ("Command_Motor2", 2, 8), ("Reply", 0, 6)}


def test_the_service_is_the_master_and_each_drive_a_node_of_its_own() -> None:
    nodes = {p: [n.name for n in load(dbc_of(shipped(p))).nodes] for p in CONFIG}
    assert nodes == {
        "cia402": ["Master", "Drive1", "Drive2"],
        "odrive": ["Master", "ODrive_Axis1", "ODrive_Axis2"],
        "mit": ["Master", "Motor1", "Motor2"],
    }


# --- ODrive: ODrive's own DBC, message by message ---------------------------------------------
@pytest.fixture(scope="module")
def odrives() -> Database:
    db = odrive_can.get_dbc(ODRIVES_DBC)
    assert isinstance(db, Database)
    assert db.version == "0.6.10"
    return db


def ours_for_odrives_nodes() -> Database:
    n = len(ODRIVES_NODES)
    return load(odrive_dbc(ODRIVES_NODES, 100, [1.0] * n, [1] * n))


def test_odrive_says_what_odrives_own_dbc_says(odrives: Database) -> None:
    """Every message: the same id and name, the same signals (position, width, byte order,
    sign, float, scaling, unit), every value name ODrive's; only the two setters' lengths
    differ, ours the 4 bytes the service sends."""
    ours = ours_for_odrives_nodes()
    lengths = {}
    for m in ours.messages:
        theirs = odrives.get_message_by_frame_id(m.frame_id)
        assert theirs.name == m.name
        short = m.name.split("_", 1)[1]
        lengths[short] = (m.length, theirs.length)
        assert {s.name for s in theirs.signals} == {s.name for s in m.signals}, m.name
        for s in m.signals:
            t = theirs.get_signal_by_name(s.name)
            assert (s.start, s.length, s.byte_order, s.is_signed, s.is_float, s.scale,
                    s.offset) == (t.start, t.length, t.byte_order, t.is_signed, t.is_float,
                                  t.scale, t.offset), (m.name, s.name)  # fmt: skip
            assert (s.unit or "") == (t.unit or ""), (m.name, s.name)
            mine = {int(k): str(v) for k, v in (s.choices or {}).items()}
            theirs_ = {int(k): str(v) for k, v in (t.choices or {}).items()}
            assert mine.items() <= theirs_.items(), (m.name, s.name)
    assert {k: v for k, v in lengths.items() if v[0] != v[1]} == SHORTER


def codec_frames(node: int) -> list[tuple[odrive.Command, bytes, dict[str, Any]]]:
    """Frames of every message the codec encodes, and the raw values in them."""
    C = odrive.Command
    hb = odrive.Heartbeat(int(odrive.ODriveError.DRV_FAULT | odrive.ODriveError.MISSING_INPUT),
                          odrive.AxisState.CLOSED_LOOP_CONTROL, odrive.ProcedureResult.TIMEOUT,
                          trajectory_done=True)  # fmt: skip
    return [
        (C.HEARTBEAT, odrive.encode_heartbeat(hb),
         {"Axis_Error": 0x60, "Axis_State": 8, "Procedure_Result": 11, "Trajectory_Done_Flag": 1}),
        (C.ESTOP, odrive.encode_estop(), {}),
        (C.GET_ERROR, odrive.encode_get_error(odrive.ErrorStatus(0x0100_0000, 0x0200_0000)),
         {"Active_Errors": 0x0100_0000, "Disarm_Reason": 0x0200_0000}),
        (C.RX_SDO, odrive.encode_rx_sdo_write_u32(0x1234, 0xDEADBEEF),
         {"Opcode": 1, "Endpoint_ID": 0x1234, "Reserved": 0, "Value": 0xDEADBEEF}),
        (C.TX_SDO, odrive.encode_tx_sdo_u32(0x0ABC, 7),
         {"Reserved0": 0, "Endpoint_ID": 0x0ABC, "Reserved1": 0, "Value": 7}),
        (C.SET_AXIS_STATE, odrive.encode_set_axis_state(odrive.AxisState.IDLE),
         {"Axis_Requested_State": 1}),
        (C.GET_ENCODER_ESTIMATES,
         odrive.encode_encoder_estimates(odrive.EncoderEstimates(-2.375, 0.1)),
         {"Pos_Estimate": -2.375, "Vel_Estimate": odrive.quantise_turns(0.1)}),
        (C.SET_CONTROLLER_MODE, odrive.encode_set_controller_mode(
            odrive.ControlMode.TORQUE_CONTROL, odrive.InputMode.PASSTHROUGH),
         {"Control_Mode": 1, "Input_Mode": 1}),
        (C.SET_INPUT_TORQUE, odrive.encode_set_input_torque(-1.5e-3),
         {"Input_Torque": odrive.quantise_torque(-1.5e-3)}),
        (C.CLEAR_ERRORS, odrive.encode_clear_errors(identify=True), {"Identify": 1}),
    ]  # fmt: skip


@pytest.mark.parametrize("node", [3, 7])
def test_odrive_frames_of_the_codec_decode_alike_with_ours_and_odrives(
    odrives: Database, node: int
) -> None:
    ours = ours_for_odrives_nodes()
    frames = codec_frames(node)
    assert {cmd for cmd, _, _ in frames} == {
        odrive.split_id(m.frame_id)[1] for m in ours.messages
    }  # every message ours has
    for cmd, data, values in frames:
        frame = (odrive.arbitration_id(node, cmd), data)
        assert decode(ours, frame) == values, cmd.name
        # ODrive's declares 8 bytes for the two setters the service sends 4 of
        truncated = len(data) < odrives.get_message_by_frame_id(frame[0]).length
        assert decode(odrives, frame, allow_truncated=truncated) == values, cmd.name
    # An SDO read is the 4-byte header: decoded as far as it goes.
    read = (odrive.arbitration_id(node, odrive.Command.RX_SDO), odrive.encode_rx_sdo_read(0x55))
    expected = {"Opcode": 0, "Endpoint_ID": 0x55, "Reserved": 0}
    assert decode(ours, read, allow_truncated=True) == expected
    assert decode(odrives, read, allow_truncated=True) == expected


def test_odrive_node_ids_beyond_odrives_eight_have_their_messages() -> None:
    """A run may configure any node id up to 0x3E; ODrive's DBC stops at 7."""
    db = load(odrive_dbc((20, 0x3E), 100, (1.0, 1.0), (1, 1)))
    torque = odrive.arbitration_id(0x3E, odrive.Command.SET_INPUT_TORQUE)
    assert db.get_message_by_frame_id(torque).name == "Axis62_Set_Input_Torque"
    assert decode(db, (torque, odrive.encode_set_input_torque(2.5))) == {"Input_Torque": 2.5}
    assert {m.frame_id >> odrive.CMD_ID_BITS for m in db.messages} == {20, 0x3E}


def test_odrive_value_names_are_the_codecs_enums() -> None:
    db = ours_for_odrives_nodes()
    state = db.get_message_by_name("Axis3_Heartbeat").get_signal_by_name("Axis_State")
    assert {int(k): str(v) for k, v in (state.choices or {}).items()} == {
        int(s): s.name for s in odrive.AxisState
    }
    frame = (
        odrive.arbitration_id(3, odrive.Command.HEARTBEAT),
        odrive.encode_heartbeat(odrive.Heartbeat(axis_state=odrive.AxisState.IDLE)),
    )
    assert named(db, frame, "Axis_State") == "IDLE"


# --- CiA 402: the PDO mapping the run configured, and the predefined connection set --------
LAYOUTS = [
    PdoLayout.from_lists([[0x6040, 0x6071]], [[0x6041, 0x6064, 0x6077]]),
    PdoLayout.from_lists([[0x6071, 0x6040]], [[0x6064, 0x6041], [0x1013, 0x606C]]),
    PdoLayout.from_lists([[0x6040, 0x6071]], [[0x6041], [0x6064], [0x6077], [0x606C, 0x1013]]),
]
SIGNAL = {0x6040: "Controlword", 0x6071: "Target_Torque", 0x6041: "Statusword",
          0x6064: "Position_Actual", 0x6077: "Torque_Actual", 0x606C: "Velocity_Actual",
          0x1013: "High_Resolution_Time_Stamp"}  # fmt: skip
VALUES = {0x6040: 0x000F, 0x6071: -123, 0x6041: 0x4237, 0x6064: -2_000_000_123,
          0x6077: 321, 0x606C: -40_000, 0x1013: 4_000_000_000}  # fmt: skip
RATED = {5: 50.0, 6: 5.0}


def cia402_db(layout: PdoLayout, rated: Mapping[int, float] = RATED, **kw: Any) -> Database:
    args = {"sync_counter": False, "drive_heartbeat_ms": 100, "master_node_id": 100,
            "master_heartbeat_ms": 50, **kw}  # fmt: skip
    return load(cia402_dbc((5, 6), layout, rated, **args))


@pytest.mark.parametrize("layout", LAYOUTS, ids=["default", "swapped", "four-tpdos"])
def test_cia402_each_pdo_on_its_cob_id_each_object_where_the_mapping_puts_it(
    layout: PdoLayout,
) -> None:
    """The bytes PdoLayout packs decode to the values, the torques in N m of each drive's rated
    torque (per mille times rated / 1000), positions and velocities in increments."""
    db = cia402_db(layout)
    for node, rated in RATED.items():
        for pdo in (*layout.rpdos, *layout.tpdos):
            data = pdo.format.pack(*(VALUES[i] for i in pdo.objects))
            msg = db.get_message_by_frame_id(pdo.cob_id(node))
            assert (msg.name, msg.length) == (f"{pdo.name}_Drive{node}", len(data))
            got = decode(db, (pdo.cob_id(node), data))
            want: dict[str, Any] = {SIGNAL[i]: VALUES[i] for i in pdo.objects}
            for i in set(pdo.objects) & {0x6071, 0x6077}:
                want[SIGNAL[i]] = pytest.approx(cia402.permille_to_torque(VALUES[i], rated),
                                                rel=1e-15)  # fmt: skip
            assert got == want
            raw = decode(db, (pdo.cob_id(node), data), scaling=False)
            assert raw == {SIGNAL[i]: VALUES[i] for i in pdo.objects}  # the per mille itself


def test_cia402_a_drive_without_a_rated_torque_has_its_torques_in_per_mille() -> None:
    db = cia402_db(LAYOUTS[0], rated={5: 50.0})
    rpdo = LAYOUTS[0].rpdos[0]
    assert decode(db, (rpdo.cob_id(6), cia402.encode_rpdo(0x0F, -123)))["Target_Torque"] == -123
    signal = db.get_message_by_frame_id(rpdo.cob_id(6)).get_signal_by_name("Target_Torque")
    assert (signal.scale, signal.unit) == (1, "per mille")


def test_cia402_nmt_sync_heartbeat_emcy_and_sdo() -> None:
    db = cia402_db(LAYOUTS[0], sync_counter=True)
    nmt = (cia402.NMT_ID, cia402.encode_nmt(cia402.NmtCommand.RESET_NODE, 0))
    assert decode(db, nmt) == {"Command": 0x81, "Node_ID": 0}
    assert named(db, nmt, "Command") == "reset node"
    assert decode(db, (cia402.SYNC_ID, cia402.encode_sync(7))) == {"Counter": 7}
    for node_id in (5, 100):  # a drive's and the master's
        beat = (cia402.HEARTBEAT_BASE + node_id,
                cia402.encode_heartbeat(cia402.NmtState.PRE_OPERATIONAL))  # fmt: skip
        assert named(db, beat, "NMT_State") == "pre-operational"
    emcy = cia402.Emergency(cia402.EMCY_OVER_TORQUE, cia402.ERROR_REGISTER_GENERIC,
                            bytes.fromhex("0102030405"))  # fmt: skip
    frame = (cia402.EMCY_BASE + 6, emcy.encode())
    assert decode(db, frame) == {"Error_Code": 0x8311, "Error_Register": 1,
                                 "Vendor": 0x0504030201}  # fmt: skip
    assert named(db, frame, "Error_Code") == "excess torque"
    # An expedited SDO download of 0x6040:00 = 0x000F (2 bytes), as vfc-hil's own frame
    # description reads it.
    sdo = struct.pack("<BHBI", 0x2B, 0x6040, 0, 0x000F)
    got = decode(db, (cia402.SDO_RX_BASE + 5, sdo))
    assert got == {"Command": 0x2B, "Index": 0x6040, "Subindex": 0, "Data": 0x000F}
    described = describe_frame(
        "cia402",
        FrameContext(node_ids=(5, 6)),
        can.Message(arbitration_id=0x605, data=sdo, is_extended_id=False),
    )
    v = described["values"]
    assert (v["index"], v["subindex"], v["value"]) == (got["Index"], got["Subindex"], got["Data"])


def test_cia402_a_sync_without_a_counter_has_no_data() -> None:
    assert cia402_db(LAYOUTS[0]).get_message_by_name("SYNC").length == 0


def test_cia402_heartbeats_carry_their_configured_cycle_times() -> None:
    db = load(dbc_of(shipped("cia402", "cia402.heartbeat_period_ms=120",
                             "cia402.master.heartbeat_period_ms=40")))  # fmt: skip
    times = {m.name: m.cycle_time for m in db.messages if m.name.startswith("Heartbeat")}
    assert times == {"Heartbeat_Master": 40, "Heartbeat_Drive1": 120, "Heartbeat_Drive2": 120}


# --- MIT: each actuator's ranges, the reply multiplexed by its first byte -------------------
MIT_RANGES = {3: mit.PRESETS["ak80_9"], 9: mit.PRESETS["ak10_9"]}


def tolerance(lo: float, hi: float) -> float:
    return FLOAT32_STEPS * max(abs(lo), abs(hi))


def test_mit_commands_and_replies_over_each_actuators_ranges() -> None:
    db = load(mit_dbc(MIT_RANGES, (1.0, 1.0), (1, 1)))
    for motor, r in MIT_RANGES.items():
        for values in ((0.3, -4.0, 0.0, 0.0, -7.25), (r.p_max, r.v_min, 12.0, 1.5, r.t_max),
                       (-1e9, 1e9, 0.0, 0.0, -1e9)):  # fmt: skip
            data = mit.encode_command(*values, r)
            got = decode(db, (motor, data))
            want = mit.decode_command(data, r)
            for name, value, lo, hi in (
                ("P_Des", want.p, r.p_min, r.p_max), ("V_Des", want.v, r.v_min, r.v_max),
                ("Kp", want.kp, mit.KP_MIN, r.kp_max), ("Kd", want.kd, mit.KD_MIN, r.kd_max),
                ("T_FF", want.t_ff, r.t_min, r.t_max),
            ):  # fmt: skip
                assert got[name] == pytest.approx(value, abs=tolerance(lo, hi)), (motor, name)
        reply = mit.encode_reply(motor, -2.0, 3.5, -1.25, r)
        want_r = mit.decode_reply(reply, r)
        for data in (reply, reply + bytes(2)):  # and a CubeMars 8-byte reply
            got = decode(db, (mit.MASTER_ID, data))
            assert set(got) == {"Motor_ID", f"P_Motor{motor}", f"V_Motor{motor}",
                                f"T_Motor{motor}"}  # fmt: skip
            assert got["Motor_ID"] == motor
            assert got[f"P_Motor{motor}"] == pytest.approx(
                want_r.p, abs=tolerance(r.p_min, r.p_max)
            )
            assert got[f"V_Motor{motor}"] == pytest.approx(
                want_r.v, abs=tolerance(r.v_min, r.v_max)
            )
            assert got[f"T_Motor{motor}"] == pytest.approx(
                want_r.t, abs=tolerance(r.t_min, r.t_max)
            )


def test_mit_the_ends_of_each_range_are_exact() -> None:
    """0 is the range's min and 2^bits - 1 its max, in single precision, as the firmware has
    them: the signal's offset and scale end there."""
    db = load(mit_dbc(MIT_RANGES, (1.0, 1.0), (1, 1)))
    r = MIT_RANGES[9]
    low = decode(db, (9, bytes(8)))
    assert low == {"P_Des": r.p_min, "V_Des": r.v_min, "Kp": 0.0, "Kd": 0.0, "T_FF": r.t_min}
    top = mit.encode_command(r.p_max, r.v_max, 0.0, 0.0, r.t_max, r)
    assert decode(db, (9, top))["T_FF"] == pytest.approx(r.t_max, abs=1e-12)


def test_mit_the_special_frames_are_named_in_the_commands_comment() -> None:
    db = load(mit_dbc(MIT_RANGES, (1.0, 1.0), (1, 1)))
    message = db.get_message_by_frame_id(3)
    assert "FF FF FF FF FF FF FF FC is enter motor mode, FD exit motor mode, FE set zero" in (
        message.comment or ""
    )
    got = decode(db, (3, mit.ENTER_MOTOR_MODE))  # a command with every field near its max
    r = MIT_RANGES[3]
    assert (got["P_Des"], got["V_Des"], got["Kp"], got["Kd"]) == pytest.approx(
        (r.p_max, r.v_max, r.kp_max, r.kd_max)
    )


# --- a short lockstep run of each protocol: its CAN log decodes to samples.csv -------------
@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One lockstep run of each protocol with --can-log RUN/can.log."""
    out = {}
    for protocol, config in CONFIG.items():
        run = tmp_path_factory.mktemp(f"dbc-{protocol}") / "run"
        sets = CIA402_SETS if protocol == "cia402" else ()
        argv = ["run", "--config", str(CONFIGS / config), "--lockstep", "--duration", DURATION_S,
                "--out", str(run), "--can-log", str(run / "can.log"), "--no-figures",
                "--no-telemetry", "--set", f"bus.channel=vfc-dbc-{uuid.uuid4().hex[:8]}",
                "--set", "stop.controlled=false", "--set", "run.steady_state_from_s=0",
                *(a for s in sets for a in ("--set", s))]  # fmt: skip
        assert main(argv) == 0
        out[protocol] = run
    return out


Windows = list[dict[str, dict[str, Any]]]  # each cycle's frames: message name -> values


def windows(run: Path, db: Database) -> Windows:
    """Every data frame of the run's log decoded with its DBC, grouped by the cycle it belongs
    to (from a cycle's start to the next's), as vfc-hil itself finds the cycles' starts; a
    multiplexed message (MIT's replies) by its name and its multiplexer's value."""
    cfg = load_config(run / "config.yaml")
    log = read_can_log(run / "can.log")
    assert log.error is None
    ctx = FrameContext.from_config(cfg)
    described = [describe_frame(cfg.drives.protocol, ctx, m) for m in log.frames]
    starts = cycle_starts(cfg.drives.protocol, ctx, described)
    out: Windows = []
    for lo, hi in zip(starts, [*starts[1:], len(log.frames)], strict=True):
        cycle: dict[str, dict[str, Any]] = {}
        for msg in log.frames[lo:hi]:
            if msg.is_remote_frame:  # a request: no data, which no DBC can say
                continue
            message = db.get_message_by_frame_id(msg.arbitration_id)
            got = decode(db, msg)
            mux = [s.name for s in message.signals if s.is_multiplexer]
            # the first: the cycle's own (in the last cycle the stop's frames follow it)
            cycle.setdefault("_".join([message.name, *(str(got[m]) for m in mux)]), got)
        out.append(cycle)
    return out


# What a cycle's frames say of joint j, (q rad, tau N m) as samples.csv has them: the position
# in the cycle's feedback; the torque in its command (CiA 402, ODrive: sent before the next
# cycle starts) or, MIT, in the command that starts the next cycle (the cycle is the commands).
Reading = Callable[[Config, Windows, int, int], tuple[float, float]]


def cia402_reading(cfg: Config, w: Windows, k: int, j: int) -> tuple[float, float]:
    node = cfg.drives.node_ids[j]
    counts = w[k][f"TPDO1_Drive{node}"]["Position_Actual"]
    q = counts * (2 * math.pi / cfg.plant.encoder_counts_per_rev[j])
    return q, w[k][f"RPDO1_Drive{node}"]["Target_Torque"]


def odrive_reading(cfg: Config, w: Windows, k: int, j: int) -> tuple[float, float]:
    o, node = odrive_settings(cfg), cfg.drives.node_ids[j]
    g, d = o.gear_ratio[j], o.direction[j]
    turns = w[k][f"Axis{node}_Get_Encoder_Estimates"]["Pos_Estimate"]
    motor_nm = w[k][f"Axis{node}_Set_Input_Torque"]["Input_Torque"]
    return d * turns * 2 * math.pi / g, d * motor_nm * g


def mit_reading(cfg: Config, w: Windows, k: int, j: int) -> tuple[float, float]:
    m, node = mit_settings(cfg), cfg.drives.node_ids[j]
    g, d = m.gear_ratio[j], m.direction[j]
    p = w[k][f"Reply_{node}"][f"P_Motor{node}"]
    return d * p / g, d * g * w[k + 1][f"Command_Motor{node}"]["T_FF"]


def exact(cfg: Config, j: int) -> tuple[float, float]:
    """The same doubles, up to the order of one product's factors."""
    return 0.0, 0.0


def mit_tolerance(cfg: Config, j: int) -> tuple[float, float]:
    """The firmware's single precision against the tools' double (FLOAT32_STEPS)."""
    r, g = mit_settings(cfg).joint_ranges()[j], mit_settings(cfg).gear_ratio[j]
    return tolerance(r.p_min, r.p_max) / g, tolerance(r.t_min, r.t_max) * g


@dataclass(frozen=True)
class Readings:
    """How to read a protocol's cycles from its log, and how close to samples.csv."""

    reading: Reading
    tolerances: Callable[[Config, int], tuple[float, float]]  # (q, tau) for joint j
    # The last cycles whose torque is in samples.csv but in no frame: MIT sends cycle k's in the
    # command that starts cycle k + 1, and after the last the stop's commands start the cycles.
    unsent: int = 0


READINGS = {
    "cia402": Readings(cia402_reading, exact),
    "odrive": Readings(odrive_reading, exact),
    "mit": Readings(mit_reading, mit_tolerance, unsent=1),
}
REL = 1e-12  # of two doubles computed in another order


@pytest.mark.parametrize("protocol", sorted(CONFIG))
def test_a_lockstep_runs_can_log_decodes_with_the_dbc_beside_it_to_samples_csv(
    runs: dict[str, Path], protocol: str
) -> None:
    """Cycle by cycle, every joint's commanded torque and position: what the tools read from the
    log with its DBC is what the run logged."""
    run = runs[protocol]
    summary = json.loads((run / "summary.json").read_text())
    assert (summary["can_log"], summary["can_dbc"]) == ("can.log", "can.dbc")
    cfg = load_config(run / "config.yaml")
    assert (run / "can.dbc").read_bytes() == dbc_of(cfg).encode()
    db = cantools.database.load_file(run / "can.dbc")
    assert isinstance(db, Database)
    w = windows(run, db)
    s = read_samples(run / "samples.csv")
    n = s["cycle"].size
    assert [int(c) for c in s["cycle"]] == list(range(n))
    assert n == round(float(DURATION_S) / cfg.loop.period_s)
    assert len(w) > n  # and the stop's cycles after
    how = READINGS[protocol]
    sent = n - how.unsent
    for j in range(2):
        q_tol, tau_tol = how.tolerances(cfg, j)
        got = [how.reading(cfg, w, k, j) for k in range(n)]
        q, tau = s[f"q{j + 1}"], s[f"tau{j + 1}"]
        assert [g[0] for g in got] == pytest.approx(list(q), rel=REL, abs=q_tol), j
        assert [g[1] for g in got[:sent]] == pytest.approx(list(tau[:sent]), rel=REL,
                                                           abs=tau_tol), j  # fmt: skip
        assert len(set(q)) > 1  # the arm moved: a test that can fail
        assert len(set(tau)) > 1


def test_cia402_the_runs_mapping_its_time_stamps_and_its_sync_echo(runs: dict[str, Path]) -> None:
    """Three TPDOs as configured; each drive's time stamp advances one period per SYNC, its
    statusword echoes the SYNC's counter, its torque actual is the torque of the RPDO before."""
    run = runs["cia402"]
    cfg = load_config(run / "config.yaml")
    w = windows(run, cantools.database.load_file(run / "can.dbc"))  # type: ignore[arg-type]
    n = read_samples(run / "samples.csv")["cycle"].size
    period_us = round(cfg.loop.period_s * US_PER_S)
    for node in cfg.drives.node_ids:
        stamps = [w[k][f"TPDO2_Drive{node}"]["High_Resolution_Time_Stamp"] for k in range(n)]
        assert {b - a for a, b in itertools.pairwise(stamps)} == {period_us}
        for k in range(n):
            sw = w[k][f"TPDO1_Drive{node}"]["Statusword"]
            assert cia402.echoed_counter(sw) == w[k]["SYNC"]["Counter"] & 7
        for k in range(1, n):
            assert (w[k][f"TPDO2_Drive{node}"]["Torque_Actual"]
                    == w[k - 1][f"RPDO1_Drive{node}"]["Target_Torque"])  # fmt: skip
        assert any(w[k][f"TPDO3_Drive{node}"]["Velocity_Actual"] != 0 for k in range(n))


def test_odrive_the_runs_log_decodes_alike_with_odrives_own_dbc(
    runs: dict[str, Path], odrives: Database
) -> None:
    """Every data frame of the run, start-up's and the stop's too: the same message and values
    with ODrive's DBC as with ours (both read an SDO read's header as far as it goes)."""
    run = runs["odrive"]
    ours = cantools.database.load_file(run / "can.dbc")
    assert isinstance(ours, Database)
    seen = set()
    for msg in read_can_log(run / "can.log").frames:
        if msg.is_remote_frame:
            continue
        mine, theirs = (db.get_message_by_frame_id(msg.arbitration_id) for db in (ours, odrives))
        assert mine.name == theirs.name
        seen.add(mine.name.split("_", 1)[1])
        read = mine.name.endswith("RxSdo") and len(msg.data) == odrive.SDO_HEADER_LENGTH
        assert decode(ours, msg, allow_truncated=read) == decode(
            odrives, msg, allow_truncated=len(msg.data) < theirs.length
        )
    assert seen == {"Heartbeat", "Clear_Errors", "Set_Controller_Mode", "RxSdo", "TxSdo",
                    "Set_Axis_State", "Get_Encoder_Estimates", "Set_Input_Torque"}  # fmt: skip


# --- export --dbc: a run directory written before -------------------------------------------
@pytest.fixture
def run_copy(runs: dict[str, Path], tmp_path: Path) -> Path:
    """The ODrive run's directory as a run written before this DBC existed: without it."""
    copy = tmp_path / "run"
    shutil.copytree(runs["odrive"], copy)
    (copy / "can.dbc").unlink()
    summary = json.loads((copy / "summary.json").read_text())
    del summary["can_dbc"]
    (copy / "summary.json").write_text(json.dumps(summary))
    return copy


def test_export_dbc_writes_beside_the_runs_can_log_what_the_run_would_have(
    run_copy: Path, runs: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["export", str(run_copy), "--dbc"]) == 0
    assert capsys.readouterr().out == f"{run_copy / 'can.dbc'}\n"
    assert (run_copy / "can.dbc").read_bytes() == (runs["odrive"] / "can.dbc").read_bytes()
    out = run_copy / "elsewhere.dbc"
    assert main(["export", str(run_copy), "--dbc", str(out)]) == 0
    assert out.read_bytes() == (runs["odrive"] / "can.dbc").read_bytes()


def test_export_dbc_of_a_run_without_a_can_log_is_run_dir_can_dbc(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    summary = json.loads((run_copy / "summary.json").read_text())
    (run_copy / "can.log").unlink()
    (run_copy / "summary.json").write_text(json.dumps({**summary, "can_log": None}))
    assert main(["export", str(run_copy), "--dbc"]) == 0
    assert capsys.readouterr().out == f"{run_copy / 'can.dbc'}\n"
    assert load((run_copy / "can.dbc").read_text()).get_message_by_name("Axis1_Heartbeat")


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["{run}", "--dbc", "{run}/samples.csv"],
         "vfc-hil: error: {run}/samples.csv exists: --force overwrites it"),
        (["{run}", "--dbc", "{run}"],
         "vfc-hil: error: {run} is a directory: give the file to write, e.g. {run}/can.dbc"),
        (["{tmp}", "--dbc"], "vfc-hil: error: {tmp}: not a vfc-hil run directory (no "
         "summary.json, recording.json or samples.csv of ours)"),
        (["{rec}", "--dbc"], "vfc-hil: error: {rec}: no config.yaml (a recording has none): "
         "its drives' node ids and ranges, which the DBC is made of, are unknown"),
    ],
)  # fmt: skip
def test_export_dbc_refused_in_one_line_and_nothing_written(
    run_copy: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
    line: str,
) -> None:  # fmt: skip
    rec = tmp_path / "rec"
    rec.mkdir()
    (rec / "recording.json").write_text(json.dumps({"schema": "vfc-hil/recording/1"}))
    before = sorted(p.name for p in tmp_path.rglob("*"))
    fill = {"tmp": str(tmp_path), "run": str(run_copy), "rec": str(rec)}
    assert main(["export", *(a.format(**fill) for a in args)]) == 2
    assert capsys.readouterr().err == line.format(**fill) + "\n"
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_export_takes_one_of_mcap_rosbag2_and_dbc(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for argv in (["export", str(run_copy), "--mcap", "--dbc"], ["export", str(run_copy)]):
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == (
        "vfc-hil export: error: one of the arguments --mcap --rosbag2 --dbc is required"
    )
    assert "vfc-hil export: error: argument --dbc: not allowed with argument --mcap" in err


# --- beside the log, in and out of a run directory ------------------------------------------
def test_a_new_run_in_the_directory_takes_the_old_runs_dbc_away(run_copy: Path) -> None:
    """A run directory reused: the earlier run's CAN log and DBC go with its other files."""
    from vfc_hil.rundir.layout import reuse_run_dir

    summary = json.loads((run_copy / "summary.json").read_text())
    (run_copy / "can.dbc").write_text("the earlier run's")
    (run_copy / "summary.json").write_text(json.dumps({**summary, "can_dbc": "can.dbc"}))
    reuse_run_dir(run_copy)
    assert not (run_copy / "can.log").exists()
    assert not (run_copy / "can.dbc").exists()


def test_a_dbc_that_cannot_be_written_is_one_line_and_the_run_does_not_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "can.dbc").mkdir()  # where the DBC would go: a directory
    out = tmp_path / "run"
    argv = ["run", "--config", str(CONFIGS / CONFIG["mit"]), "--lockstep", "--duration", "0.1",
            "--out", str(out), "--can-log", str(tmp_path / "can.log"), "--no-telemetry",
            "--set", f"bus.channel=vfc-dbc-{uuid.uuid4().hex[:8]}"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (f"vfc-hil: error: cannot write the CAN log's DBC {tmp_path / 'can.dbc'}: "
                   "Is a directory\n")  # fmt: skip
    assert not out.exists()
