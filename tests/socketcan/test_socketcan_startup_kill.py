"""SIGKILL of the service in start-up, after the drives' enable, over SocketCAN (issue 20).

`vfc-hil run` (kept in start-up for a while after the enable by `tests.socketcan.slow_startup`)
beside `firmware-sim` in its own process on vcan0, as on the bench. The service's heartbeat is
on the wire from before the enable (start-up sends it until the loop's first cycle), so each
drive's consumer (0x1016) is armed: once the service is killed, each drive reacts per 0x6007 a
consumer timeout later (EMCY 0x8130) and reads back stopped. Before the fix the master's
heartbeat started with the loop: the killed service left both drives OPERATION ENABLED.

Lockstep, as the other SocketCAN tests; the heartbeats and the drives' consumers run on the
wall clock either way.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Final

import can
import canopen
import pytest

from firmware_sim.node import EDS_PATH
from tests.pipes import lines_until
from tests.socketcan.conftest import CONFIG, STOP_TIMEOUT_S, VCAN, gather, stop_process
from tests.socketcan.slow_startup import ENABLED
from tests.stops import enables
from vfc_hil.config import load_config
from vfc_hil.drives.cia402 import codec as c
from vfc_hil.drives.cia402.settings import settings_of as cia402_settings

pytestmark = pytest.mark.socketcan

MS_PER_S: Final = 1e3
# User-mode Linux on a loaded host stalls for a few hundred milliseconds: a patient consumer
# (1 s, the default is 200 ms) and stall watchdog, so that only the kill stops the drives.
CONSUMER_TIMEOUT_MS: Final = 1000
SETTINGS: Final = (
    f"cia402.master.drive_consumer_timeout_ms={CONSUMER_TIMEOUT_MS}",
    "loop.stall_timeout_s=2",
)
SLOW_S: Final = 60  # start-up kept on after the enable; killed long before
STARTUP_TIMEOUT_S: Final = 120.0  # the service's start-up inside UML
BEATS_BEFORE_KILL: Final = 4  # heartbeat periods of start-up watched after the enable
UML_SLACK_S: Final = 0.3  # a thread's wake-up inside UML on a loaded host
MASTER_SILENT_AFTER_S: Final = 0.05  # a frame of the master's stamped later: sent for it
COLLECT_S: Final = 3.0
SDO_TIMEOUT_S: Final = 2.0

CFG: Final = load_config(CONFIG, list(SETTINGS))
NODE_IDS: Final = CFG.drives.node_ids
HEARTBEAT: Final = c.HEARTBEAT_BASE + cia402_settings(CFG).master.node_id
MASTER_IDS: Final = (c.SYNC_ID, c.NMT_ID, HEARTBEAT, *(c.SDO_RX_BASE + n for n in NODE_IDS))
STOPPED: Final = frozenset({c.State.QUICK_STOP_ACTIVE, c.State.SWITCH_ON_DISABLED})


def test_sigkill_in_start_up_after_the_enable_leaves_the_drives_to_their_consumers(
    firmware_sim: subprocess.Popen[str], tmp_path: Path
) -> None:
    timeout_s = CONSUMER_TIMEOUT_MS / MS_PER_S
    beat_s = cia402_settings(CFG).master.heartbeat_period_ms / MS_PER_S
    argv = [sys.executable, "-m", "tests.socketcan.slow_startup", str(SLOW_S), "--",
            "run", "--config", str(CONFIG), "--lockstep", "--no-telemetry", "--duration", "5",
            "--out", str(tmp_path / "run"), "--no-figures",
            *(a for s in SETTINGS for a in ("--set", s))]  # fmt: skip
    watched = [*MASTER_IDS, *(base + n for base in (c.EMCY_BASE, c.SDO_TX_BASE) for n in NODE_IDS)]
    filters: list[can.typechecking.CanFilter] = [
        {"can_id": i, "can_mask": 0x7FF, "extended": False} for i in watched
    ]
    with contextlib.ExitStack() as stack:
        bus = can.Bus(interface="socketcan", channel=VCAN, can_filters=filters)
        stack.callback(bus.shutdown)
        service = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                   text=True)  # fmt: skip
        stack.callback(stop_process, service)
        assert service.stderr is not None
        stack.callback(service.stderr.close)
        lines_until(service.stderr, lambda line: ENABLED in line, STARTUP_TIMEOUT_S)
        time.sleep(BEATS_BEFORE_KILL * beat_s)
        killed_at = time.time()  # the clock of SocketCAN's timestamps
        os.kill(service.pid, signal.SIGKILL)
        assert service.wait(STOP_TIMEOUT_S) == -signal.SIGKILL
        frames = gather(bus, killed_at + COLLECT_S)

        # Each drive sends EMCY 0x8130 once its consumer's timeout has run out, not before.
        for node in NODE_IDS:
            emcys = [(f.timestamp, c.Emergency.decode(f.data)) for f in frames
                     if f.arbitration_id == c.EMCY_BASE + node]  # fmt: skip
            lost = [(t, e) for t, e in emcys if e.error_code == c.EMCY_HEARTBEAT]
            assert lost, f"drive {node}: no EMCY 0x8130 within {COLLECT_S} s; got {emcys}"
            t, emcy = lost[0]
            after = t - killed_at
            assert timeout_s - 2 * beat_s <= after <= timeout_s + UML_SLACK_S, (node, after)
            assert emcy.error_register & c.ERROR_REGISTER_COMMUNICATION

        # The heartbeat went out before the first enable and at its period through start-up.
        beats = [f.timestamp for f in frames if f.arbitration_id == HEARTBEAT]
        first_enable = next(f.timestamp for f in frames if enables(f))
        assert beats, "no heartbeat of the service"
        assert beats[0] < first_enable
        gaps = [b - a for a, b in itertools.pairwise(t for t in beats if t <= killed_at)]
        assert len(gaps) >= BEATS_BEFORE_KILL
        assert max(gaps) <= beat_s + UML_SLACK_S, gaps
        late = [f for f in frames if f.arbitration_id in MASTER_IDS
                and f.timestamp > killed_at + MASTER_SILENT_AFTER_S]  # fmt: skip
        assert late == [], "frames of the master after its SIGKILL"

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
