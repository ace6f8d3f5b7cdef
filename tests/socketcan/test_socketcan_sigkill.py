"""SIGKILL of the service mid-run over SocketCAN: the drives stop by themselves, the log survives.

A killed service cannot stop anything: no quick stop, no NMT stop, no summary. What protects the
arm then is each drive's heartbeat consumer (0x1016, written at start-up): once the master's
heartbeat has been silent for cia402.master.drive_consumer_timeout_ms, the drive reacts per
0x6007 and says so with EMCY 0x8130. This test kills `vfc-hil run` while `firmware-sim` drives
the arm in its own process on vcan0, as on the bench, and checks with its own SocketCAN socket
and a canopen SDO client that both drives did exactly that, and that samples.csv holds every
row up to its last flushed chunk.

Both run in lockstep: the heartbeats and the drives' watchdogs run on the wall clock either
way, while real-time control inside user-mode Linux is not: its slow syscalls put milliseconds
between the loop's SYNC times and the drives', enough for the Euler velocity to spike and the
safety limits (rightly) to stop the run before the kill.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Final

import can
import canopen
import numpy as np
import pytest

from firmware_sim.node import EDS_PATH
from tests.socketcan.conftest import CONFIG, STOP_TIMEOUT_S, VCAN, gather, stop_process
from vfc_hil.config import load_config
from vfc_hil.drives.cia402 import codec as c
from vfc_hil.drives.cia402.settings import settings_of as cia402_settings
from vfc_hil.rundir.samples import COLUMNS, read_samples
from vfc_hil.rundir.summary import FILENAME as SUMMARY

pytestmark = pytest.mark.socketcan

CHUNK_ROWS: Final = 100  # samples.csv is flushed every this many rows: 0.25 s at 400 Hz
CHUNKS_BEFORE_KILL: Final = 2
# Syscalls in user-mode Linux are slow (about 1 ms a cross-process cycle) and its one CPU runs
# both processes: the run must not stop on a late cycle, nor on a stall of UML under the stall
# watchdog's default bound, nor on a master heartbeat that UML's CPU, on a loaded host, held
# past the drives' default 200 ms (EMCY 0x8130 before the kill). It is killed long before 30 s.
SERVICE_SETTINGS: Final = (
    "loop.max_missed_cycles=1000",
    "loop.stall_timeout_s=2",
    "cia402.master.drive_consumer_timeout_ms=1000",
    f"run.log_chunk_rows={CHUNK_ROWS}",
)
RUN_DURATION_S: Final = 30
RUNNING_TIMEOUT_S: Final = 120.0  # the service's start-up and its first chunks inside UML
LISTEN_BEFORE_KILL_S: Final = 0.1  # our socket sees the cyclic phase before the kill
# The drive's watchdog polls every 10 ms; inside UML its thread may wake late too.
EMCY_SLACK_S: Final = 0.3
# The master falls silent at the kill; a frame of its stamped later than this would be a
# heartbeat or SYNC sent on its behalf (e.g. a kernel BCM task outliving it).
MASTER_SILENT_AFTER_S: Final = 0.05
COLLECT_S: Final = 3.0  # how long after the kill the frames are gathered
SDO_TIMEOUT_S: Final = 2.0
POLL_S: Final = 0.1

CFG: Final = load_config(CONFIG, list(SERVICE_SETTINGS))
NODE_IDS: Final = CFG.drives.node_ids
MASTER_IDS: Final = (c.SYNC_ID, c.HEARTBEAT_BASE + cia402_settings(CFG).master.node_id)
QUICK_STOP: Final = 3  # 0x6007 abort connection option
STOPPED: Final = frozenset({c.State.QUICK_STOP_ACTIVE, c.State.SWITCH_ON_DISABLED})


def complete_rows(path: Path) -> int:
    """Rows of samples.csv that end in a newline (the header aside)."""
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except OSError:
        return 0


def wait_for_chunks(proc: subprocess.Popen[bytes], log: Path, err: Path) -> int:
    """Wait until the cyclic phase has flushed CHUNKS_BEFORE_KILL chunks; the rows seen."""
    deadline = time.monotonic() + RUNNING_TIMEOUT_S
    while (rows := complete_rows(log)) < CHUNKS_BEFORE_KILL * CHUNK_ROWS:
        assert proc.poll() is None, f"the service ended by itself: {err.read_text()}"
        assert time.monotonic() < deadline, f"only {rows} rows after {RUNNING_TIMEOUT_S} s"
        time.sleep(POLL_S)
    return rows


def test_sigkill_leaves_the_drives_stopped_by_their_heartbeat_consumer(
    firmware_sim: subprocess.Popen[str], tmp_path: Path
) -> None:
    m = cia402_settings(CFG).master
    assert (m.abort_connection_option, m.quick_stop_option) == (QUICK_STOP, 2), "the premise"
    timeout_s = m.drive_consumer_timeout_ms / 1000
    beat_s = m.heartbeat_period_ms / 1000
    out = tmp_path / "run"
    log, err = out / "samples.csv", tmp_path / "service.stderr"
    argv = [sys.executable, "-m", "vfc_hil", "run", "--config", str(CONFIG), "--lockstep",
            "--no-telemetry", "--duration", str(RUN_DURATION_S), "--out", str(out),
            "--no-figures", *(a for s in SERVICE_SETTINGS for a in ("--set", s))]  # fmt: skip
    watched = [
        *MASTER_IDS,
        *(base + n for base in (c.EMCY_BASE, c.TPDO1_BASE, c.SDO_TX_BASE) for n in NODE_IDS),
    ]
    filters: list[can.typechecking.CanFilter] = [
        {"can_id": i, "can_mask": 0x7FF, "extended": False} for i in watched
    ]
    with contextlib.ExitStack() as stack, err.open("wb") as err_file:
        service = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err_file)
        stack.callback(stop_process, service)
        rows_seen = wait_for_chunks(service, log, err)
        bus = can.Bus(interface="socketcan", channel=VCAN, can_filters=filters)
        stack.callback(bus.shutdown)
        time.sleep(LISTEN_BEFORE_KILL_S)
        killed_at = time.time()  # the clock of SocketCAN's timestamps
        os.kill(service.pid, signal.SIGKILL)
        assert service.wait(STOP_TIMEOUT_S) == -signal.SIGKILL
        frames = gather(bus, killed_at + COLLECT_S)

        # The drives were producing torque until the kill, and the master is silent after it.
        for node in NODE_IDS:
            tpdos = [f for f in frames if f.arbitration_id == c.TPDO1_BASE + node]
            assert tpdos, f"no TPDO of drive {node} in the cyclic phase"
            before = [f for f in tpdos if f.timestamp <= killed_at]
            statusword = c.decode_tpdo(before[-1].data)[0]
            assert c.decode_state(statusword) is c.State.OPERATION_ENABLED
        late = [f for f in frames if f.arbitration_id in MASTER_IDS
                and f.timestamp > killed_at + MASTER_SILENT_AFTER_S]  # fmt: skip
        assert late == [], "frames of the master after its SIGKILL"

        # Each drive sends EMCY 0x8130 once the consumer timeout has run out, not before.
        for node in NODE_IDS:
            emcys = [(f.timestamp, c.Emergency.decode(f.data)) for f in frames
                     if f.arbitration_id == c.EMCY_BASE + node]  # fmt: skip
            lost = [(t, e) for t, e in emcys if e.error_code == c.EMCY_HEARTBEAT]
            assert lost, f"drive {node}: no EMCY 0x8130 within {COLLECT_S} s; got {emcys}"
            t, emcy = lost[0]
            after = t - killed_at
            assert timeout_s - 2 * beat_s <= after <= timeout_s + EMCY_SLACK_S, (node, after)
            assert emcy.error_register & c.ERROR_REGISTER_COMMUNICATION

        # And an SDO read by another master finds them stopped.
        network = canopen.Network(bus)
        network.connect()
        stack.callback(network.disconnect)
        for node in NODE_IDS:
            remote = network.add_node(canopen.RemoteNode(node, str(EDS_PATH)))
            remote.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
            statusword = remote.sdo[c.OD_STATUSWORD].raw
            assert isinstance(statusword, int)
            assert c.decode_state(statusword) in STOPPED, (node, hex(statusword))
        assert firmware_sim.poll() is None, "the simulated drives outlive the service"

    # The log: every row up to the last flush before the kill, nothing half-read, no summary.
    assert not (out / SUMMARY).exists(), "a SIGKILLed service wrote a summary"
    text = log.read_text(encoding="ascii")
    lines = text.split("\n")
    partial = lines[-1]  # "" when the kill fell between two chunks
    rows = read_samples(log)
    cycles = rows["cycle"]
    # Exactly the newline-terminated rows (a row cut by the kill is no row, even if it parses).
    assert len(cycles) == len(lines) - 2 >= rows_seen, f"trailing partial row {partial!r}"
    assert all(np.all(np.isfinite(rows[name])) for name in COLUMNS)
    assert np.array_equal(cycles, np.arange(len(cycles)))  # every cycle from 0, in order
    assert np.all(np.diff(rows["t"]) > 0)
