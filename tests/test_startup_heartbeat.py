"""The service's heartbeat from the first enable on (issue 20): a start-up that dies or hangs
after enabling leaves no drive enabled longer than its heartbeat consumer's timeout.

A drive's consumer (0x1016) arms at the first heartbeat it hears (CiA 301, as the simulated
drive does), and the loop sends the master's only from its first cycle: before the fix, a
service killed between the enable and that cycle left both drives OPERATION ENABLED for good.

The deaths are staged in this process, on an in-process channel shared with a simulated arm
that has a receive thread of its own (as a separate `firmware-sim` would): start-up, on a thread
of its own without the signal watchdog (no interrupt, no hard exit: nothing of the service
stops the drives), enables the drives and then either hangs in a call (the main thread makes no
progress, start-up's heartbeat thread stays alive) or is cut off the bus at once (what a SIGKILL
does: the process's sockets close). Then the normal runs: in the CAN log the heartbeat goes out
before the first enable and at its period through start-up and the loop, which takes it over
without a second sender.
"""

from __future__ import annotations

import itertools
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Final

import can
import pytest

from firmware_sim.node import SimulatedArm
from tests.conftest import CONFIGS, tolerant
from tests.stops import enables
from vfc_hil.cli.main import main
from vfc_hil.config import Config, load_config
from vfc_hil.drives.cia402 import codec as p
from vfc_hil.drives.cia402.master import DriveMaster
from vfc_hil.drives.cia402.settings import settings_of as cia402_settings
from vfc_hil.drives.inproc import INTERFACE
from vfc_hil.drives.odrive import codec as o
from vfc_hil.drives.odrive.session import OdriveSession
from vfc_hil.drives.odrive.settings import settings_of as odrive_settings
from vfc_hil.drives.simulators import simulated_arm
from vfc_hil.rundir.samples import SampleLog
from vfc_hil.runtime.heartbeat import NAME
from vfc_hil.runtime.lifecycle import DriveLifecycle
from vfc_hil.runtime.signals import NotedSignal

NODES: Final = (1, 2)
MS_PER_S: Final = 1e3
# Start-up's stall bound, 3 SDO timeouts + loop.stall_timeout_s: 0.4 s here, not 1.75.
FAST = ("cia402.sdo_timeout_s=0.1", "loop.stall_timeout_s=0.1", "simulator.embedded=false")
# A thread's wake-up on a loaded 2-core machine (the GIL, the other tests): what a time bound
# below allows beyond the period or the timeout it is about.
SLACK_S: Final = 0.1
# The simulated drive's consumer is polled every 10 ms; its thread may wake late too.
EMCY_SLACK_S: Final = 0.15
WAIT_S: Final = 5.0  # any wait for something that must come (start-up's own steps included)
JOIN_S: Final = 10.0
STOPPED: Final = frozenset({p.State.QUICK_STOP_ACTIVE, p.State.SWITCH_ON_DISABLED})
CHUNK_ROWS: Final = 100
# Start-up made to last this many heartbeat periods past the enable, alive (checking signals):
# its own heartbeat shows its period.
SLOW_PERIODS: Final = 6
SLOW_POLL_S: Final = 0.005
# The heartbeats' intervals: near the period, never far below it (a second sender would put
# two in one period), never near the drives' consumer timeout (200 ms).
SHORTEST: Final = 0.8  # of the period
LONGEST: Final = 1.5
# Real time at 100 Hz, memory not locked: the heartbeat's period is what is looked at, and a
# loaded machine keeps more of a coarser loop's deadlines (mlockall of this whole process
# would cost seconds, for page faults nothing here is about).
REAL_TIME = ("loop.period_s=0.01", "loop.lock_memory=false")


# drives.protocol -> its configuration, its start-up session, the simulated arm's clock (the
# ODrive arm's watchdog in lockstep waits out the loop's patience on top of its timeout).
PROTOCOLS: Final[dict[str, tuple[str, Any, str]]] = {
    "cia402": ("arm.yaml", DriveMaster, "lockstep"),
    "odrive": ("arm-odrive.yaml", OdriveSession, "realtime"),
}
STATE_POLL_S: Final = 0.002  # how often a test looks at the simulated axes' states


class Recorder(can.Listener):
    """Every frame on the channel, stamped at its send, with a bounded wait on them."""

    def __init__(self) -> None:
        self.frames: list[can.Message] = []
        self._cond = threading.Condition()

    def on_message_received(self, msg: can.Message) -> None:
        with self._cond:
            self.frames.append(msg)
            self._cond.notify_all()

    def wait(self, found: Callable[[list[can.Message]], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        with self._cond:
            while not found(self.frames):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def snapshot(self) -> list[can.Message]:
        with self._cond:
            return list(self.frames)


def heartbeat_lost(frames: list[can.Message], node: int) -> list[can.Message]:
    """`node`'s EMCYs 0x8130 (its heartbeat consumer timed out)."""
    return [
        f
        for f in frames
        if f.arbitration_id == p.EMCY_BASE + node
        and p.Emergency.decode(f.data).error_code == p.EMCY_HEARTBEAT
    ]


class Bench:
    """The service's start-up on a thread, and a simulated arm on the same channel with its
    receive thread; every frame recorded. After the enable, `after` stages the death."""

    def __init__(
        self, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, protocol: str = "cia402"
    ) -> None:
        channel = f"vfc-hb-{uuid.uuid4().hex[:8]}"
        config, session, clock = PROTOCOLS[protocol]
        self.cfg: Config = load_config(CONFIGS / config, [*FAST, f"bus.channel={channel}"])
        self.recorder = Recorder()
        self._watch = can.Bus(interface=INTERFACE, channel=channel)
        self._notifier = can.Notifier(self._watch, [self.recorder], 0.01)
        arm_bus = can.Bus(interface=INTERFACE, channel=channel)
        arm_class: Any = simulated_arm(self.cfg.drives.protocol)  # the clock: a test's string
        self.arm: Any = arm_class(self.cfg, arm_bus, clock)
        self.arm.start()
        self.bus = can.Bus(interface=INTERFACE, channel=channel)
        self.signals = NotedSignal()  # without the watchdog: nothing interrupts start-up
        self.warnings: list[str] = []
        self.log = SampleLog(tmp_path / "samples.csv", CHUNK_ROWS)
        log = self.log
        self.lifecycle = DriveLifecycle(self.cfg, self.bus, log, True, self.signals,
                                        self.warnings)  # fmt: skip
        self.release = threading.Event()  # ends the staged death, for the clean-up
        self.enabled = threading.Event()
        self.enabled_at = 0.0  # time.time(), the frames' clock
        self.states_enabled: dict[int, Any] = {}  # each drive's state as the enable returned
        self.after: Callable[[Any], None] = self.hang
        self.failure: BaseException | None = None
        enable = session.enable

        def enable_then(master: Any, hold_nm: tuple[float, float]) -> None:
            enable(master, hold_nm)
            self.enabled_at = time.time()
            self.states_enabled = self.states()
            self.enabled.set()
            self.after(master)

        monkeypatch.setattr(session, "enable", enable_then)
        self._thread = threading.Thread(target=self._start_up, name="start-up under test")

    def states(self) -> dict[int, Any]:
        """CiA 402: each drive's state machine; ODrive: each axis's state."""
        if isinstance(self.arm, SimulatedArm):
            return {n: d.state for n, d in self.arm.drives.items()}
        return {n: a.state for n, a in self.arm.axes.items()}

    def hang(self, master: Any) -> None:
        """Stuck in a call: no progress, until the test is over."""
        self.release.wait(JOIN_S)

    def _start_up(self) -> None:
        try:
            self.lifecycle.configure()
            self.lifecycle.activate()
        except BaseException as exc:
            self.failure = exc
        finally:  # start-up's way out, once the test released it
            self.lifecycle.on_error(RuntimeError("the test is over"))

    def start(self) -> None:
        self._thread.start()
        assert self.enabled.wait(WAIT_S), f"no enable: {self.failure!r}"

    def close(self) -> None:
        self.release.set()
        if self._thread.ident is not None:
            self._thread.join(JOIN_S)
            assert not self._thread.is_alive(), "start-up did not end"
        self.bus.shutdown()
        self.arm.stop()
        self._notifier.stop()
        self._watch.shutdown()
        self.log.close()


@pytest.fixture
def bench(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Bench]:
    made = Bench(tmp_path, monkeypatch)
    try:
        yield made
    finally:
        made.close()
    assert not [t for t in threading.enumerate() if t.name == NAME], "a heartbeat thread left"


def cia402_enabled(bench: Bench) -> None:
    bench.start()
    assert bench.states_enabled == dict.fromkeys(NODES, p.State.OPERATION_ENABLED)


def master_heartbeats(cfg: Config, frames: list[can.Message]) -> list[can.Message]:
    cob = p.HEARTBEAT_BASE + cia402_settings(cfg).master.node_id
    return [f for f in frames if f.arbitration_id == cob]


def assert_stopped_by_their_consumers(bench: Bench, silent_from: float) -> None:
    """Each drive's EMCY 0x8130 a consumer timeout after the service's last heartbeat, and
    the drive out of OPERATION ENABLED; nothing the service sent stopped them."""
    m = cia402_settings(bench.cfg).master
    timeout_s = m.drive_consumer_timeout_ms / MS_PER_S
    bound = silent_from - bench.enabled_at + timeout_s + EMCY_SLACK_S
    came = bench.recorder.wait(lambda fs: all(heartbeat_lost(fs, n) for n in NODES), WAIT_S)
    frames = bench.recorder.snapshot()
    assert came, (
        f"no EMCY 0x8130 from both drives within {WAIT_S} s of their enable "
        f"(the bound: {bound:.2f} s); states {[d.state for d in bench.arm.drives.values()]}"
    )
    states = {n: d.state for n, d in bench.arm.drives.items()}
    beats = master_heartbeats(bench.cfg, frames)
    assert beats, "no heartbeat of the service at all"
    last = beats[-1].timestamp
    for node in NODES:
        at = heartbeat_lost(frames, node)[0].timestamp
        # Timed by the consumer: its timeout after the last heartbeat, not before.
        assert timeout_s <= at - last <= timeout_s + EMCY_SLACK_S, (node, at - last)
        assert at - bench.enabled_at <= bound, (node, at - bench.enabled_at)
    assert set(states.values()) <= STOPPED, states
    assert bench.arm.stats["heartbeat_lost"] == len(NODES)
    # The service sent nothing that stopped them: no disable, no NMT stop before the EMCYs.
    first_emcy = min(heartbeat_lost(frames, n)[0].timestamp for n in NODES)
    service = {p.NMT_ID, *(p.SDO_RX_BASE + n for n in NODES)}
    assert not [f for f in frames if f.arbitration_id in service
                and bench.enabled_at < f.timestamp < first_emcy]  # fmt: skip


# --- start-up dies after the enable -----------------------------------------------------------
def test_a_start_up_that_hangs_after_the_enable_falls_silent_and_the_drives_stop(
    bench: Bench,
) -> None:
    """The main thread stuck in a call right after the enable (no progress; the process alive,
    start-up's heartbeat thread too): the heartbeat goes on until start-up's stall bound has
    passed without progress, then stops; a consumer timeout later each drive reacts per 0x6007
    (quick stop) and says so with EMCY 0x8130."""
    cia402_enabled(bench)
    stall_s = 3 * cia402_settings(bench.cfg).sdo_timeout_s + bench.cfg.loop.stall_timeout_s
    period_s = cia402_settings(bench.cfg).master.heartbeat_period_ms / MS_PER_S
    # The last progress was start-up's last check, during the enable's last confirmation.
    assert_stopped_by_their_consumers(bench, bench.enabled_at + stall_s + period_s + SLACK_S)
    beats = master_heartbeats(bench.cfg, bench.recorder.snapshot())
    after_enable = [b.timestamp - bench.enabled_at for b in beats if b.timestamp > bench.enabled_at]
    # Alive, it beat on while progress was recent enough; hung, it fell silent.
    assert after_enable, "no heartbeat after the enable"
    assert stall_s - period_s - SLACK_S <= after_enable[-1] <= stall_s + SLACK_S, after_enable


def test_a_start_up_cut_off_the_bus_after_the_enable_leaves_the_drives_to_their_consumers(
    bench: Bench,
) -> None:
    """Right after the enable every thread of the service loses the bus at once (a SIGKILL:
    the process's sockets close): its heartbeat stops at that instant, and each drive stops
    itself a consumer timeout after its last heartbeat."""
    killed: list[float] = []
    cut = threading.Event()

    def cut_off(master: DriveMaster) -> None:
        master.release_bus()  # its receive thread, which would see the bus close
        bench.bus.shutdown()
        killed.append(time.time())
        cut.set()
        bench.release.wait(JOIN_S)

    bench.after = cut_off
    cia402_enabled(bench)
    assert cut.wait(WAIT_S)
    killed_at = killed[0]
    assert_stopped_by_their_consumers(bench, killed_at)
    frames = bench.recorder.snapshot()
    beats = [b.timestamp for b in master_heartbeats(bench.cfg, frames)]
    period_s = cia402_settings(bench.cfg).master.heartbeat_period_ms / MS_PER_S
    # It was beating up to the kill, and nothing of the service came after it.
    assert killed_at - beats[-1] <= period_s + SLACK_S, (killed_at, beats)
    first_sdo = min(f.timestamp for f in frames if p.SDO_RX_BASE < f.arbitration_id
                    <= p.SDO_RX_BASE + max(NODES))  # fmt: skip
    assert beats[0] > first_sdo  # not before start-up's configuration (0x1016) began
    service = {p.NMT_ID, p.SYNC_ID, p.HEARTBEAT_BASE + cia402_settings(bench.cfg).master.node_id,
               *(p.SDO_RX_BASE + n for n in NODES)}  # fmt: skip
    assert not [f for f in frames if f.timestamp > killed_at and f.arbitration_id in service]


def test_odrive_has_no_master_heartbeat_and_a_hung_start_up_is_left_to_the_axes_watchdog(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """CANSimple has no master heartbeat: an ODrive axis's watchdog (axis.config.enable_watchdog,
    odrive.watchdog_timeout_s) is the equivalent, armed as the axis enters closed loop and fed
    by the torque commands only. A start-up stuck right after the enable feeds nothing more:
    each axis goes IDLE with WATCHDOG_TIMER_EXPIRED a watchdog timeout after its last
    Set_Input_Torque; no start-up heartbeat runs."""
    bench = Bench(tmp_path, monkeypatch, "odrive")
    try:
        bench.start()
        closed = o.AxisState.CLOSED_LOOP_CONTROL
        assert bench.states_enabled == dict.fromkeys(NODES, closed)
        assert not [t for t in threading.enumerate() if t.name == NAME]
        idle_at: dict[int, float] = {}
        deadline = time.monotonic() + WAIT_S
        while len(idle_at) < len(NODES) and time.monotonic() < deadline:
            for node, axis in bench.arm.axes.items():
                if node not in idle_at and axis.state == o.AxisState.IDLE:
                    idle_at[node] = time.time()
            time.sleep(STATE_POLL_S)
        assert sorted(idle_at) == list(NODES), bench.states()
        watchdog_s = odrive_settings(bench.cfg).watchdog_timeout_s
        frames = bench.recorder.snapshot()
        for node, axis in bench.arm.axes.items():
            assert axis.error & o.ODriveError.WATCHDOG_TIMER_EXPIRED
            torque_id = o.arbitration_id(node, o.Command.SET_INPUT_TORQUE)
            feeds = [f.timestamp for f in frames if f.arbitration_id == torque_id]
            after = idle_at[node] - feeds[-1]
            assert watchdog_s <= after <= watchdog_s + EMCY_SLACK_S, (node, after)
            assert feeds[-1] <= bench.enabled_at  # nothing fed it once start-up hung
    finally:
        bench.close()


# --- a normal run: on the wire ----------------------------------------------------------------
def first_loop_sync(frames: list[can.Message]) -> int:
    """The index of the loop's first SYNC: the first after the last "enable operation"."""
    last_enable = max(i for i, f in enumerate(frames) if enables(f))
    return next(i for i in range(last_enable, len(frames)) if frames[i].arbitration_id == p.SYNC_ID)


def consumer_writes(frames: list[can.Message]) -> list[int]:
    """The indices of the SDO writes of 0x1016:1 (the consumer heartbeat time)."""
    index = p.OD_CONSUMER_HEARTBEAT_TIME.to_bytes(2, "little") + b"\x01"
    return [
        i
        for i, f in enumerate(frames)
        if p.SDO_RX_BASE < f.arbitration_id <= p.SDO_RX_BASE + p.MAX_NODE_ID
        and bytes(f.data[1:4]) == index
    ]


def controlword_writes(frames: list[can.Message]) -> list[int]:
    index = p.OD_CONTROLWORD.to_bytes(2, "little") + b"\x00"
    return [
        i
        for i, f in enumerate(frames)
        if p.SDO_RX_BASE < f.arbitration_id <= p.SDO_RX_BASE + p.MAX_NODE_ID
        and bytes(f.data[1:4]) == index
    ]


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
@pytest.mark.parametrize("slow", [False, True], ids=["start-up as it is", "slow start-up"])
def test_the_heartbeat_is_on_the_wire_from_before_the_first_enable_and_handed_over_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    clock: str, slow: bool,
) -> None:  # fmt: skip
    """`vfc-hil run --can-log`: the service's first heartbeat follows every drive's 0x1016 write
    (it arms their consumers) and precedes the enable's first controlword; from there every
    interval is near the heartbeat period through start-up (`slow`: start-up kept alive six
    periods past the enable, so that its own heartbeats show) and the loop, which sends its
    own from its first cycle: one shorter interval at the hand-over, none after it (one
    sender at a time), and start-up's thread is gone once the run is over."""
    cfg = load_config(CONFIGS / "arm.yaml", [])
    period_s = cia402_settings(cfg).master.heartbeat_period_ms / MS_PER_S
    if slow:
        enable = DriveMaster.enable

        def slow_enable(master: DriveMaster, hold_nm: tuple[float, float]) -> None:
            enable(master, hold_nm)
            until = time.monotonic() + SLOW_PERIODS * period_s
            while time.monotonic() < until:
                master._interrupted()  # start-up's checks: progress
                time.sleep(SLOW_POLL_S)

        monkeypatch.setattr(DriveMaster, "enable", slow_enable)
    can_log = tmp_path / "can.log"
    argv = ["run", "--config", str(CONFIGS / "arm.yaml"), "--out", str(tmp_path / "run"),
            "--no-figures", "--no-telemetry", "--can-log", str(can_log), "--duration", "0.5",
            "--set", f"bus.channel=vfc-hb-{uuid.uuid4().hex[:8]}",
            "--set", "run.steady_state_from_s=0", *tolerant()]  # fmt: skip
    if clock == "lockstep":
        argv.append("--lockstep")
    else:
        argv += [a for s in REAL_TIME for a in ("--set", s)]
    assert main(argv) == 0, capsys.readouterr().err
    capsys.readouterr()
    assert not [t for t in threading.enumerate() if t.name == NAME]

    frames = list(can.LogReader(can_log))
    cob = p.HEARTBEAT_BASE + cia402_settings(cfg).master.node_id
    beat_at = [i for i, f in enumerate(frames) if f.arbitration_id == cob]
    assert beat_at, "no heartbeat of the service in the log"
    assert max(consumer_writes(frames)) < beat_at[0] < min(controlword_writes(frames))
    loop_start = first_loop_sync(frames)
    startup = [frames[i].timestamp for i in beat_at if i < loop_start]
    loop = [frames[i].timestamp for i in beat_at if i > loop_start]
    assert startup
    assert loop
    if slow:
        assert len(startup) >= SLOW_PERIODS
    for beats in (startup, loop):  # each sender alone: at its period
        gaps = [b - a for a, b in itertools.pairwise(beats)]
        assert all(SHORTEST * period_s <= g <= LONGEST * period_s for g in gaps), gaps
    handover = loop[0] - startup[-1]
    assert 0 < handover <= LONGEST * period_s, handover
    # The loop's first heartbeat goes out in its first cycle.
    assert loop[0] - frames[loop_start].timestamp <= SLACK_S
