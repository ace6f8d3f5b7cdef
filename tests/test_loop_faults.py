"""The cyclic loop against scripted drives: each fault detected at its exact cycle, the drives
quick-stopped with zero torque, malformed and foreign frames counted and survived.

`ScriptedBus` is a python-can bus whose other end is two `SimDrive`s answering in the same
thread: a SYNC applies the pending RPDOs and queues each drive's TPDO at once, so every test is
deterministic to the cycle. `script(cycle)` may replace or add the frames of any cycle; the
loop's clock is a counter that advances one period per SYNC (and by the timeout when a receive
finds nothing), which makes the heartbeat timeout a number of cycles.
"""

from __future__ import annotations

import math
import signal
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import pytest

from firmware_sim.drive import SimDrive
from tests.stops import Rpdo, assert_stop_rpdos, rpdos_in
from vfc_hil.config import load_config
from vfc_hil.config.build import build_controller, build_field
from vfc_hil.drives.cia402 import codec as p
from vfc_hil.drives.cia402.cyclic import ECHO, Cia402Cyclic
from vfc_hil.drives.cia402.pdo import SIMULATED_DRIVE_LAYOUT
from vfc_hil.drives.session import DriveInfo
from vfc_hil.rundir.samples import SampleLog, read_samples
from vfc_hil.runtime.loop import CyclicLoop, LoopResult, LoopSettings
from vfc_hil.runtime.safety import SafetyLimits, SafetyMonitor

NODES = (1, 2)
PERIOD = 0.0025
CYCLES = 200
MAX_MISSED = 4
MAX_MALFORMED = 3
HEARTBEAT_EVERY = 40  # cycles between the drives' heartbeats (0.1 s)
HEARTBEAT_TIMEOUT_S = 0.301  # not a whole number of periods: no rounding at the boundary
RATED = (50.0, 5.0)
MASTER_ID = 100
MASTER_HEARTBEAT_S = 0.05
COUNTS = (128000, 163840)  # q = (45, 90) deg with the default encoders

Frames = list[tuple[int, bytes]]
Script = Callable[[int, Frames], Frames]  # (cycle, the drives' own frames) -> what goes out


class ScriptedBus(can.BusABC):
    """Two simulated drives behind a python-can bus, answering SYNC in the sender's thread."""

    def __init__(self, script: Script | None = None) -> None:
        super().__init__(channel="scripted")
        self.now = 0.0
        self.cycle = -1
        self.script = script
        self.drives = {n: SimDrive(RATED[i]) for i, n in enumerate(NODES)}
        for drive in self.drives.values():
            drive.write_mode(p.MODE_CST)
            for command in (p.Command.SHUTDOWN, p.Command.SWITCH_ON, p.Command.ENABLE_OPERATION):
                drive.write_controlword(p.CONTROLWORD[command])
        self.pending: dict[int, tuple[int, int]] = {}
        self.inbox: deque[can.Message] = deque()
        self.sent: list[can.Message] = []  # what the loop sent, in order

    def clock(self) -> float:
        return self.now

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        cob = msg.arbitration_id
        self.sent.append(
            can.Message(arbitration_id=cob, data=bytes(msg.data), is_extended_id=False)
        )
        if cob - p.RPDO1_BASE in self.drives:
            self.pending[cob - p.RPDO1_BASE] = p.decode_rpdo(msg.data)
        elif cob == p.SYNC_ID:
            self._on_sync(p.decode_sync(msg.data))

    def _on_sync(self, counter: int | None) -> None:
        self.cycle += 1
        self.now += PERIOD
        frames: Frames = []
        for node, drive in self.drives.items():
            drive.sync()
            if node in self.pending:
                controlword, torque = self.pending.pop(node)
                frames += [(p.EMCY_BASE + node, e) for e in drive.write_controlword(controlword)]
                drive.write_target_torque(torque)
            sw = p.with_sync_echo(drive.statusword, counter)  # which SYNC it answers
            tpdo = p.encode_tpdo(sw, COUNTS[node - 1], drive.torque_permille)
            frames.append((p.TPDO1_BASE + node, tpdo))
            if self.cycle % HEARTBEAT_EVERY == 0:
                frames.append((p.HEARTBEAT_BASE + node, p.encode_heartbeat(p.NmtState.OPERATIONAL)))
        if self.script is not None:
            frames = self.script(self.cycle, frames)
        for cob, data in frames:
            self.inbox.append(can.Message(arbitration_id=cob, data=data, is_extended_id=False))

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame, or None after the whole timeout passed on the loop's clock."""
        if self.inbox:
            return self.inbox.popleft()
        self.now += timeout or 0.0
        return None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        raise AssertionError("recv is overridden")

    def rpdos(self) -> list[Rpdo]:
        """Every RPDO the loop sent, in order, tagged with its SYNC index."""
        return rpdos_in(self.sent, self.drives)


def run_loop(
    tmp_path: Path,
    script: Script | None = None,
    feedback_timeout_s: float = 0.01,
    heartbeat_timeout_s: float = HEARTBEAT_TIMEOUT_S,
    torque_tolerance: int | None = None,
    max_missed: int = MAX_MISSED,
    **limits: Any,
) -> tuple[LoopResult, ScriptedBus, Path]:
    cfg = load_config(None, [f"limits.{k}={v}" for k, v in limits.items()])
    bus = ScriptedBus(script)
    field = build_field(cfg)
    settings = LoopSettings(
        period_s=PERIOD, cycles=CYCLES, lockstep=True, feedback_timeout_s=feedback_timeout_s,
        spin_s=0.0, status_interval_s=1.0, shutdown_cycles=5, max_missed_cycles=max_missed,
        heartbeat_timeout_s=heartbeat_timeout_s, max_malformed_cycles=MAX_MALFORMED,
    )  # fmt: skip
    infos = [
        DriveInfo(n, RATED[i], cfg.plant.encoder_counts_per_rev[i]) for i, n in enumerate(NODES)
    ]
    # CiA 402 drives with the simulated drive's mapping and its SYNC-counter echo.
    protocol = Cia402Cyclic(NODES, RATED, MASTER_ID, MASTER_HEARTBEAT_S, torque_tolerance,
                            SIMULATED_DRIVE_LAYOUT, ECHO)  # fmt: skip
    path = tmp_path / "samples.csv"
    with SampleLog(path, chunk_rows=50) as log:
        loop = CyclicLoop(
            bus, settings, build_controller(cfg, field), field, infos, log, protocol,
            clock=bus.clock, safety=SafetyMonitor(SafetyLimits.from_config(cfg)),
        )  # fmt: skip
        result = loop.run()
    bus.shutdown()
    return result, bus, path


def echoing(cycle: int, statusword: int) -> int:
    """`statusword` as a drive answering the SYNC of `cycle` sends it: with that SYNC's counter
    (the first SYNC carries 1)."""
    return p.with_sync_echo(statusword, cycle % p.SYNC_COUNTER_OVERFLOW + 1)


def assert_safe_stop(result: LoopResult, bus: ScriptedBus, cycle: int, reason: str) -> None:
    """Stopped at `cycle` for `reason`, safely on the wire; the drives end switched off."""
    assert (result.outcome, result.stop_reason) == ("stopped", reason)
    assert result.stop_cycle == cycle
    assert result.stop_t == pytest.approx(cycle * PERIOD)
    assert_stop_rpdos(bus.rpdos(), cycle, len(NODES))
    for drive in bus.drives.values():
        assert drive.torque_permille == 0
        assert drive.state in (p.State.SWITCH_ON_DISABLED, p.State.FAULT)


def samples_up_to(path: Path, cycle: int) -> None:
    """The log holds every cycle that produced a sample, in order, none after the stop."""
    cycles = read_samples(path)["cycle"]
    assert cycles.size > 0
    assert cycles[-1] <= cycle
    assert (cycles == sorted(cycles)).all()


def test_scripted_drives_complete_a_run(tmp_path: Path) -> None:
    result, bus, path = run_loop(tmp_path)
    assert result.outcome == "completed"
    assert read_samples(path)["cycle"].size == CYCLES
    assert (result.frames.malformed, result.frames.unexpected) == (0, 0)
    assert {d.state for d in bus.drives.values()} == {p.State.SWITCH_ON_DISABLED}


def drop_tpdo(node: int, cycles: range) -> Script:
    def script(cycle: int, frames: Frames) -> Frames:
        if cycle in cycles:
            return [f for f in frames if f[0] != p.TPDO1_BASE + node]
        return frames

    return script


def test_missing_tpdos_below_the_bound_are_tolerated_and_counted(tmp_path: Path) -> None:
    result, _, path = run_loop(tmp_path, drop_tpdo(2, range(50, 50 + MAX_MISSED)))
    assert result.outcome == "completed"
    assert result.timing.feedback_misses == MAX_MISSED
    # The cycles without feedback are the gap in the log; the next answers its own SYNC.
    logged = set(read_samples(path)["cycle"].astype(int))
    assert logged == set(range(CYCLES)) - set(range(50, 50 + MAX_MISSED))


def test_a_late_answer_to_a_missed_sync_is_not_taken_for_the_next(tmp_path: Path) -> None:
    """Drive 1's TPDO of cycle 60 comes after SYNC 61 (before its own): a loop that took it
    for cycle 61's would see half the velocity, then double. It echoes SYNC 60's counter: it
    is dropped and counted, and cycle 61 uses its own answer, over the two periods from 59."""
    held: list[tuple[int, bytes]] = []

    def late(cycle: int, frames: Frames) -> Frames:
        tpdo = p.TPDO1_BASE + 1
        if cycle == 60:
            held.extend(f for f in frames if f[0] == tpdo)
            return [f for f in frames if f[0] != tpdo]
        if cycle == 61:
            return [*held, *frames]  # the stale one first, then this cycle's
        return frames

    result, _, path = run_loop(tmp_path, late)
    assert result.outcome == "completed"
    assert (result.timing.feedback_misses, result.frames.late_tpdos) == (1, 1)
    logged = read_samples(path)["cycle"].astype(int)
    assert {59, 61, 62} <= set(logged)
    assert 60 not in set(logged)


def test_one_more_missing_tpdo_stops_the_run(tmp_path: Path) -> None:
    result, bus, path = run_loop(tmp_path, drop_tpdo(2, range(50, 60)))
    stop = 50 + MAX_MISSED
    assert_safe_stop(
        result, bus, stop,
        f"no TPDO from drive 2 at cycle {stop} ({MAX_MISSED + 1} consecutive cycles)",
    )  # fmt: skip
    samples_up_to(path, 49)


def test_a_malformed_tpdo_is_counted_and_taken_as_missing(tmp_path: Path) -> None:
    def short_tpdo(cycle: int, frames: Frames) -> Frames:
        if cycle == 70:
            return [(c, d[:5]) if c == p.TPDO1_BASE + 1 else (c, d) for c, d in frames]
        return frames

    result, _, _ = run_loop(tmp_path, short_tpdo)
    assert result.outcome == "completed"
    assert (result.frames.malformed, result.timing.feedback_misses) == (1, 1)


def test_frames_of_other_nodes_are_counted_and_ignored(tmp_path: Path) -> None:
    def foreign(cycle: int, frames: Frames) -> Frames:
        return [*frames, (p.TPDO1_BASE + 9, bytes(8)), (0x123, b"\x01\x02"), (0x700 + 9, b"\x05")]

    result, bus, _ = run_loop(tmp_path, foreign)
    assert result.outcome == "completed"
    # Three a SYNC, counted in every cycle, and in the stop's cycles as far as they were read.
    assert 3 * CYCLES <= result.frames.unexpected <= 3 * (bus.cycle + 1)


def test_persistent_malformed_frames_stop_the_run(tmp_path: Path) -> None:
    def bad_emcy(cycle: int, frames: Frames) -> Frames:
        return [*frames, (p.EMCY_BASE + 1, b"\x00\x10")] if cycle >= 20 else frames

    result, bus, _ = run_loop(tmp_path, bad_emcy)
    # Seen in cycles 20.. (drained at the start of the next one); one over the bound stops.
    stop = 20 + MAX_MALFORMED + 1
    assert_safe_stop(
        result, bus, stop,
        f"malformed frames from the drives in {MAX_MALFORMED + 1} consecutive cycles "
        f"({MAX_MALFORMED + 1} in all)",
    )  # fmt: skip


def test_an_emcy_stops_the_run_in_its_cycle(tmp_path: Path) -> None:
    def emcy(cycle: int, frames: Frames) -> Frames:
        if cycle == 33:
            return [(p.EMCY_BASE + 2, p.Emergency(0x2310, 0x03).encode()), *frames]
        return frames

    result, bus, path = run_loop(tmp_path, emcy)
    assert_safe_stop(result, bus, 33, "drive 2: EMCY 0x2310 (error register 0x03)")
    samples_up_to(path, 32)


def test_a_fault_in_the_statusword_stops_the_run(tmp_path: Path) -> None:
    """A drive reporting FAULT in its TPDO (its EMCY lost): stopped in that cycle."""
    sw = p.encode_statusword(p.State.FAULT, p.SW_REMOTE)

    def fault_tpdo(cycle: int, frames: Frames) -> Frames:
        if cycle >= 12:
            tpdo = p.encode_tpdo(echoing(cycle, sw), COUNTS[0], 0)
            return [(c, tpdo) if c == p.TPDO1_BASE + 1 else (c, d) for c, d in frames]
        return frames

    result, bus, _ = run_loop(tmp_path, fault_tpdo)
    assert_safe_stop(
        result,
        bus,
        12,
        f"drive 1 left operation enabled: 'fault' (statusword 0x{sw:04X}) at cycle 12",
    )


def test_a_silent_heartbeat_stops_the_run_after_its_timeout(tmp_path: Path) -> None:
    def no_heartbeat_from_1(cycle: int, frames: Frames) -> Frames:
        return [f for f in frames if f[0] != p.HEARTBEAT_BASE + 1] if cycle >= 40 else frames

    result, bus, _ = run_loop(tmp_path, no_heartbeat_from_1)
    # Last heard in the answer to SYNC 0, read at the start of cycle 1 (clock: 1 period); the
    # check at the start of each cycle c (clock: c periods) first finds it silent for more than
    # 0.301 s at c - 1 = 121.
    stop = math.ceil(HEARTBEAT_TIMEOUT_S / PERIOD) + 1
    assert result.stop_reason is not None
    assert result.stop_reason.startswith("drive 1: heartbeat lost (none for 30")
    assert result.stop_reason.endswith(" ms, timeout 301 ms)")
    assert_safe_stop(result, bus, stop, result.stop_reason)


def test_a_heartbeat_in_another_nmt_state_stops_the_run(tmp_path: Path) -> None:
    def rebooted(cycle: int, frames: Frames) -> Frames:
        if cycle == 80:
            return [*frames, (p.HEARTBEAT_BASE + 2, p.encode_heartbeat(p.NmtState.BOOT_UP))]
        return frames

    result, bus, _ = run_loop(tmp_path, rebooted)
    assert_safe_stop(result, bus, 81, "drive 2: its heartbeat reports NMT BOOT_UP")


def test_a_safety_breach_sends_no_torque_from_its_cycle_on(tmp_path: Path) -> None:
    # The arm holds still at x1 = 0.636 m: a box ending at 0.6 m is breached at once.
    result, bus, path = run_loop(tmp_path, workspace_m="[[0.0, 0.6], [-0.1, 0.65]]")
    assert result.stop_reason is not None
    assert result.stop_reason.startswith("tip x1 = 0.636 m outside the workspace [0, 0.6] m")
    assert_safe_stop(result, bus, 0, result.stop_reason)
    samples = read_samples(path)
    assert list(samples["cycle"]) == [0]
    assert (samples["tau1"][0], samples["tau2"][0]) == (0.0, 0.0)


def test_the_service_heartbeat_goes_on_while_the_loop_waits(tmp_path: Path) -> None:
    """A lockstep loop may wait long for a TPDO (here 1 s, 20 heartbeat periods): its
    heartbeat must not pause, or the drives would stop for a master that is only waiting."""
    # The scripted drives beat every 40 cycles, not on the clock: they must not time out here.
    result, bus, _ = run_loop(
        tmp_path, drop_tpdo(1, range(30, 31)), feedback_timeout_s=1.0, heartbeat_timeout_s=10.0
    )
    assert result.outcome == "completed"
    sync = -1
    beats_in_wait = 0
    for msg in bus.sent:
        if msg.arbitration_id == p.SYNC_ID:
            sync += 1
        elif msg.arbitration_id == p.HEARTBEAT_BASE + MASTER_ID and sync == 30:
            beats_in_wait += 1
    assert beats_in_wait == round(1.0 / MASTER_HEARTBEAT_S)


def test_a_statusword_of_no_402_state_is_a_safe_stop(tmp_path: Path) -> None:
    """Found by fuzzing: 0x0001 matches no CiA 402 state; it used to raise out of the loop."""

    def nonsense(cycle: int, frames: Frames) -> Frames:
        if cycle == 7:
            return [
                (c, p.encode_tpdo(echoing(cycle, 0x0001), COUNTS[0], 0))
                if c == p.TPDO1_BASE + 1
                else (c, d)
                for c, d in frames
            ]
        return frames

    result, bus, _ = run_loop(tmp_path, nonsense)
    assert_safe_stop(
        result, bus, 7,
        "drive 1 left operation enabled: 'no CiA 402 state' (statusword 0x0001) at cycle 7",
    )  # fmt: skip


def test_more_faults_during_the_stop_do_not_cut_it_short(tmp_path: Path) -> None:
    """Drive 2 sends EMCY at cycle 33, and drive 1 sends one with every answer after it (its
    SYNC watchdog, say): the stop still waits for both drives to confirm it."""

    def emcys(cycle: int, frames: Frames) -> Frames:
        if cycle == 33:
            return [(p.EMCY_BASE + 2, p.Emergency(0x2310, 0x03).encode()), *frames]
        if cycle > 33:
            return [(p.EMCY_BASE + 1, p.Emergency(p.EMCY_SYNC_LOST, 0x11).encode()), *frames]
        return frames

    result, bus, _ = run_loop(tmp_path, emcys)
    assert_safe_stop(result, bus, 33, "drive 2: EMCY 0x2310 (error register 0x03)")
    assert result.heard_after_stop == {1, 2}
    assert {p.decode_state(sw) for sw in result.drive_words.values()} == {
        p.State.SWITCH_ON_DISABLED
    }


@pytest.mark.parametrize(
    ("signum", "reason"),
    [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "terminated (SIGTERM)")],
)
def test_a_signal_is_acted_on_at_the_next_cycle_not_inside_a_send(
    tmp_path: Path, signum: int, reason: str
) -> None:
    """A signal that comes while a frame is being sent (here: while the drives answer SYNC 70)
    does not raise there, where it could leave a lock half taken: the answer goes out whole,
    and the loop's next check (as it reads the answers) stops the run with the signal's
    reason, no torque sent for that cycle, safely on the wire."""
    answered: list[int] = []

    def signal_mid_send(cycle: int, frames: Frames) -> Frames:
        if cycle == 70:
            signal.raise_signal(signum)
            answered.append(cycle)  # not reached if the signal raised here
        return frames

    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    result, bus, path = run_loop(tmp_path, signal_mid_send)
    assert answered == [70]
    assert (result.outcome, result.stop_reason, result.stop_cycle) == ("interrupted", reason, 70)
    assert_stop_rpdos(bus.rpdos(), 70, len(NODES))
    assert {d.state for d in bus.drives.values()} == {p.State.SWITCH_ON_DISABLED}
    samples_up_to(path, 69)
    assert {s: signal.getsignal(s) for s in handlers} == handlers  # the run's own are undone


def test_torque_actual_off_the_commanded_torque_stops_the_run(tmp_path: Path) -> None:
    """Drive 1 reports producing 3000 per mille at cycle 30, which the service never commanded
    (an RPDO it could not see, from another segment of the bus): stopped in that cycle."""

    def foreign_torque(cycle: int, frames: Frames) -> Frames:
        if cycle != 30:
            return frames
        out = []
        for cob, data in frames:
            if cob == p.TPDO1_BASE + 1:
                sw, pos, _ = p.decode_tpdo(data)
                data = p.encode_tpdo(sw, pos, 3000)
            out.append((cob, data))
        return out

    result, bus, _ = run_loop(tmp_path, foreign_torque, torque_tolerance=0)
    commanded = next(r[3] for r in reversed(bus.rpdos()) if r[0] == 29 and r[1] == 1)
    assert_safe_stop(
        result, bus, 30,
        f"drive 1: torque actual 3000 per mille, {commanded} commanded, at cycle 30: an RPDO "
        "the service did not send?",
    )  # fmt: skip


def test_torque_actual_equal_to_the_commanded_torque_runs_to_the_end(tmp_path: Path) -> None:
    """The check is exact against the scripted drives, which report what they were sent."""
    result, _, _ = run_loop(tmp_path, torque_tolerance=0)
    assert result.outcome == "completed"


def test_a_second_answer_to_one_sync_is_a_third_party_on_the_bus(tmp_path: Path) -> None:
    """Drive 2's TPDO of cycle 40 comes twice: a drive answers a SYNC once, so the second is
    someone else's, sending as the drive. Seen as the next cycle starts: stopped there."""

    def twice(cycle: int, frames: Frames) -> Frames:
        if cycle == 40:
            return [*frames, *(f for f in frames if f[0] == p.TPDO1_BASE + 2)]
        return frames

    result, bus, _ = run_loop(tmp_path, twice)
    counter = 40 % p.SYNC_COUNTER_OVERFLOW + 1
    assert_safe_stop(
        result, bus, 41,
        f"drive 2: a second TPDO for one SYNC (counter ...{counter & 7}): another node on the "
        "bus sends as the drive",
    )  # fmt: skip


def test_a_drive_that_answers_no_sync_for_too_long_stops_the_run_whatever_is_tolerated(
    tmp_path: Path,
) -> None:
    """With the misses tolerated without bound, a drive that answers none of 7 SYNCs in a row
    still stops the run: its 8th late answer would echo the counter of the SYNC it came after."""
    result, bus, _ = run_loop(tmp_path, drop_tpdo(1, range(50, CYCLES)), max_missed=1000)
    unanswered = p.MAX_UNANSWERED_SYNCS + 1
    stop = 50 + unanswered - 1
    assert_safe_stop(
        result, bus, stop,
        f"drive 1 answered none of {unanswered} SYNCs in a row (cycle {stop}): its next answer "
        "could pass for a later SYNC's",
    )  # fmt: skip
