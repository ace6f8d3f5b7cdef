"""One MCAP file from a run directory, for the tools of the field (Foxglove, Lichtblick,
PlotJuggler, rosbag2, rosbags), written by ROS 2's convention (vfc_hil.rundir.rosbag2): every
channel a ROS 2 message in CDR (vfc_hil.rundir.rosmsgs), which rosbag2 and rosbags read whole
and Foxglove decodes from the definitions the file carries. The joint states and the drives'
states are `sensor_msgs/msg/JointState` and `diagnostic_msgs/msg/DiagnosticArray`; the full
sample, the events, the CAN frames and the run's outcome are the project's own types
(`vfc_hil_msgs/msg/Sample`, `Event`, `CanFrame`, `Summary`), their fields the telemetry's JSON
keys. The documents themselves (config.yaml, summary.json, events.jsonl, the CAN log) are
attached as they are.

Times: every message's log and publish time, and a JointState's header.stamp, is the sample's
SYNC time t in nanoseconds, round(t * 1e9), counted from the run's start at 0 (the Unix epoch):
run-relative, like samples.csv, so that the file is the same for the same run. The messages at
the end (outcome, diagnostics) carry the last sample's time. An event (/vfc/events) is at its
own t; one without a t but with a cycle (a miss the loop tolerated, whose cycle has no sample)
at its cycle's sample, or the last sample before it plus the cycles between at the run's period
(summary.json's period_s); any other (start-up, a remote stop's request, an event of a recording
whose cycle it has no sample of) at the next event's time that has one (start-up's at the first
cycle's), else the last sample's: shown late rather than before it happened. Its sequence number
is its place among the run's events, which keeps their order.

/can/frames: every frame of the CAN log that summary.json's `can_log` names (`run --can-log`),
with what it means in the run's protocol (vfc_hil.drives.framedesc), the log attached as it is. Its
time is the frame's on the run's clock (vfc_hil.rundir.canlog): the first cycle's start (CiA 402:
the first SYNC) at cycle 0's time, the first sample's t; the log's own timestamp is in the message.
Start-up's frames come before the first cycle: their t is negative, their log time 0 (an MCAP
time cannot be less). Without a CAN log (simulate has no bus, a recording hears none, a run
without --can-log) there is no /can/frames, and the metadata's `can_frames` says why.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from mcap.writer import Writer

from ..config import ConfigError, load_config
from ..drives.framedesc import FrameContext, describe_frame
from ..errors import UsageError
from . import rosbag2
from .canlog import LOCKSTEP, cycle_starts, media_type, read_can_log, run_times
from .events import read_events_from
from .layout import (
    CONFIG_FILENAME,
    EVENTS_FILENAME,
    MCAP_FILENAME,
    RECORDING_FILENAME,
    SUMMARY_FILENAME,
    is_run_dir,
)
from .rosmsgs import (
    CAN_FRAME_TYPE,
    CDR,
    DIAGNOSTIC_ARRAY_TYPE,
    EVENT_TYPE,
    JOINT_STATE_TYPE,
    NS_PER_S,
    ROS2MSG,
    SAMPLE_TYPE,
    SUMMARY_TYPE,
    RosMessages,
)
from .samples import COLUMNS, LogReadError, read_samples
from .samples import FILENAME as SAMPLES_FILENAME

JOINT_STATES_TOPIC = "/joint_states"
SAMPLE_TOPIC = "/vfc/sample"
EVENTS_TOPIC = "/vfc/events"
CAN_TOPIC = "/can/frames"
SUMMARY_TOPIC = "/vfc/summary"
DIAGNOSTICS_TOPIC = "/diagnostics"
COMPLETED = "completed"  # the outcome whose drives are OK
METADATA_NAME = "vfc-hil"
# What is attached, when the run directory has it, with its media type.
ATTACHMENTS = {
    CONFIG_FILENAME: "application/yaml",
    SUMMARY_FILENAME: "application/json",
    RECORDING_FILENAME: "application/json",
    EVENTS_FILENAME: "application/jsonl",  # JSON Lines
}
TMP_SUFFIX = ".tmp"
# Where /vfc/events came from, said in the metadata (vfc_hil.rundir.events.read_events_from).
EVENTS_SOURCES = {
    EVENTS_FILENAME: "events.jsonl: every event the run said",
    RECORDING_FILENAME: "recording.json: the events the recording heard",
    SUMMARY_FILENAME: "summary.json: only the start and the end it implies (no events.jsonl)",
}
INTEGER_COLUMNS = frozenset({"cycle"})


class ExportError(UsageError):
    """The run directory cannot be exported, or the file not written; one line for the user."""


def sample_rows(samples: Mapping[str, npt.NDArray[Any]]) -> Iterator[dict[str, Any]]:
    """/vfc/sample's objects, one per row of `samples` (samples.csv's columns, or a telemetry
    batch's): the columns in order, `cycle` an integer."""
    # .tolist(): Python floats, whose repr (json's) reads back to the same double.
    columns = [samples[name].tolist() for name in COLUMNS]
    for values in zip(*columns, strict=True):
        row = dict(zip(COLUMNS, values, strict=True))
        for name in INTEGER_COLUMNS:
            row[name] = int(row[name])
        yield row


def joint_state(ros: RosMessages, ns: int, row: Mapping[str, Any]) -> bytes:
    """/joint_states' message of one /vfc/sample object, stamped `ns`."""
    return ros.joint_state(
        ns, [row["q1"], row["q2"]], [row["qd1"], row["qd2"]], [row["tau1"], row["tau2"]]
    )


def time_ns(t: float) -> int:
    """A sample time in seconds as the file's nanoseconds (see the module's docstring)."""
    return round(t * NS_PER_S)


def event_ns(
    ev: Mapping[str, Any],
    cycles: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64],
    period_s: float | None,
) -> int | None:
    """An event's own time in the file (see the module's docstring), None for one without any;
    `cycles` and `t` samples.csv's columns, ascending."""
    own = ev.get("t")
    if own is not None:
        return max(0, time_ns(own))
    cycle = ev.get("cycle")
    if not isinstance(cycle, int):
        return None
    i = int(np.searchsorted(cycles, cycle, side="right")) - 1
    if i < 0:
        return None
    if cycles[i] == cycle:
        return time_ns(float(t[i]))
    if period_s is None:
        return None
    return time_ns(float(t[i]) + (cycle - int(cycles[i])) * period_s)


def event_times(
    events: Sequence[Mapping[str, Any]],
    cycles: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64],
    period_s: float | None,
) -> list[int]:
    """Each event's time in the file: its own, else the next event's that has one (start-up's
    before the first cycle, a remote stop's request at the stop it asked for: late, never
    before it happened), else the last sample's."""
    later = time_ns(float(t[-1])) if t.size else 0
    times: list[int] = []
    for ev in reversed(events):
        own = event_ns(ev, cycles, t, period_s)
        later = later if own is None else own
        times.append(later)
    return times[::-1]


def json_bytes(obj: Any) -> bytes:
    """Compact JSON: a summary's document in /vfc/summary, a JSON channel's message live."""
    return json.dumps(obj, separators=(",", ":")).encode("utf-8")


def _read_document(run_dir: Path) -> tuple[str, dict[str, Any]] | None:
    """summary.json, else recording.json: the run's outcome, as (file name, content)."""
    for name in (SUMMARY_FILENAME, RECORDING_FILENAME):
        path = run_dir / name
        if not path.is_file():
            continue
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ExportError(f"{path}: unreadable: {exc}") from None
        if isinstance(doc, dict):
            return name, doc
    return None


class RosWriter:
    """An MCAP writer by rosbag2's convention (vfc_hil.rundir.rosbag2): one schema per type, one
    channel per topic, each message counted for the bag's metadata."""

    def __init__(self, stream: Any, ros: RosMessages) -> None:
        self.ros = ros
        self.writer = Writer(stream)  # the metadata and attachments go straight to it
        self.writer.start(profile=rosbag2.PROFILE)
        self.schemas: dict[str, int] = {}
        self.topics: dict[int, tuple[str, str]] = {}  # channel -> (topic, type)
        self.counts: dict[int, int] = {}
        self.first_ns: int | None = None
        self.last_ns: int | None = None

    def channel(self, topic: str, typename: str) -> int:
        if typename not in self.schemas:
            definition = self.ros.msgdef(typename)
            self.schemas[typename] = self.writer.register_schema(typename, ROS2MSG, definition)
        metadata = rosbag2.channel_metadata(self.ros.type_hash(typename))
        channel = self.writer.register_channel(topic, CDR, self.schemas[typename], metadata)
        self.topics[channel] = (topic, typename)
        self.counts[channel] = 0
        return channel

    def add(self, channel: int, ns: int, data: bytes, sequence: int = 0) -> None:
        """One message, its log and publish time `ns`."""
        self.writer.add_message(channel, log_time=ns, publish_time=ns, data=data, sequence=sequence)
        self.counts[channel] += 1
        self.first_ns = ns if self.first_ns is None else min(self.first_ns, ns)
        self.last_ns = ns if self.last_ns is None else max(self.last_ns, ns)

    def finish(self, file_name: str, custom: Mapping[str, str]) -> rosbag2.BagInfo:
        """The file ended with rosbag2's metadata record (the file named `file_name`, `custom`
        its custom data); what that record says."""
        topics = tuple(
            rosbag2.Topic(topic, typename, self.ros.type_hash(typename), self.counts[channel])
            for channel, (topic, typename) in self.topics.items()
        )
        info = rosbag2.BagInfo(file_name, topics, self.first_ns, self.last_ns, custom)
        record = {rosbag2.RECORD_KEY: rosbag2.serialized_metadata(info)}
        self.writer.add_metadata(rosbag2.RECORD_NAME, record)
        self.writer.finish()  # type: ignore[no-untyped-call]  # mcap 1.6 leaves it unannotated
        return info


def write_mcap(
    stream: Any, run_dir: Path, samples: dict[str, npt.NDArray[np.float64]], file_name: str
) -> rosbag2.BagInfo:
    """The run directory as an MCAP file named `file_name` into `stream`; what a bag's
    metadata.yaml says of it."""
    ros = RosMessages()
    doc = _read_document(run_dir)
    w = RosWriter(stream, ros)
    js = w.channel(JOINT_STATES_TOPIC, JOINT_STATE_TYPE)
    sample_ch = w.channel(SAMPLE_TOPIC, SAMPLE_TYPE)
    end_ns = 0
    for row in sample_rows(samples):
        ns = time_ns(row["t"])
        end_ns = ns
        seq = row["cycle"]
        w.add(js, ns, joint_state(ros, ns, row), seq)
        w.add(sample_ch, ns, ros.sample(row), seq)
    events_source, events = read_events_from(run_dir)
    if events:
        ev_ch = w.channel(EVENTS_TOPIC, EVENT_TYPE)
        period = None if doc is None else doc[1].get("period_s")
        period = float(period) if isinstance(period, (int, float)) and period > 0 else None
        times = event_times(events, samples["cycle"], samples["t"], period)
        for i, (ev, ns) in enumerate(zip(events, times, strict=True)):
            w.add(ev_ch, ns, ros.event(ev), i)
    if doc is not None:
        source, content = doc
        outcome = str(content.get("outcome"))
        summary_ch = w.channel(SUMMARY_TOPIC, SUMMARY_TYPE)
        summary = ros.summary(outcome, content.get("stop_reason"), source,
                              json_bytes(content).decode("utf-8"))  # fmt: skip
        w.add(summary_ch, end_ns, summary)
        drives = content.get("drives")
        if isinstance(drives, dict) and drives:
            diag = w.channel(DIAGNOSTICS_TOPIC, DIAGNOSTIC_ARRAY_TYPE)
            w.add(diag, end_ns, ros.diagnostics(end_ns, drives, ok=outcome == COMPLETED))
    metadata = {"time_base": "run-relative: t = 0 s at the Unix epoch"}
    metadata["can_frames"], can_path = _write_can(w, run_dir, doc, samples, end_ns)
    if doc is not None:
        content = doc[1]
        metadata.update({k: str(content[k]) for k in ("command", "mode", "controller")
                         if k in content})  # fmt: skip
    metadata["events_source"] = "none" if events_source is None else EVENTS_SOURCES[events_source]
    w.writer.add_metadata(METADATA_NAME, metadata)
    for name, kind in ATTACHMENTS.items():
        path = run_dir / name
        if path.is_file():
            created = path.stat().st_mtime_ns
            w.writer.add_attachment(
                create_time=created,
                log_time=end_ns,
                name=name,
                media_type=kind,
                data=path.read_bytes(),
            )
    if can_path is not None:
        w.writer.add_attachment(
            create_time=can_path.stat().st_mtime_ns,
            log_time=end_ns,
            name=can_path.name,
            media_type=media_type(can_path),
            data=can_path.read_bytes(),
        )
    return w.finish(file_name, {f"{METADATA_NAME}.{k}": v for k, v in metadata.items()})


def _frame_context(run_dir: Path, content: Mapping[str, Any]) -> tuple[str | None, FrameContext]:
    """The run's protocol and what its configuration says of its drives (config.yaml); without
    a configuration that loads, the protocol its summary names and nothing more."""
    try:
        cfg = load_config(run_dir / CONFIG_FILENAME)
    except (ConfigError, OSError):
        drives = content.get("drives")
        first = next(iter(drives.values()), None) if isinstance(drives, dict) else None
        protocol = first.get("protocol") if isinstance(first, dict) else None
        return (protocol if isinstance(protocol, str) else None), FrameContext()
    return cfg.drives.protocol, FrameContext.from_config(cfg)


def _no_can_log(doc: tuple[str, dict[str, Any]] | None) -> str:
    """Why a run directory has no CAN log, for the metadata."""
    if doc is not None and doc[0] == RECORDING_FILENAME:
        return "none: a recording hears no CAN (Zenoh carries the samples, not the frames)"
    command = None if doc is None else doc[1].get("command")
    if command == "simulate":
        return "none: simulate has no CAN bus"
    if command == "run":
        return "none: the run had no --can-log"
    return "none: no CAN log named (summary.json's can_log)"


def _write_can(
    w: RosWriter,
    run_dir: Path,
    doc: tuple[str, dict[str, Any]] | None,
    samples: dict[str, npt.NDArray[np.float64]],
    end_ns: int,
) -> tuple[str, Path | None]:
    """/can/frames from the run's CAN log; what the metadata says of it, and the log to attach."""
    content = {} if doc is None else doc[1]
    named = content.get("can_log")
    if not isinstance(named, str) or not named:
        return _no_can_log(doc), None
    path = Path(named) if Path(named).is_absolute() else run_dir / named
    if not path.is_file():
        return f"none: the CAN log {named} (summary.json's can_log) is missing", None
    protocol, ctx = _frame_context(run_dir, content)
    log = read_can_log(path)
    frames = log.frames
    described = [describe_frame(protocol or "", ctx, msg) for msg in frames]
    starts = cycle_starts(protocol or "", ctx, described)
    cycles, t = samples["cycle"], samples["t"]
    t0 = float(t[0]) if t.size and cycles[0] == 0 else 0.0
    period = content.get("period_s")
    times = run_times(
        [msg.timestamp for msg in frames],
        starts,
        lockstep=content.get("mode") == LOCKSTEP,
        period_s=float(period) if isinstance(period, (int, float)) else 0.0,
        t0=t0,
    )
    if frames:
        channel = w.channel(CAN_TOPIC, CAN_FRAME_TYPE)
        for i, (msg, d, ft) in enumerate(zip(frames, described, times, strict=True)):
            message = {
                "t": ft,
                "timestamp": msg.timestamp,
                "arbitration_id": msg.arbitration_id,
                "is_extended_id": msg.is_extended_id,
                "dlc": msg.dlc,
                "data": bytes(msg.data),
                "is_error_frame": msg.is_error_frame,
                "is_remote_frame": msg.is_remote_frame,
                **d,
            }
            w.add(channel, max(0, time_ns(ft)), w.ros.can_frame(message), i)
    note = f"{len(frames)} frames of {named} ({protocol or 'protocol unknown'})"
    if log.error is not None:
        note += f"; the log is read up to there: {log.error}"
    if frames and not starts:
        note += "; no cycle start in it: times from its first frame"
    return note, path


def parent_problem(out: Path) -> str | None:
    """Why nothing can be made at `out` (its directory missing, or not ours to write), or None."""
    parent = out.absolute().parent
    if not parent.is_dir():
        return f"cannot write {out}: no directory {parent}"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot write {out}: permission denied"
    return None


def check_out(out: Path, force: bool, example: str = MCAP_FILENAME) -> str | None:
    """Why `out` cannot be written, or None; creates nothing. `example`: the file name a
    directory given as `out` is told to take."""
    if out.is_dir():  # before --force's advice: it would not help
        return f"{out} is a directory: give the file to write, e.g. {out / example}"
    if out.exists() and not force:
        return f"{out} exists: --force overwrites it"
    return parent_problem(out)


def check_run_dir(run_dir: Path) -> None:
    """ExportError unless `run_dir` is a run directory of ours."""
    if not run_dir.is_dir() or not is_run_dir(run_dir):
        raise ExportError(
            f"{run_dir}: not a vfc-hil run directory (no summary.json, recording.json or "
            "samples.csv of ours)"
        )


def read_run_samples(run_dir: Path) -> dict[str, npt.NDArray[np.float64]]:
    """The run's samples.csv; ExportError when it cannot be read."""
    try:
        return read_samples(run_dir / SAMPLES_FILENAME)
    except LogReadError as exc:
        raise ExportError(str(exc)) from None


def export_mcap(run_dir: Path, out: Path | None = None, *, force: bool = False) -> Path:
    """Write the run directory `run_dir` as one MCAP file `out` (default run_dir/run.mcap).

    Written to `out`.tmp and renamed, so that `out` is whole or absent: a failure leaves
    nothing. Raises ExportError for a directory that is not a run, or an `out` refused.
    """
    run_dir = Path(run_dir)
    out = run_dir / MCAP_FILENAME if out is None else Path(out)
    check_run_dir(run_dir)
    problem = check_out(out, force)
    if problem is not None:
        raise ExportError(problem)
    samples = read_run_samples(run_dir)
    tmp = out.with_name(out.name + TMP_SUFFIX)
    try:
        with tmp.open("wb") as f:
            write_mcap(f, run_dir, samples, out.name)
        tmp.replace(out)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise ExportError(f"cannot write {out}: {exc.strerror or exc}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return out
