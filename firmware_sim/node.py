"""The simulated arm on the bus: two CiA 402 drives of one rigid-body plant, as CANopen nodes.

python `canopen` provides what it does well, one `LocalNode` per drive built from the shipped
EDS: SDO server, NMT slave, boot-up and heartbeat producer (0x1017). What `LocalNode` does not do
is done here: the PDOs follow the mapping the master wrote over SDO (CiA 301 dynamic mapping,
`firmware_sim.pdo`; power-on values per `simulator.cia402_drive`), packed with the codec's
formats (`vfc_hil.drives.cia402.pdo`); PDOs are ignored outside NMT OPERATIONAL; synchronous
RPDOs are applied at the next SYNC (the one period of actuation delay of a real drive, so the
plant itself has none), event-driven ones at once; each SYNC is answered with the synchronous
TPDOs due, and an event-driven TPDO leaves when its data changes; the master's heartbeat is
consumed, the loss of SYNC watched, and the faults of `simulator.inject` injected
(`firmware_sim.faults` says which are active when). Frame handlers run on canopen's receive
thread, or, embedded on the project's in-process bus with `inline=True`, on the thread that sent
the frame, inside its `send` (`vfc_hil.drives.inproc` says why); the watchdogs (heartbeat consumer,
SYNC) and the delayed frames on a thread of their own; one lock guards the drives and the plant
for all of them.

Every frame the arm sends, its own and canopen's (SDO answers, boot-up, heartbeats), passes one
gate on the bus, which is how a silenced drive sends nothing at all.
"""

from __future__ import annotations

import dataclasses
import logging
import struct
import threading
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from types import TracebackType
from typing import Final

import can
import canopen
from canopen import SdoAbortedError
from canopen.objectdictionary import ODVariable
from canopen.sdo.constants import (
    ABORT_INVALID_COMMAND_SPECIFIER,
    ABORT_INVALID_VALUE,
    RESPONSE_ABORTED,
)

from firmware_sim.arm_clock import ArmClock
from firmware_sim.drive import SimDrive
from firmware_sim.faults import INJECTED_STAT, DelayedFrames, FaultSchedule
from firmware_sim.pdo import TRANSMISSION_ACYCLIC, VENDOR_STATUSWORD, DrivePdos, Pdo, Refused
from vfc_hil.config import Clock, Config
from vfc_hil.config.injection import FaultKind
from vfc_hil.drives.cia402.codec import (
    EMCY_BASE,
    EMCY_DEVICE_HARDWARE,
    EMCY_GENERIC,
    EMCY_NO_ERROR,
    EMCY_OVER_TORQUE,
    ERROR_REGISTER_COMMUNICATION,
    ERROR_REGISTER_GENERIC,
    HEARTBEAT_BASE,
    NMT_ID,
    OD_ABORT_CONNECTION_OPTION,
    OD_CONSUMER_HEARTBEAT_TIME,
    OD_CONTROLWORD,
    OD_ERROR_CODE,
    OD_ERROR_REGISTER,
    OD_MODES_OF_OPERATION,
    OD_MODES_OF_OPERATION_DISPLAY,
    OD_POSITION_ACTUAL,
    OD_POSITION_ENCODER_RESOLUTION,
    OD_PRODUCER_HEARTBEAT_TIME,
    OD_QUICK_STOP_OPTION,
    OD_RATED_TORQUE,
    OD_STATUSWORD,
    OD_TARGET_TORQUE,
    OD_TORQUE_ACTUAL,
    RPDO1_BASE,
    SDO_TX_BASE,
    SYNC_ID,
    TPDO1_BASE,
    Emergency,
    NmtCommand,
    NmtState,
    decode_heartbeat,
    decode_heartbeat_consumer_entry,
    decode_sync,
    to_int32,
    with_sync_echo,
)
from vfc_hil.drives.cia402.pdo import (
    COB_STEP,
    MAPPABLE,
    MAX_PDOS,
    OD_HIGH_RESOLUTION_TIME_STAMP,
    OD_SYNC_WINDOW,
    OD_VELOCITY_ACTUAL,
    RPDO_OBJECTS,
)
from vfc_hil.drives.cia402.settings import settings_of as cia402_settings
from vfc_hil.drives.frames import frame
from vfc_hil.drives.inproc import INTERFACE, InProcessBus
from vfc_hil.plant.rigid_body import (
    TWO_PI,
    ArmPlant,
    TruthRecorder,
    plant_from_config,
    tip_speeds_kept,
)

log = logging.getLogger(__name__)

EDS_PATH: Final = Path(__file__).with_name("cia402_drive.eds")

WATCHDOG_POLL_S: Final = 0.01  # heartbeat and SYNC checks: a loss is seen within timeout + this
NOTIFIER_POLL_S: Final = 0.05  # canopen's receive thread checks its stop flag this often
THREAD_JOIN_TIMEOUT_S: Final = 2.0  # stop() waits at most this long for the watchdog
# A SYNC stamped further from this host's clock than this is stamped in another time base (an
# adapter's own clock): the synchronous window cannot be measured, and is not applied.
FOREIGN_STAMP_S: Final = 1.0
MS_PER_S: Final = 1000.0
US_PER_S: Final = 1_000_000
UINT32_MODULUS: Final = 1 << 32  # 0x1013 counts microseconds modulo 2^32 (CiA 301)
# CiA 301 emergency error codes of an RPDO whose length is not its mapping's.
EMCY_PDO_LENGTH: Final = 0x8210  # PDO not processed due to length error
EMCY_PDO_LENGTH_EXCEEDED: Final = 0x8220  # PDO length exceeded
ENCODER_MOTOR_REVOLUTIONS: Final = 1  # 0x608F sub 2: the encoder counts per joint revolution
SUB_ENCODER_INCREMENTS: Final = 1  # 0x608F sub-indices
SUB_MOTOR_REVOLUTIONS: Final = 2
SUB_CONSUMER_1: Final = 1  # 0x1016 sub 1: the one heartbeat consumer entry
COMMUNICATION_PROFILE: Final = range(0x1000, 0x2000)  # what NMT reset communication restores

# NMT state after each command (CiA 301); resets end in PRE-OPERATIONAL after the boot-up.
NMT_NEXT: Final[dict[NmtCommand, NmtState]] = {
    NmtCommand.START: NmtState.OPERATIONAL,
    NmtCommand.STOP: NmtState.STOPPED,
    NmtCommand.ENTER_PRE_OPERATIONAL: NmtState.PRE_OPERATIONAL,
    NmtCommand.RESET_NODE: NmtState.PRE_OPERATIONAL,
    NmtCommand.RESET_COMMUNICATION: NmtState.PRE_OPERATIONAL,
}
# The command that puts canopen's NmtSlave into each steady state (to keep it agreeing with us).
NMT_ENTER: Final[dict[NmtState, NmtCommand]] = {
    NmtState.OPERATIONAL: NmtCommand.START,
    NmtState.STOPPED: NmtCommand.STOP,
    NmtState.PRE_OPERATIONAL: NmtCommand.ENTER_PRE_OPERATIONAL,
}
NMT_FRAME_LENGTH: Final = 2
NMT_ALL_NODES: Final = 0  # NMT node id 0 addresses every node
SDO_FRAME_LENGTH: Final = 8  # CiA 301: an SDO frame always has 8 bytes
SDO_ABORT_FORMAT: Final = "<BHBL"  # command, index, sub-index, abort code

# The COB-IDs a drive sends on: what the gate holds back once the drive is silent (TPDOs the
# master moved to other CAN-IDs are added as it does).
TPDO_BASES: Final = tuple(TPDO1_BASE + n * COB_STEP for n in range(MAX_PDOS))
TRANSMIT_BASES: Final = (EMCY_BASE, *TPDO_BASES, SDO_TX_BASE, HEARTBEAT_BASE)
RPDO_BASES: Final = tuple(RPDO1_BASE + n * COB_STEP for n in range(MAX_PDOS))

Frames = list[tuple[int, bytes]]
FrameHandler = Callable[[int, bytearray, float], None]


class _TransmitGate(can.BusABC):
    """The arm's bus with a gate on sending: a frame for which `muted` is true is not sent.

    Receiving is the wrapped bus's own. Periodic sends (canopen's heartbeats) run on python-can's
    thread-based task over this gate, so they pass it too.
    """

    def __init__(self, bus: can.BusABC, muted: Callable[[int], bool]) -> None:
        self._inner = bus
        self._muted = muted
        self.channel_info = f"{bus.channel_info} (firmware-sim transmit gate)"
        # python-can's stop of a periodic task does not wait for its thread: a heartbeat could
        # be sent on the closed bus. Sends and the shutdown take turns; after it, none goes out.
        self._open = True
        self._sending = threading.Lock()
        super().__init__(channel=bus.channel_info)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        with self._sending:
            if self._open and not self._muted(msg.arbitration_id):
                self._inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self._inner.recv(timeout), True  # the wrapped bus applied its filters

    def fileno(self) -> int:
        return self._inner.fileno()

    def shutdown(self) -> None:
        super().shutdown()  # stops the periodic tasks first
        with self._sending:
            self._open = False
        self._inner.shutdown()


@dataclasses.dataclass
class _Consumer:
    """One drive's heartbeat consumer (0x1016 sub 1); watching starts at the first heartbeat."""

    producer_id: int = 0
    timeout_s: float = 0.0
    last_seen_s: float | None = None
    expired: bool = False

    @property
    def enabled(self) -> bool:
        return self.producer_id != 0 and self.timeout_s > 0.0


@dataclasses.dataclass
class _Endpoint:
    """One drive as a node: its canopen LocalNode, its SimDrive, what the bus told it."""

    node_id: int
    joint: int
    node: canopen.LocalNode
    drive: SimDrive
    pdos: DrivePdos
    nmt: NmtState = NmtState.BOOT_UP
    # The synchronous RPDOs received since the last SYNC: RPDO number -> {object: value}.
    pending: dict[int, dict[int, int]] = dataclasses.field(default_factory=dict)
    # What each TPDO sent last (event-driven and acyclic ones: sent again on a change).
    last_sent: dict[int, bytes] = dataclasses.field(default_factory=dict)
    sync_counts: dict[int, int] = dataclasses.field(default_factory=dict)  # SYNCs per TPDO
    sync_window_us: int = 0  # 0x1007; 0: no window
    time_stamp_us: int = 0  # 0x1013 at the last SYNC
    time_stamp_offset_us: int = 0  # what a write of 0x1013 set the clock ahead by
    pdo_length_error: bool = False  # an RPDO of the wrong length, until one of the right length
    consumer: _Consumer = dataclasses.field(default_factory=_Consumer)
    # The SYNC watchdog: when the last SYNC was heard while producing torque; None: disarmed.
    sync_heard_s: float | None = None
    faults: frozenset[FaultKind] = frozenset()  # injected faults active now
    position_offset: int = 0  # encoder increments added by encoder glitches


class SimulatedArm:
    """The two drives of one simulated arm, as CANopen nodes on `bus`.

    A SYNC advances the plant by the time since the previous one: exactly `cfg.loop.period_s`
    with the `lockstep` clock, the wall-clock time with `realtime`, as long as the brake is
    released: while at least one drive produced torque since the previous SYNC. The first SYNC
    of a cyclic phase (after start, after no drive was NMT OPERATIONAL, or after no drive
    produced torque: the arm was held) advances nothing, so that its TPDOs report the state at
    t = 0 and a lockstep run equals the offline simulation sample for sample; drives that are
    NMT OPERATIONAL but not enabled answer every SYNC while the arm stays held. Torques are
    latched at SYNC: the plant holds, until the next SYNC, what the drives produce once that
    SYNC's RPDOs are applied; the TPDOs report exactly that torque.

    The arm's own time, the time base of injected faults, is the sum of the plant's steps since
    the first SYNC of the first cyclic phase (0 at that SYNC; exactly k * T at the k-th in
    lockstep); a later cyclic phase continues it.
    """

    def __init__(self, cfg: Config, bus: can.BusABC, clock: Clock, *, inline: bool = False) -> None:
        self.arm_clock = ArmClock(clock, cfg.loop.period_s)  # refuses an unknown clock
        self._inline: InProcessBus | None = None
        self._busy_s = 0.0  # inline: time spent handling frames inside their senders' sends
        if inline:
            if not isinstance(bus, InProcessBus):
                raise ValueError(f"inline delivery needs the {INTERFACE} bus, not {bus!r}")
            self._inline = bus
        self._cfg = cfg
        self._clock = clock
        self._released = [False, False]  # each joint left its support: its drive produced torque
        sim = cfg.simulator
        self._schedule = FaultSchedule(sim.inject, cfg.drives.node_ids)
        self._profile = sim.cia402_drive
        self._vendor_statusword = VENDOR_STATUSWORD[self._profile.mapping]
        # The drives' power-on 0x1007; the master may write its own.
        self._power_on_window_us = round(sim.sync_window_periods * cfg.loop.period_s * US_PER_S)
        # In lockstep the service may leave loop.lockstep_timeout_s between two SYNCs while it
        # waits for a TPDO: a pause it makes on purpose, on top of which the watchdog counts.
        self._sync_timeout_s = sim.sync_timeout_ms / MS_PER_S + (
            cfg.loop.lockstep_timeout_s if clock == "lockstep" else 0.0
        )
        self._silent: set[int] = set()  # node ids of silenced drives (read by the gate)
        self._sender = {b + n: n for b in TRANSMIT_BASES for n in cfg.drives.node_ids}
        self._bus: can.BusABC = _TransmitGate(bus, self._is_muted)
        bus = self._bus
        # The one-period actuation delay comes from the synchronous RPDO, not from the plant.
        no_delay = dataclasses.replace(cfg.plant, actuation_delay_cycles=0)
        self.plant: ArmPlant = plant_from_config(dataclasses.replace(cfg, plant=no_delay))
        # The tip's true speed at each SYNC, over the longest controlled stop and after.
        self.plant.keep_tip_speeds(tip_speeds_kept(cfg))
        # Lockstep: the plant's state at each cycle's sample, the run's ground truth (kept in
        # memory; in real time the plant's instants are not the samples').
        self.truth = TruthRecorder(cfg.cycles) if clock == "lockstep" else None
        self.network = canopen.Network(bus)
        self.network.NOTIFIER_CYCLE = NOTIFIER_POLL_S
        self.stats: dict[str, int] = {
            "malformed": 0,  # frames of a wrong length or content, ignored
            "ignored_pdo": 0,  # RPDOs outside NMT OPERATIONAL, or on a disabled RPDO's CAN-ID
            "rpdo_length": 0,  # RPDOs longer or shorter than their mapping (EMCY 0x8220/0x8210)
            "heartbeat_lost": 0,  # consumer timeouts
            "sync_lost": 0,  # SYNC watchdog timeouts
            "outside_sync_window": 0,  # TPDOs not sent: this thread handled their SYNC too late
            "over_torque": 0,  # drives faulted on a target torque beyond their limit
            "send_errors": 0,  # frames the bus refused
            "errors": 0,  # exceptions in a handler (each faults the drives)
            **{key: 0 for key in INJECTED_STAT.values()},  # injected faults begun, per node
        }
        # Re-entrant: canopen calls back into the SDO read callback from inside our locked
        # sections (entering PRE-OPERATIONAL reads 0x1017 through the SDO server).
        self._lock = threading.RLock()
        # The watchdog thread sleeps on this until its next poll or the next delayed frame.
        self._timer = threading.Condition(threading.Lock())
        self._stopping = False  # guarded by _timer
        self._delayed = DelayedFrames()  # guarded by _timer
        self._watchdog: threading.Thread | None = None
        self._started = False
        self._stopped = False
        self._sync_count = 0
        self._endpoints: dict[int, _Endpoint] = {}
        self._by_rpdo: dict[int, tuple[_Endpoint, Pdo]] = {}  # CAN-ID -> an operating RPDO
        self._rpdo_ids: set[int] = set()  # the CAN-IDs subscribed for RPDOs
        self._heartbeat_ids: set[int] = set()
        for joint, node_id in enumerate(cfg.drives.node_ids):
            node = canopen.LocalNode(node_id, str(EDS_PATH))
            if not self._profile.time_stamp:
                del node.object_dictionary[OD_HIGH_RESOLUTION_TIME_STAMP]  # as if never there
            end = _Endpoint(
                node_id, joint, node, self._new_drive(joint), self._new_pdos(node, node_id)
            )
            node.add_read_callback(partial(self._on_sdo_read, end))  # type: ignore[no-untyped-call]
            node.add_write_callback(partial(self._on_sdo_write, end))  # type: ignore[no-untyped-call]
            self.network.add_node(node)
            # NMT and SDO requests pass through our handlers first (length checks, our NMT
            # state as the authority), which then feed canopen's. Never remove these nodes from
            # the network: canopen's remove_network() would look for its own subscriptions.
            # (Which callbacks LocalNode subscribes is canopen's detail: pinned, pyproject.toml.)
            self.network.unsubscribe(NMT_ID, node.nmt.on_command)
            self.network.unsubscribe(node.sdo.rx_cobid, node.sdo.on_request)
            self.network.subscribe(node.sdo.rx_cobid, self._guard(partial(self._on_sdo, end)))
            self._endpoints[node_id] = end
            self._set_boot_values(end)
            for base in RPDO_BASES:
                self._subscribe_rpdo(base + node_id)
        self.network.subscribe(SYNC_ID, self._guard(self._on_sync))
        self.network.subscribe(NMT_ID, self._guard(self._on_nmt))

    # --- what tests look at ------------------------------------------------------------------
    @property
    def drives(self) -> dict[int, SimDrive]:
        """Node id -> its drive (a reset node gives a fresh one)."""
        return {node_id: end.drive for node_id, end in self._endpoints.items()}

    @property
    def sync_count(self) -> int:
        """SYNC frames received, in any NMT state."""
        return self._sync_count

    def nmt_state(self, node_id: int) -> NmtState:
        return self._endpoints[node_id].nmt

    @property
    def arm_time_s(self) -> float | None:
        """The arm's own time, the faults' time base; None before the first cyclic SYNC."""
        return self.arm_clock.time_s

    def active_faults(self, node_id: int) -> frozenset[FaultKind]:
        return self._endpoints[node_id].faults

    @property
    def busy_s(self) -> float | None:
        """Inline: the time spent handling frames inside their senders' sends (the part of the
        sender's CPU that is the arm's); None on a receive thread of its own."""
        return self._busy_s if self._inline is not None else None

    # --- lifecycle ---------------------------------------------------------------------------
    def start(self) -> None:
        """Start receiving, send each drive's boot-up, enter PRE-OPERATIONAL, start the watchdog."""
        if self._started or self._stopped:
            raise RuntimeError("a SimulatedArm starts once")
        self._started = True
        if self._inline is not None:
            self._inline.set_handler(self._on_frame)  # the frames it holds already first
        else:
            self.network.connect()
        with self._lock:
            for end in self._endpoints.values():
                self._boot(end)
        self._watchdog = threading.Thread(
            target=self._watch, name="firmware-sim watchdog", daemon=True
        )
        self._watchdog.start()

    def stop(self) -> None:
        """Stop the watchdog, the heartbeats and the receive thread; shut the bus down."""
        if self._stopped:
            return
        self._stopped = True
        with self._timer:
            self._stopping = True
            self._timer.notify_all()
        if self._watchdog is not None:
            self._watchdog.join(THREAD_JOIN_TIMEOUT_S)
            if self._watchdog.is_alive():
                log.error("watchdog thread did not stop within %s s", THREAD_JOIN_TIMEOUT_S)
        for end in self._endpoints.values():
            end.node.nmt.stop_heartbeat()  # type: ignore[no-untyped-call]
        try:
            self.network.disconnect()  # stops the notifier, shuts the bus down
        except Exception:  # the receive thread's own failure, re-raised by canopen's check()
            log.exception("the CAN receive thread had failed")

    def _on_frame(self, msg: can.Message) -> None:
        """One frame handed over inside its sender's `send` (inline), handled as canopen's
        receive thread would, one at a time; nothing raises into the sender."""
        if msg.is_error_frame or msg.is_remote_frame:
            return
        started = time.perf_counter()
        try:
            with self._lock:
                self.network.notify(msg.arbitration_id, msg.data, msg.timestamp)
        except Exception:
            self._internal_error(f"canopen handling of 0x{msg.arbitration_id:03X}")
        # On the sender's thread: the service's cost per cycle is its CPU less this.
        self._busy_s += time.perf_counter() - started

    def __enter__(self) -> SimulatedArm:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # --- boot and NMT ------------------------------------------------------------------------
    def _new_drive(self, joint: int) -> SimDrive:
        """A drive as it powers up, with its over-torque limit."""
        return SimDrive(
            cia402_settings(self._cfg).rated_torque_nm[joint],
            fault_torque_permille=self._cfg.simulator.fault_torque_permille[joint],
        )

    def _new_pdos(self, node: canopen.LocalNode, node_id: int) -> DrivePdos:
        """The PDOs as the drive's profile powers them up; it maps what its dictionary marks
        mappable and the cyclic path knows (RPDO: the objects the master commands)."""
        od = node.object_dictionary
        mappable = frozenset(
            index
            for index in MAPPABLE
            if index in od and isinstance(var := od[index], ODVariable) and var.pdo_mappable
        )
        return DrivePdos(self._profile, node_id, mappable & RPDO_OBJECTS, mappable)

    def _set_boot_values(self, end: _Endpoint) -> None:
        """Power-on values of the communication profile, from the configuration: the heartbeat
        producer time 0x1017, the PDOs of the drive's profile, the synchronous window 0x1007,
        the time stamp's clock (what NMT reset communication restores)."""
        od = end.node.object_dictionary[OD_PRODUCER_HEARTBEAT_TIME]
        assert isinstance(od, ODVariable)
        raw = od.encode_raw(cia402_settings(self._cfg).heartbeat_period_ms)
        end.node.data_store.setdefault(OD_PRODUCER_HEARTBEAT_TIME, {})[0] = raw
        end.pdos = self._new_pdos(end.node, end.node_id)
        end.sync_window_us = self._power_on_window_us
        end.time_stamp_offset_us = 0
        end.pdo_length_error = False
        self._route_pdos()

    def _subscribe_rpdo(self, can_id: int) -> None:
        if can_id not in self._rpdo_ids:
            self._rpdo_ids.add(can_id)
            self.network.subscribe(can_id, self._guard(self._on_rpdo))

    def _route_pdos(self) -> None:
        """After a PDO changed: which RPDO each CAN-ID feeds, and whose TPDOs the gate mutes."""
        self._by_rpdo = {}
        for end in self._endpoints.values():
            for pdo in end.pdos.rpdos:
                if pdo.operating:
                    self._by_rpdo.setdefault(pdo.can_id, (end, pdo))
                    self._subscribe_rpdo(pdo.can_id)
            for pdo in end.pdos.tpdos:
                if pdo.enabled:
                    self._sender.setdefault(pdo.can_id, end.node_id)

    def _boot(self, end: _Endpoint) -> None:
        """Boot-up (0x700 + id, 00), then PRE-OPERATIONAL with the heartbeat producer running."""
        end.nmt = NmtState.PRE_OPERATIONAL
        end.pending = {}
        end.last_sent = {}
        end.sync_counts = {}
        end.consumer = _Consumer()
        end.sync_heard_s = None
        nmt = end.node.nmt
        nmt.send_command(NmtCommand.RESET_NODE)  # canopen sends the boot-up in this state
        nmt.send_command(NmtCommand.ENTER_PRE_OPERATIONAL)  # starts the 0x1017 heartbeat
        self._keep_silent(end)

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        command: NmtCommand | None = None
        if len(data) == NMT_FRAME_LENGTH:
            try:
                command = NmtCommand(data[0])
            except ValueError:
                command = None
        if command is None:
            self.stats["malformed"] += 1
            return
        with self._lock:
            for end in self._endpoints.values():
                if data[1] in (NMT_ALL_NODES, end.node_id) and end.nmt is not NmtState.BOOT_UP:
                    self._apply_nmt(end, command)
            frames, late = self._events()  # entering OPERATIONAL sends the event-driven TPDOs
        self._dispatch(frames, late)

    def _apply_nmt(self, end: _Endpoint, command: NmtCommand) -> None:
        was_operational = end.nmt is NmtState.OPERATIONAL
        new = NMT_NEXT[command]
        if was_operational and new is not NmtState.OPERATIONAL:
            end.drive.nmt_left_operational()
        if command is NmtCommand.RESET_NODE:
            end.drive = self._new_drive(end.joint)
            end.node.data_store.clear()
        elif command is NmtCommand.RESET_COMMUNICATION:
            for index in [i for i in end.node.data_store if i in COMMUNICATION_PROFILE]:
                del end.node.data_store[index]
        if command in (NmtCommand.RESET_NODE, NmtCommand.RESET_COMMUNICATION):
            self._set_boot_values(end)
            self._boot(end)
            return
        if new is not end.nmt:
            end.sync_counts = {}
        end.nmt = new
        if new is not NmtState.OPERATIONAL:
            end.pending = {}
            end.last_sent = {}  # each event-driven TPDO leaves once on entering OPERATIONAL
        self._disarm_if_idle(end)
        end.node.nmt.send_command(NMT_ENTER[new])

    # --- cyclic path -------------------------------------------------------------------------
    def _on_rpdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        """An RPDO, decoded per its mapping: synchronous ones wait for the next SYNC, event-driven
        ones act at once. A frame shorter than the mapping is not processed, a longer one is
        (its first bytes); both raise an EMCY (CiA 301), counted and `malformed` as well."""
        frames: Frames = []
        late: Frames = []
        with self._lock:
            route = self._by_rpdo.get(can_id)
            if route is None:
                self.stats["ignored_pdo"] += 1
                return
            end, pdo = route
            size = pdo.format.size
            if len(data) != size:
                self.stats["malformed"] += 1
            if end.nmt is not NmtState.OPERATIONAL:
                if len(data) == size:
                    self.stats["ignored_pdo"] += 1
                return
            if len(data) != size:
                self.stats["rpdo_length"] += 1
                code = EMCY_PDO_LENGTH if len(data) < size else EMCY_PDO_LENGTH_EXCEEDED
                frames.extend(self._pdo_length_error(end, code))
                if len(data) < size:
                    self._send(frames)
                    return
            elif end.pdo_length_error:
                frames.extend(self._pdo_length_ok(end))
            values = dict(zip(pdo.objects, pdo.format.unpack_from(data), strict=True))
            if pdo.synchronous:
                end.pending[pdo.number] = values
            else:
                frames.extend(self._apply_rpdo(end, values))
                now, late = self._events()
                frames.extend(now)
        self._dispatch(frames, late)

    def _apply_rpdo(self, end: _Endpoint, values: dict[int, int]) -> Frames:
        """What an RPDO carries, applied at once; an object it does not map keeps the value last
        written (over SDO or by another RPDO)."""
        drive = end.drive
        controlword = values.get(OD_CONTROLWORD)
        torque = values.get(OD_TARGET_TORQUE)
        if controlword is not None and torque is not None:
            emcy = drive.apply_rpdo(controlword, torque)
        elif controlword is not None:
            emcy = drive.write_controlword(controlword)
        elif torque is not None:
            emcy = drive.write_target_torque(torque)
        else:
            emcy = []
        return self._emergencies(end, emcy)

    def _pdo_length_error(self, end: _Endpoint, code: int) -> Frames:
        """EMCY of an RPDO of the wrong length; the error register's communication bit stays
        set until an RPDO of the right length comes (as CANopenNode has it)."""
        end.pdo_length_error = True
        register = self._error_register(end)
        log.info("node %d: EMCY 0x%04X", end.node_id, code)
        return [(EMCY_BASE + end.node_id, Emergency(code, register).encode())]

    def _pdo_length_ok(self, end: _Endpoint) -> Frames:
        """The RPDO length error is gone: EMCY "error reset" with the register left."""
        end.pdo_length_error = False
        log.info("node %d: RPDO length error reset", end.node_id)
        payload = Emergency(EMCY_NO_ERROR, self._error_register(end)).encode()
        return [(EMCY_BASE + end.node_id, payload)]

    def _error_register(self, end: _Endpoint) -> int:
        """0x1001: the drive's, and the communication error of an RPDO length error."""
        register = end.drive.error_register
        if end.pdo_length_error:
            register |= ERROR_REGISTER_GENERIC | ERROR_REGISTER_COMMUNICATION
        return register

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        """Advance the plant, apply the pending RPDOs, latch the torques, answer with TPDOs.

        Real time runs on the frames' timestamps (an in-process bus stamps a frame when it is sent,
        SocketCAN when the kernel receives it), as a drive latches its encoder when SYNC arrives:
        the time this thread took to wake up does not leak into the plant's time. Injected
        faults are brought up to the arm's time first, so that this SYNC's TPDO shows them; a
        drive that lost SYNC hears none of this, but the plant still advances. The plant
        advances only over a period in which a drive produced torque (the brake).
        """
        now = timestamp
        try:
            counter = decode_sync(data)  # echoed in the TPDO: which SYNC it answers
        except ValueError:
            self.stats["malformed"] += 1
            return
        heard_s = time.perf_counter()
        # CiA 301 0x1007: a synchronous PDO that cannot leave inside the synchronous window
        # after its SYNC is not sent. A real drive answers in microseconds; this thread may be
        # scheduled a period late, and its answer would then pass for the next SYNC's.
        lag = time.time() - timestamp
        frames: Frames = []
        late: Frames = []  # delayed TPDOs
        windowed: list[tuple[_Endpoint, int, bytes]] = []  # synchronous TPDOs: 0x1007 applies
        with self._lock:
            self._sync_count += 1
            ends = list(self._endpoints.values())
            active = [end for end in ends if end.nmt is NmtState.OPERATIONAL]
            if not active:
                for end in ends:
                    if FaultKind.LOST_SYNC not in end.faults:
                        end.drive.sync()
                self.arm_clock.hold()  # the arm is held until the cyclic phase resumes
                return
            dt = self.arm_clock.step(now)
            self.plant.advance(dt)
            self.plant.note_tip(now)
            frames.extend(self._advance_faults(ends, dt))
            if self.truth is not None:
                self.truth.record(self.arm_clock.steps, self.plant.state)
            hearing = [end for end in ends if FaultKind.LOST_SYNC not in end.faults]
            for end in hearing:
                end.drive.sync()
            cyclic = [end for end in active if end in hearing]
            stamp_us = self._sampling_time_us(timestamp)
            for end in cyclic:
                end.time_stamp_us = (stamp_us + end.time_stamp_offset_us) % UINT32_MODULUS
                if end.pending:
                    values: dict[int, int] = {}
                    for number in sorted(end.pending):
                        values.update(end.pending[number])
                    end.pending = {}
                    frames.extend(self._apply_rpdo(end, values))
            self.plant.command((ends[0].drive.torque_nm, ends[1].drive.torque_nm))
            if self._brakes_follow(ends):
                self.arm_clock.hold()  # the brakes hold the arm until a drive produces torque
            counts = self.plant.encoder_counts()
            for end in hearing:
                end.sync_heard_s = heard_s
                self._disarm_if_idle(end)
            for end in cyclic:
                in_window = self._in_window(end, lag)
                for pdo in end.pdos.sync_tpdos:
                    if not self._due(end, pdo):
                        continue
                    payload = self._tpdo_payload(end, pdo, counts, counter)
                    if pdo.transmission_type == TRANSMISSION_ACYCLIC:
                        if end.last_sent.get(pdo.number) == payload:
                            continue
                        end.last_sent[pdo.number] = payload
                    if not in_window and FaultKind.DELAYED_TPDO not in end.faults:
                        self.stats["outside_sync_window"] += 1
                        continue
                    if self._transmit(end, pdo, payload, late):
                        windowed.append((end, pdo.can_id, payload))
            now_frames, late_events = self._events(counts)
            frames.extend(now_frames)
            late.extend(late_events)
        self._send(frames)
        # The window once more as they leave: this thread may have been preempted since.
        lag = time.time() - timestamp
        leaving = [(cob, data) for end, cob, data in windowed if self._in_window(end, lag)]
        self._send(leaving)
        self.stats["outside_sync_window"] += len(windowed) - len(leaving)
        if late:
            self._send_later(heard_s + self._cfg.simulator.tpdo_delay_s, late)

    def _brakes_follow(self, ends: list[_Endpoint]) -> bool:
        """Each joint held while its drive produces no torque, by its brake
        (`simulator.brakes`), or before its drive first produced any by the support it rests
        on; a joint without a brake is free once its drive has let it go. Whether both are
        held (the plant then stands still)."""
        brakes = self._cfg.simulator.brakes
        held = []
        for j, end in enumerate(ends[:2]):
            producing = end.drive.producing_torque
            self._released[j] = self._released[j] or producing
            held.append(not producing and (brakes[j] or not self._released[j]))
        self.plant.set_brakes((held[0], held[1]))
        return all(held)

    def _torque_changed(self, timestamp: float) -> None:
        """A drive began or ceased to produce torque between SYNCs (an SDO controlword): in real
        time the plant advances to this instant and goes on under the torques produced now, so
        that a drive enabled with too little torque lets the arm fall before the first cycle,
        as a real one does (`ArmClock.interim`; in lockstep nothing moves between SYNCs)."""
        self.plant.advance(self.arm_clock.interim(timestamp))
        ends = list(self._endpoints.values())
        self.plant.command((ends[0].drive.torque_nm, ends[1].drive.torque_nm))
        self._brakes_follow(ends)

    def _sampling_time_us(self, timestamp: float) -> int:
        """The drive's sampling time of this SYNC (0x1013): the SYNC frame's time stamp in real
        time; in lockstep one period per SYNC heard (deterministic). The drive's clock runs
        whether the brake holds the arm or not, as a real drive's does."""
        if self._clock == "lockstep":
            return round((self._sync_count - 1) * self._cfg.loop.period_s * US_PER_S)
        return round(timestamp * US_PER_S)

    def _in_window(self, end: _Endpoint, lag_s: float) -> bool:
        """Whether this SYNC's synchronous TPDOs can still leave within 0x1007 (real time)."""
        window_s = end.sync_window_us / US_PER_S
        if self._clock != "realtime" or window_s <= 0.0:
            return True
        return not window_s < lag_s < FOREIGN_STAMP_S

    def _due(self, end: _Endpoint, pdo: Pdo) -> bool:
        """Transmission type n: every n-th SYNC (0, acyclic: every SYNC, if the data changed)."""
        n = max(pdo.transmission_type, 1)
        count = end.sync_counts.get(pdo.number, 0) + 1
        end.sync_counts[pdo.number] = 0 if count >= n else count
        return count >= n

    def _events(self, counts: tuple[int, int] | None = None) -> tuple[Frames, Frames]:
        """The event-driven TPDOs whose data changed since they were last sent, of every drive
        in NMT OPERATIONAL: (frames to send now, delayed ones)."""
        frames: Frames = []
        late: Frames = []
        for end in self._endpoints.values():
            if end.nmt is not NmtState.OPERATIONAL:
                continue
            for pdo in end.pdos.event_tpdos:
                if counts is None:
                    counts = self.plant.encoder_counts()
                payload = self._tpdo_payload(end, pdo, counts, None)
                if end.last_sent.get(pdo.number) == payload:
                    continue
                end.last_sent[pdo.number] = payload
                if self._transmit(end, pdo, payload, late):
                    frames.append((pdo.can_id, payload))
        return frames, late

    def _transmit(self, end: _Endpoint, pdo: Pdo, payload: bytes, late: Frames) -> bool:
        """One TPDO, as the injected faults let it leave: dropped, delayed (put in `late`), or
        now (True: the caller sends it). A delayed one that would leave after the synchronous
        window 0x1007 is not sent, as CiA 301 asks of a drive (real time; the window's value as
        written, 0: none)."""
        if FaultKind.DROPPED_TPDO in end.faults:
            return False
        if FaultKind.DELAYED_TPDO in end.faults:
            window_s = end.sync_window_us / US_PER_S
            if self._clock == "realtime" and 0.0 < window_s < self._cfg.simulator.tpdo_delay_s:
                self.stats["outside_sync_window"] += 1
            else:
                late.append((pdo.can_id, payload))
            return False
        return True

    def _tpdo_payload(
        self, end: _Endpoint, pdo: Pdo, counts: tuple[int, int], counter: int | None
    ) -> bytes:
        """A TPDO's bytes: its mapped objects' values now (`counter`: of the SYNC a synchronous
        TPDO answers, which its statusword echoes with `sync_echo`; None: the SYNC had none)."""
        echo = self._profile.sync_echo and pdo.synchronous
        values = [self._tpdo_value(end, i, counts, echo, counter) for i in pdo.objects]
        return pdo.format.pack(*values)

    def _tpdo_value(
        self, end: _Endpoint, index: int, counts: tuple[int, int], echo: bool, counter: int | None
    ) -> int:
        drive = end.drive
        if index == OD_STATUSWORD:
            statusword = self._statusword(end)
            return with_sync_echo(statusword, counter) if echo else statusword
        if index == OD_POSITION_ACTUAL:
            return to_int32(counts[end.joint] + end.position_offset)
        if index == OD_TORQUE_ACTUAL:
            return drive.torque_permille
        if index == OD_VELOCITY_ACTUAL:
            return self._velocity(end)
        if index == OD_HIGH_RESOLUTION_TIME_STAMP:
            return end.time_stamp_us
        if index == OD_CONTROLWORD:
            return drive.controlword
        if index == OD_TARGET_TORQUE:
            return drive.target_torque_permille
        raise AssertionError(f"0x{index:04X} is not mappable")  # DrivePdos refuses it

    def _statusword(self, end: _Endpoint) -> int:
        """0x6041 as the drive reports it: its state, and the vendor's bits of the profile."""
        return end.drive.statusword | self._vendor_statusword

    def _velocity(self, end: _Endpoint) -> int:
        """0x606C: the joint's velocity in encoder increments per second."""
        qd = self.plant.state[2 + end.joint]
        counts_per_rad = self._cfg.plant.encoder_counts_per_rev[end.joint] / TWO_PI
        return to_int32(round(qd * counts_per_rad))

    def _advance_faults(self, ends: list[_Endpoint], dt: float) -> Frames:
        """Bring the arm's time to this SYNC, begin the faults due by then; their EMCY frames."""
        before, now = self.arm_clock.advance(dt)
        if not self._schedule:
            return []
        frames: Frames = []
        for activation in self._schedule.activations(before, now):
            end = self._endpoints[activation.node_id]
            kind = activation.spec.kind
            self.stats[INJECTED_STAT[kind]] += 1
            log.info(
                "node %d: injected fault %s begins at SYNC %d, arm time %.6f s: '%s'",
                end.node_id, kind.value, self._sync_count - 1, now, activation.spec,
            )  # fmt: skip
            if kind is FaultKind.SILENT_DRIVE:
                self._silent.add(end.node_id)
                self._keep_silent(end)
            elif kind is FaultKind.ENCODER_GLITCH:
                end.position_offset += self._cfg.simulator.encoder_glitch_counts
            elif kind is FaultKind.DRIVE_FAULT:
                frames.extend(self._emergencies(end, end.drive.fault(EMCY_DEVICE_HARDWARE)))
        for end in ends:
            end.faults = self._schedule.active(end.node_id, now)
        return frames

    # --- heartbeat consumer ------------------------------------------------------------------
    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        now = time.perf_counter()
        try:
            decode_heartbeat(data)  # any state, boot-up included, shows the producer alive
        except ValueError:
            self.stats["malformed"] += 1
            return
        producer = can_id - HEARTBEAT_BASE
        with self._lock:
            for end in self._endpoints.values():
                consumer = end.consumer
                if consumer.enabled and consumer.producer_id == producer:
                    consumer.last_seen_s = now
                    consumer.expired = False

    def _set_consumer(self, end: _Endpoint, entry: int) -> None:
        producer, timeout_ms = decode_heartbeat_consumer_entry(entry)
        end.consumer = _Consumer(producer, timeout_ms / MS_PER_S)
        cob_id = HEARTBEAT_BASE + producer
        if end.consumer.enabled and cob_id not in self._heartbeat_ids:
            self._heartbeat_ids.add(cob_id)
            self.network.subscribe(cob_id, self._guard(self._on_heartbeat))

    def _watch(self) -> None:
        """Poll the heartbeat consumers and SYNC watchdogs; send the delayed frames when due."""
        next_poll = time.perf_counter() + WATCHDOG_POLL_S
        while True:
            with self._timer:
                while True:
                    if self._stopping:
                        return
                    now = time.perf_counter()
                    next_due = self._delayed.next_due
                    wake = next_poll if next_due is None else min(next_poll, next_due)
                    if now >= wake:
                        break
                    self._timer.wait(wake - now)
                due = self._delayed.pop_due(now)
            try:
                self._send(due)
                if now >= next_poll:
                    next_poll = now + WATCHDOG_POLL_S
                    self._check_watchdogs(now)
            except Exception:
                self._internal_error("watchdog")

    def _check_watchdogs(self, now: float) -> None:
        """A silence longer than its timeout while OPERATIONAL: the master's heartbeat, or SYNC
        while producing torque, is lost."""
        frames: Frames = []
        sync_timeout_s = self._sync_timeout_s
        with self._lock:
            for end in self._endpoints.values():
                consumer = end.consumer
                if (
                    end.nmt is NmtState.OPERATIONAL
                    and consumer.enabled
                    and consumer.last_seen_s is not None
                    and not consumer.expired
                    and now - consumer.last_seen_s > consumer.timeout_s
                ):
                    consumer.expired = True
                    self.stats["heartbeat_lost"] += 1
                    log.info("node %d: master heartbeat lost", end.node_id)
                    frames.extend(self._emergencies(end, end.drive.heartbeat_lost()))
                self._disarm_if_idle(end)
                heard = end.sync_heard_s
                if heard is not None and now - heard > sync_timeout_s:
                    end.sync_heard_s = None  # one reaction per loss
                    self.stats["sync_lost"] += 1
                    log.info(
                        "node %d: no SYNC for %.0f ms while producing torque: SYNC lost",
                        end.node_id, (now - heard) * MS_PER_S,
                    )  # fmt: skip
                    frames.extend(self._emergencies(end, end.drive.sync_lost()))
            now_frames, late = self._events()
            frames.extend(now_frames)
        self._dispatch(frames, late)

    def _disarm_if_idle(self, end: _Endpoint) -> None:
        """The SYNC watchdog watches only a drive producing torque in NMT OPERATIONAL."""
        if end.nmt is not NmtState.OPERATIONAL or not end.drive.producing_torque:
            end.sync_heard_s = None

    # --- SDO: the object dictionary values the drive owns -------------------------------------
    def _on_sdo(self, end: _Endpoint, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) != SDO_FRAME_LENGTH:
            self.stats["malformed"] += 1
            return
        try:
            end.node.sdo.on_request(can_id, data, timestamp)  # type: ignore[no-untyped-call]
        except struct.error:
            # canopen 2.4: a segment or an unknown command before the node's first initiate
            # makes its SdoServer.abort() pack an index of None. The answer it meant to give:
            self.stats["malformed"] += 1
            abort = struct.pack(
                SDO_ABORT_FORMAT, RESPONSE_ABORTED, 0, 0, ABORT_INVALID_COMMAND_SPECIFIER
            )
            self._send([(SDO_TX_BASE + end.node_id, abort)])
        with self._lock:
            self._keep_silent(end)  # a 0x1017 write restarts canopen's heartbeat producer

    def _on_sdo_read(
        self, end: _Endpoint, *, index: int, subindex: int, od: ODVariable
    ) -> int | None:
        """Live values for canopen's SDO server; None leaves it to the EDS or the stored value."""
        read = _DRIVE_READS.get(index)
        if read is not None:
            with self._lock:
                return read(end.drive)
        with self._lock:
            if DrivePdos.handles(index):
                return end.pdos.read(index, subindex)
            if index == OD_STATUSWORD:
                return self._statusword(end)
            if index == OD_ERROR_REGISTER:
                return self._error_register(end)
            if index == OD_POSITION_ACTUAL:
                return to_int32(self.plant.encoder_counts()[end.joint] + end.position_offset)
            if index == OD_VELOCITY_ACTUAL:
                return self._velocity(end)
            if index == OD_SYNC_WINDOW:
                return end.sync_window_us
            if index == OD_HIGH_RESOLUTION_TIME_STAMP:
                return end.time_stamp_us
        if index == OD_POSITION_ENCODER_RESOLUTION:
            if subindex == SUB_ENCODER_INCREMENTS:
                return self._cfg.plant.encoder_counts_per_rev[end.joint]
            if subindex == SUB_MOTOR_REVOLUTIONS:
                return ENCODER_MOTOR_REVOLUTIONS
        return None

    def _on_sdo_write(
        self, end: _Endpoint, *, index: int, subindex: int, od: ODVariable, data: bytes
    ) -> None:
        """Writes the drive acts on; a value it rejects aborts the SDO transfer."""
        if index not in _DRIVE_WRITES and not DrivePdos.handles(index):
            return
        value = od.decode_raw(data)
        assert isinstance(value, int)
        frames: Frames = []
        late: Frames = []
        with self._lock:
            drive = end.drive
            producing = [e.drive.producing_torque for e in self._endpoints.values()]
            if DrivePdos.handles(index):
                self._write_pdo(end, index, subindex, value)
            elif index == OD_SYNC_WINDOW:
                end.sync_window_us = value
            elif index == OD_HIGH_RESOLUTION_TIME_STAMP:
                # The master sets the drive's clock: it reads `value` now, and runs on from it.
                end.time_stamp_offset_us += value - end.time_stamp_us
                end.time_stamp_us = value
            try:
                if index == OD_CONTROLWORD:
                    frames.extend(self._emergencies(end, drive.write_controlword(value)))
                elif index == OD_MODES_OF_OPERATION:
                    frames.extend(self._emergencies(end, drive.write_mode(value)))
                elif index == OD_TARGET_TORQUE:
                    frames.extend(self._emergencies(end, drive.write_target_torque(value)))
                elif index == OD_QUICK_STOP_OPTION:
                    drive.write_quick_stop_option(value)
                elif index == OD_ABORT_CONNECTION_OPTION:
                    drive.write_abort_connection_option(value)
                elif index == OD_CONSUMER_HEARTBEAT_TIME and subindex == SUB_CONSUMER_1:
                    self._set_consumer(end, value)
            except ValueError as exc:
                log.info(
                    "node %d rejects 0x%04X:%02X = %r: %s", end.node_id, index, subindex, value, exc
                )
                raise SdoAbortedError(ABORT_INVALID_VALUE) from None
            self._disarm_if_idle(end)
            if [e.drive.producing_torque for e in self._endpoints.values()] != producing:
                self._torque_changed(time.time())
            now, late = self._events()
            frames.extend(now)
        self._dispatch(frames, late)

    def _write_pdo(self, end: _Endpoint, index: int, subindex: int, value: int) -> None:
        """A PDO parameter, as CiA 301's dynamic mapping allows it; else the SDO aborts."""
        try:
            pdo = end.pdos.write(index, subindex, value)
        except Refused as refused:
            log.info(
                "node %d refuses 0x%04X:%02X = 0x%X: %s (abort 0x%08X)",
                end.node_id, index, subindex, value, refused, refused.code,
            )  # fmt: skip
            raise SdoAbortedError(refused.code) from None
        # A PDO changed starts afresh: its SYNC count, and an event-driven one is sent anew.
        end.sync_counts.pop(pdo.number, None)
        if pdo.transmit:
            end.last_sent.pop(pdo.number, None)
        else:
            end.pending.pop(pdo.number, None)
        self._route_pdos()

    # --- sending and failures ----------------------------------------------------------------
    def _emergencies(self, end: _Endpoint, payloads: list[bytes]) -> Frames:
        """The EMCY frames of what a drive raised, each logged (and counted if over-torque)."""
        for payload in payloads:
            code = Emergency.decode(payload).error_code
            if code == EMCY_OVER_TORQUE:
                self.stats["over_torque"] += 1
            log.info("node %d: EMCY 0x%04X", end.node_id, code)
        return [(EMCY_BASE + end.node_id, payload) for payload in payloads]

    def _is_muted(self, can_id: int) -> bool:
        """The gate's question: is this frame from a silenced drive? (Any thread, no lock.)"""
        return self._sender.get(can_id) in self._silent

    def _keep_silent(self, end: _Endpoint) -> None:
        """A silent drive's heartbeat producer stays stopped (the gate holds it back anyway)."""
        if end.node_id in self._silent:
            end.node.nmt.stop_heartbeat()  # type: ignore[no-untyped-call]

    def _send_later(self, due: float, frames: Frames) -> None:
        """Hand frames to the watchdog thread, to send at `due` (perf_counter seconds)."""
        with self._timer:
            for can_id, data in frames:
                self._delayed.push(due, can_id, data)
            self._timer.notify()

    def _dispatch(self, frames: Frames, late: Frames) -> None:
        """Send `frames` now, and the delayed TPDOs `late` (delayed-tpdo) after their delay."""
        self._send(frames)
        if late:
            self._send_later(time.perf_counter() + self._cfg.simulator.tpdo_delay_s, late)

    def _send(self, frames: Frames) -> None:
        for can_id, data in frames:
            message = frame(can_id, data)
            try:
                with self.network.send_lock:
                    self._bus.send(message)
            except can.CanError as exc:
                self.stats["send_errors"] += 1
                log.warning("cannot send 0x%03X: %s", can_id, exc)

    def _guard(self, handler: FrameHandler) -> FrameHandler:
        """A handler never raises into the receive thread: a bug there faults the drives."""

        def guarded(can_id: int, data: bytearray, timestamp: float) -> None:
            try:
                handler(can_id, data, timestamp)
            except Exception:
                self._internal_error(f"handler of 0x{can_id:03X}")

        return guarded

    def _internal_error(self, where: str) -> None:
        log.exception("firmware-sim: internal error in the %s; the drives fault", where)
        frames: Frames = []
        try:
            with self._lock:
                self.stats["errors"] += 1
                for end in self._endpoints.values():
                    frames.extend(self._emergencies(end, end.drive.fault(EMCY_GENERIC)))
                now, late = self._events()
                frames.extend(now)
            self._dispatch(frames, late)
        except Exception:
            log.exception("firmware-sim: cannot fault the drives")


# Objects the drive answers from its own state (the endpoint: 0x1001, 0x6041 and the rest).
_DRIVE_READS: Final[dict[int, Callable[[SimDrive], int]]] = {
    OD_ERROR_CODE: lambda d: d.error_code,
    OD_CONTROLWORD: lambda d: d.controlword,
    OD_MODES_OF_OPERATION: lambda d: d.mode,
    OD_MODES_OF_OPERATION_DISPLAY: lambda d: d.mode_display,
    OD_TARGET_TORQUE: lambda d: d.target_torque_permille,
    OD_TORQUE_ACTUAL: lambda d: d.torque_permille,
    OD_QUICK_STOP_OPTION: lambda d: d.quick_stop_option,
    OD_ABORT_CONNECTION_OPTION: lambda d: int(d.abort_connection_option),
    OD_RATED_TORQUE: lambda d: d.rated_torque_mnm,
}
# Objects whose writes the drive acts on (the rest the EDS and canopen's store handle).
_DRIVE_WRITES: Final = frozenset(
    {
        OD_CONTROLWORD,
        OD_MODES_OF_OPERATION,
        OD_TARGET_TORQUE,
        OD_QUICK_STOP_OPTION,
        OD_ABORT_CONNECTION_OPTION,
        OD_CONSUMER_HEARTBEAT_TIME,
        OD_SYNC_WINDOW,
        OD_HIGH_RESOLUTION_TIME_STAMP,
    }
)
