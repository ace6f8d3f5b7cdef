"""ROS 2 opens the recordings: `vfc-hil export RUN_DIR --mcap` and `--rosbag2 DIR` read with
rosbags' readers (`rosbags.highlevel.AnyReader`, `rosbags.rosbag2.Reader`), which hold a file
to rosbag2's convention (profile ros2, ros2msg definitions, CDR, a bag's metadata.yaml and its
QoS, the type hashes checked against the definitions), every topic read and the JointStates
compared with samples.csv; the definitions and metadata compared with what rosbag2 writes."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path
from typing import Any

import can
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tests.test_mcap import (
    QOS_TEXT,
    QUICK,
    entries,
    listing,
    metadata_of,
    record_mcap,
    sim_run,  # noqa: F401  # the fixture: a simulated run, shared
)
from vfc_hil import __version__
from vfc_hil.cli.main import main
from vfc_hil.rundir import mcap as mx
from vfc_hil.rundir import rosmsgs as rm
from vfc_hil.rundir.samples import COLUMNS, read_samples

# The type hashes a ROS 2 installation announces for these types (`ros2 topic info --verbose`,
# rosidl's generated type descriptions): REP 2011's, which rosbags computes.
ROS2_HASHES = {
    "sensor_msgs/msg/JointState":
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    "diagnostic_msgs/msg/DiagnosticArray":
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
}  # fmt: skip
# JointState's definition as rosbag2 writes it (rosbag2_cpp's LocalMessageDefinitionSource:
# the type, then each type it uses, each after a blank line, 80 "=" and "MSG: <name>").
JOINT_STATE_DEFINITION = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort

================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id

================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
PACKAGE_DIR = Path(mx.__file__).parent / "vfc_hil_msgs"
TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/vfc/sample": "vfc_hil_msgs/msg/Sample",
    "/vfc/events": "vfc_hil_msgs/msg/Event",
    "/vfc/summary": "vfc_hil_msgs/msg/Summary",
}


@pytest.fixture
def run_copy(sim_run: Path, tmp_path: Path) -> Path:  # noqa: F811
    return Path(shutil.copytree(sim_run, tmp_path / "run"))


def export_bag(run: Path, bag: Path, capsys: pytest.CaptureFixture[str], *more: str) -> Path:
    assert main(["export", str(run), "--rosbag2", str(bag), *more]) == 0
    assert capsys.readouterr().out == f"{bag}\n"
    return bag


def read_with_anyreader(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every topic's messages, (log time, message), as rosbags' AnyReader decodes them from the
    definitions the file carries (and, for a bag, the type hashes its metadata.yaml gives)."""
    got: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as reader:
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            got.setdefault(connection.topic, []).append((timestamp, msg))
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {topic: len(msgs) for topic, msgs in got.items()}
    return got


def read_with_reader(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """The same with rosbags.rosbag2.Reader: the raw messages, decoded by a type store built from
    the definitions its connections carry; its topics, counts and times checked."""
    got: dict[str, list[tuple[int, Any]]] = {}
    with Reader(path) as reader:
        store = get_typestore(Stores.EMPTY)
        for connection in reader.connections:
            assert connection.msgdef.data, connection.topic
            types = get_types_from_msg(connection.msgdef.data, connection.msgtype)
            store.register({k: v for k, v in types.items() if k not in store.types})
        for connection, timestamp, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            got.setdefault(connection.topic, []).append((timestamp, msg))
        assert {t: info.msgtype for t, info in reader.topics.items()} == {
            c.topic: c.msgtype for c in reader.connections
        }
        assert reader.message_count == sum(len(m) for m in got.values())
        times = [t for msgs in got.values() for t, _ in msgs]
        assert (reader.start_time, reader.end_time) == (min(times), max(times) + 1)
    return got


def assert_joint_states_are_samples_csv(got: dict[str, list[tuple[int, Any]]], run: Path) -> None:
    """Each JointState at its sample's time, stamped with it, its values the sample's; each
    Sample the row of samples.csv, every column; bit for bit."""
    samples = read_samples(run / "samples.csv")
    times = [round(t * 1e9) for t in samples["t"].tolist()]
    joints = got["/joint_states"]
    assert [t for t, _ in joints] == times
    for i, (t, js) in enumerate(joints):
        assert js.header.stamp.sec * rm.NS_PER_S + js.header.stamp.nanosec == t
        assert js.name == ["joint1", "joint2"]
        for field, col in (("position", "q"), ("velocity", "qd"), ("effort", "tau")):
            assert getattr(js, field).tolist() == [samples[f"{col}1"][i], samples[f"{col}2"][i]]
    rows = got["/vfc/sample"]
    assert [t for t, _ in rows] == times
    for i, (_, row) in enumerate(rows):
        assert [getattr(row, c) for c in COLUMNS] == [samples[c][i] for c in COLUMNS]


def assert_rosbags_reads(path: Path, run: Path, topics: dict[str, str]) -> None:
    """Both of rosbags' readers read every topic of `path` (an MCAP file or a bag) alike, the
    samples exactly samples.csv's."""
    by_any, by_reader = read_with_anyreader(path), read_with_reader(path)
    assert set(by_any) == set(by_reader) == set(topics)
    for topic, msgs in by_any.items():
        assert msgs[0][1].__msgtype__ == topics[topic]
        assert [t for t, _ in msgs] == [t for t, _ in by_reader[topic]]
        assert [repr(m) for _, m in msgs] == [repr(m) for _, m in by_reader[topic]], topic
    assert_joint_states_are_samples_csv(by_any, run)


def test_rosbags_reads_the_mcap_file_and_the_bag(
    run_copy: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["export", str(run_copy), "--mcap"]) == 0
    capsys.readouterr()
    bag = export_bag(run_copy, tmp_path / "bag", capsys)
    for path in (run_copy / "run.mcap", bag):
        assert_rosbags_reads(path, run_copy, TOPICS)
    # The events and the outcome, as rosbags reads them.
    got = read_with_anyreader(bag)
    events = [ev for _, ev in got["/vfc/events"]]
    assert [(e.kind, e.cycle, e.message, e.seq) for e in events] == [
        ("state", 0, "running inverse_dynamics", 0), ("state", 200, "completed", 1)
    ]  # fmt: skip
    assert events[0].t == 0.0
    assert math.isnan(events[1].t)
    ((_, summary),) = got["/vfc/summary"]
    assert (summary.outcome, summary.stop_reason, summary.source) == (
        "completed",
        "",
        "summary.json",
    )
    assert json.loads(summary.summary) == json.loads((run_copy / "summary.json").read_text())


def test_a_run_with_a_can_log_and_its_drives_reads_whole(tmp_path: Path) -> None:
    """A lockstep run with --can-log: /can/frames and /diagnostics too, through both readers."""
    run, bag = tmp_path / "run", tmp_path / "bag"
    argv = ["run", "--lockstep", "--no-telemetry", "--out", str(run), "--can-log",
            str(run / "can.log"), *QUICK, "--duration", "0.05",
            "--set", f"bus.channel=vfc-rosbag2-{tmp_path.name}"]  # fmt: skip
    assert main(argv) == 0
    assert main(["export", str(run), "--rosbag2", str(bag)]) == 0
    topics = {**TOPICS, "/can/frames": "vfc_hil_msgs/msg/CanFrame",
              "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}  # fmt: skip
    assert_rosbags_reads(bag, run, topics)
    got = read_with_anyreader(bag)
    frames = list(can.LogReader(run / "can.log"))
    assert [(f.arbitration_id, bytes(f.data)) for f in frames] == [
        (m.arbitration_id, bytes(m.data)) for _, m in got["/can/frames"]
    ]
    ((_, diag),) = got["/diagnostics"]
    assert [(s.level, s.name) for s in diag.status] == [(0, "drive 1"), (0, "drive 2")]


def test_record_writes_its_mcap_by_the_same_convention(tmp_path: Path) -> None:
    """`record --format mcap` writes with the export's writer: rosbags reads it whole."""
    out = tmp_path / "rec"
    assert record_mcap(out) == 0
    assert_rosbags_reads(out / "run.mcap", out, TOPICS)


def test_the_bag_directory_is_what_rosbag2_writes(
    run_copy: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """metadata.yaml version 9 (Jazzy's), storage mcap, the file named as rosbag2 names a bag's
    first, its topics' counts, QoS and type hashes those of the MCAP file; the same document
    in the file's `rosbag2` record; the file's messages those of `export --mcap`."""
    bag = export_bag(run_copy, tmp_path / "my_bag", capsys)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "my_bag_0.mcap"]
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    assert list(doc) == ["rosbag2_bagfile_information"]
    meta = doc["rosbag2_bagfile_information"]
    with (bag / "my_bag_0.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    stats = summary.statistics
    assert stats is not None
    counts = {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()}
    assert list(meta) == ["version", "storage_identifier", "duration", "starting_time",
                          "message_count", "topics_with_message_count", "compression_format",
                          "compression_mode", "relative_file_paths", "files", "custom_data",
                          "ros_distro"]  # fmt: skip
    duration = stats.message_end_time - stats.message_start_time
    assert (meta["version"], meta["storage_identifier"]) == (9, "mcap")
    assert meta["duration"] == {"nanoseconds": duration} == {"nanoseconds": 500_000_000}
    assert (
        meta["starting_time"]
        == {"nanoseconds_since_epoch": stats.message_start_time}
        == {"nanoseconds_since_epoch": 0}
    )
    assert meta["message_count"] == stats.message_count == 403
    assert (meta["compression_format"], meta["compression_mode"]) == ("", "")
    assert meta["relative_file_paths"] == ["my_bag_0.mcap"]
    assert meta["files"] == [{"path": "my_bag_0.mcap", "starting_time": meta["starting_time"],
                              "duration": meta["duration"], "message_count": 403}]  # fmt: skip
    assert meta["ros_distro"] == ""
    assert meta["custom_data"] == {
        f"vfc-hil.{k}": v for k, v in metadata_of(bag / "my_bag_0.mcap").items()
    }
    qos = yaml.safe_load(QOS_TEXT)
    channels = {c.topic: c for c in summary.channels.values()}
    assert [t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]] == list(TOPICS)
    for topic in meta["topics_with_message_count"]:
        md = topic["topic_metadata"]
        assert md == {
            "name": md["name"], "type": TOPICS[md["name"]], "serialization_format": "cdr",
            "offered_qos_profiles": qos,
            "type_description_hash": channels[md["name"]].metadata["topic_type_hash"],
        }  # fmt: skip
        assert topic["message_count"] == counts[md["name"]]
    assert (
        meta["topics_with_message_count"][0]["topic_metadata"]["type_description_hash"]
        == (ROS2_HASHES["sensor_msgs/msg/JointState"])
    )
    record = yaml.safe_load(metadata_of(bag / "my_bag_0.mcap", "rosbag2")["serialized_metadata"])
    assert record == meta

    assert main(["export", str(run_copy), "--mcap"]) == 0
    with (run_copy / "run.mcap").open("rb") as a, (bag / "my_bag_0.mcap").open("rb") as b:
        alone = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(a).iter_messages()]
        in_bag = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(b).iter_messages()]
    assert alone == in_bag


def test_the_definitions_are_written_as_rosbag2_writes_them() -> None:
    ros = rm.RosMessages()
    assert ros.msgdef(rm.JOINT_STATE_TYPE).decode() == JOINT_STATE_DEFINITION
    # DiagnosticArray's types, depth first in the sorted order of their names, each once.
    text = ros.msgdef(rm.DIAGNOSTIC_ARRAY_TYPE).decode()
    assert re.findall(r"^MSG: (.*)$", text, re.MULTILINE) == [
        "diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue", "std_msgs/Header",
        "builtin_interfaces/Time",
    ]  # fmt: skip
    for typename, digest in ROS2_HASHES.items():
        assert ros.type_hash(typename) == digest
    # Our own types: the package's files as they are, then what they use.
    can = ros.msgdef(rm.CAN_FRAME_TYPE).decode()
    own = (PACKAGE_DIR / "msg" / "CanFrame.msg").read_text()
    assert (
        can == own + "\n" + "=" * 80 + "\nMSG: diagnostic_msgs/KeyValue\nstring key\nstring value\n"
    )
    for typename in (rm.SAMPLE_TYPE, rm.EVENT_TYPE, rm.SUMMARY_TYPE):
        name = typename.rsplit("/", 1)[1]
        assert ros.msgdef(typename).decode() == (PACKAGE_DIR / "msg" / f"{name}.msg").read_text()


def test_the_message_package_builds_what_the_exporter_writes() -> None:
    """vfc_hil_msgs: a ROS 2 interface package whose CMakeLists.txt generates every .msg the
    exporter writes, at the project's version; Sample's fields are samples.csv's columns."""
    files = sorted(p.name for p in (PACKAGE_DIR / "msg").iterdir())
    cmake = (PACKAGE_DIR / "CMakeLists.txt").read_text()
    assert re.findall(r'"msg/(\w+\.msg)"', cmake) == [
        f"{t.rsplit('/', 1)[1]}.msg" for t in rm.OWN_TYPES
    ]
    assert sorted(re.findall(r'"msg/(\w+\.msg)"', cmake)) == files
    assert "project(vfc_hil_msgs)" in cmake
    assert "DEPENDENCIES diagnostic_msgs" in cmake  # CanFrame's values
    package = (PACKAGE_DIR / "package.xml").read_text()
    assert "<name>vfc_hil_msgs</name>" in package
    assert f"<version>{__version__}</version>" in package
    assert "<member_of_group>rosidl_interface_packages</member_of_group>" in package
    sample = (PACKAGE_DIR / "msg" / "Sample.msg").read_text()
    fields = [line.split()[1] for line in sample.splitlines() if line[:1].isalpha()]
    assert fields == list(COLUMNS)


# --- where the bag goes (the refusals: tests/test_mcap.py) -------------------------------------
def test_an_existing_bag_refused_without_force_and_replaced_with_it(
    run_copy: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = export_bag(run_copy, tmp_path / "bag", capsys)
    before = listing(bag)
    assert main(["export", str(run_copy), "--rosbag2", str(bag)]) == 2
    assert capsys.readouterr().err == f"vfc-hil: error: {bag} exists: --force replaces it\n"
    assert listing(bag) == before
    # --force: the bag of a changed run in its place, and nothing else beside it.
    path = run_copy / "summary.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "outcome": "stopped"}))
    export_bag(run_copy, bag, capsys, "--force")
    beside_run = [e for e in entries(tmp_path) if e != "run" and not e.startswith("run/")]
    assert beside_run == ["bag", "bag/bag_0.mcap", "bag/metadata.yaml"]
    ((_, summary),) = read_with_anyreader(bag)["/vfc/summary"]
    assert summary.outcome == "stopped"


def test_an_empty_directory_is_written_into(
    run_copy: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "empty"
    bag.mkdir()
    export_bag(run_copy, bag, capsys)
    assert sorted(p.name for p in bag.iterdir()) == ["empty_0.mcap", "metadata.yaml"]
    assert_rosbags_reads(bag, run_copy, TOPICS)


@pytest.mark.parametrize("replacing", [False, True])
def test_a_failed_write_leaves_nothing(
    run_copy: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    replacing: bool,
) -> None:
    """A disk that fails mid-file: one line, exit 2, the directory as it was (absent, or the
    bag it held), no temporary directory beside it."""
    bag = tmp_path / "bag"
    if replacing:
        export_bag(run_copy, bag, capsys)
    before = listing(tmp_path), entries(tmp_path)

    def full(stream: Any, *args: Any) -> None:
        stream.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mx, "write_mcap", full)
    argv = ["export", str(run_copy), "--rosbag2", str(bag), *(["--force"] if replacing else [])]
    assert main(argv) == 2
    assert (
        capsys.readouterr().err == f"vfc-hil: error: cannot write {bag}: No space left on device\n"
    )
    assert (listing(tmp_path), entries(tmp_path)) == before


def test_an_interrupted_write_leaves_nothing(
    run_copy: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    before = entries(tmp_path)

    def interrupted(stream: Any, *args: Any) -> None:
        stream.write(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(mx, "write_mcap", interrupted)
    assert main(["export", str(run_copy), "--rosbag2", str(tmp_path / "bag")]) == 130
    assert capsys.readouterr().err == "vfc-hil: interrupted\n"
    assert entries(tmp_path) == before
