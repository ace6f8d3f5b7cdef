"""`vfc-hil export RUN_DIR --mcap`: the file read back with the mcap reader, every channel
decoded (CDR with a rosbags type store built from the definitions the file carries, as a reader
that knows none of our types builds it) and compared with samples.csv, events.jsonl and the CAN
log. tests/test_rosbag2.py reads the same files with rosbags' own readers."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tests.test_telemetry import (
    KEYS,
    REPO,
    WAIT_S,
    listen_session,
    make_row,
    settings,
    wait_for,
)
from vfc_hil.cli import telemetry as commands
from vfc_hil.cli.main import main
from vfc_hil.rundir import mcap as mx
from vfc_hil.rundir import rosmsgs as rm
from vfc_hil.rundir.samples import COLUMNS, read_samples
from vfc_hil.telemetry.publisher import TelemetryPublisher
from vfc_hil.telemetry.session import close_quietly, open_session

QUICK = ("--duration", "0.5", "--set", "run.steady_state_from_s=0", "--no-figures")
ROS = rm.RosMessages()


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short `vfc-hil simulate` run directory, shared by the tests that only read it."""
    run = tmp_path_factory.mktemp("mcap") / "run"
    assert main(["simulate", "--out", str(run), *QUICK]) == 0
    return run


@pytest.fixture
def run_copy(sim_run: Path, tmp_path: Path) -> Path:
    """A copy of the run to export or change."""
    return Path(shutil.copytree(sim_run, tmp_path / "run"))


class Decoder:
    """CDR decoded by the types the file's own schemas define (nothing of vfc_hil's)."""

    def __init__(self) -> None:
        self.store = get_typestore(Stores.EMPTY)
        self.known: set[str] = set()

    def __call__(self, schema: Any, data: bytes) -> Any:
        assert (schema.encoding, schema.name.count("/")) == ("ros2msg", 2), schema.name
        if schema.name not in self.known:
            types = get_types_from_msg(schema.data.decode(), schema.name)
            self.store.register({k: v for k, v in types.items() if k not in self.store.types})
            self.known.add(schema.name)
        return self.store.deserialize_cdr(data, schema.name)


DECODE = Decoder()


def read_mcap(path: Path) -> dict[str, list[tuple[Any, Any, Any]]]:
    """Every message by topic: (schema, channel, message); every channel by ROS 2's convention."""
    by_topic: dict[str, list[tuple[Any, Any, Any]]] = {}
    with path.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None, channel.topic
            assert (schema.encoding, channel.message_encoding) == ("ros2msg", "cdr")
            assert schema.data == ROS.msgdef(schema.name)
            assert channel.metadata == {
                "offered_qos_profiles": QOS_TEXT,
                "topic_type_hash": ROS.type_hash(schema.name),
            }
            by_topic.setdefault(channel.topic, []).append((schema, channel, message))
    return by_topic


# What rosbag2 writes of a default publisher's QoS, as Jazzy's MCAP storage plugin writes it.
QOS_TEXT = """- history: unknown
  depth: 0
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


def exported(run: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    assert main(["export", str(run), "--mcap"]) == 0
    out = run / "run.mcap"
    assert capsys.readouterr().out == f"{out}\n"
    return out


def assert_samples_match(path: Path, run: Path) -> dict[str, list[tuple[Any, Any, Any]]]:
    """/joint_states and /vfc/sample carry samples.csv's float64s bit for bit, at t in ns."""
    samples = read_samples(run / "samples.csv")
    n = samples["t"].size
    msgs = read_mcap(path)
    times = [round(t * 1e9) for t in samples["t"].tolist()]
    cycles = samples["cycle"].astype(int).tolist()

    joint = msgs[mx.JOINT_STATES_TOPIC]
    assert len(joint) == n
    for i, (schema, _, m) in enumerate(joint):
        assert schema.name == "sensor_msgs/msg/JointState"
        assert m.log_time == m.publish_time == times[i]
        assert m.sequence == cycles[i]
        js = DECODE(schema, m.data)
        assert js.header.stamp.sec * 1_000_000_000 + js.header.stamp.nanosec == times[i]
        assert js.name == ["joint1", "joint2"]
        for field, cols in (("position", "q"), ("velocity", "qd"), ("effort", "tau")):
            got = getattr(js, field)
            assert got.dtype == np.float64
            want = [samples[f"{cols}1"][i], samples[f"{cols}2"][i]]
            assert got.tolist() == want, (field, i)

    sample = msgs[mx.SAMPLE_TOPIC]
    assert len(sample) == n
    for i, (schema, _, m) in enumerate(sample):
        assert schema.name == "vfc_hil_msgs/msg/Sample"
        assert m.log_time == m.publish_time == times[i]
        row = DECODE(schema, m.data)
        assert row.cycle == cycles[i]
        assert isinstance(row.cycle, int)
        assert [getattr(row, c) for c in COLUMNS] == [samples[c][i] for c in COLUMNS]
    return msgs


def test_every_channel_decodes_to_samples_csv_exactly(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = exported(run_copy, capsys)
    msgs = assert_samples_match(out, run_copy)
    assert set(msgs) == {mx.JOINT_STATES_TOPIC, mx.SAMPLE_TOPIC, mx.SUMMARY_TOPIC, mx.EVENTS_TOPIC}
    sample = msgs[mx.SAMPLE_TOPIC]

    # The definition has every column, in order, each with its unit in its comment.
    lines = [line for line in sample[0][0].data.decode().splitlines() if line[:1].isalpha()]
    fields = {line.split()[1]: line.split()[0] for line in lines}
    assert list(fields) == list(COLUMNS)
    assert {k for n, k in fields.items() if n != "cycle"} == {"float64"}
    assert fields["cycle"] == "int64"
    units = {line.split()[1]: line.split("# [", 1)[1].split("]")[0] for line in lines}
    assert (units["tau1"], units["qd1"], units["cycle"]) == ("N m", "rad/s", "1")

    # rosbag2's metadata record: the bag's metadata, its counts and times the file's.
    meta = yaml.safe_load(metadata_of(out, "rosbag2")["serialized_metadata"])
    counts = {t: len(m) for t, m in msgs.items()}
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run.mcap"]
    assert meta["message_count"] == sum(counts.values()) == 403
    assert meta["starting_time"] == {"nanoseconds_since_epoch": 0}
    assert meta["duration"] == {"nanoseconds": 500_000_000}  # the last event, a period late
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in meta["topics_with_message_count"]} == counts  # fmt: skip
    assert meta["custom_data"]["vfc-hil.command"] == "simulate"


def test_the_outcome_at_the_end_and_the_attachments(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = exported(run_copy, capsys)
    summary = json.loads((run_copy / "summary.json").read_text())
    last_t = round(read_samples(run_copy / "samples.csv")["t"][-1] * 1e9)
    (schema, _, m), = read_mcap(out)[mx.SUMMARY_TOPIC]  # fmt: skip
    assert schema.name == "vfc_hil_msgs/msg/Summary"
    assert m.log_time == m.publish_time == last_t
    got = DECODE(schema, m.data)
    assert (got.outcome, got.stop_reason, got.source) == ("completed", "", "summary.json")
    assert json.loads(got.summary) == summary
    with out.open("rb") as f:
        reader = make_reader(f)
        attached = {a.name: (a.media_type, a.data) for a in reader.iter_attachments()}
        metadata = {md.name: md.metadata for md in reader.iter_metadata()}
    assert attached == {
        "config.yaml": ("application/yaml", (run_copy / "config.yaml").read_bytes()),
        "summary.json": ("application/json", (run_copy / "summary.json").read_bytes()),
        "events.jsonl": ("application/jsonl", (run_copy / "events.jsonl").read_bytes()),
    }
    assert metadata["vfc-hil"]["command"] == "simulate"
    assert metadata["vfc-hil"]["events_source"] == "events.jsonl: every event the run said"
    assert not list(run_copy.glob("*.tmp"))


@pytest.mark.parametrize(("outcome", "level"), [("completed", 0), ("stopped", 2)])
def test_the_drives_final_states_as_diagnostics(
    run_copy: Path, capsys: pytest.CaptureFixture[str], outcome: str, level: int
) -> None:
    """A run's `drives` (here written into the summary as `run` writes them) become one
    DiagnosticArray at the end, a status per drive, OK only for a completed run."""
    path = run_copy / "summary.json"
    summary = json.loads(path.read_text())
    summary["outcome"] = outcome
    summary["drives"] = {
        "1": {"protocol": "cia402", "state": "switch on disabled", "word": 592,
              "answered_stop": True},
        "2": {"protocol": "cia402", "state": None, "word": None, "answered_stop": False},
    }  # fmt: skip
    path.write_text(json.dumps(summary))
    (schema, _, m), = read_mcap(exported(run_copy, capsys))[mx.DIAGNOSTICS_TOPIC]  # fmt: skip
    assert schema.name == "diagnostic_msgs/msg/DiagnosticArray"
    last_t = round(read_samples(run_copy / "samples.csv")["t"][-1] * 1e9)
    assert m.log_time == m.publish_time == last_t
    diag = DECODE(schema, m.data)
    got = [
        (s.level, s.name, s.message, s.hardware_id, {v.key: v.value for v in s.values})
        for s in diag.status
    ]
    assert got == [
        (level, "drive 1", "switch on disabled", "1",
         {"protocol": "cia402", "word": "592", "answered_stop": "true"}),
        (level, "drive 2", "unknown", "2",
         {"protocol": "cia402", "word": "null", "answered_stop": "false"}),
    ]  # fmt: skip


def assert_events_match(
    msgs: dict[str, list[tuple[Any, Any, Any]]], events: list[dict[str, Any]]
) -> list[int]:
    """/vfc/events: each event, in order (sequence its index), no time a NaN and no cycle or
    number -1; returns the times."""
    got = msgs[mx.EVENTS_TOPIC]
    assert len(got) == len(events)
    times = []
    for i, (schema, _, m) in enumerate(got):
        assert schema.name == "vfc_hil_msgs/msg/Event"
        ev = DECODE(schema, m.data)
        want = events[i]
        assert (ev.kind, ev.cycle, ev.message, ev.seq) == (
            want["kind"], -1 if want["cycle"] is None else want["cycle"], want["message"],
            want.get("seq", -1),
        )  # fmt: skip
        assert math.isnan(ev.t) if want["t"] is None else ev.t == want["t"]
        assert m.sequence == i
        assert m.log_time == m.publish_time
        times.append(m.log_time)
    return times


def test_the_events_at_their_times(run_copy: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """simulate's two: running at 0, completed (no time of its own, the cycle after the last)
    a period after the last sample: the run's duration."""
    msgs = read_mcap(exported(run_copy, capsys))
    events = [json.loads(line) for line in (run_copy / "events.jsonl").read_text().splitlines()]
    assert [(e["message"], e["t"], e["cycle"]) for e in events] == [
        ("running inverse_dynamics", 0.0, 0), ("completed", None, 200)
    ]  # fmt: skip
    assert read_samples(run_copy / "samples.csv")["t"][-1] == 0.4975
    assert assert_events_match(msgs, events) == [0, 500_000_000]


def test_a_run_without_events_jsonl_gets_its_start_and_end_from_the_summary(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (run_copy / "events.jsonl").unlink()
    out = exported(run_copy, capsys)
    summary = json.loads((run_copy / "summary.json").read_text())
    events = [
        {"schema": "vfc-hil/event/1", "kind": "state", "t": 0.0, "cycle": 0,
         "message": "running inverse_dynamics"},
        {"schema": "vfc-hil/event/1", "kind": "state", "t": None, "cycle": summary["cycles"],
         "message": "completed"},
    ]  # fmt: skip
    assert_events_match(read_mcap(out), events)
    assert metadata_of(out)["events_source"] == (
        "summary.json: only the start and the end it implies (no events.jsonl)"
    )


def test_a_run_with_a_tolerated_miss_has_its_events_at_their_cycles(tmp_path: Path) -> None:
    """A lockstep run whose drive 2 stops answering at 0.25 s: starting (no time, no cycle: at
    the next event's, running's 0), running (0), the tolerated miss (cycle 100, which has no
    sample: a period after cycle 99's) and the stop (its t, after the last sample: the cycles
    of a miss have none; at loop.max_gap_s, 30 ms, without a sample)."""
    run = tmp_path / "run"
    argv = ["run", "--lockstep", "--no-telemetry", "--out", str(run), *QUICK,
            "--set", "loop.max_missed_cycles=40", "--inject", "dropped-tpdo:2@0.25"]  # fmt: skip
    assert main(argv) == 3
    assert main(["export", str(run), "--mcap"]) == 0
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    assert [(e["kind"], e["t"], e["cycle"]) for e in events] == [
        ("state", None, None), ("state", 0.0, 0), ("fault", None, 100), ("stop", 0.28, 112)
    ]  # fmt: skip
    samples = read_samples(run / "samples.csv")
    assert samples["cycle"][-1] == 99
    last = round(samples["t"][-1] * 1e9)
    assert last == 247_500_000
    times = assert_events_match(read_mcap(run / "run.mcap"), events)
    assert last == 247_500_000  # the end, where the starting event stood once
    assert times == [0, 0, 250_000_000, 280_000_000]


def test_a_lockstep_run_exports_its_drives(tmp_path: Path) -> None:
    """The `drives` that `run` writes, as they are: read back as two OK statuses."""
    run = tmp_path / "run"
    argv = ["run", "--lockstep", "--no-telemetry", "--out", str(run), *QUICK]
    assert main([*argv, "--duration", "0.1"]) == 0  # the last --duration wins
    assert main(["export", str(run), "--mcap"]) == 0
    (schema, _, m), = read_mcap(run / "run.mcap")[mx.DIAGNOSTICS_TOPIC]  # fmt: skip
    diag = DECODE(schema, m.data)
    statuses = diag.status
    assert [(s.level, s.name) for s in statuses] == [(0, "drive 1"), (0, "drive 2")]
    assert statuses[0].values[0].value == "cia402"
    assert metadata_of(run / "run.mcap")["can_frames"] == "none: the run had no --can-log"


# --- /can/frames -------------------------------------------------------------------------------
FIRST_START = {"arm.yaml": "SYNC", "arm-odrive.yaml": "Get_Encoder_Estimates request",
               "arm-mit.yaml": "command"}  # fmt: skip


def metadata_of(path: Path, name: str = "vfc-hil") -> dict[str, str]:
    with path.open("rb") as f:
        (md,) = [md for md in make_reader(f).iter_metadata() if md.name == name]
    return dict(md.metadata)


@pytest.mark.parametrize(("config", "inside"), [("arm.yaml", True), ("arm-odrive.yaml", False),
                                                ("arm-mit.yaml", True)])  # fmt: skip
def test_the_can_log_frame_by_frame_on_the_runs_clock(
    tmp_path: Path, config: str, inside: bool
) -> None:
    """A lockstep run with --can-log: /can/frames is the log, frame for frame (id, flags, dlc,
    bytes, timestamp), each described as framedesc does; cycle start k at cycle k's sample time
    exactly (the lockstep clock is nominal), start-up before it at log time 0, its t negative;
    the log attached as it is."""
    import can

    from vfc_hil.config import load_config
    from vfc_hil.drives.framedesc import FrameContext, describe_frame
    from vfc_hil.rundir.canlog import cycle_starts

    run = tmp_path / "run"
    log = run / "can.log" if inside else tmp_path / "elsewhere" / "bus.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    argv = ["run", "--config", str(REPO / "configs" / config), "--lockstep", "--no-telemetry",
            "--out", str(run), "--can-log", str(log), *QUICK, "--duration", "0.1",
            "--set", f"bus.channel=vfc-mcap-{os.getpid()}-{config}"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["can_log"] == ("can.log" if inside else str(log.resolve()))
    assert main(["export", str(run), "--mcap"]) == 0
    out = run / "run.mcap"
    msgs = assert_samples_match(out, run)
    frames = list(can.LogReader(log))
    got = msgs[mx.CAN_TOPIC]
    assert len(got) == len(frames) > 40
    cfg = load_config(run / "config.yaml")
    ctx = FrameContext.from_config(cfg)
    protocol = cfg.drives.protocol
    assert protocol == {"arm.yaml": "cia402", "arm-odrive.yaml": "odrive",
                        "arm-mit.yaml": "mit"}[config]  # fmt: skip
    described = []
    for i, ((schema, _, m), fr) in enumerate(zip(got, frames, strict=True)):
        assert schema.name == "vfc_hil_msgs/msg/CanFrame"
        body = DECODE(schema, m.data)
        assert m.sequence == i
        assert m.log_time == m.publish_time == max(0, round(body.t * 1e9))
        want = describe_frame(protocol, ctx, fr)
        described.append(want)
        assert (body.timestamp, body.arbitration_id, body.is_extended_id, body.dlc,
                bytes(body.data), body.is_error_frame, body.is_remote_frame) == (
            fr.timestamp, fr.arbitration_id, fr.is_extended_id, fr.dlc, bytes(fr.data),
            fr.is_error_frame, fr.is_remote_frame)  # fmt: skip
        assert (body.kind, body.node, body.meaning) == (
            want["kind"], -1 if want["node"] is None else want["node"], want["meaning"]
        )  # fmt: skip
        assert {kv.key: kv.value for kv in body.values} == {
            k: v if isinstance(v, str) else json.dumps(v) for k, v in want["values"].items()
        }
        assert want["kind"] not in ("unknown", "malformed"), want
    starts = cycle_starts(protocol, ctx, described)
    assert described[starts[0]]["kind"] == FIRST_START[config]
    samples = read_samples(run / "samples.csv")
    cycles = samples["cycle"].size
    assert cycles == 40
    sample_ns = [m.log_time for _, _, m in msgs[mx.JOINT_STATES_TOPIC]]
    start_ns = [got[i][2].log_time for i in starts]
    assert start_ns[:cycles] == sample_ns  # cycle k's start at its sample's time
    # Start-up before the first cycle: negative t, log time 0.
    before = [DECODE(got[i][0], got[i][2].data).t for i in range(starts[0])]
    assert before
    assert all(t < 0 for t in before)
    assert {got[i][2].log_time for i in range(starts[0])} == {0}
    # Every frame between cycle starts k and k+1 within that period.
    for k in range(cycles - 1):
        for i in range(starts[k], starts[k + 1]):
            assert sample_ns[k] <= got[i][2].log_time <= sample_ns[k + 1]
    with out.open("rb") as f:
        attached = {a.name: (a.media_type, a.data) for a in make_reader(f).iter_attachments()}
    assert attached[log.name] == ("text/plain", log.read_bytes())
    assert metadata_of(out)["can_frames"] == (
        f"{len(frames)} frames of {summary['can_log']} ({protocol})"
    )


def test_without_a_can_log_no_channel_and_the_metadata_says_why(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = exported(run_copy, capsys)
    assert mx.CAN_TOPIC not in read_mcap(out)
    assert metadata_of(out)["can_frames"] == "none: simulate has no CAN bus"
    # A log named that is not there: said, and nothing else changes.
    path = run_copy / "summary.json"
    summary = json.loads(path.read_text())
    path.write_text(json.dumps({**summary, "command": "run", "can_log": "gone.log"}))
    assert main(["export", str(run_copy), "--mcap", "--force"]) == 0
    assert mx.CAN_TOPIC not in read_mcap(out)
    assert metadata_of(out)["can_frames"] == (
        "none: the CAN log gone.log (summary.json's can_log) is missing"
    )
    path.write_text(json.dumps({**summary, "command": "run", "can_log": None}))
    assert main(["export", str(run_copy), "--mcap", "--force"]) == 0
    assert metadata_of(out)["can_frames"] == "none: the run had no --can-log"


def test_a_can_log_cut_short_gives_the_frames_before_the_cut(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A log whose last line is half written (a run killed): its whole frames, and the reason
    in the metadata; the log attached as it is."""
    text = (
        "(1797325285.100000) vcan0 080#01 R\n"
        "(1797325285.100100) vcan0 181#3703000000000000 R\n"
        "(1797325285.10"
    )
    (run_copy / "can.log").write_text(text)
    path = run_copy / "summary.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "can_log": "can.log"}))
    out = exported(run_copy, capsys)
    got = [DECODE(schema, m.data) for schema, _, m in read_mcap(out)[mx.CAN_TOPIC]]
    tpdo_t = pytest.approx(1e-4, abs=1e-6)
    assert [(g.kind, g.t) for g in got] == [("SYNC", 0.0), ("TPDO1", tpdo_t)]
    assert [bytes(g.data) for g in got] == [b"\x01", bytes.fromhex("3703000000000000")]
    note = metadata_of(out)["can_frames"]
    assert note.startswith("2 frames of can.log (cia402); the log is read up to there: ")
    with out.open("rb") as f:
        attached = {a.name: a.data for a in make_reader(f).iter_attachments()}
    assert attached["can.log"] == text.encode()


def test_force_overwrites_and_out_elsewhere(
    run_copy: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "elsewhere.mcap"
    out.write_bytes(b"old")
    assert main(["export", str(run_copy), "--mcap", str(out), "--force"]) == 0
    assert len(read_mcap(out)[mx.JOINT_STATES_TOPIC]) == 200
    assert not (run_copy / "run.mcap").exists()


def test_a_new_run_in_the_directory_removes_the_old_file(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """run.mcap is a run's artefact: a new run into the directory must not leave it stale."""
    exported(run_copy, capsys)
    assert main(["simulate", "--out", str(run_copy), *QUICK]) == 0
    assert not (run_copy / "run.mcap").exists()


def listing(root: Path) -> dict[str, bytes]:
    """Every file under `root` with its bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def entries(root: Path) -> list[str]:
    """Every name under `root`, hidden ones and empty directories too."""
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["{tmp}", "--mcap"], "vfc-hil: error: {tmp}: not a vfc-hil run directory (no "
         "summary.json, recording.json or samples.csv of ours)"),
        (["{tmp}/none", "--mcap"], "vfc-hil: error: {tmp}/none: not a vfc-hil run directory "
         "(no summary.json, recording.json or samples.csv of ours)"),
        (["{run}", "--mcap", "{run}/samples.csv"],
         "vfc-hil: error: {run}/samples.csv exists: --force overwrites it"),
        (["{run}", "--mcap", "{tmp}/no/dir.mcap"],
         "vfc-hil: error: cannot write {tmp}/no/dir.mcap: no directory {tmp}/no"),
        (["{run}", "--mcap", "{run}"],
         "vfc-hil: error: {run} is a directory: give the file to write, e.g. {run}/run.mcap"),
        (["{run}", "--mcap", "{run}", "--force"],
         "vfc-hil: error: {run} is a directory: give the file to write, e.g. {run}/run.mcap"),
        (["{tmp}", "--rosbag2", "{tmp}/bag"], "vfc-hil: error: {tmp}: not a vfc-hil run "
         "directory (no summary.json, recording.json or samples.csv of ours)"),
        (["{run}", "--rosbag2", "{run}/samples.csv"], "vfc-hil: error: {run}/samples.csv exists "
         "and is not a directory: give a new directory for the bag"),
        (["{run}", "--rosbag2", "{run}/samples.csv", "--force"], "vfc-hil: error: "
         "{run}/samples.csv exists and is not a directory: give a new directory for the bag"),
        (["{run}", "--rosbag2", "{run}"], "vfc-hil: error: {run} is not empty and not a "
         "rosbag2 directory: give a new or empty one"),
        (["{run}", "--rosbag2", "{run}", "--force"], "vfc-hil: error: {run} is not empty and "
         "not a rosbag2 directory: give a new or empty one"),
        (["{run}", "--rosbag2", "{tmp}/no/bag"],
         "vfc-hil: error: cannot write {tmp}/no/bag: no directory {tmp}/no"),
    ],
)  # fmt: skip
def test_refused_in_one_line_and_nothing_written(
    run_copy: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    line: str,
) -> None:
    """--mcap OUT and --rosbag2 DIR alike."""
    (tmp_path / "stray.txt").write_text("not a run")
    before = listing(tmp_path), entries(tmp_path)
    fill = {"tmp": str(tmp_path), "run": str(run_copy)}
    assert main(["export", *(a.format(**fill) for a in args)]) == 2
    err = capsys.readouterr().err
    assert err == line.format(**fill) + "\n"
    assert (listing(tmp_path), entries(tmp_path)) == before


def test_an_existing_file_refused_without_force(
    run_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = exported(run_copy, capsys)
    before = out.read_bytes()
    assert main(["export", str(run_copy), "--mcap"]) == 2
    assert capsys.readouterr().err == f"vfc-hil: error: {out} exists: --force overwrites it\n"
    assert out.read_bytes() == before


def test_a_failed_write_leaves_nothing(
    run_copy: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A disk that fails mid-file: one line, exit 2, neither the file nor its .tmp."""

    def full(stream: Any, *args: Any) -> None:
        stream.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mx, "write_mcap", full)
    before = listing(run_copy)
    assert main(["export", str(run_copy), "--mcap"]) == 2
    err = capsys.readouterr().err
    assert err == f"vfc-hil: error: cannot write {run_copy}/run.mcap: No space left on device\n"
    assert listing(run_copy) == before


# --- record --format mcap -------------------------------------------------------------------
def record_mcap(out: Path) -> int:
    """`record --format mcap` in process, over loopback Zenoh, of 60 samples and 3 events from
    a publisher that then goes away; record's exit code."""
    a, ep = listen_session()
    b = open_session([], [ep], shared_memory=False)
    stop = commands.Stop()
    result: list[int] = []
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=10, queue_batches=64))
    recorder = threading.Thread(
        target=lambda: result.append(
            commands.record(b, KEYS, out, WAIT_S, stop, quiet_s=0.2, fmt="mcap")
        )
    )
    try:
        recorder.start()
        assert wait_for(lambda: pub.has_subscribers)
        pub.start()
        pub.event("state", "running vfc", t=0.0, cycle=0)
        for i in range(60):
            pub.offer(make_row(i))
        pub.event("fault", "tolerated: no TPDO from drive 2 at cycle 30", cycle=30)
        pub.event("stop", "remote stop requested: bench")
        pub.close()  # the token goes: record ends once the data stops
        recorder.join(WAIT_S)
        assert not recorder.is_alive()
    finally:
        stop.set()
        recorder.join(WAIT_S)
        pub.close()
        close_quietly(b)
        close_quietly(a)
    (code,) = result
    return code


def test_record_writes_the_mcap_of_its_recording(tmp_path: Path) -> None:
    """The recording's run.mcap matches its samples.csv, its outcome is the recording's,
    recording.json attached."""
    out = tmp_path / "rec"
    assert record_mcap(out) == 0
    msgs = assert_samples_match(out / "run.mcap", out)
    assert len(msgs[mx.JOINT_STATES_TOPIC]) == 60
    (schema, _, m), = msgs[mx.SUMMARY_TOPIC]  # fmt: skip
    got = DECODE(schema, m.data)
    assert (got.outcome, got.source) == ("service ended", "recording.json")
    assert json.loads(got.summary) == json.loads((out / "recording.json").read_text())
    with (out / "run.mcap").open("rb") as f:
        names = [att.name for att in make_reader(f).iter_attachments()]
    assert names == ["recording.json"]
    assert metadata_of(out / "run.mcap")["can_frames"] == (
        "none: a recording hears no CAN (Zenoh carries the samples, not the frames)"
    )
    # The events the recording heard: at their t, their cycle's sample, or the end.
    heard = json.loads((out / "recording.json").read_text())["events"]
    assert [e["message"] for e in heard] == [
        "running vfc", "tolerated: no TPDO from drive 2 at cycle 30", "remote stop requested: bench"
    ]  # fmt: skip
    times = assert_events_match(msgs, heard)
    assert times == [0, round(30 * 0.0025 * 1e9), round(59 * 0.0025 * 1e9)]
    # A directory with a run.mcap is refused for an mcap recording, before any session.
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "run.mcap").write_bytes(b"")
    assert commands.check_out(lone, "csv") is None
    assert commands.check_out(lone, "mcap") == (
        f"--out: {lone}/run.mcap exists: record into a new directory"
    )


def test_an_mcap_file_not_written_is_exit_1_and_the_recording_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A disk that fails while run.mcap is written: one line on stderr, exit 1, the run
    directory whole (its samples.csv read back), no run.mcap nor its .tmp."""

    def full(stream: Any, *args: Any) -> None:
        stream.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mx, "write_mcap", full)
    out = tmp_path / "rec"
    assert record_mcap(out) == 1
    err = capsys.readouterr().err
    assert err == (
        f"vfc-hil: error: the MCAP file was not written: cannot write {out}/run.mcap: No space "
        f"left on device; the recording is in {out}\n"
    )
    assert sorted(p.name for p in out.iterdir()) == [
        "recording.json", "samples.csv", "telemetry.csv"
    ]  # fmt: skip
    assert read_samples(out / "samples.csv")["cycle"].tolist() == list(range(60))
    assert json.loads((out / "recording.json").read_text())["outcome"] == "service ended"


def test_sigterm_ends_an_mcap_recording_with_its_file(tmp_path: Path) -> None:
    """`vfc-hil record --format mcap` sent SIGTERM: the directory and run.mcap complete."""
    a, ep = listen_session()
    pub = TelemetryPublisher(a, KEYS, settings(batch_cycles=10))
    out = tmp_path / "rec"
    argv = [sys.executable, "-m", "vfc_hil", "record", "--out", str(out), "--format", "mcap",
            "--zenoh-connect", ep, "--set", f"zenoh.key_prefix={KEYS.prefix}",
            "--set", f"arm.name={KEYS.arm}"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert wait_for(lambda: pub.has_subscribers or proc.poll() is not None, 20.0)
        assert proc.poll() is None, proc.communicate()
        pub.start()
        for i in range(95):
            pub.offer(make_row(i))
        pub.flush()
        samples = out / "samples.csv"
        assert wait_for(lambda: samples.read_text().count("\n") == 1 + 95, 10.0)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        pub.close()
        close_quietly(a)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert stdout.splitlines()[-1] == f"wrote {out}/run.mcap"
    msgs = assert_samples_match(out / "run.mcap", out)
    assert len(msgs[mx.SAMPLE_TOPIC]) == 95
    (schema, _, m), = msgs[mx.SUMMARY_TOPIC]  # fmt: skip
    assert DECODE(schema, m.data).outcome == "interrupted"
    assert not list(out.glob("*.tmp"))
