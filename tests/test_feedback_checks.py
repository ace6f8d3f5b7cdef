"""Each of `cia402.feedback`'s checks against the drives it is for: a run completes, and a
delayed TPDO, a forged TPDO pair, a duplicate and a foreign SYNC end as they must (a safe stop,
or dropped and counted).

    window      the simulated drive as a typical third-party drive: its own power-on mapping,
                which start-up replaces, no SYNC-counter echo, statusword bit 14 set
    time-stamp  the same drive with 0x1013, mapped over two TPDOs
    sync-echo   the simulated drive's own mapping and echo (a vendor feature)
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import can
import pytest

import firmware_sim.node
from tests.conftest import tolerant
from tests.faulty_bus import FaultyBus, Intruder, install, is_sync
from tests.test_run_faults import assert_drives_stopped
from tests.test_safe_stop import AT, CALM, MAX_MISSED, NODES, NOT_USED, PERIOD, Run, stopped_at
from vfc_hil.drives.cia402 import codec as p
from vfc_hil.drives.cia402 import pdo
from vfc_hil.exitcodes import EXIT_FAULT
from vfc_hil.rundir.samples import read_samples

THIRD_PARTY = ("--set", "simulator.cia402_drive.mapping=third-party",
               "--set", "simulator.cia402_drive.sync_echo=false")  # fmt: skip
SPLIT = [[0x6041, 0x6064], [0x6077, 0x1013]]
TIME_STAMPED = (*THIRD_PARTY, "--set", "simulator.cia402_drive.time_stamp=true",
                "--set", "cia402.feedback=time-stamp",
                "--set", f"cia402.pdo.tpdo={SPLIT}")  # fmt: skip
CHECKS: dict[str, tuple[str, ...]] = {
    "window": THIRD_PARTY,
    "time-stamp": TIME_STAMPED,
    "sync-echo": ("--set", "cia402.feedback=sync-echo"),
}
LAYOUTS = {
    "window": pdo.SIMULATED_DRIVE_LAYOUT,
    "time-stamp": pdo.PdoLayout.from_lists([[0x6040, 0x6071]], SPLIT),
    "sync-echo": pdo.SIMULATED_DRIVE_LAYOUT,
}
TAG = {"window": "no counter", "time-stamp": "no counter", "sync-echo": "counter ...5"}


@pytest.mark.parametrize("check", CHECKS)
def test_a_run_completes_and_stops_the_drives(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm], check: str
) -> None:
    run = Run(tmp_path)
    assert run(*CHECKS[check]) == 0
    s = run.summary()
    assert (s["outcome"], s["cycles"]) == ("completed", round(1 / PERIOD))
    assert s["frames"]["late_tpdos"] == 0
    assert_drives_stopped(arms, None)


@pytest.mark.parametrize("check", CHECKS)
def test_a_tpdo_delayed_in_real_time_is_never_used(
    tmp_path: Path, capsys: pytest.CaptureFixture[str],
    arms: list[firmware_sim.node.SimulatedArm], check: str,
) -> None:  # fmt: skip
    """Drive 1's TPDOs 5 ms late from 0.5 s on, each landing after a later SYNC: none is used,
    and the run stops within loop.max_missed_cycles + 2 cycles of the fault."""
    run = Run(tmp_path)
    code = run(*CHECKS[check], "--inject", "delayed-tpdo:1@0.5", *CALM, lockstep=False)
    s = run.summary()
    assert code == EXIT_FAULT, s["stop_reason"]
    first_missing = max(run.cycles()) + 1
    assert abs(first_missing - round(0.5 / PERIOD)) <= 2, s["stop_reason"]
    assert s["stop_cycle"] - first_missing <= MAX_MISSED + 2
    assert s["stop_reason"].startswith(NOT_USED), s["stop_reason"]
    assert_drives_stopped(arms, None)
    capsys.readouterr()


def tpdos(layout: pdo.PdoLayout, node: int, values: dict[int, int]) -> list[tuple[int, bytes]]:
    """The TPDO frames of `node` under `layout`, carrying `values` (object index -> value)."""
    return [(t.cob_id(node), t.format.pack(*(values[i] for i in t.objects))) for t in layout.tpdos]


def forge(run: Run, arms: list[firmware_sim.node.SimulatedArm], check: str) -> Any:
    """A hook that, just before the SYNC of cycle AT, puts on the bus TPDOs that answer it as
    well as a third party can: the drives' drive_words (and the echo of that SYNC's counter),
    the positions they report now, the torque commanded, and the time stamp of the drive's
    last sample (a forger cannot know the next)."""
    intruder = Intruder(run.channel)
    layout = LAYOUTS[check]

    def before(bus: FaultyBus, msg: can.Message) -> None:
        if not (is_sync(msg) and bus.syncs == AT):
            return
        (arm,) = arms
        counts = arm.plant.encoder_counts()
        for i, node in enumerate(NODES):
            sw = arm.drives[node].statusword
            if check == "sync-echo":
                sw = p.with_sync_echo(sw, AT % p.SYNC_COUNTER_OVERFLOW + 1)
            values = {p.OD_STATUSWORD: sw, p.OD_POSITION_ACTUAL: counts[i],
                      p.OD_TORQUE_ACTUAL: bus.rpdo_torque[node],
                      pdo.OD_HIGH_RESOLUTION_TIME_STAMP: bus.last_stamp.get(node, 0)}  # fmt: skip
            for cob, data in tpdos(layout, node, values):
                intruder.send(cob, data)

    return before


def note_stamps(layout: pdo.PdoLayout) -> Any:
    """Keep the last 0x1013 each drive sent (what a forger on the bus can know)."""
    where = {
        t.cob_id(n): (n, t.objects.index(pdo.OD_HIGH_RESOLUTION_TIME_STAMP), t.format)
        for t in layout.tpdos
        for n in NODES
        if pdo.OD_HIGH_RESOLUTION_TIME_STAMP in t.objects
    }

    def seen(bus: FaultyBus, msg: can.Message) -> None:
        found = where.get(msg.arbitration_id)
        if found is not None:
            node, k, fmt = found
            bus.last_stamp[node] = fmt.unpack(msg.data)[k]

    return where, seen


@pytest.mark.parametrize("check", CHECKS)
def test_a_forged_tpdo_pair_stops_the_run_or_is_dropped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm], check: str,
) -> None:  # fmt: skip
    """Without a time stamp the forged pair is used once (bounded by the slew limit), and the
    drives' own answers are then a second answer to one SYNC: a stop at the next cycle. With
    one, the forged pair's stale time stamp is not this SYNC's sample: dropped and counted, and
    the drives' own answers are used."""
    run = Run(tmp_path)
    made = install(monkeypatch, before=forge(run, arms, check))
    if check == "time-stamp":
        made_bus_hook(monkeypatch, made, LAYOUTS[check])
    code = run(*CHECKS[check])
    err = capsys.readouterr().err
    s = run.summary()
    if check == "time-stamp":
        assert (code, s["outcome"]) == (0, "completed"), s["stop_reason"]
        assert s["frames"]["late_tpdos"] == len(NODES)  # each drive's forged answer
        assert AT in read_samples(run.out / "samples.csv")["cycle"]
    else:
        assert code == EXIT_FAULT
        reason = (f"drive 1: a second TPDO for one SYNC ({TAG[check]}): another node on the "
                  "bus sends as the drive")  # fmt: skip
        stopped_at(run, err, AT + 1, reason)
    assert_drives_stopped(arms, None)


def made_bus_hook(monkeypatch: pytest.MonkeyPatch, made: list[FaultyBus],
                  layout: pdo.PdoLayout) -> None:  # fmt: skip
    """The FaultyBus of the run also notes each drive's last time stamp as it receives it."""
    _, seen = note_stamps(layout)
    original = FaultyBus.recv

    def recv(self: FaultyBus, timeout: float | None = None) -> can.Message | None:
        msg = original(self, timeout)
        if msg is not None:
            seen(self, msg)
        return msg

    monkeypatch.setattr(FaultyBus, "recv", recv)


@pytest.mark.parametrize("check", CHECKS)
def test_a_duplicate_answer_stops_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm], check: str,
) -> None:  # fmt: skip
    """A copy of drive 1's answer to SYNC AT, sent right after it: a second answer to one SYNC,
    which only someone else could send."""
    run = Run(tmp_path)
    intruder = Intruder(run.channel)
    layout = LAYOUTS[check]
    answers = {t.cob_id(1) for t in layout.tpdos}
    copied: list[can.Message] = []

    def recv_copy(bus: FaultyBus, timeout: float | None) -> can.Message | None:
        msg = bus.inner.recv(timeout)
        fresh = msg is not None and msg.arbitration_id in answers and bus.syncs == AT + 1
        if fresh and len(copied) < len(answers):
            assert msg is not None
            copied.append(msg)
            intruder.send(msg.arbitration_id, bytes(msg.data))
        return msg

    install(monkeypatch)
    monkeypatch.setattr(FaultyBus, "recv", lambda self, timeout=None: recv_copy(self, timeout))
    assert run(*CHECKS[check]) == EXIT_FAULT
    reason = (f"drive 1: a second TPDO for one SYNC ({TAG[check]}): another node on the bus "
              "sends as the drive")  # fmt: skip
    stopped_at(run, capsys.readouterr().err, AT + 1, reason)
    assert_drives_stopped(arms, None)


@pytest.mark.parametrize("check", CHECKS)
def test_a_foreign_sync_stops_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm], check: str,
) -> None:  # fmt: skip
    run = Run(tmp_path)
    intruder = Intruder(run.channel)
    sent: list[int] = []
    last_rpdo = p.RPDO1_BASE + NODES[-1]

    def after(bus: FaultyBus, msg: can.Message) -> None:
        if msg.arbitration_id == last_rpdo and bus.syncs == AT + 1 and not sent:
            sent.append(1)
            intruder.send(p.SYNC_ID, b"")

    install(monkeypatch, after=after)
    assert run(*CHECKS[check]) == EXIT_FAULT
    reason = "CAN bus: a SYNC the service did not send: another SYNC producer on the bus"
    stopped_at(run, capsys.readouterr().err, AT + 1, reason)
    assert_drives_stopped(arms, None)


@pytest.mark.parametrize("lockstep", [True, False], ids=["lockstep", "realtime"])
def test_the_paper_s_run_on_third_party_drives(
    tmp_path: Path, arms: list[firmware_sim.node.SimulatedArm], lockstep: bool
) -> None:
    """20 s against drives with a vendor's power-on mapping and no echo, in lockstep and in real
    time: the paper's figures, and the drives disabled at the end."""
    run = Run(tmp_path)
    # Real time on a host loaded by other work: its timing tolerated (a late proof SYNC's
    # answer, a stall), as every real-time run of the paper's in the suite does.
    loaded = () if lockstep else tuple(tolerant())
    code = run(*THIRD_PARTY, "--duration", "20", "--set", "run.steady_state_from_s=5",
               *CALM, *loaded, lockstep=lockstep)  # fmt: skip
    s = run.summary()
    assert (code, s["outcome"]) == (0, "completed"), s["stop_reason"]
    # Real time: a few cycles may go without a sample (a late SYNC, a dropped TPDO).
    assert s["cycles"] >= (1 if lockstep else 0.99) * round(20 / PERIOD)
    assert 0.003 <= s["contour_error_m"]["peak_abs_ss"] <= 0.006
    assert s["speed_mps"]["mean_ss"] == pytest.approx(0.1, rel=0.02)
    assert_drives_stopped(arms, None)


WAIT_AFTER_ENABLE_S = 0.1  # a slow host between the enable and the first cycle


@pytest.mark.parametrize("held", [True, False], ids=["gravity-hold", "zero-hold"])
def test_an_arm_enabled_without_its_hold_torque_falls_before_the_first_cycle(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    arms: list[firmware_sim.node.SimulatedArm], held: bool,
) -> None:  # fmt: skip
    """Real time, 100 ms between the enable and the first cycle: the drives produce from their
    enable the torque start-up set, and the simulated arm moves under it from that instant (no
    brake once a drive is enabled). With the model's gravity the first sample is where the
    drives were enabled; with zero torque (a test-only override) joint 1 has fallen."""
    import vfc_hil.control.model
    import vfc_hil.drives.cia402.master

    release = vfc_hil.drives.cia402.master.DriveMaster.release_bus

    def slow_release(self: vfc_hil.drives.cia402.master.DriveMaster) -> None:
        time.sleep(WAIT_AFTER_ENABLE_S)
        release(self)

    monkeypatch.setattr(vfc_hil.drives.cia402.master.DriveMaster, "release_bus", slow_release)
    if not held:
        monkeypatch.setattr(
            vfc_hil.control.model.ArmModel, "gravity", lambda self, q1, q2: (0.0, 0.0)
        )
    run = Run(tmp_path)
    run(*THIRD_PARTY, "--duration", "0.05", "--set", "run.steady_state_from_s=0", *CALM,
        "--set", "loop.max_missed_cycles=20", lockstep=False)  # fmt: skip
    first = read_samples(run.out / "samples.csv")
    q1_deg = math.degrees(first["q1"][0])
    initial = 45.0  # plant.initial_q_deg of arm.yaml
    if held:
        assert abs(q1_deg - initial) < 0.1, q1_deg
    else:
        assert abs(q1_deg - initial) > 1.0, q1_deg
