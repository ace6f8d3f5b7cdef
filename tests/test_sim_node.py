"""The simulated arm on an in-process CAN bus, against python `canopen` as an independent master.

canopen's RemoteNode does the SDO, NMT and PDO-mapping work a third-party master would; raw
frames (SYNC, RPDO, heartbeats, malformed ones) are sent by hand. Each test has its own
channel; every wait is bounded and every wait for "nothing happened" is closed by an SDO round
trip, which the simulation answers only after every frame sent before it.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from unittest import mock
from uuid import uuid4

import can
import canopen
import pytest
from canopen.objectdictionary import ODArray, ODRecord, ODVariable, datatypes, import_od

from firmware_sim.cli import main
from firmware_sim.node import EDS_PATH, SimulatedArm
from tests.socketcand import firmware_sim_heard
from vfc_hil.config import Config, load_config
from vfc_hil.drives.cia402 import codec as c
from vfc_hil.drives.cia402.settings import settings_of as cia402_settings
from vfc_hil.drives.inproc import INTERFACE
from vfc_hil.plant.rigid_body import plant_from_config

REPO = Path(__file__).resolve().parents[1]
WAIT_S = 2.0  # bound on any wait for a frame that should come
SDO_TIMEOUT_S = 1.0
NOTIFIER_POLL_S = 0.05
MASTER_ID = 100


class Recorder(can.Listener):
    """Every frame the master's bus receives, with a bounded wait for a condition on them."""

    def __init__(self) -> None:
        self.frames: list[can.Message] = []
        self._cond = threading.Condition()

    def on_message_received(self, msg: can.Message) -> None:
        with self._cond:
            self.frames.append(msg)
            self._cond.notify_all()

    def of(self, can_id: int) -> list[can.Message]:
        with self._cond:
            return [m for m in self.frames if m.arbitration_id == can_id]

    def wait_count(self, can_id: int, n: int, timeout: float = WAIT_S) -> list[can.Message]:
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                got = [m for m in self.frames if m.arbitration_id == can_id]
                left = deadline - time.monotonic()
                if len(got) >= n or left <= 0:
                    break
                self._cond.wait(left)
        assert len(got) >= n, f"{len(got)} of {n} frames 0x{can_id:03X} within {timeout} s"
        return got

    def clear(self) -> None:
        with self._cond:
            self.frames.clear()


@dataclasses.dataclass
class Rig:
    cfg: Config
    arm: SimulatedArm
    network: canopen.Network
    bus: can.BusABC
    sim_bus: can.BusABC
    rec: Recorder
    nodes: dict[int, canopen.RemoteNode]

    def send(self, can_id: int, data: bytes = b"") -> None:
        self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

    def sync(self) -> None:
        self.send(c.SYNC_ID)

    def barrier(self) -> None:
        """Returns once the simulation has handled every frame sent before."""
        self.nodes[self.ids[0]].sdo[0x1000].raw  # noqa: B018

    @property
    def ids(self) -> tuple[int, int]:
        return self.cfg.drives.node_ids

    def enable(self, node_id: int) -> None:
        node = self.nodes[node_id]
        node.sdo[c.OD_MODES_OF_OPERATION].raw = c.MODE_CST
        for command in c.path_to_operation_enabled(c.State.SWITCH_ON_DISABLED):
            node.sdo[c.OD_CONTROLWORD].raw = c.CONTROLWORD[command]
        assert c.decode_state(node.sdo[c.OD_STATUSWORD].raw) is c.State.OPERATION_ENABLED

    def start_nmt(self) -> None:
        self.send(c.NMT_ID, c.encode_nmt(c.NmtCommand.START, 0))
        self.barrier()


RigFactory = Callable[..., Rig]


def build_rig(cfg: Config, channel: str, inline: bool = False) -> Rig:
    """An arm (clock: cfg.loop.clock) and a canopen master on `channel`, the arm not started:
    on python-can's virtual bus with the arm's receive thread, as firmware-sim has it, or
    (`inline`) on our in-process bus, the arm handling frames inside the sender's send, as
    embedded in the service."""
    interface = INTERFACE if inline else "virtual"
    sim_bus = can.Bus(interface=interface, channel=channel)
    bus = can.Bus(interface=interface, channel=channel)
    network = canopen.Network(bus)
    network.NOTIFIER_CYCLE = NOTIFIER_POLL_S
    rec = Recorder()
    network.listeners.append(rec)  # type: ignore[arg-type]  # any can.Listener works
    network.connect()
    nodes = {}
    for node_id in cfg.drives.node_ids:
        node = network.add_node(node_id, str(EDS_PATH))
        node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
        nodes[node_id] = node
    arm = SimulatedArm(cfg, sim_bus, cfg.loop.clock, inline=inline)
    return Rig(cfg, arm, network, bus, sim_bus, rec, nodes)


def start_rig(rig: Rig) -> Rig:
    """Start the arm and wait for both boot-ups."""
    rig.arm.start()
    for node_id in rig.ids:
        rig.rec.wait_count(c.HEARTBEAT_BASE + node_id, 1)  # the boot-up
    return rig


@pytest.fixture(params=["thread", "inline"])
def make_rig(request: pytest.FixtureRequest) -> Iterator[RigFactory]:
    """Build a started arm and a canopen master on a fresh channel; stop both after. Each test
    runs with the arm on its receive thread (firmware-sim, on python-can's virtual bus) and
    inline (embedded, on the in-process bus)."""
    made: list[Rig] = []

    def make(clock: str = "lockstep", overrides: tuple[str, ...] = ()) -> Rig:
        cfg = load_config(None, [f"loop.clock={clock}", *overrides])
        rig = build_rig(cfg, f"vfc-hil-test-{uuid4()}", inline=request.param == "inline")
        made.append(rig)
        return start_rig(rig)

    yield make
    for rig in made:
        rig.arm.stop()
        rig.network.disconnect()


def default(var: ODVariable) -> int:
    assert isinstance(var.default, int)
    return var.default


# --- the EDS, the codec and canopen agree -----------------------------------------------------
def test_eds_pdo_mapping_equals_the_codec_layouts() -> None:
    node_id = 5
    od = import_od(str(EDS_PATH), node_id)

    def subs(index: int) -> list[int]:
        record = od[index]
        assert isinstance(record, ODRecord)
        return [default(record[i]) for i in range(1, default(record[0]) + 1)]

    assert subs(0x1600) == [0x60400010, 0x60710010]
    assert subs(0x1A00) == [0x60410010, 0x60640020, 0x60770010]
    assert subs(0x1400) == [c.RPDO1_BASE + node_id, 1]
    assert subs(0x1800) == [c.TPDO1_BASE + node_id, 1]
    for index in (0x1400, 0x1800):
        record = od[index]
        assert isinstance(record, ODRecord)
        assert vars(record[1])["default_raw"].replace(" ", "").upper() == (
            f"$NODEID+0X{(c.RPDO1_BASE if index == 0x1400 else c.TPDO1_BASE):X}"
        )
    # Each mapped length is the object's own, and the layouts add up to the codec's frames.
    for mapping, frame in ((0x1600, c.encode_rpdo(0, 0)), (0x1A00, c.encode_tpdo(0, 0, 0))):
        bits = 0
        for entry in subs(mapping):
            var = od[entry >> 16]
            assert isinstance(var, ODVariable)
            assert var.pdo_mappable
            assert len(var) == entry & 0xFF
            bits += entry & 0xFF
        assert bits == 8 * len(frame)


def test_eds_object_types() -> None:
    od = import_od(str(EDS_PATH), 1)
    expected = {
        0x1000: (datatypes.UNSIGNED32, "ro"),
        0x1001: (datatypes.UNSIGNED8, "ro"),
        0x1017: (datatypes.UNSIGNED16, "rw"),
        c.OD_ABORT_CONNECTION_OPTION: (datatypes.INTEGER16, "rw"),
        c.OD_ERROR_CODE: (datatypes.UNSIGNED16, "ro"),
        c.OD_CONTROLWORD: (datatypes.UNSIGNED16, "rw"),
        c.OD_STATUSWORD: (datatypes.UNSIGNED16, "ro"),
        c.OD_QUICK_STOP_OPTION: (datatypes.INTEGER16, "rw"),
        c.OD_MODES_OF_OPERATION: (datatypes.INTEGER8, "rw"),
        c.OD_MODES_OF_OPERATION_DISPLAY: (datatypes.INTEGER8, "ro"),
        c.OD_POSITION_ACTUAL: (datatypes.INTEGER32, "ro"),
        c.OD_TARGET_TORQUE: (datatypes.INTEGER16, "rw"),
        c.OD_RATED_TORQUE: (datatypes.UNSIGNED32, "ro"),
        c.OD_TORQUE_ACTUAL: (datatypes.INTEGER16, "ro"),
    }
    for index, (data_type, access) in expected.items():
        var = od[index]
        assert isinstance(var, ODVariable), hex(index)
        assert (var.data_type, var.access_type) == (data_type, access), hex(index)
    device_type = od[0x1000]
    assert isinstance(device_type, ODVariable)
    assert device_type.default == 0x00020192
    consumer = od[0x1016]
    assert isinstance(consumer, ODArray)
    assert (consumer[0].default, consumer[1].data_type) == (1, datatypes.UNSIGNED32)
    resolution = od[0x608F]
    assert isinstance(resolution, ODRecord)
    assert [resolution[i].data_type for i in (1, 2)] == [datatypes.UNSIGNED32] * 2
    identity = od[0x1018]
    assert isinstance(identity, ODRecord)
    assert identity[0].default == 4


# --- boot, SDO, NMT ------------------------------------------------------------------------
def test_boot_up_then_pre_operational_heartbeats(make_rig: RigFactory) -> None:
    rig = make_rig()
    for node_id in rig.ids:
        first, second = rig.rec.wait_count(c.HEARTBEAT_BASE + node_id, 2)[:2]
        assert bytes(first.data) == b"\x00"  # boot-up
        assert bytes(second.data) == bytes([c.NmtState.PRE_OPERATIONAL])
        assert rig.arm.nmt_state(node_id) is c.NmtState.PRE_OPERATIONAL


def test_sdo_reads_report_the_configuration(make_rig: RigFactory) -> None:
    rig = make_rig()
    for joint, node_id in enumerate(rig.ids):
        node = rig.nodes[node_id]
        assert node.sdo[0x1000].raw == 0x00020192
        assert node.sdo[c.OD_RATED_TORQUE].raw == round(
            cia402_settings(rig.cfg).rated_torque_nm[joint] * 1000
        )
        resolution = node.sdo[c.OD_POSITION_ENCODER_RESOLUTION]
        assert resolution[1].raw == rig.cfg.plant.encoder_counts_per_rev[joint]
        assert resolution[2].raw == 1
        assert node.sdo[c.OD_STATUSWORD].raw == 0x0250
        assert (
            node.sdo[c.OD_PRODUCER_HEARTBEAT_TIME].raw
            == cia402_settings(rig.cfg).heartbeat_period_ms
        )
        counts = rig.arm.plant.encoder_counts()[joint]
        assert node.sdo[c.OD_POSITION_ACTUAL].raw == c.to_int32(counts)


def test_sdo_writes(make_rig: RigFactory) -> None:
    rig = make_rig()
    node_id = rig.ids[1]
    node = rig.nodes[node_id]
    drive = rig.arm.drives[node_id]
    node.sdo[c.OD_MODES_OF_OPERATION].raw = c.MODE_CST
    assert node.sdo[c.OD_MODES_OF_OPERATION_DISPLAY].raw == c.MODE_CST
    node.sdo[c.OD_QUICK_STOP_OPTION].raw = 5
    node.sdo[c.OD_ABORT_CONNECTION_OPTION].raw = 3
    entry = c.heartbeat_consumer_entry(MASTER_ID, 150)
    node.sdo[c.OD_CONSUMER_HEARTBEAT_TIME][1].raw = entry
    assert (drive.mode, drive.quick_stop_option, int(drive.abort_connection_option)) == (10, 5, 3)
    assert node.sdo[c.OD_QUICK_STOP_OPTION].raw == 5
    assert node.sdo[c.OD_CONSUMER_HEARTBEAT_TIME][1].raw == entry
    # 0x1017 restarts canopen's heartbeat producer at the new period.
    node.sdo[c.OD_PRODUCER_HEARTBEAT_TIME].raw = 10
    assert node.sdo[c.OD_PRODUCER_HEARTBEAT_TIME].raw == 10
    rig.rec.clear()
    beats = rig.rec.wait_count(c.HEARTBEAT_BASE + node_id, 4, timeout=0.5)
    assert beats[3].timestamp - beats[0].timestamp < 0.1
    # Values the drive rejects, and read-only objects, abort the transfer.
    rejected = {
        (c.OD_QUICK_STOP_OPTION, 3): 0x06090030,
        (c.OD_ABORT_CONNECTION_OPTION, 7): 0x06090030,
        (c.OD_MODES_OF_OPERATION, 8): 0x06090030,
        (c.OD_STATUSWORD, 0): 0x06010002,
        (c.OD_RATED_TORQUE, 1): 0x06010002,
    }
    for (index, value), code in rejected.items():
        with pytest.raises(canopen.SdoAbortedError) as info:
            node.sdo[index].raw = value
        assert info.value.code == code, hex(index)
    assert (drive.mode, drive.quick_stop_option) == (10, 5)


def test_enable_over_sdo(make_rig: RigFactory) -> None:
    rig = make_rig()
    node = rig.nodes[rig.ids[0]]
    node.sdo[c.OD_MODES_OF_OPERATION].raw = c.MODE_CST
    for controlword, statusword in ((0x06, 0x0231), (0x07, 0x0233), (0x0F, 0x0237)):
        node.sdo[c.OD_CONTROLWORD].raw = controlword
        assert node.sdo[c.OD_STATUSWORD].raw == statusword
        assert node.sdo[c.OD_CONTROLWORD].raw == controlword
    assert rig.arm.drives[rig.ids[0]].state is c.State.OPERATION_ENABLED
    assert rig.arm.drives[rig.ids[1]].state is c.State.SWITCH_ON_DISABLED


def test_nmt_start_stop_and_reset(make_rig: RigFactory) -> None:
    rig = make_rig()
    a, b = rig.ids
    rig.nodes[a].sdo[c.OD_PRODUCER_HEARTBEAT_TIME].raw = 10
    rig.enable(a)
    rig.start_nmt()
    assert [rig.arm.nmt_state(i) for i in rig.ids] == [c.NmtState.OPERATIONAL] * 2
    # NMT stop of an enabled drive is a quick stop; its heartbeat says STOPPED.
    rig.nodes[a].nmt.send_command(c.NmtCommand.STOP)
    rig.barrier()
    assert rig.arm.nmt_state(a) is c.NmtState.STOPPED
    assert rig.arm.nmt_state(b) is c.NmtState.OPERATIONAL
    assert rig.arm.drives[a].state is c.State.QUICK_STOP_ACTIVE
    rig.rec.clear()
    beat = rig.rec.wait_count(c.HEARTBEAT_BASE + a, 1)[0]
    assert bytes(beat.data) == bytes([c.NmtState.STOPPED])
    # Reset node: a new boot-up, back in PRE-OPERATIONAL, the drive powered up afresh.
    rig.rec.clear()
    rig.nodes[a].nmt.send_command(c.NmtCommand.RESET_NODE)
    first = rig.rec.wait_count(c.HEARTBEAT_BASE + a, 1)[0]
    assert bytes(first.data) == b"\x00"
    assert rig.arm.nmt_state(a) is c.NmtState.PRE_OPERATIONAL
    assert rig.arm.drives[a].state is c.State.SWITCH_ON_DISABLED
    assert rig.nodes[a].sdo[c.OD_PRODUCER_HEARTBEAT_TIME].raw == (
        cia402_settings(rig.cfg).heartbeat_period_ms
    )


# --- the cyclic path ---------------------------------------------------------------------------
def test_canopen_pdo_machinery_agrees_with_the_codec(make_rig: RigFactory) -> None:
    rig = make_rig()
    node_id = rig.ids[0]
    node = rig.nodes[node_id]
    node.tpdo.read()  # the mapping, read from the drive's 0x1800 / 0x1A00 over SDO
    node.rpdo.read()
    tpdo, rpdo = node.tpdo[1], node.rpdo[1]
    assert (tpdo.cob_id, tpdo.trans_type, tpdo.enabled) == (c.TPDO1_BASE + node_id, 1, True)
    assert (rpdo.cob_id, rpdo.trans_type) == (c.RPDO1_BASE + node_id, 1)
    assert [v.index for v in tpdo.map] == [0x6041, 0x6064, 0x6077]
    # canopen packs an RPDO exactly as the codec does.
    rpdo[c.OD_CONTROLWORD].raw = 0x000F
    rpdo[c.OD_TARGET_TORQUE].raw = -123
    assert bytes(rpdo.data) == c.encode_rpdo(0x000F, -123)
    # Enable, run one cycle with a torque, and decode the TPDO both ways.
    rig.enable(node_id)
    rig.start_nmt()
    rig.send(c.RPDO1_BASE + node_id, c.encode_rpdo(0x000F, 150))
    rig.sync()
    frame = rig.rec.wait_count(c.TPDO1_BASE + node_id, 1)[0]
    assert tpdo.is_received  # canopen handled it before our recorder saw it
    statusword, position, torque = c.decode_tpdo(frame.data)
    assert (statusword, torque) == (0x0237, 150)
    assert position == c.to_int32(rig.arm.plant.encoder_counts()[0])
    assert tpdo[c.OD_STATUSWORD].raw == statusword
    assert tpdo[c.OD_POSITION_ACTUAL].raw == position
    assert tpdo[c.OD_TORQUE_ACTUAL].raw == torque


def test_rpdo_takes_effect_at_the_next_sync(make_rig: RigFactory) -> None:
    rig = make_rig()
    a, b = rig.ids
    rig.enable(a)
    rig.enable(b)  # at zero torque: joint 2 leaves its support too
    rig.start_nmt()
    period = rig.cfg.loop.period_s
    reference = plant_from_config(
        dataclasses.replace(
            rig.cfg, plant=dataclasses.replace(rig.cfg.plant, actuation_delay_cycles=0)
        )
    )
    rig.sync()  # 1: nothing commanded yet; the first SYNC reports t = 0
    rig.rec.wait_count(c.TPDO1_BASE + a, 1)
    rig.send(c.RPDO1_BASE + a, c.encode_rpdo(0x000F, 200))
    rig.barrier()
    drive = rig.arm.drives[a]
    assert drive.torque_permille == 0  # received, not applied
    assert rig.nodes[a].sdo[c.OD_TORQUE_ACTUAL].raw == 0
    assert rig.arm.plant.applied_torque == (0.0, 0.0)
    rig.sync()  # 2: applied now, held until SYNC 3
    tpdos = rig.rec.wait_count(c.TPDO1_BASE + a, 2)
    assert [c.decode_tpdo(m.data)[2] for m in tpdos] == [0, 200]
    assert c.decode_tpdo(rig.rec.wait_count(c.TPDO1_BASE + b, 2)[1].data)[2] == 0
    torque = 200 / 1000 * cia402_settings(rig.cfg).rated_torque_nm[0]
    assert rig.arm.plant.applied_torque == (torque, 0.0)
    reference.advance(period)  # 1 -> 2 with zero torque
    reference.command((torque, 0.0))
    rig.sync()  # 3
    rig.rec.wait_count(c.TPDO1_BASE + a, 3)
    reference.advance(period)  # 2 -> 3 with the torque of the RPDO
    assert rig.arm.plant.state == reference.state


def test_pdos_are_ignored_before_nmt_start(make_rig: RigFactory) -> None:
    rig = make_rig()
    a = rig.ids[0]
    rig.enable(a)
    rig.send(c.RPDO1_BASE + a, c.encode_rpdo(0x000F, 300))
    rig.sync()
    rig.barrier()
    assert rig.rec.of(c.TPDO1_BASE + a) == []
    assert rig.arm.stats["ignored_pdo"] == 1
    assert rig.arm.drives[a].target_torque_permille == 0
    assert rig.arm.plant.time_s == 0.0  # held while not operational
    rig.start_nmt()
    rig.sync()
    frame = rig.rec.wait_count(c.TPDO1_BASE + a, 1)[0]
    assert c.decode_tpdo(frame.data)[2] == 0  # the pre-operational RPDO was dropped


def test_lockstep_advances_exactly_one_period_per_sync(make_rig: RigFactory) -> None:
    """N SYNCs with zero torque: the first reports t = 0, each further one advances exactly T
    (a drive enabled with a zero target lets its joint go)."""
    rig = make_rig("lockstep")
    for node_id in rig.ids:
        rig.enable(node_id)
    rig.start_nmt()
    n = 200
    for _ in range(n):
        rig.sync()
    for node_id in rig.ids:
        rig.rec.wait_count(c.TPDO1_BASE + node_id, n)
    reference = plant_from_config(rig.cfg)
    first = c.decode_tpdo(rig.rec.of(c.TPDO1_BASE + rig.ids[1])[0].data)
    assert first[1] == c.to_int32(reference.encoder_counts()[1])
    for _ in range(n - 1):
        reference.advance(rig.cfg.loop.period_s)
    assert rig.arm.sync_count == n
    assert rig.arm.plant.state == reference.state
    assert rig.arm.plant.time_s == reference.time_s
    assert rig.arm.plant.state != plant_from_config(rig.cfg).state  # it did fall under gravity
    last = c.decode_tpdo(rig.rec.of(c.TPDO1_BASE + rig.ids[1])[-1].data)
    assert last[1] == c.to_int32(reference.encoder_counts()[1])


def test_realtime_advances_by_the_wall_clock(make_rig: RigFactory) -> None:
    """The clock starts as the first drive is enabled (it produces torque from then on, and
    the arm moves under it), and runs on the wall clock from SYNC to SYNC."""
    rig = make_rig("realtime")
    started = time.perf_counter()  # before the enable: the arm's time is within elapsed
    rig.enable(rig.ids[0])
    rig.start_nmt()
    time.sleep(0.02)
    rig.sync()
    rig.rec.wait_count(c.TPDO1_BASE + rig.ids[0], 1)
    assert 0.02 <= rig.arm.plant.time_s <= time.perf_counter() - started
    time.sleep(0.05)
    rig.sync()
    rig.rec.wait_count(c.TPDO1_BASE + rig.ids[0], 2)
    elapsed = time.perf_counter() - started
    assert 0.06 < rig.arm.plant.time_s <= elapsed + 0.01


# --- supervision ---------------------------------------------------------------------------
def test_heartbeat_consumer_quick_stops_both_drives(make_rig: RigFactory) -> None:
    rig = make_rig(overrides=("cia402.master.drive_consumer_timeout_ms=100",))
    timeout_s = cia402_settings(rig.cfg).master.drive_consumer_timeout_ms / 1000
    master = c.HEARTBEAT_BASE + cia402_settings(rig.cfg).master.node_id
    for node_id in rig.ids:
        node = rig.nodes[node_id]
        node.sdo[c.OD_ABORT_CONNECTION_OPTION].raw = 3
        node.sdo[c.OD_QUICK_STOP_OPTION].raw = 5  # stay in quick stop active, to be seen
        node.sdo[c.OD_CONSUMER_HEARTBEAT_TIME][1].raw = c.heartbeat_consumer_entry(
            cia402_settings(rig.cfg).master.node_id,
            cia402_settings(rig.cfg).master.drive_consumer_timeout_ms,
        )
        rig.enable(node_id)
    rig.start_nmt()
    # Watching starts at the first heartbeat: a master silent from the start trips nothing.
    time.sleep(1.5 * timeout_s)
    rig.barrier()
    assert all(rig.rec.of(c.EMCY_BASE + i) == [] for i in rig.ids)
    for i in range(5):
        if i:
            time.sleep(timeout_s / 4)
        rig.send(master, bytes([c.NmtState.OPERATIONAL]))
        last_beat = time.time()  # the clock of virtual-bus timestamps
    for node_id in rig.ids:
        assert rig.arm.drives[node_id].state is c.State.OPERATION_ENABLED
    margin_s = 0.2
    for node_id in rig.ids:
        emcy = rig.rec.wait_count(c.EMCY_BASE + node_id, 1, timeout=timeout_s + margin_s)[0]
        assert bytes(emcy.data) == bytes.fromhex("3081110000000000")
        assert timeout_s - 0.01 <= emcy.timestamp - last_beat <= timeout_s + margin_s
        statusword = rig.nodes[node_id].sdo[c.OD_STATUSWORD].raw
        assert c.decode_state(statusword) is c.State.QUICK_STOP_ACTIVE
        assert rig.nodes[node_id].sdo[c.OD_ERROR_CODE].raw == c.EMCY_HEARTBEAT
    assert rig.arm.stats["heartbeat_lost"] == 2


def test_malformed_frames_do_not_kill_the_node(make_rig: RigFactory) -> None:
    rig = make_rig()
    a, b = rig.ids
    rig.nodes[a].sdo[c.OD_CONSUMER_HEARTBEAT_TIME][1].raw = c.heartbeat_consumer_entry(
        MASTER_ID, 1000
    )
    rig.start_nmt()
    bad = [
        (c.RPDO1_BASE + a, b"\x0f\x00\x00"),
        (c.RPDO1_BASE + b, b"\x0f\x00\x00\x00\x00"),
        (c.RPDO1_BASE + a, b""),
        (c.SYNC_ID, b"\x01\x02"),
        (c.NMT_ID, b"\x01"),
        (c.NMT_ID, b"\x02\x00\x00"),
        (c.NMT_ID, b"\x55\x00"),  # no such command
        (c.HEARTBEAT_BASE + MASTER_ID, b"\x05\x00"),
        (c.HEARTBEAT_BASE + MASTER_ID, b"\x42"),  # no such NMT state
        (c.SDO_RX_BASE + a, b""),
        (c.SDO_RX_BASE + b, b"\x40\x00\x10"),
    ]
    for can_id, data in bad:
        rig.send(can_id, data)
    rig.barrier()
    assert rig.arm.stats["malformed"] == len(bad)
    assert rig.arm.stats["errors"] == 0
    assert [rig.arm.nmt_state(i) for i in rig.ids] == [c.NmtState.OPERATIONAL] * 2
    rig.sync()
    for node_id in rig.ids:
        frame = rig.rec.wait_count(c.TPDO1_BASE + node_id, 1)[0]
        assert c.decode_tpdo(frame.data)[0] == 0x0250
    assert rig.nodes[b].sdo[0x1000].raw == 0x00020192


def test_a_handler_bug_faults_the_drives_instead_of_killing_the_node(
    make_rig: RigFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    rig = make_rig()
    rig.start_nmt()

    def broken(dt: float) -> None:
        raise ZeroDivisionError("simulated bug")

    monkeypatch.setattr(rig.arm.plant, "advance", broken)
    rig.sync()
    for node_id in rig.ids:
        emcy = rig.rec.wait_count(c.EMCY_BASE + node_id, 1)[0]
        assert bytes(emcy.data) == bytes.fromhex("0010010000000000")  # 0x1000 generic
        assert rig.arm.drives[node_id].state is c.State.FAULT
    assert rig.arm.stats["errors"] == 1
    assert rig.nodes[rig.ids[0]].sdo[c.OD_STATUSWORD].raw == 0x0218


def test_stop_is_idempotent_and_releases_everything(make_rig: RigFactory) -> None:
    rig = make_rig()
    rig.arm.stop()
    rig.arm.stop()
    with pytest.raises(can.CanOperationError):
        rig.sim_bus.send(can.Message(arbitration_id=c.SYNC_ID, is_extended_id=False))
    names = [t.name for t in threading.enumerate()]
    assert not any("firmware-sim" in name for name in names)
    with pytest.raises(RuntimeError):
        rig.arm.start()


def is_arm_receive_thread(thread: threading.Thread) -> bool:
    """python-can's Notifier thread on the arm's bus ('Notifier for bus "... firmware-sim ..."')."""
    return thread.name.startswith("Notifier for bus") and "firmware-sim" in thread.name


def test_a_receive_thread_is_recognised(
    make_rig: RigFactory, request: pytest.FixtureRequest
) -> None:
    """The check the inline test relies on sees the thread where there is one."""
    make_rig()
    threads = any(is_arm_receive_thread(t) for t in threading.enumerate())
    assert threads is (request.node.callspec.params["make_rig"] == "thread")


def test_inline_arm_answers_before_the_sync_send_returns() -> None:
    channel = f"vfc-hil-test-{uuid4()}"
    rig = build_rig(load_config(None, ["loop.clock=lockstep"]), channel, inline=True)
    sniffer = can.Bus(interface=INTERFACE, channel=channel)  # joins before the arm starts
    try:
        start_rig(rig)
        a, b = rig.ids
        rig.start_nmt()
        while sniffer.recv(0.0) is not None:
            pass
        rig.sync()
        cyclic = {c.SYNC_ID, c.TPDO1_BASE + a, c.TPDO1_BASE + b}
        heard = []
        while (msg := sniffer.recv(0.0)) is not None:  # no wait: all there when send returned
            if msg.arbitration_id in cyclic:
                heard.append(msg.arbitration_id)
        assert heard == [c.SYNC_ID, c.TPDO1_BASE + a, c.TPDO1_BASE + b]
        # No receive thread of its own: python-can's would be named after the arm's bus.
        assert not any(is_arm_receive_thread(t) for t in threading.enumerate())
    finally:
        rig.arm.stop()
        rig.network.disconnect()
        sniffer.shutdown()


def test_inline_arm_never_raises_into_the_sender(monkeypatch: pytest.MonkeyPatch) -> None:
    rig = build_rig(load_config(None, ["loop.clock=lockstep"]), f"vfc-hil-test-{uuid4()}", True)
    try:
        start_rig(rig)
        rig.start_nmt()

        def broken(can_id: int, data: bytearray, timestamp: float) -> None:
            raise RuntimeError("a bug in canopen's handling")

        monkeypatch.setattr(rig.arm.network, "notify", broken)
        rig.sync()  # returns: the bug faults the drives instead
        for node_id in rig.ids:
            emcy = rig.rec.wait_count(c.EMCY_BASE + node_id, 1)[0]
            assert bytes(emcy.data) == bytes.fromhex("0010010000000000")  # 0x1000 generic
            assert rig.arm.drives[node_id].state is c.State.FAULT
        assert rig.arm.stats["errors"] == 1
    finally:
        rig.arm.stop()
        rig.network.disconnect()


def test_inline_needs_the_in_process_bus() -> None:
    socketcan_like = mock.Mock(spec=can.BusABC)
    with pytest.raises(ValueError, match=f"needs the {INTERFACE} bus"):
        SimulatedArm(load_config(None, []), socketcan_like, "lockstep", inline=True)
    with (
        can.Bus(interface="virtual", channel=f"vfc-hil-test-{uuid4()}") as virtual,
        pytest.raises(ValueError, match=f"needs the {INTERFACE} bus"),
    ):
        SimulatedArm(load_config(None, []), virtual, "lockstep", inline=True)


# --- the command line ------------------------------------------------------------------------
def test_cli_bad_config_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("drives:\n  node_ids: [1, 1]\n")
    assert main(["--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("firmware-sim: error: ")
    assert "drives.node_ids" in err
    assert main(["--set", "bus.interface=no-such-interface"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("firmware-sim: error: cannot open the CAN bus")


def test_cli_runs_until_sigterm() -> None:
    """In a process of its own, on a bus that reaches this one: its drives' boot-ups arrive."""
    ids = {c.HEARTBEAT_BASE + node for node in (1, 2)}
    line, frames = firmware_sim_heard(["--lockstep"], lambda f: ids <= {i for i, _ in f})
    assert line == "firmware-sim: drives 1, 2 on socketcand vcan0, lockstep clock; Ctrl-C to stop\n"
    first: dict[int, bytes] = {}  # each drive's first frame: its boot-up, before its heartbeats
    for i, data in frames:
        first.setdefault(i, data)
    assert {i: first[i] for i in ids} == dict.fromkeys(ids, b"\x00")


def test_a_heartbeat_sent_as_the_arm_stops_goes_nowhere_rather_than_onto_a_closed_bus() -> None:
    """python-can's stop of a periodic task does not wait for its thread, which may send once
    more after the bus closed (seen as 'Cannot operate on a closed bus' in a fuzz run): the
    transmit gate lets nothing out once it is shut down, and raises nothing."""
    from firmware_sim.node import _TransmitGate

    inner = can.Bus(interface="virtual", channel=f"gate-{uuid4().hex[:8]}")
    gate = _TransmitGate(inner, lambda _cob: False)
    gate.send(can.Message(arbitration_id=0x701, data=b"\x05", is_extended_id=False))
    gate.shutdown()
    with pytest.raises(can.CanOperationError):
        inner.send(can.Message(arbitration_id=0x701, data=b"\x05", is_extended_id=False))
    gate.send(can.Message(arbitration_id=0x701, data=b"\x05", is_extended_id=False))  # no raise
