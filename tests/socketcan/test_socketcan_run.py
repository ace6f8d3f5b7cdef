"""End to end over SocketCAN: `firmware-sim` and `vfc-hil run` as two processes on vcan0.

The full start-up (NMT reset, boot-up, SDO configuration, NMT start, enable), the cyclic run
and the shut-down (quick stop, disable, NMT stop) cross a real kernel CAN stack, as on the
bench. Lockstep, so that the result is the offline simulation's, bit for bit.
"""

from __future__ import annotations

import json
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import CONFIGS
from vfc_hil.cli import main
from vfc_hil.protocols.cia402 import State
from vfc_hil.samplelog import read_samples

pytestmark = pytest.mark.socketcan

CONFIG = CONFIGS / "arm-socketcan.yaml"
READY_TIMEOUT_S = 20.0
RUN_TIMEOUT_S = 300.0
STOP_TIMEOUT_S = 10.0


@pytest.fixture
def firmware_sim() -> Iterator[subprocess.Popen[str]]:
    """A `firmware-sim --lockstep` process on vcan0, ready; always terminated and reaped."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "firmware_sim.cli", "--config", str(CONFIG), "--lockstep"],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert proc.stderr is not None
        deadline = time.monotonic() + READY_TIMEOUT_S
        line = ""
        while "firmware-sim: drives" not in line:
            left = deadline - time.monotonic()
            assert left > 0, "firmware-sim did not report ready"
            ready, _, _ = select.select([proc.stderr], [], [], left)
            if ready:
                line = proc.stderr.readline()
                assert line, f"firmware-sim exited early with {proc.poll()}"
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_service(out: Path, *args: str) -> dict[str, object]:
    argv = [sys.executable, "-m", "vfc_hil", "run", "-c", str(CONFIG), "--lockstep",
            "--out", str(out), "--no-figures", "--no-telemetry", *args]  # fmt: skip
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, check=False)
    assert proc.returncode == 0, proc.stderr
    summary: dict[str, object] = json.loads((out / "summary.json").read_text())
    return summary


@pytest.mark.parametrize("controller", ["inverse_dynamics", "two_loop"])
def test_two_processes_over_vcan_reproduce_the_offline_run(
    firmware_sim: subprocess.Popen[str], tmp_path: Path, controller: str
) -> None:
    args = ("--controller", controller)
    s = run_service(tmp_path / "can", *args)
    assert (s["command"], s["mode"], s["outcome"]) == ("run", "lockstep", "completed")
    e = s["contour_error_m"]
    assert isinstance(e, dict)
    assert 0.003 <= e["peak_abs_ss"] <= 0.006
    drives = s["drives"]
    assert isinstance(drives, dict)
    assert {d["state"] for d in drives.values()} == {State.SWITCH_ON_DISABLED.value}

    offline = tmp_path / "offline"
    assert main(["simulate", "-c", str(CONFIG), "--out", str(offline), "--no-figures", *args]) == 0
    a = read_samples(tmp_path / "can" / "samples.csv")
    b = read_samples(offline / "samples.csv")
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)

    # The simulated drives outlive the service and stop cleanly on SIGTERM.
    assert firmware_sim.poll() is None
    firmware_sim.send_signal(signal.SIGTERM)
    assert firmware_sim.wait(STOP_TIMEOUT_S) == 0
