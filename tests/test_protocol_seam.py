"""The loop behind its protocol seam (`vfc_hil.drives.base`), with a protocol that is not
CiA 402: a request starts each cycle, answers carry no tag, a torque goes out as a float, the
stop is one step, no heartbeat. If the loop still knew a CiA 402 frame, these would fail. And
with a protocol whose commands are the cycle start and whose answers share one id (as MIT's)."""

from __future__ import annotations

import math
import struct
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from vfc_hil.config import load_config
from vfc_hil.config.build import build_controller, build_field
from vfc_hil.drives.base import SHARED, DriveProtocol, Feedback, Reading, Verdict
from vfc_hil.drives.session import DriveInfo
from vfc_hil.rundir.samples import SampleLog, read_samples
from vfc_hil.runtime.loop import CyclicLoop, LoopResult, LoopSettings
from vfc_hil.runtime.spin import SpinSettings

PERIOD = 0.0025
CYCLES = 40
REQUEST_ID = 0x10  # starts a cycle, for every joint
FEEDBACK_BASE = 0x20  # + joint: position (float32, rad) and state (uint8)
COMMAND_BASE = 0x30  # + joint: torque (float32, N m) and mode (uint8)
FAULT_ID = 0x40  # any frame here is a drive's fault report
RUNNING, IDLE = 1, 0
POSTURE = (math.radians(45.0), math.radians(90.0))
_FEEDBACK = struct.Struct("<fB")
_COMMAND = struct.Struct("<fB")


class ToyProtocol:
    """Floats on the wire, no tags (tag 0 always), one stop step: zero torque and idle."""

    name = "toy"
    tags = 1
    max_unanswered: int | None = None
    stop_steps = 1
    keepalive_period_s = 1e9
    start_name = "request"
    feedback_name = "answer"

    def __init__(self, node_ids: Sequence[int]) -> None:
        self.node_ids = tuple(node_ids)
        self.feedback_ids = {FEEDBACK_BASE + j: j for j in range(len(node_ids))}
        self.command_names = tuple(f"command to drive {n}" for n in node_ids)

    def start_cycle(self) -> tuple[list[can.Message], int]:
        return [can.Message(arbitration_id=REQUEST_ID, data=b"", is_extended_id=False)], 0

    def describe_tag(self, tag: int) -> str:
        return "untagged"

    def decode_feedback(self, joint: int, data: bytes | bytearray) -> Feedback:
        if len(data) != _FEEDBACK.size:
            raise ValueError("short")
        position, state = _FEEDBACK.unpack(data)
        return Feedback(0, position, state, 0.0)

    def unwrap(self, joint: int, position: int | float) -> float:
        return float(position) / (2 * math.pi)  # in revolutions: the unit is a whole turn

    def check_feedback(self, joint: int, fb: Feedback, cycle: int) -> str | None:
        return None if fb.word == RUNNING else f"drive {self.node_ids[joint]} idle at {cycle}"

    def other_frame(self, msg: can.Message) -> Reading:
        if msg.arbitration_id == FAULT_ID:
            return Reading(Verdict.STOP, reason=f"toy fault {bytes(msg.data).hex()}")
        return Reading(Verdict.UNEXPECTED)

    def torque_frames(
        self, tau_nm: tuple[float, ...]
    ) -> tuple[list[can.Message], tuple[float, ...]]:
        frames = [_command(j, t, RUNNING) for j, t in enumerate(tau_nm)]
        return frames, tuple(quantise(t) for t in tau_nm)

    def stop_frames(self, step: int, joint: int) -> can.Message | None:
        return _command(joint, 0.0, IDLE)

    def stop_done(self, step: int, words: Sequence[int]) -> bool:
        return all(w == IDLE for w in words)

    def keepalive(self) -> can.Message | None:
        return None

    def state(self, word: int) -> str | None:
        return {RUNNING: "running", IDLE: "idle"}.get(word)


def quantise(tau: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", tau))[0])


def _command(joint: int, tau: float, mode: int) -> can.Message:
    return can.Message(arbitration_id=COMMAND_BASE + joint, data=_COMMAND.pack(tau, mode),
                       is_extended_id=False)  # fmt: skip


class ToyBus(can.BusABC):
    """Two toy drives that hold their posture and answer each request at once; `extra` adds
    frames after the answers of a cycle; `late` makes a joint's answer of a cycle come late:
    after the loop's wait for it ended ("drain": before the next request), or first among the
    next cycle's answers, whose own answer from that joint is lost ("next")."""

    def __init__(
        self,
        extra: dict[int, list[tuple[int, bytes]]] | None = None,
        late: dict[int, tuple[int, str]] | None = None,
    ) -> None:
        super().__init__(channel="toy")
        self.now = 0.0
        self.cycle = -1
        self.mode = [RUNNING, RUNNING]
        self.extra = extra or {}
        self.late = late or {}
        self.held: tuple[can.Message, str] | None = None
        self.inbox: deque[can.Message] = deque()
        self.sent: list[tuple[int, bytes]] = []

    def clock(self) -> float:
        return self.now

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append((msg.arbitration_id, bytes(msg.data)))
        if COMMAND_BASE <= msg.arbitration_id < COMMAND_BASE + 2:
            self.mode[msg.arbitration_id - COMMAND_BASE] = _COMMAND.unpack(msg.data)[1]
        elif msg.arbitration_id == REQUEST_ID:
            self.cycle += 1
            self.now += PERIOD
            lost = None
            if self.held is not None and self.held[1] == "next":
                self.inbox.append(self.held[0])
                lost, self.held = self.held[0].arbitration_id, None
            late = self.late.get(self.cycle)
            for j in range(2):
                data = _FEEDBACK.pack(POSTURE[j], self.mode[j])
                answer = can.Message(arbitration_id=FEEDBACK_BASE + j, data=data)
                if late is not None and late[0] == j:
                    self.held = (answer, late[1])
                elif answer.arbitration_id != lost:
                    self.inbox.append(answer)
            for cob, data in self.extra.get(self.cycle, []):
                self.inbox.append(can.Message(arbitration_id=cob, data=data))

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self.inbox:
            return self.inbox.popleft()
        self.now += timeout or 0.0
        if self.held is not None and self.held[1] == "drain":  # after the wait: for the drain
            self.inbox.append(self.held[0])
            self.held = None
        return None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        raise AssertionError("recv is overridden")


def run_toy(
    tmp_path: Path, bus: ToyBus, lockstep: bool = True, spin: SpinSettings | None = None
) -> tuple[LoopResult, Path]:
    cfg = load_config(None)
    field = build_field(cfg)
    settings = LoopSettings(
        period_s=PERIOD, cycles=CYCLES, lockstep=lockstep, feedback_timeout_s=0.01,
        spin_s=0.0 if spin is None else spin.max_s, status_interval_s=1.0, shutdown_cycles=5,
        max_missed_cycles=2, heartbeat_timeout_s=1e9, max_malformed_cycles=2, spin=spin,
    )  # fmt: skip
    # Positions in revolutions: one unit per revolution.
    infos = [DriveInfo(n, 1.0, 1) for n in (1, 2)]
    cfg_units = load_config(None, ["plant.encoder_counts_per_rev=[1, 1]"])
    protocol: DriveProtocol = ToyProtocol((1, 2))
    path = tmp_path / "samples.csv"
    with SampleLog(path, chunk_rows=10) as log:
        controller = build_controller(cfg_units, field)
        loop = CyclicLoop(bus, settings, controller, field, infos, log, clock=bus.clock,
                          protocol=protocol)  # fmt: skip
        result = loop.run()
    return result, path


def test_a_run_over_another_protocol_uses_its_frames_only(tmp_path: Path) -> None:
    bus = ToyBus()
    result, path = run_toy(tmp_path, bus)
    assert result.outcome == "completed"
    ids = {cob for cob, _ in bus.sent}
    assert ids == {REQUEST_ID, COMMAND_BASE, COMMAND_BASE + 1}  # no SYNC, RPDO or heartbeat
    s = read_samples(path)
    assert s["cycle"].size == CYCLES
    assert s["q1"][0] == pytest.approx(POSTURE[0], abs=1e-6)
    # The torque logged is the float32 the drive received, as the protocol quantised it.
    commands = [d for cob, d in bus.sent if cob == COMMAND_BASE]
    first = _COMMAND.unpack(commands[0])[0]
    assert s["tau1"][0] == first == quantise(first)
    # The stop: zero torque and idle to each drive, until both answered idle.
    assert commands[-1] == _COMMAND.pack(0.0, IDLE)
    assert bus.mode == [IDLE, IDLE]


def test_a_fault_the_protocol_reads_stops_the_run_at_its_cycle(tmp_path: Path) -> None:
    bus = ToyBus({7: [(FAULT_ID, b"\x2a")]})
    result, _ = run_toy(tmp_path, bus)
    assert (result.outcome, result.stop_reason, result.stop_cycle) == (
        "stopped", "toy fault 2a", 8  # found by the housekeeping before cycle 8
    )  # fmt: skip
    assert bus.mode == [IDLE, IDLE]
    assert result.drive_words == {1: IDLE, 2: IDLE}
    assert result.heard_after_stop == frozenset({1, 2})


def test_a_second_untagged_answer_in_a_cycle_is_another_node_s(tmp_path: Path) -> None:
    forged = _FEEDBACK.pack(0.0, RUNNING)
    bus = ToyBus({5: [(FEEDBACK_BASE + 1, forged)]})
    result, _ = run_toy(tmp_path, bus)
    assert result.outcome == "stopped"
    assert result.stop_reason == (
        "drive 2: a second answer for one request (untagged): another node on the bus sends "
        "as the drive"
    )
    assert bus.mode == [IDLE, IDLE]


def test_a_state_the_protocol_refuses_stops_the_run(tmp_path: Path) -> None:
    bus = ToyBus()
    bus.mode[1] = IDLE  # drive 2 never ran
    result, _ = run_toy(tmp_path, bus)
    assert (result.outcome, result.stop_reason) == ("stopped", "drive 2 idle at 0")


# --- a protocol whose commands start the cycle, with feedback on one shared id ---------------
SHARED_FEEDBACK_ID = 0x50  # every drive's answer, the joint in its last byte
_SHARED = struct.Struct("<fBB")  # position, state, joint


class ToyCommandProtocol(ToyProtocol):
    """As the MIT protocol: the commands are the cycle start (torque_frames keeps the torque
    for the next start, stop_frames returns None), and every answer comes on one id."""

    start_name = "command"

    def __init__(self, node_ids: Sequence[int]) -> None:
        super().__init__(node_ids)
        self.feedback_ids = {SHARED_FEEDBACK_ID: SHARED}
        self._next = [_command(j, 0.0, RUNNING) for j in range(len(node_ids))]

    def feedback_joint(self, msg: can.Message) -> int | None:
        if len(msg.data) != _SHARED.size:
            raise ValueError("short")
        joint = msg.data[-1]
        return joint if joint < len(self.node_ids) else None

    def decode_feedback(self, joint: int, data: bytes | bytearray) -> Feedback:
        position, state, _ = _SHARED.unpack(data)
        return Feedback(0, position, state, 0.0)

    def start_cycle(self) -> tuple[list[can.Message], int]:
        return list(self._next), 0

    def torque_frames(
        self, tau_nm: tuple[float, ...]
    ) -> tuple[list[can.Message], tuple[float, ...]]:
        self._next = [_command(j, t, RUNNING) for j, t in enumerate(tau_nm)]
        return [], tuple(quantise(t) for t in tau_nm)

    def stop_frames(self, step: int, joint: int) -> can.Message | None:
        self._next[joint] = _command(joint, 0.0, IDLE)
        return None


class ToyCommandBus(ToyBus):
    """Drives that answer each command on the shared id, the first drive's starting a cycle;
    `extra` adds frames after the answers of a cycle."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append((msg.arbitration_id, bytes(msg.data)))
        j = msg.arbitration_id - COMMAND_BASE
        assert 0 <= j < 2, f"only commands go out, got 0x{msg.arbitration_id:03X}"
        if j == 0:
            self.cycle += 1
            self.now += PERIOD
        reply = _SHARED.pack(POSTURE[j], self.mode[j], j)  # the state before the command
        self.mode[j] = _COMMAND.unpack(msg.data)[1]
        self.inbox.append(can.Message(arbitration_id=SHARED_FEEDBACK_ID, data=reply))
        if j == 1:
            for cob, data in self.extra.get(self.cycle, []):
                self.inbox.append(can.Message(arbitration_id=cob, data=data))


def run_command_toy(tmp_path: Path, bus: ToyCommandBus) -> tuple[LoopResult, Path]:
    cfg = load_config(None)
    field = build_field(cfg)
    settings = LoopSettings(
        period_s=PERIOD, cycles=CYCLES, lockstep=True, feedback_timeout_s=0.01, spin_s=0.0,
        status_interval_s=1.0, shutdown_cycles=5,
        max_missed_cycles=2, heartbeat_timeout_s=1e9, max_malformed_cycles=2,
    )  # fmt: skip
    infos = [DriveInfo(n, 1.0, 1) for n in (1, 2)]
    cfg_units = load_config(None, ["plant.encoder_counts_per_rev=[1, 1]"])
    path = tmp_path / "samples.csv"
    with SampleLog(path, chunk_rows=10) as log:
        loop = CyclicLoop(bus, settings, build_controller(cfg_units, field), field, infos, log,
                          clock=bus.clock, protocol=ToyCommandProtocol((1, 2)))  # fmt: skip
        result = loop.run()
    return result, path


def test_commands_that_start_the_cycle_and_answers_on_a_shared_id(tmp_path: Path) -> None:
    bus = ToyCommandBus()
    result, path = run_command_toy(tmp_path, bus)
    assert result.outcome == "completed"
    s = read_samples(path)
    assert s["cycle"].size == CYCLES  # every answer on the shared id reached its joint
    assert s["q2"][0] == pytest.approx(POSTURE[1], abs=1e-6)
    commands = [d for cob, d in bus.sent if cob == COMMAND_BASE]
    # One command a cycle, none sent beside it: cycle k's torque is cycle k + 1's start.
    assert _COMMAND.unpack(commands[0]) == (0.0, RUNNING)
    assert _COMMAND.unpack(commands[1])[0] == s["tau1"][0] != 0.0
    # The stop's steps are cycle starts too: the answer to the first idle command shows the
    # state before it, running; the second's shows idle, and the stop is done.
    assert len(commands) == CYCLES + 2
    assert _COMMAND.unpack(commands[-1]) == (0.0, IDLE)
    assert bus.mode == [IDLE, IDLE]
    assert result.drive_words == {1: IDLE, 2: IDLE}
    assert result.heard_after_stop == frozenset({1, 2})


def test_a_shared_id_frame_of_no_joint_is_unexpected_and_a_short_one_malformed(
    tmp_path: Path,
) -> None:
    stranger = _SHARED.pack(0.0, RUNNING, 5)
    bus = ToyCommandBus({3: [(SHARED_FEEDBACK_ID, stranger), (SHARED_FEEDBACK_ID, b"\x01")]})
    result, path = run_command_toy(tmp_path, bus)
    assert result.outcome == "completed"
    assert (result.frames.unexpected, result.frames.malformed) == (1, 1)
    assert read_samples(path)["cycle"].size == CYCLES


def test_a_second_answer_on_the_shared_id_is_another_node_s(tmp_path: Path) -> None:
    forged = _SHARED.pack(0.0, RUNNING, 1)
    bus = ToyCommandBus({5: [(SHARED_FEEDBACK_ID, forged)]})
    result, _ = run_command_toy(tmp_path, bus)
    assert (result.outcome, result.stop_reason) == (
        "stopped", "drive 2: a second answer for one command (untagged): another node on the bus "
        "sends as the drive",
    )  # fmt: skip
    assert bus.mode == [IDLE, IDLE]


AT = 10


def test_an_untagged_answer_late_past_the_next_request_is_never_used(tmp_path: Path) -> None:
    """Drive 2's answer to request AT comes after request AT + 1, and its answer to that one is
    lost: nothing tells the late answer from a current one, so it is not used, nor any answer
    of drive 2 after it while one request is still open; the run stops (max_missed_cycles 2)."""
    bus = ToyBus(late={AT: (1, "next")})
    result, path = run_toy(tmp_path, bus)
    assert result.outcome == "stopped"
    assert result.stop_reason == (
        f"an answer of cycle {AT + 2} may answer an earlier request: one was still unanswered, "
        "and the answers carry no tag (3 consecutive cycles)"
    )
    assert result.timing.ambiguous_answers == 2
    assert read_samples(path)["cycle"].max() == AT - 1  # no sample from AT on
    assert bus.mode == [IDLE, IDLE]


def test_an_untagged_answer_late_but_before_the_next_request_is_dropped_and_forgotten(
    tmp_path: Path,
) -> None:
    """The same late answer, drained before request AT + 1: counted late, and the answers of
    the cycles after are used again."""
    bus = ToyBus(late={AT: (1, "drain")})
    result, path = run_toy(tmp_path, bus)
    assert result.outcome == "completed"
    assert (result.frames.late_tpdos, result.timing.ambiguous_answers) == (1, 0)
    cycles = read_samples(path)["cycle"]
    assert AT not in cycles
    assert AT + 1 in cycles


NO_BUFFER = "Failed to transmit: [Errno 105] No buffer space available"


class FailingCommandBus(ToyCommandBus):
    """Every command to drive 1 (joint 0) from cycle AT on cannot be sent, the stop's too."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.arbitration_id == COMMAND_BASE and self.cycle + 1 >= AT:
            self.failed += 1
            raise can.CanOperationError(NO_BUFFER)
        super().send(msg, timeout)
        if msg.arbitration_id == COMMAND_BASE + 1 and self.cycle + 1 >= AT:
            self.cycle += 1  # drive 1's command started no cycle: drive 2's stands for it
            self.now += PERIOD

    failed = 0


def test_a_command_that_cannot_be_sent_does_not_keep_the_other_drive_from_its_stop(
    tmp_path: Path,
) -> None:
    """Commands are the cycle start (MIT): drive 1's fails from cycle AT on, the stop's too.
    Drive 2 still gets every step of the stop, and each failure is noted."""
    bus = FailingCommandBus()
    result, path = run_command_toy(tmp_path, bus)
    bus.shutdown()  # python-can warns at exit of a bus not shut down; this one outlives the run
    assert result.outcome == "stopped"
    assert result.stop_reason == f"CAN bus: the command could not be sent: {NO_BUFFER}"
    assert read_samples(path)["cycle"].max() < AT
    assert bus.mode[1] == IDLE  # drive 2 stopped
    assert _COMMAND.unpack(bus.sent[-1][1]) == (0.0, IDLE)
    assert bus.sent[-1][0] == COMMAND_BASE + 1
    # The stop's first command to drive 1 failed, drive 2's went; drive 1 did not answer, which
    # ends the step (the toy's only one).
    assert result.stop_failures == (f"command of the stop: {NO_BUFFER}",)
    assert bus.failed == 2


class StrayBeforeRequestBus(ToyBus):
    """A frame on drive 1's answer id comes after the loop's drain before request AT and
    before that request goes out: while the loop waits for the deadline (a third party asking
    for the estimates, a cyclic message the drive sends on its own)."""

    def __init__(self) -> None:
        super().__init__()
        self.stray: can.Message | None = None
        self.injected = False

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self.stray is not None:
            msg, self.stray = self.stray, None
            return msg
        got = super().recv(timeout)
        if got is None and self.cycle == AT - 1 and not self.injected:
            self.injected = True  # the drain found nothing: the stray comes right after it
            data = _FEEDBACK.pack(POSTURE[0] + 0.5, RUNNING)
            self.stray = can.Message(arbitration_id=FEEDBACK_BASE, data=data)
        return got


def test_an_untagged_frame_that_comes_before_the_request_is_no_answer_to_it(
    tmp_path: Path,
) -> None:
    """Whatever is waiting when a cycle starts came before its request: dropped as late, never
    its answer. (Used, its position would have moved joint 1 by 0.5 rad for one sample, and
    the drive's real answer would have been a second one.)"""
    bus = StrayBeforeRequestBus()
    result, path = run_toy(tmp_path, bus)
    assert bus.injected
    assert result.outcome == "completed"
    assert (result.frames.late_tpdos, result.timing.ambiguous_answers) == (1, 0)
    s = read_samples(path)
    assert s["cycle"].size == CYCLES
    assert np.ptp(s["q1"]) == 0.0  # every sample is the drive's own answer


def test_in_real_time_a_frame_that_comes_as_the_deadline_nears_is_no_answer_either(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The drain at the start of the spin before the deadline leaves its last loop.spin_s: an
    untagged protocol drains again right before its request goes out, so a frame that came in
    the spin is dropped as late too."""
    import vfc_hil.runtime.loop

    bus = ToyBus()
    spins = [0]

    def wait_until(clock: Any, deadline: float, spin_s: float, before_spin: Any = None) -> None:
        bus.now = max(bus.now, deadline)  # the deadline, reached at once on the toy's clock
        if before_spin is not None:
            before_spin()
        spins[0] += 1
        if spins[0] == AT + 1:  # in the spin before request AT: after that drain
            data = _FEEDBACK.pack(POSTURE[0] + 0.5, RUNNING)
            bus.inbox.append(can.Message(arbitration_id=FEEDBACK_BASE, data=data))

    monkeypatch.setattr(vfc_hil.runtime.loop, "wait_until", wait_until)
    result, path = run_toy(tmp_path, bus, lockstep=False)
    assert spins[0] > AT
    assert result.outcome == "completed"
    assert (result.frames.late_tpdos, result.timing.ambiguous_answers) == (1, 0)
    assert np.ptp(read_samples(path)["q1"]) == 0.0  # every sample is the drive's own answer


def test_the_loop_spins_as_its_wake_ups_need_and_counts_what_it_spun(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Real time: each wait is given the adaptive spin's length, and its wake-up is the spin's
    to learn from: quiet ones narrow it window by window, one it did not cover widens it for
    the next cycle at once. The spin's total and its last length are the run's figures."""
    import vfc_hil.runtime.loop
    from vfc_hil.runtime.loop import Wake

    bus = ToyBus()
    asked: list[float] = []
    spun = 5e-6

    def wait_until(clock: Any, deadline: float, spin_s: float, before_spin: Any = None) -> Wake:
        bus.now = max(bus.now, deadline)
        if before_spin is not None:
            before_spin()
        asked.append(spin_s)
        late = 2 * spin_s if len(asked) == AT else 1e-6  # one wake-up it did not cover
        return Wake(late, spun)

    monkeypatch.setattr(vfc_hil.runtime.loop, "wait_until", wait_until)
    spin = SpinSettings(max_s=3e-4, adaptive=True, min_s=2e-5, quantile=0.99, margin=1.5,
                        window_cycles=2, narrow_s=PERIOD, period_s=PERIOD)  # fmt: skip
    result, _ = run_toy(tmp_path, bus, lockstep=False, spin=spin)
    assert result.outcome == "completed"
    assert asked[0] == 3e-4  # nothing known yet: the bound
    assert asked[1] == asked[0] > asked[2] > asked[4] > asked[AT - 1]  # narrowing a window each
    assert asked[AT] == pytest.approx(2 * asked[AT - 1] * 1.5)  # widened at once
    assert result.timing.spin_widened == 1
    assert result.timing.spun_s == pytest.approx(spun * CYCLES)  # the run's, not the stop's
    assert result.timing.spin_s is not None
    assert result.timing.spin_s <= asked[-1]


FLOOD_FRAME_S = 1e-4  # the bus time a foreign frame takes
MAX_FLOOD = 200_000  # frames: a wait still reading them by then never ends (20 s of bus time)


class FloodBus(ToyBus):
    """From request AT on drive 2 answers no more, and frames of another node flood the bus:
    whenever nothing else is waiting, there is one more."""

    def __init__(self) -> None:
        super().__init__()
        self.flooded = 0

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        super().send(msg, timeout)
        if self.cycle >= AT:
            lost = FEEDBACK_BASE + 1
            self.inbox = deque(m for m in self.inbox if m.arbitration_id != lost)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self.inbox or self.cycle < AT:
            return super().recv(timeout)
        self.flooded += 1
        assert self.flooded <= MAX_FLOOD, "the loop's wait never ended"
        self.now += FLOOD_FRAME_S
        return can.Message(arbitration_id=0x7F, data=b"\xaa", is_extended_id=False)


def test_a_flood_does_not_keep_a_wait_for_answers_past_its_deadline(tmp_path: Path) -> None:
    """A wait read through the flood's frames until the answers were all in: with drive 2
    silent it never ended (and its beats kept the stall watchdog and the heartbeat quiet). It
    ends at its deadline: the missed cycles stop the run, and the stop's own waits end too."""
    bus = FloodBus()
    result, path = run_toy(tmp_path, bus)
    bus.shutdown()
    assert (result.outcome, result.stop_reason) == (
        "stopped", "no answer from drive 2 at cycle 12 (3 consecutive cycles)"
    )  # fmt: skip
    assert read_samples(path)["cycle"].max() == AT - 1
    assert result.frames.unexpected > 0
    assert bus.mode == [IDLE, IDLE]  # the stop went out to both
    assert bus.flooded < MAX_FLOOD


def test_the_wait_for_a_deadline_drains_as_its_spin_begins() -> None:
    """Real time: `before_spin` (the loop's drain) runs once the sleep ends, `spin_s` before the
    deadline, so that a frame that came while the loop slept is drained in the spin's time and
    the start still leaves on its deadline."""
    from vfc_hil.runtime.loop import wait_until

    now = [0.0]
    slept: list[float] = []
    seen: list[float] = []

    def clock() -> float:
        now[0] += 1e-6  # each look at the clock takes a microsecond
        return now[0]

    def sleep(s: float) -> None:
        slept.append(s)
        now[0] += s

    wake = wait_until(clock, 0.0025, 0.0003, before_spin=lambda: seen.append(now[0]), sleep=sleep)
    assert slept == [pytest.approx(0.0022, abs=1e-5)]
    assert seen == [pytest.approx(0.0022, abs=1e-5)]  # after the sleep, before the spin
    assert 0.0025 <= now[0] < 0.0025 + 1e-5  # the spin ended on the deadline
    # What the adaptive spin is told: ready one clock read after the spin was to begin; the rest
    # spun (the last read, on the deadline, ends it).
    assert wake.late_s == pytest.approx(1e-6, abs=1e-9)
    assert wake.spun_s == pytest.approx(0.0003 - 1e-6, abs=2e-6)
    # The work ran past the spin's beginning: no sleep, so no wake-up to learn from.
    now[0] = 0.0024
    late = wait_until(clock, 0.0025, 0.0003, sleep=sleep)
    assert late.late_s is None
    assert late.spun_s == pytest.approx(0.0001, abs=2e-6)
