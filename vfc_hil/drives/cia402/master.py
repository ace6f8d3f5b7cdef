"""Start-up and shut-down of the CiA 402 drives over SDO and NMT, through the `canopen` library.

Configure = communication up: reset, boot-up, SDO configuration with the PDO mapping the
configuration names (CiA 301 dynamic mapping, read back: a drive's power-on mapping is its
vendor's), NMT start, and a few SYNCs that prove the PDO path before any drive is enabled.
Activate = power up (the hold torque, then shutdown -> switch on -> enable operation). The
cyclic exchange is not here: the loop packs its PDOs with the codec, since canopen's PDO and 402
helpers are too slow for a 1 kHz loop. Every refusal comes before any enable, in one line.
Between its steps, and while it waits, start-up calls `interrupted` (the service's noted signal:
a Ctrl-C raises there, never inside an SDO exchange); the best-effort disable does not.
"""

from __future__ import annotations

import itertools
import struct
import threading
import time
from collections.abc import Callable
from typing import Final

import can
import canopen
from canopen.sdo.exceptions import SdoAbortedError, SdoError

from ...config import Config
from ..session import DriveError, DriveInfo
from . import codec as p
from . import eds as cia402_eds
from . import pdo
from .cyclic import COUNTER_BITS, ECHO, STOP_CONTROLWORDS
from .settings import settings_of

# How often the statusword is polled over SDO while waiting for a state change.
STATE_POLL_S = 0.005
BOOT_POLL_S = 0.05  # the wait for a boot-up looks for a noted signal this often
# The receive thread's wait for a frame: releasing the bus to the loop, between the enable and
# the first cycle, waits for it to end (canopen's one second cost 57 ms of an unheld arm).
RECEIVE_POLL_S = 0.002
US_PER_S = 1e6
STAMP_SPAN = 2**32  # CiA 301 0x1013 wraps at this many us
# A reception time stamp further than this from time.time() is in another time base (an
# adapter's own clock): it cannot place an answer in its SYNC's window.
FOREIGN_STAMP_S = 1.0
# SDO aborts (CiA 301) of an object or sub-index a drive does not have: a PDO it lacks is not
# there to disable, and an optional object (0x1007) is done without.
ABORT_NO_OBJECT = frozenset({0x06020000, 0x06090011})
ABORT_READ_ONLY = 0x06010002  # CiA 301: attempt to write a read only object
STATIC_HINT = (
    " (a static mapping: where it carries the statusword and the position actual, set "
    "cia402.pdo to it)"
)
# The proof's RPDO: zero torque with "disable voltage", a command that enables nothing.
PROOF_CONTROLWORD = STOP_CONTROLWORDS[-1]


class DriveMaster:
    """The service's CANopen side of start-up and shut-down, for the drives of one arm."""

    def __init__(
        self,
        cfg: Config,
        bus: can.BusABC,
        interrupted: Callable[[], None] = lambda: None,
        waiting: Callable[[str], None] = lambda message: None,
        lockstep: bool = False,
    ) -> None:
        self.cfg = cfg
        self.settings = settings_of(cfg)
        self.lockstep = lockstep
        self.layout = self.settings.pdo.layout
        self.warnings: list[str] = []  # what start-up did without, for the run's warnings
        self._interrupted = interrupted
        self._waiting = waiting  # told, once a wait outlasts its first poll, what it waits for
        self.network = canopen.Network(bus)
        # canopen's, which each of its sends holds (SDO, NMT, SYNC, PDO): start-up's heartbeat
        # holds it too (`vfc_hil.runtime.heartbeat`).
        self.send_lock = self.network.send_lock
        self._bus = bus
        self._notifier: can.Notifier | None = None
        self.nodes: dict[int, canopen.RemoteNode] = {}
        self.touched: set[int] = set()  # drives start-up sent anything to: disabled on failure
        self._answered: dict[int, int] = {}  # each drive's last SDO answer, in order (a count)
        self._answers = 0
        self._booted: dict[int, threading.Event] = {}
        for node_id in cfg.drives.node_ids:
            node = canopen.RemoteNode(node_id, canopen.ObjectDictionary())  # type: ignore[no-untyped-call]
            node.sdo.RESPONSE_TIMEOUT = self.settings.sdo_timeout_s
            self.network.add_node(node)
            event = threading.Event()
            node.nmt.add_heartbeat_callback(_on_boot(event))
            self.nodes[node_id] = node
            self._booted[node_id] = event

    # --- configure ---------------------------------------------------------------------------
    def connect(self) -> None:
        """Start a receive thread that feeds the bus to canopen (SDO answers, boot-ups): our
        own python-can Notifier over the network's listeners, so that releasing the bus
        touches nothing of canopen's (its disconnect() would shut the bus down too)."""
        if self._notifier is None:
            network = self.network
            self._notifier = can.Notifier(self._bus, network.listeners, RECEIVE_POLL_S)

    def release_bus(self) -> None:
        """Stop the receive thread, so that the loop alone reads the bus."""
        notifier, self._notifier = self._notifier, None
        if notifier is not None:
            notifier.stop(self.network.NOTIFIER_SHUTDOWN_TIMEOUT)

    def configure(self) -> list[DriveInfo]:
        """The vendor's EDS checked; per drive NMT reset communication, boot-up, the CST
        configuration and the PDO mapping; NMT start; the PDO path proven."""
        self._check_eds()
        infos = []
        for node_id in self.nodes:
            self._interrupted()
            booted = self._booted[node_id]
            booted.clear()
            self.touched.add(node_id)
            self._nmt(node_id, p.NmtCommand.RESET_COMMUNICATION)
            if not self._wait_boot(booted, node_id):
                raise DriveError(
                    f"drive {node_id} sent no boot-up within {self.cfg.drives.boot_timeout_s:g} s "
                    "of an NMT reset communication (is it powered and on this bus?)"
                )
            infos.append(self._configure_one(node_id))
        for node_id in self.nodes:
            self._nmt(node_id, p.NmtCommand.START)
        self.prove_path()
        return infos

    def _configure_one(self, node_id: int) -> DriveInfo:
        m = self.settings.master
        consumer = p.heartbeat_consumer_entry(m.node_id, m.drive_consumer_timeout_ms)
        writes: list[tuple[int, int, str, int, str]] = [
            (p.OD_TARGET_TORQUE, 0, "<h", 0, "target torque"),
            (p.OD_MODES_OF_OPERATION, 0, "<b", p.MODE_CST, "mode of operation"),
            (p.OD_PRODUCER_HEARTBEAT_TIME, 0, "<H", self.settings.heartbeat_period_ms,
             "producer heartbeat time"),
            (p.OD_CONSUMER_HEARTBEAT_TIME, 1, "<I", consumer, "consumer heartbeat time"),
            (p.OD_QUICK_STOP_OPTION, 0, "<h", m.quick_stop_option, "quick stop option"),
            (p.OD_ABORT_CONNECTION_OPTION, 0, "<h", m.abort_connection_option,
             "abort connection option"),
        ]  # fmt: skip
        if self.settings.feedback == ECHO:
            # The SYNC carries a counter and the drive's TPDO echoes it (cia402's docstring):
            # a drive that cannot aborts here, before it ever moves.
            writes.append((p.OD_SYNC_COUNTER_OVERFLOW, 0, "<B", p.SYNC_COUNTER_OVERFLOW,
                           "synchronous counter overflow value"))  # fmt: skip
        for index, sub, fmt, value, name in writes:
            self._interrupted()
            self._download(node_id, index, sub, fmt, value, name)
        window = self._write_sync_window(node_id)
        self._map_pdos(node_id)
        mode = self._upload(node_id, p.OD_MODES_OF_OPERATION_DISPLAY, 0, "<b", "mode display")
        if mode != p.MODE_CST:
            raise DriveError(
                f"drive {node_id} reports mode of operation {mode}, not CST ({p.MODE_CST})"
            )
        rated_mnm = self._upload(node_id, p.OD_RATED_TORQUE, 0, "<I", "rated torque")
        res = p.OD_POSITION_ENCODER_RESOLUTION
        increments = self._upload(node_id, res, 1, "<I", "encoder increments")
        revolutions = self._upload(node_id, res, 2, "<I", "motor revolutions")
        if rated_mnm == 0 or increments == 0 or revolutions == 0:
            raise DriveError(
                f"drive {node_id} reports rated torque {rated_mnm} mN m and encoder resolution "
                f"{increments}/{revolutions}: zero is not usable"
            )
        return DriveInfo(
            node_id, rated_mnm / p.MNM_PER_NM, increments // revolutions, window, position_step=1.0
        )

    # --- the PDO mapping -------------------------------------------------------------------
    @property
    def sync_window_us(self) -> int:
        c = self.settings
        return round(c.sync_window_periods * self.cfg.loop.period_s * US_PER_S)

    def _write_sync_window(self, node_id: int) -> bool:
        """0x1007 (optional in CiA 301): a drive that has it drops a TPDO it could not send
        inside the window, rather than send one that would land after the next SYNC."""
        try:
            self.nodes[node_id].sdo.download(
                pdo.OD_SYNC_WINDOW, 0, struct.pack("<I", self.sync_window_us)
            )
            self._answer(node_id)
        except SdoAbortedError as exc:
            if exc.code not in ABORT_NO_OBJECT:
                raise DriveError(
                    f"drive {node_id}: SDO write of synchronous window length "
                    f"(0x{pdo.OD_SYNC_WINDOW:04X}:0) failed: {exc}"
                ) from None
            self.warnings.append(
                f"drive {node_id} has no synchronous window 0x{pdo.OD_SYNC_WINDOW:04X}: an "
                "answer it sends late may land after the next SYNC, so that an unanswered "
                "SYNC stays open and the answers after it are not used"
            )
            return False
        except (SdoError, can.CanError, OSError) as exc:
            raise DriveError(
                f"drive {node_id}: SDO write of synchronous window length "
                f"(0x{pdo.OD_SYNC_WINDOW:04X}:0) failed: {self._why(exc)}"
            ) from None
        return True

    def _map_pdos(self, node_id: int) -> None:
        """The layout's PDOs mapped (CiA 301 dynamic mapping), the others disabled, every value
        read back: a drive that refuses is refused here, before it is ever enabled."""
        layout = self.layout
        for mapped in (*layout.rpdos, *layout.tpdos):
            writes = pdo.configure_writes(mapped, node_id, pdo.TRANSMISSION_SYNCHRONOUS)
            if self._maps_already(node_id, writes):
                continue  # a static mapping that is the layout's serves as it is
            before = self._mapping_now(node_id, mapped)  # for a refusal: the vendor's mapping
            for write in writes:
                self._interrupted()
                self._pdo_write(node_id, mapped, write, before)
            for write in writes:
                if write.verify:
                    self._verify(node_id, mapped, write)
        for transmit, used in ((False, layout.rpdos), (True, layout.tpdos)):
            for number in pdo.unused(used):
                write = pdo.disable_write(transmit, number, node_id)
                try:
                    if self._disabled_already(node_id, write):
                        continue
                    self._sdo_download(node_id, write)
                except SdoAbortedError as exc:
                    if exc.code not in ABORT_NO_OBJECT:
                        raise DriveError(
                            f"drive {node_id}: cannot disable {write.name[:5]}, which cia402.pdo "
                            f"does not use: SDO abort 0x{exc.code:08X} ({_meaning(exc)})"
                        ) from None

    def _maps_already(self, node_id: int, writes: list[pdo.SdoWrite]) -> bool:
        """Whether the drive holds every value `writes` would leave (read over SDO): then
        nothing is written, and a drive with a static mapping that is the layout's is used."""
        for write in writes:
            if not write.verify:
                continue
            try:
                data = self.nodes[node_id].sdo.upload(write.od_index, write.sub)
                self._answer(node_id)
                value = struct.unpack_from("<" + write.code, data)[0]
            except (SdoError, struct.error):
                return False  # not readable as written: the writes will say why
            except (can.CanError, OSError) as exc:
                raise DriveError(
                    f"drive {node_id}: SDO read of {write.name} (0x{write.od_index:04X}:"
                    f"{write.sub}) failed: {self._why(exc)}"
                ) from None
            if value != write.value:
                return False
        return True

    def _disabled_already(self, node_id: int, write: pdo.SdoWrite) -> bool:
        """Whether an unused PDO's COB-ID has its bit 31 (the PDO disabled) set already; an
        abort is raised as it is (the PDO may not exist)."""
        try:
            data = self.nodes[node_id].sdo.upload(write.od_index, write.sub)
            self._answer(node_id)
            return bool(struct.unpack_from("<I", data)[0] & pdo.COB_ID_INVALID)
        except SdoAbortedError:
            raise
        except (SdoError, can.CanError, OSError, struct.error) as exc:
            raise DriveError(
                f"drive {node_id}: SDO read of {write.name} (0x{write.od_index:04X}:"
                f"{write.sub}) failed: {self._why(exc)}"
            ) from None

    def _sdo_download(self, node_id: int, write: pdo.SdoWrite) -> None:
        """One download; an abort is raised as it is, any other failure as a DriveError."""
        try:
            self.nodes[node_id].sdo.download(write.od_index, write.sub, write.data)
            self._answer(node_id)
        except SdoAbortedError:
            raise
        except (SdoError, can.CanError, OSError) as exc:
            raise DriveError(
                f"drive {node_id}: SDO write of {write.name} (0x{write.od_index:04X}:"
                f"{write.sub}) failed: {self._why(exc)}"
            ) from None

    def _pdo_write(
        self, node_id: int, mapped: pdo.PdoMap, write: pdo.SdoWrite, before: str
    ) -> None:
        try:
            self._sdo_download(node_id, write)
        except SdoAbortedError as exc:
            hint = STATIC_HINT if exc.code == ABORT_READ_ONLY else ""
            raise DriveError(
                f"drive {node_id} refuses the PDO mapping, no drive enabled: {write.name} "
                f"(0x{write.od_index:04X}:{write.sub} = 0x{write.value:X}): SDO abort "
                f"0x{exc.code:08X} ({_meaning(exc)}); its mapping was {before}, cia402.pdo needs "
                f"{_describe(mapped)}{hint}"
            ) from None

    def _verify(self, node_id: int, mapped: pdo.PdoMap, write: pdo.SdoWrite) -> None:
        value = self._upload(node_id, write.od_index, write.sub, "<" + write.code, write.name)
        if value != write.value:
            raise DriveError(
                f"drive {node_id}: {write.name} (0x{write.od_index:04X}:{write.sub}) reads back "
                f"0x{value:X}, 0x{write.value:X} was written: the mapping did not take, no drive "
                f"enabled (cia402.pdo needs {_describe(mapped)})"
            )

    def _mapping_now(self, node_id: int, mapped: pdo.PdoMap) -> str:
        """What the drive maps in this PDO, read over SDO, for a refusal's message."""
        sdo = self.nodes[node_id].sdo
        try:
            cob = struct.unpack("<I", sdo.upload(mapped.communication_index, pdo.SUB_COB_ID))[0]
            count = sdo.upload(mapped.mapping_index, pdo.SUB_COUNT)[0]
            entries = [
                struct.unpack("<I", sdo.upload(mapped.mapping_index, sub))[0]
                for sub in range(1, count + 1)
            ]
        except (SdoError, can.CanError, OSError, struct.error, IndexError) as exc:
            return f"in {mapped.name} what it does not say (reading it failed: {exc})"
        objects = ", ".join(pdo.describe_entry(e) for e in entries) or "nothing"
        off = " (disabled)" if cob & pdo.COB_ID_INVALID else ""
        return f"{mapped.name}{off} = {objects}"

    # --- the proof of the PDO path ---------------------------------------------------------
    def prove_path(self) -> None:
        """Before any enable: `cia402.proof_syncs` SYNCs, a loop period apart, each answered by
        every drive with each TPDO of the layout, once, of the mapped length, and a zero-torque
        RPDO (controlword disable voltage) after each, taken without an EMCY; the feedback
        check in use shown to work (the echo follows the counter; the time stamps advance by
        the time between the SYNCs; the reception time stamps are this host's clock).

        Start-up's own SYNCs, not the loop's: no drive produces torque yet, and the loop's
        first SYNC is its first cycle."""
        c = self.settings
        layout = self.layout
        codec = pdo.TpdoCodec(layout)
        period = self.cfg.loop.period_s
        expected = {t.cob_id(n): (n, k, t) for n in self.nodes for k, t in enumerate(layout.tpdos)}
        emcy_ids = {p.EMCY_BASE + n: n for n in self.nodes}
        heard: list[tuple[int, bytes, float]] = []
        arrived = threading.Condition()

        def on_frame(can_id: int, data: bytearray, timestamp: float) -> None:
            with arrived:
                heard.append((can_id, bytes(data), timestamp))
                arrived.notify_all()

        for cob in (*expected, *emcy_ids):
            self.network.subscribe(cob, on_frame)
        rpdo_codec = pdo.RpdoCodec(layout)
        rpdo = layout.rpdos[0]
        stamps: dict[int, list[tuple[int, float]]] = {n: [] for n in self.nodes}
        try:
            for k in range(c.proof_syncs):
                self._interrupted()
                counter = k % p.SYNC_COUNTER_OVERFLOW + 1
                data = p.encode_sync(counter) if c.feedback == ECHO else b""
                with arrived:
                    heard.clear()
                sent_wall = time.time()
                sent = time.perf_counter()
                try:
                    self.network.send_message(p.SYNC_ID, data)
                except (can.CanError, OSError) as exc:
                    raise DriveError(f"start-up's SYNC not sent: {exc}") from None
                frames = self._proof_answers(heard, arrived, expected, emcy_ids, k)
                for can_id, payload, timestamp in frames:
                    node, part, tpdo = expected[can_id]
                    self._check_answer(node, tpdo, payload, timestamp, sent_wall, k, counter)
                    sample = codec.decode(part, payload)
                    if (
                        c.feedback == "time-stamp"
                        and pdo.OD_HIGH_RESOLUTION_TIME_STAMP in tpdo.objects
                    ):
                        stamp = sample[tpdo.objects.index(pdo.OD_HIGH_RESOLUTION_TIME_STAMP)]
                        stamps[node].append((stamp, k * period if self.lockstep else sent))
                if k + 1 < c.proof_syncs:
                    for node in self.nodes:
                        payload = rpdo_codec.encode(PROOF_CONTROLWORD, 0)
                        self._send_frame(rpdo.cob_id(node), payload, f"{rpdo.name} to drive {node}")
                time.sleep(period)
        finally:
            for cob in (*expected, *emcy_ids):
                self.network.unsubscribe(cob, on_frame)
        self._check_stamps(stamps)

    def _proof_answers(
        self,
        heard: list[tuple[int, bytes, float]],
        arrived: threading.Condition,
        expected: dict[int, tuple[int, int, pdo.PdoMap]],
        emcy_ids: dict[int, int],
        k: int,
    ) -> list[tuple[int, bytes, float]]:
        """The TPDOs that answer the proof's SYNC `k`, once every one came; a refusal for an
        EMCY, a TPDO that does not come within cia402.proof_timeout_s, or one that comes
        twice."""
        timeout = self.settings.proof_timeout_s
        deadline = time.monotonic() + timeout
        with arrived:
            while True:
                for can_id, data, _ in heard:
                    node = emcy_ids.get(can_id)
                    if node is not None:
                        self._refuse_emcy(node, data, k)
                got = [f for f in heard if f[0] in expected]
                ids = [f[0] for f in got]
                for cob in set(ids):
                    if ids.count(cob) > 1:
                        node, _, tpdo = expected[cob]
                        raise DriveError(
                            f"drive {node} sent {tpdo.name} (0x{cob:03X}) {ids.count(cob)} times "
                            f"for one SYNC of start-up's proof: it is not synchronous "
                            f"(transmission type 1 was written and read back), no drive enabled"
                        )
                if set(ids) == set(expected):
                    return got
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                arrived.wait(min(left, BOOT_POLL_S))
        absent = sorted(set(expected) - set(ids))
        names = ", ".join(
            f"drive {expected[c][0]} {expected[c][2].name} (0x{c:03X})" for c in absent
        )
        raise DriveError(
            f"no answer to SYNC {k + 1} of start-up's proof within {timeout:g} s: {names}; "
            "no drive enabled (is the TPDO mapped and synchronous? see docs/bench.md)"
        )

    def _refuse_emcy(self, node: int, data: bytes, k: int) -> None:
        try:
            emcy = p.Emergency.decode(data)
        except ValueError:
            raise DriveError(
                f"drive {node} sent a malformed EMCY ({data.hex()}) during start-up's proof, "
                "no drive enabled"
            ) from None
        if emcy.is_reset:
            return
        raise DriveError(
            f"drive {node}: EMCY 0x{emcy.error_code:04X} (error register "
            f"0x{emcy.error_register:02X}) at SYNC {k + 1} of start-up's proof, after a "
            f"zero-torque RPDO: {EMCY_MEANINGS.get(emcy.error_code, 'see the drive manual')}; "
            "no drive enabled"
        )

    def _check_answer(
        self,
        node: int,
        tpdo: pdo.PdoMap,
        payload: bytes,
        timestamp: float,
        sent_wall: float,
        k: int,
        counter: int,
    ) -> None:
        c = self.settings
        if len(payload) != tpdo.length:
            raise DriveError(
                f"drive {node} answered start-up's SYNC with {tpdo.name} of {len(payload)} bytes; "
                f"the mapping written has {tpdo.length} ({_describe(tpdo)}), no drive enabled"
            )
        if c.feedback == ECHO and p.OD_STATUSWORD in tpdo.objects:
            sw = tpdo.format.unpack(payload)[tpdo.objects.index(p.OD_STATUSWORD)]
            if p.echoed_counter(sw) != counter & COUNTER_BITS:
                raise DriveError(
                    f"drive {node}: its statusword bits 8, 14, 15 do not follow the SYNC counter "
                    f"(SYNC counter {counter} answered with statusword 0x{sw:04X}): "
                    "cia402.feedback sync-echo needs a drive that echoes it; window works with "
                    "any drive; no drive enabled"
                )
        if (
            c.feedback != ECHO
            and c.reception_timestamps
            and not self.lockstep
            and abs(timestamp - sent_wall) > FOREIGN_STAMP_S
        ):
            raise DriveError(
                f"the CAN adapter's reception time stamps are not this host's clock (drive "
                f"{node}'s {tpdo.name} stamped {timestamp - sent_wall:+.3f} s from its SYNC): set "
                "cia402.reception_timestamps: false; no drive enabled"
            )

    def _check_stamps(self, stamps: dict[int, list[tuple[int, float]]]) -> None:
        """time-stamp: each drive's 0x1013 advanced by the time between the proof's SYNCs."""
        c = self.settings
        tol_us = c.time_stamp_tolerance_periods * self.cfg.loop.period_s * US_PER_S
        for node, seen in stamps.items():
            for (s0, t0), (s1, t1) in itertools.pairwise(seen):
                advanced = (s1 - s0) % STAMP_SPAN
                between = (t1 - t0) * US_PER_S
                if abs(advanced - between) > tol_us:
                    raise DriveError(
                        f"drive {node}: its time stamp 0x{pdo.OD_HIGH_RESOLUTION_TIME_STAMP:04X} "
                        f"advanced {advanced} us between two SYNCs {between:.0f} us apart: it is "
                        "not the drive's sampling time in us; cia402.feedback time-stamp cannot "
                        "use it (window works with any drive), no drive enabled"
                    )

    def _send_frame(self, can_id: int, data: bytes, name: str) -> None:
        try:
            self.network.send_message(can_id, data)
        except (can.CanError, OSError) as exc:
            raise DriveError(f"start-up: {name} not sent: {exc}") from None

    # --- the vendor's EDS ------------------------------------------------------------------
    def _check_eds(self) -> None:
        """cia402.eds, when given: everything start-up touches is in it, before any write."""
        path = self.settings.eds
        if not path:
            return
        needs = self._needs()
        for node_id in self.nodes:
            try:
                od = cia402_eds.read_eds(path, node_id)
                self.warnings.extend(cia402_eds.check(od, needs, path))
            except ValueError as exc:
                raise DriveError(f"{exc}; nothing written to the drives") from None
            return  # one EDS for every drive: one check

    def _needs(self) -> list[cia402_eds.Need]:
        Need = cia402_eds.Need
        needs = [
            Need(p.OD_CONTROLWORD, 0, "H", "controlword", write=True),
            Need(p.OD_STATUSWORD, 0, "H", "statusword"),
            Need(p.OD_TARGET_TORQUE, 0, "h", "target torque", write=True),
            Need(p.OD_MODES_OF_OPERATION, 0, "b", "modes of operation", write=True),
            Need(p.OD_MODES_OF_OPERATION_DISPLAY, 0, "b", "modes of operation display"),
            Need(p.OD_PRODUCER_HEARTBEAT_TIME, 0, "H", "producer heartbeat time", write=True),
            Need(p.OD_CONSUMER_HEARTBEAT_TIME, 1, "I", "consumer heartbeat time", write=True),
            Need(p.OD_QUICK_STOP_OPTION, 0, "h", "quick stop option code", write=True),
            Need(p.OD_ABORT_CONNECTION_OPTION, 0, "h", "abort connection option", write=True),
            Need(p.OD_RATED_TORQUE, 0, "I", "motor rated torque"),
            Need(p.OD_POSITION_ENCODER_RESOLUTION, 1, "I", "encoder increments"),
            Need(p.OD_POSITION_ENCODER_RESOLUTION, 2, "I", "motor revolutions"),
            Need(p.OD_POSITION_ACTUAL, 0, "i", "position actual value"),
            Need(pdo.OD_SYNC_WINDOW, 0, "I", "synchronous window length", write=True,
                 optional=True),
        ]  # fmt: skip
        if self.settings.feedback == ECHO:
            needs.append(Need(p.OD_SYNC_COUNTER_OVERFLOW, 0, "B", "synchronous counter overflow",
                              write=True))  # fmt: skip
        for mapped in (*self.layout.rpdos, *self.layout.tpdos):
            comm, mapping = mapped.communication_index, mapped.mapping_index
            needs += [
                Need(comm, pdo.SUB_COB_ID, "I", f"{mapped.name} COB-ID", write=True),
                Need(comm, pdo.SUB_TRANSMISSION_TYPE, "B", f"{mapped.name} transmission type",
                     write=True),
                Need(mapping, pdo.SUB_COUNT, "B", f"{mapped.name} number of entries", write=True),
            ]  # fmt: skip
            for sub, index in enumerate(mapped.objects, start=1):
                needs.append(Need(mapping, sub, "I", f"{mapped.name} entry {sub}", write=True))
                known = pdo.MAPPABLE[index]
                needs.append(
                    Need(index, 0, known.code, known.name, write=not mapped.transmit,
                         mapped=True)
                )  # fmt: skip
        return needs

    def positions(self) -> list[int]:
        """Each drive's position actual (0x6064, encoder increments), read over SDO: where the
        arm is before any drive is enabled."""
        counts = []
        for node_id in self.nodes:
            self._interrupted()
            counts.append(self._upload(node_id, p.OD_POSITION_ACTUAL, 0, "<i", "position actual"))
        return counts

    # --- activate / deactivate ---------------------------------------------------------------
    def enable(self, hold_nm: tuple[float, float]) -> None:
        """Every drive's target torque set to its hold torque, then every drive walked to
        SWITCHED ON, then each enabled in turn without a wait between them (the confirmations
        after), so that they start producing torque as close together as SDO allows."""
        rated = self.settings.rated_torque_nm
        for (node_id, hold), r in zip(zip(self.nodes, hold_nm, strict=True), rated, strict=True):
            self._interrupted()
            permille = p.torque_to_permille(hold, r)
            self._download(node_id, p.OD_TARGET_TORQUE, 0, "<h", permille, "target torque")
        states = {}
        for node_id in self.nodes:
            state = self.state(node_id)
            path = p.path_to_operation_enabled(state)
            for command in path[:-1] if path else []:
                self._interrupted()
                self.write_controlword(node_id, p.CONTROLWORD[command])
                state = self._wait_state(node_id, p.next_state(state, command))
            states[node_id] = (state, path[-1] if path else None)
        for node_id, (_, last) in states.items():
            if last is not None:
                self.write_controlword(node_id, p.CONTROLWORD[last])
        for node_id, (state, last) in states.items():
            if last is not None:
                self._interrupted()
                self._wait_state(node_id, p.next_state(state, last))

    def state(self, node_id: int) -> p.State:
        return p.decode_state(self._upload(node_id, p.OD_STATUSWORD, 0, "<H", "statusword"))

    def write_controlword(self, node_id: int, controlword: int) -> None:
        self._download(node_id, p.OD_CONTROLWORD, 0, "<H", controlword, "controlword")

    def _wait_state(self, node_id: int, want: p.State) -> p.State:
        deadline = time.monotonic() + self.settings.sdo_timeout_s
        while True:
            state = self.state(node_id)
            if state is want:
                return state
            if time.monotonic() > deadline:
                raise DriveError(f"drive {node_id} is in '{state.value}', expected '{want.value}'")
            self._interrupted()
            time.sleep(STATE_POLL_S)

    def _wait_boot(self, booted: threading.Event, node_id: int) -> bool:
        """Wait up to drives.boot_timeout_s for the boot-up, looking for a noted signal; say what
        it waits for when the drive did not answer at once (a silent bus is no silent wait)."""
        timeout = self.cfg.drives.boot_timeout_s
        deadline = time.monotonic() + timeout
        told = False
        while not booted.wait(min(BOOT_POLL_S, max(0.0, deadline - time.monotonic()))):
            self._interrupted()
            if not told:
                told = True
                bus = ", ".join(f"{k}={v}" for k, v in self.cfg.bus.items())
                self._waiting(
                    f"waiting up to {timeout:g} s for drive {node_id}'s boot-up "
                    f"(0x{p.HEARTBEAT_BASE + node_id:03X}) on the bus ({bus}) after an NMT "
                    "reset communication"
                )
            if time.monotonic() >= deadline:
                return False
        return True

    def disable_all(self) -> list[str]:
        """Best effort, for a start-up cut short: disable voltage on every drive start-up
        touched, the one that answered last first, then NMT stop; returns what failed, one line
        each, but for the disable of a drive never heard from (no boot-up, no SDO answer), which
        is sent all the same.

        Every drive is tried even when one does not answer; nothing here raises.
        """
        failed = []
        # The drive that answered last first: one that fell silent (its SDO waits out its
        # timeout) must not hold up the others' disable, nor the hard exit cut it off.
        order = sorted(self.touched, key=lambda n: -self._answered.get(n, -1))
        for node_id in order:
            try:
                self.write_controlword(node_id, p.CONTROLWORD[p.Command.DISABLE_VOLTAGE])
            except DriveError as exc:
                if self._heard(node_id):  # of one never heard, start-up's error says it already
                    failed.append(str(exc))
        return failed + self.nmt_stop(order)

    def _heard(self, node_id: int) -> bool:
        """Whether the drive has sent anything this start-up: its boot-up or an SDO answer."""
        return self._booted[node_id].is_set() or node_id in self._answered

    def deactivate(self) -> list[str]:
        """The lifecycle's deactivate: NMT stop to every drive."""
        return self.nmt_stop()

    def nmt_stop(self, node_ids: list[int] | None = None) -> list[str]:
        """NMT stop to every drive (or to `node_ids`): PDOs off, the drive quiet but for its
        heartbeat. Best effort, drive by drive; returns the sends that failed, one line each."""
        failed = []
        for node_id in self.nodes if node_ids is None else node_ids:
            try:
                self.nodes[node_id].nmt.send_command(p.NmtCommand.STOP)
            except (can.CanError, OSError) as exc:
                failed.append(f"drive {node_id}: NMT stop not sent: {exc}")
        return failed

    # --- NMT and SDO with one-line errors --------------------------------------------------
    def _nmt(self, node_id: int, command: p.NmtCommand) -> None:
        try:
            self.nodes[node_id].nmt.send_command(command)
        except (can.CanError, OSError) as exc:
            raise DriveError(f"drive {node_id}: NMT {command.name} not sent: {exc}") from None

    def _download(
        self, node_id: int, index: int, sub: int, fmt: str, value: int, name: str
    ) -> None:
        try:
            self.nodes[node_id].sdo.download(index, sub, struct.pack(fmt, value))
            self._answer(node_id)
        except (SdoError, can.CanError, OSError, struct.error) as exc:
            raise DriveError(
                f"drive {node_id}: SDO write of {name} (0x{index:04X}:{sub}) failed: "
                f"{self._why(exc)}"
            ) from None

    def _upload(self, node_id: int, index: int, sub: int, fmt: str, name: str) -> int:
        try:
            data = self.nodes[node_id].sdo.upload(index, sub)
            self._answer(node_id)
            value: int = struct.unpack_from(fmt, data)[0]
        except (SdoError, can.CanError, OSError, struct.error) as exc:
            raise DriveError(
                f"drive {node_id}: SDO read of {name} (0x{index:04X}:{sub}) failed: "
                f"{self._why(exc)}"
            ) from None
        return value

    def _answer(self, node_id: int) -> None:
        self._answers += 1
        self._answered[node_id] = self._answers

    def _why(self, exc: Exception) -> str:
        """The error, and the receive thread's own if it has stopped (no answer gets in)."""
        stopped = self._notifier.exception if self._notifier is not None else None
        return str(exc) if stopped is None else f"{exc} (the CAN receive thread stopped: {stopped})"


# EMCY error codes (CiA 301) a drive may answer a PDO it cannot take with.
EMCY_MEANINGS: Final = {
    0x8210: "PDO not processed due to length error (the RPDO is shorter than its mapping)",
    0x8220: "PDO length exceeded (the RPDO is longer than its mapping)",
    0x8240: "unexpected SYNC data length (a SYNC with or without a counter the drive does not "
    "expect: 0x1019)",
}


def _meaning(exc: SdoAbortedError) -> str:
    """An SDO abort code's CiA 301 meaning, as canopen knows it."""
    return SdoAbortedError.CODES.get(exc.code, "an abort code CiA 301 does not define")


def _describe(mapped: pdo.PdoMap) -> str:
    objects = ", ".join(f"0x{i:04X} {pdo.MAPPABLE[i].name}" for i in mapped.objects)
    return f"{mapped.name} = {objects}"


def _on_boot(event: threading.Event) -> Callable[[int], None]:
    def callback(state: int) -> None:
        if state == p.NmtState.BOOT_UP:
            event.set()

    return callback
