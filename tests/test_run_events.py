"""events.jsonl: what `run` and `simulate` said, kept in the run directory, line for line."""

from __future__ import annotations

import errno
import json
import threading
import time
import uuid
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import CONFIGS, tolerant
from tests.test_run_telemetry import WAIT_S, Subscriber
from tests.test_telemetry import free_port
from vfc_hil.cli import telemetry as commands
from vfc_hil.cli.main import main
from vfc_hil.exitcodes import EXIT_FAULT
from vfc_hil.rundir import events as runevents
from vfc_hil.rundir.atomic import DiskFault
from vfc_hil.rundir.events import read_events
from vfc_hil.telemetry.session import Keys, close_quietly

S = "vfc-hil/event/1"
ARM = str(CONFIGS / "arm.yaml")
STARTING = {"schema": S, "kind": "state", "t": None, "cycle": None,
            "message": "starting: drives being configured"}  # fmt: skip
RUNNING = {"schema": S, "kind": "state", "t": 0.0, "cycle": 0,
           "message": "running inverse_dynamics"}  # fmt: skip


QUICK = ("--duration", "0.1", "--no-figures")


def ev(kind: str, message: str, t: float | None, cycle: int | None) -> dict[str, Any]:
    return {"schema": S, "kind": kind, "t": t, "cycle": cycle, "message": message}


def run_argv(out: Path, *args: str) -> list[str]:
    return ["run", "--config", ARM, "--out", str(out), "--no-figures",
            "--set", f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}",
            *tolerant("run.steady_state_from_s=0"), *args]  # fmt: skip


def lines(run: Path) -> list[dict[str, Any]]:
    """events.jsonl, each line parsed: one compact JSON object a line, nothing else."""
    raw = (run / "events.jsonl").read_bytes()
    assert raw.endswith(b"\n")
    parsed = [json.loads(line) for line in raw.split(b"\n")[:-1]]
    assert b"\n".join(json.dumps(e, separators=(",", ":")).encode() for e in parsed) + b"\n" == raw
    assert read_events(run) == parsed
    # Numbered in the order they were said, from 0 (a subscriber that came late merges by it),
    # and, when published, by one run (what tells them from the next run's numbers).
    assert [e.pop("seq") for e in parsed] == list(range(len(parsed)))
    runs = [e.pop("run", None) for e in parsed]
    assert len(set(runs)) <= 1
    return parsed


@pytest.mark.parametrize(
    ("inject", "fault"),
    [
        ("drive-fault:2@0.5", []),
        ("dropped-tpdo:2@0.25",
         [ev("fault", "tolerated: no TPDO from drive 2 at cycle 100", None, 100)]),
    ],
)  # fmt: skip
def test_a_run_stopped_by_a_fault_keeps_its_events(
    tmp_path: Path, inject: str, fault: list[dict[str, Any]]
) -> None:
    """Lockstep, no telemetry: the events are kept all the same, the stop's as in summary.json."""
    run = tmp_path / "run"
    argv = run_argv(run, "--lockstep", "--no-telemetry", "--duration", "1", "--inject", inject)
    assert main(argv) == 3
    s = json.loads((run / "summary.json").read_text())
    stop = ev("stop", s["stop_reason"], s["stop_t_s"], s["stop_cycle"])
    assert lines(run) == [STARTING, RUNNING, *fault, stop]
    assert s["events"] == {"file": "events.jsonl", "kept": 3 + len(fault), "dropped": 0}
    if not fault:
        assert (stop["message"], stop["t"], stop["cycle"]) == (
            "drive 2: EMCY 0x5000 (error register 0x01)", 0.5, 200
        )  # fmt: skip


def test_a_completed_run_ends_with_completed(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert main(run_argv(run, "--lockstep", "--no-telemetry", "--duration", "0.1")) == 0
    assert lines(run) == [STARTING, RUNNING, ev("state", "completed", None, 40)]


def remote_stopper(
    port: int, keys: Keys, reason: str, subs: list[Subscriber], stopped: list[int],
    after_s: float = 0.0,
) -> threading.Thread:  # fmt: skip
    """A started thread that subscribes (into `subs`) once the service listens, and `after_s`
    after its status says running sends `vfc-hil stop` (its exit code into `stopped`). The run
    stays in the test's thread: it sets signal handlers."""

    def stop_it() -> None:
        deadline = time.monotonic() + WAIT_S
        while not subs:
            try:
                subs.append(Subscriber(port, keys))
            except Exception:  # not listening yet
                if time.monotonic() > deadline:
                    return
                time.sleep(0.05)
        sub = subs[0]
        sub.wait(lambda: any(st["state"] == "running" for st in sub.status))
        time.sleep(after_s)
        stopped.append(commands.stop(sub.session, keys, reason, wait_s=5.0))

    stopper = threading.Thread(target=stop_it, name="stopper")
    stopper.start()
    return stopper


def test_a_remote_stop_is_kept_as_published(tmp_path: Path) -> None:
    """A real-time run with telemetry, stopped by `vfc-hil stop`: events.jsonl holds the
    request and the stop, and what a subscriber heard is the file's, in the same order.

    The run in this thread (it sets signal handlers); the subscriber that stops it in another.
    """
    port = free_port()
    arm = f"arm-{uuid.uuid4().hex[:6]}"
    keys = Keys("vfc", arm)
    run = tmp_path / "run"
    listen = f"zenoh.listen=['tcp/127.0.0.1:{port}']"
    argv = run_argv(run, "--duration", "10", "--set", listen, "--set", f"arm.name={arm}",
                    "--set", "zenoh.status_interval_s=0.02")  # fmt: skip
    subs: list[Subscriber] = []
    stopped: list[int] = []
    stopper = remote_stopper(port, keys, "test says stop", subs, stopped)
    try:
        code = main(argv)
        stopper.join(WAIT_S)
        assert not stopper.is_alive()
        assert stopped == [0]
        sub = subs[0]
        sub.wait(lambda: any(e["message"].startswith("remote stop (") for e in sub.events))
        heard = list(sub.events)
    finally:
        stopper.join(WAIT_S)
        for sub in subs:
            close_quietly(sub.session)
    assert code == 3
    s = json.loads((run / "summary.json").read_text())
    got = lines(run)
    # A loaded machine may make the real-time run tolerate a cycle, which it says (a fault).
    said = [e for e in got if not (e["kind"] == "fault" and e["message"].startswith("tolerated:"))]
    assert said == [
        STARTING,
        RUNNING,
        ev("stop", "remote stop requested: test says stop", None, None),
        ev("stop", "remote stop (test says stop)", s["stop_t_s"], s["stop_cycle"]),
    ]
    # What the subscriber heard (from the history, then live) is the run's events, each once and
    # in order; it may miss the first ones only if it came in the instant the service started.
    assert heard
    assert [e.pop("seq") for e in heard] == list(range(len(got) - len(heard), len(got)))
    (run_id,) = {e.pop("run") for e in heard}
    assert run_id == json.loads((run / "events.jsonl").read_bytes().split(b"\n")[0])["run"]
    assert heard == got[-len(heard) :]
    assert s["telemetry"]["events"] == len(got)  # published, every one


def test_simulate_keeps_its_state_events(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert main(["simulate", "-c", ARM, "--out", str(run), *QUICK]) == 0
    assert lines(run) == [RUNNING, ev("state", "completed", None, 40)]
    assert not (run / "events.jsonl.tmp").exists()


def test_events_not_written_is_a_disk_fault_and_the_summary_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The run completed, but its record is not whole: exit 3 (tests/test_full_disk.py has the
    disk fill up for real)."""

    def full(path: Path, data: bytes) -> None:
        raise DiskFault(path, OSError(errno.ENOSPC, "No space left on device"))

    monkeypatch.setattr(runevents, "write_bytes", full)
    run = tmp_path / "run"
    assert main(["simulate", "-c", ARM, "--out", str(run), *QUICK]) == EXIT_FAULT
    err = capsys.readouterr().err
    assert err == f"vfc-hil: error: {run}/events.jsonl cannot be written: No space left on device\n"
    assert not (run / "events.jsonl").exists()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["outcome"] == "completed"
    assert summary["events"]["file"] is None
