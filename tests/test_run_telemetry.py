"""`vfc-hil run` over Zenoh: what a subscriber on another session sees, and the remote stop."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

from tests.conftest import CONFIGS, REAL_TIME_TOLERANCE, REPO, tolerant
from tests.test_telemetry import HOSTILE, HOSTILE_SHOWN, free_port
from tests.test_telemetry_text import assert_clean
from vfc_hil.cli import telemetry as commands
from vfc_hil.config import Config, load_config, with_injection
from vfc_hil.exitcodes import EXIT_FAULT
from vfc_hil.rundir.samples import COLUMNS, SampleLog, read_samples
from vfc_hil.runtime.service import RunOutcome, run_over_can
from vfc_hil.telemetry.eventfeed import EventFeed
from vfc_hil.telemetry.schema import STATUS_SCHEMA, decode_batch, decode_json
from vfc_hil.telemetry.session import Keys, close_quietly, open_session
from vfc_hil.telemetry.text import MAX_TEXT_CHARS

WAIT_S = 10.0
EVENT_QUEUE = 256  # a run says far fewer
SWITCHED_OFF = {"state": "switch on disabled", "word": 0x0250, "answered_stop": True}  # CiA 402
NO_ANSWER = {"state": None, "word": None, "answered_stop": False}


def config(port: int, *sets: str) -> Config:
    return load_config(CONFIGS / "arm.yaml", [
        f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}", f"zenoh.listen=['tcp/127.0.0.1:{port}']",
        f"arm.name=arm-{uuid.uuid4().hex[:6]}", "run.steady_state_from_s=0.5",
        *REAL_TIME_TOLERANCE, *sets,
    ])  # fmt: skip


class Subscriber:
    """A second session, connected to the service's endpoint, that keeps what it hears: its
    events as `monitor` has them (those said before it came too), so a test need not win a race
    with the service's start."""

    def __init__(self, port: int, keys: Keys) -> None:
        self.session = open_session([], [f"tcp/127.0.0.1:{port}"])
        self.batches: list[Any] = []
        self.status: list[dict[str, Any]] = []
        self.alive: list[str] = []
        self._events: list[dict[str, Any]] = []
        s = self.session
        self._event_feed = EventFeed(s, keys, EVENT_QUEUE)
        self._subs = [
            s.declare_subscriber(keys.telemetry, self._on_telemetry),
            s.declare_subscriber(keys.status, lambda x: self.status.append(
                decode_json(x.payload.to_bytes(), STATUS_SCHEMA))),
            s.liveliness().declare_subscriber(keys.alive, lambda x: self.alive.append(
                str(x.kind)), history=True),
        ]  # fmt: skip

    @property
    def events(self) -> list[dict[str, Any]]:
        """The events heard so far (polled from the test's thread: the feed is not shared)."""
        self._events.extend(self._event_feed.events())
        return self._events

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        self.batches.append(decode_batch(sample.payload.to_bytes()))

    def wait(self, what: Any, timeout: float = WAIT_S) -> None:
        deadline = time.monotonic() + timeout
        while not what():
            assert time.monotonic() < deadline, "timed out waiting"
            time.sleep(0.01)

    def last_status(self, state: str) -> dict[str, Any]:
        """The service's last status, once it says `state` (the run's outcome)."""
        self.wait(lambda: bool(self.status) and self.status[-1]["state"] == state)
        return self.status[-1]


def drives(status: dict[str, Any]) -> dict[int, dict[str, Any]]:
    return {d["node"]: {k: v for k, v in d.items() if k != "node"} for d in status["drives"]}


@pytest.fixture
def port() -> int:
    return free_port()


def start_run(cfg: Config, out: Path, lockstep: bool) -> tuple[threading.Thread, list[RunOutcome]]:
    result: list[RunOutcome] = []

    def target() -> None:
        with SampleLog(out / "samples.csv", cfg.run.log_chunk_rows) as log:
            result.append(run_over_can(cfg, log, lockstep))

    out.mkdir(parents=True, exist_ok=True)
    thread = threading.Thread(target=target, name="vfc-hil run")
    thread.start()
    return thread, result


@pytest.fixture
def subscriber_factory() -> Iterator[Any]:
    made: list[Subscriber] = []

    def make(port: int, keys: Keys) -> Subscriber:
        made.append(Subscriber(port, keys))
        return made[-1]

    yield make
    for sub in made:
        close_quietly(sub.session)


def test_a_subscriber_receives_every_sample_of_a_lockstep_run(
    tmp_path: Path, port: int, subscriber_factory: Any
) -> None:
    # Lockstep runs 15-20 x real time: 8 s simulated leave the subscriber time to join, and
    # statuses every 20 ms show it the running state (the default 0.25 s could miss it).
    cfg = config(port, "run.duration_s=8", "zenoh.status_interval_s=0.02")
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    thread, result = start_run(cfg, tmp_path, lockstep=True)
    sub = subscriber_factory(port, keys)
    thread.join(60)
    assert not thread.is_alive()
    outcome = result[0]
    assert outcome.result.outcome == "completed"
    stats = outcome.telemetry
    assert stats is not None
    lost = stats["dropped"] + stats["unheard"]
    sub.wait(lambda: sum(len(b) for b in sub.batches) + lost >= stats["offered"]
             - cfg.zenoh.batch_cycles * 2)  # fmt: skip
    got = {name: np.concatenate([b.rows[name] for b in sub.batches]) for name in COLUMNS}
    log = read_samples(tmp_path / "samples.csv")
    # The service kept its first batches until the subscriber matched; had it joined too late
    # for its queue, the first message says how many went before. From then on, nothing is lost
    # that the drop counter does not explain, and every value equals the run's own log.
    first = int(got["cycle"][0])
    assert first == sub.batches[0].dropped_before
    received = len(got["cycle"])
    dropped_after = sum(b.dropped_before for b in sub.batches[1:])
    assert received + dropped_after == len(log["cycle"]) - first
    at = got["cycle"].astype(int)
    for name in COLUMNS:
        np.testing.assert_array_equal(got[name], log[name][at], err_msg=name)
    assert any(s["state"] == "running" for s in sub.status)
    assert all(s["controller"] == "inverse_dynamics" for s in sub.status)
    # Each drive's state, named by its protocol, with the raw word, while the arm runs.
    running = next(s for s in sub.status if s["state"] == "running")
    assert [(d["node"], d["state"]) for d in running["drives"]] == [
        (1, "operation enabled"), (2, "operation enabled")
    ]  # fmt: skip
    assert all(d["word"] & 0x6F == 0x27 for d in running["drives"])  # 402: operation enabled
    # The samples carry the same words.
    words = np.concatenate([b.rows["drive_word1"] for b in sub.batches])
    assert set(words.tolist()) == {running["drives"][0]["word"]}
    kinds = [(e["kind"], e["message"]) for e in sub.events]
    assert ("state", "completed") in kinds


def test_the_liveliness_token_goes_with_the_service(
    tmp_path: Path, port: int, subscriber_factory: Any
) -> None:
    cfg = config(port, "run.duration_s=1.5")
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    thread, _ = start_run(cfg, tmp_path, lockstep=False)
    sub = subscriber_factory(port, keys)
    sub.wait(lambda: "SampleKind.PUT" in sub.alive)
    thread.join(60)
    sub.wait(lambda: "SampleKind.DELETE" in sub.alive)


def test_a_drive_fault_appears_on_events(
    tmp_path: Path, port: int, subscriber_factory: Any
) -> None:
    cfg = config(port, "simulator.embedded=false", "drives.boot_timeout_s=1")
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    thread, result = start_run(cfg, tmp_path, lockstep=True)
    sub = subscriber_factory(port, keys)
    thread.join(60)
    assert result[0].result.outcome == "stopped"
    sub.wait(lambda: any(e["kind"] == "fault" for e in sub.events))
    fault = next(e for e in sub.events if e["kind"] == "fault")
    assert "drive 1 sent no boot-up" in fault["message"]
    # Stopped during start-up: the outcome in the last status, and no drive's state known.
    assert drives(sub.last_status("stopped")) == {1: NO_ANSWER, 2: NO_ANSWER}


def test_a_safe_stop_is_an_event_with_its_reason_cycle_and_time(
    tmp_path: Path, port: int, subscriber_factory: Any
) -> None:
    """Drive 2 faults at 0.5 s of a lockstep run: the stop event says why, at cycle 200."""
    cfg = with_injection(config(port, "run.duration_s=1"), ["drive-fault:2@0.5"])
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    thread, result = start_run(cfg, tmp_path, lockstep=True)
    sub = subscriber_factory(port, keys)
    thread.join(60)
    r = result[0].result
    assert (r.outcome, r.stop_cycle) == ("stopped", 200)
    sub.wait(lambda: any(e["kind"] == "stop" for e in sub.events))
    stop = next(e for e in sub.events if e["kind"] == "stop")
    assert stop["message"] == r.stop_reason == "drive 2: EMCY 0x5000 (error register 0x01)"
    assert (stop["cycle"], stop["t"]) == (200, pytest.approx(0.5))


def test_vfc_hil_stop_stops_a_real_time_run_within_two_periods(
    tmp_path: Path, port: int, subscriber_factory: Any
) -> None:
    cfg = config(port, "run.duration_s=30")
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    thread, result = start_run(cfg, tmp_path, lockstep=False)
    sub = subscriber_factory(port, keys)
    try:
        sub.wait(lambda: any(s["state"] == "running" for s in sub.status))
        assert commands.stop(sub.session, keys, f"test says stop {HOSTILE}", wait_s=5.0) == 0
    finally:
        thread.join(30)
    r = result[0].result
    assert r.outcome == "stopped"
    # The reason's ESC, BEL and U+202E as escapes, in the result and in the service's events.
    assert r.stop_reason == f"remote stop (test says stop {HOSTILE_SHOWN})"
    sub.wait(lambda: any(e["kind"] == "stop" for e in sub.events))
    said = [e["message"] for e in sub.events if e["kind"] == "stop"]
    assert said == [f"remote stop requested: test says stop {HOSTILE_SHOWN}", r.stop_reason]
    for message in said:
        assert_clean(message)
    # The last status: the drives as the stop left them, not "operation enabled" as they ran.
    running = next(s for s in sub.status if s["state"] == "running" and s["drives"])
    assert {d["state"] for d in running["drives"]} == {"operation enabled"}
    assert drives(sub.last_status("stopped")) == {1: SWITCHED_OFF, 2: SWITCHED_OFF}
    # Decided within two periods of the request reaching the service, at the loop's next look:
    # a stall of the machine in between delays that look, and the next SYNC, as much.
    reaction = result[0].stop_reaction_s
    assert reaction is not None
    timing = r.timing
    stalled = (timing.lateness.max or 0.0) + timing.skipped_cycles * cfg.loop.period_s
    assert 0 <= reaction <= 2 * cfg.loop.period_s + stalled
    assert {d for d in r.drive_words.values()} == {0x0250}  # switch on disabled


def test_the_last_status_says_no_state_for_a_drive_that_did_not_answer_the_stop(
    tmp_path: Path, port: int, subscriber_factory: Any
) -> None:
    """Drive 1 falls silent at 0.5 s: the run stops, drive 2 answers the stop and drive 1 does
    not. The last status has drive 2 switched off and no state for drive 1 (its "operation
    enabled" of before the stop no longer holds)."""
    cfg = config(port, "run.duration_s=4", "loop.lockstep_timeout_s=0.02",
                 "zenoh.status_interval_s=0.02")  # fmt: skip
    cfg = with_injection(cfg, ["silent-drive:1@0.5"])
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    thread, result = start_run(cfg, tmp_path, lockstep=True)
    sub = subscriber_factory(port, keys)
    thread.join(60)
    r = result[0].result
    assert r.outcome == "stopped"
    assert r.heard_after_stop == {2}
    assert drives(sub.last_status("stopped")) == {1: NO_ANSWER, 2: SWITCHED_OFF}


def test_a_stop_reason_with_control_characters_is_stored_and_printed_escaped(
    tmp_path: Path, port: int, subscriber_factory: Any
) -> None:
    """`vfc-hil run` stopped by `vfc-hil stop --reason` with ESC, BEL, U+202E and a reason far
    longer than kept: summary.json's stop_reason and the line on stderr have them as escapes."""
    arm = f"arm-{uuid.uuid4().hex[:6]}"
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "vfc_hil", "run", "--config", str(CONFIGS / "arm.yaml"),
            "--out", str(out), "--no-figures", "--duration", "30",
            "--set", f"zenoh.listen=['tcp/127.0.0.1:{port}']", "--set", f"arm.name={arm}",
            "--set", f"bus.channel=vfc-test-{uuid.uuid4().hex[:8]}", *tolerant()]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    reason = f"{HOSTILE} " + "x" * 500
    try:
        sub = subscriber_factory(port, Keys("vfc", arm))
        sub.wait(lambda: any(s["state"] == "running" for s in sub.status), timeout=30.0)
        assert commands.stop(sub.session, Keys("vfc", arm), reason, wait_s=5.0) == 0
        _, stderr = proc.communicate(timeout=30)
        assert proc.returncode == EXIT_FAULT, stderr
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            proc.communicate(timeout=10)
    summary = json.loads((out / "summary.json").read_text())
    stored = summary["stop_reason"]
    kept = f"{HOSTILE_SHOWN} " + "x" * (MAX_TEXT_CHARS - len(HOSTILE_SHOWN) - 2) + "…"
    assert stored == f"remote stop ({kept})"
    assert_clean(stored)
    line = stderr.decode("utf-8").splitlines()[-1]
    assert line == f"vfc-hil: stopped: {stored}"
    for raw in ("\x1b", "\x07", "\u202e"):  # nowhere on stderr, as they came
        assert raw.encode() not in stderr, raw


def test_the_last_status_says_the_last_sample_of_a_lockstep_run(
    tmp_path: Path, port: int, subscriber_factory: Any
) -> None:
    """The loop puts its figures in the status every loop.status_interval_s of its clock; a
    lockstep run is over in a fraction of that (10 s here): its last status must still say its
    last sample, not its first."""
    # 16 s: a second or so of wall time for the subscriber to join before the last status.
    cfg = config(port, "run.duration_s=16", "loop.status_interval_s=10",
                 "zenoh.status_interval_s=0.02")  # fmt: skip
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    thread, result = start_run(cfg, tmp_path, lockstep=True)
    sub = subscriber_factory(port, keys)
    thread.join(60)
    assert result[0].result.outcome == "completed"
    assert any(s["state"] == "running" for s in sub.status)  # it was there during the run
    sub.wait(lambda: any(s["state"] == "completed" for s in sub.status))
    last = [s for s in sub.status if s["state"] == "completed"][-1]
    log = read_samples(tmp_path / "samples.csv")
    assert last["cycle"] == int(log["cycle"][-1]) == cfg.cycles - 1
    assert last["t"] == log["t"][-1]
    assert last["e_c"] == log["e_c"][-1]
    assert last["tau"] == [log["tau1"][-1], log["tau2"][-1]]
