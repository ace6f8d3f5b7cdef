"""One MCAP file from a run directory, for the tools of the field (Foxglove, Lichtblick, rosbag2).

The joint states and the drives' states are ROS 2 messages in CDR (`sensor_msgs/msg/JointState`,
`diagnostic_msgs/msg/DiagnosticArray`), their definitions and serialisation rosbags' (the
humble type store: both messages are the same in every ROS 2 distribution since); the full
sample and the run's outcome are JSON under JSON Schemas of our own, which Foxglove reads.

Times: every message's log and publish time, and a JointState's header.stamp, is the sample's
SYNC time t in nanoseconds, round(t * 1e9), counted from the run's start at 0 (the Unix epoch):
run-relative, like samples.csv, so that the file is the same for the same run. The messages at
the end (outcome, diagnostics) carry the last sample's time. An event (/vfc/events) is at its
own t; one without a t but with a cycle (a miss the loop tolerated, whose cycle has no sample)
at its cycle's sample, or the last sample before it plus the cycles between at the run's period
(summary.json's period_s); any other (start-up, a remote stop's request, an event of a
recording whose cycle it has no sample of) at the last sample's time, the run's end: shown too
late rather than before it happened. Its sequence number is its place among the run's events,
which keeps their order.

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
from rosbags.typesys import Stores, get_typestore

from ..config import ConfigError, load_config
from ..drives.framedesc import FrameContext, describe_frame
from ..errors import UsageError
from ..telemetry.schema import EVENT_KINDS, EVENT_SCHEMA, encode_json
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
from .samples import COLUMNS, LogReadError, read_samples
from .samples import FILENAME as SAMPLES_FILENAME

TYPESTORE = Stores.ROS2_HUMBLE
NS_PER_S = 1_000_000_000

JOINT_STATES_TOPIC = "/joint_states"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
JOINT_NAMES = ("joint1", "joint2")
SAMPLE_TOPIC = "/vfc/sample"
SAMPLE_SCHEMA = "vfc_hil.Sample"
EVENTS_TOPIC = "/vfc/events"
EVENT_SCHEMA_NAME = "vfc_hil.Event"
CAN_TOPIC = "/can/frames"
CAN_SCHEMA = "vfc_hil.CanFrame"
SUMMARY_TOPIC = "/vfc/summary"
SUMMARY_SCHEMA = "vfc_hil.Summary"
DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
DIAGNOSTIC_STATUS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
KEY_VALUE_TYPE = "diagnostic_msgs/msg/KeyValue"
TIME_TYPE = "builtin_interfaces/msg/Time"
HEADER_TYPE = "std_msgs/msg/Header"
FRAME_ID = ""  # joint space: no tf frame
DRIVE_NAME = "drive {node}"
LEVEL_OK = 0  # diagnostic_msgs/DiagnosticStatus.OK
LEVEL_ERROR = 2  # diagnostic_msgs/DiagnosticStatus.ERROR
COMPLETED = "completed"  # the outcome whose drives are OK
SUMMARY_DRIVE_KEYS = ("protocol", "word", "answered_stop")  # of summary.json's drives
ROS2MSG, CDR, JSONSCHEMA, JSON = "ros2msg", "cdr", "jsonschema", "json"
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

# samples.csv's columns: (unit, what), for the sample schema's descriptions.
COLUMN_DOC: dict[str, tuple[str, str]] = {
    "t": ("s", "the SYNC's time, from the run's start (nominal in lockstep and offline)"),
    "cycle": ("1", "the control cycle's number, from 0"),
    "q1": ("rad", "joint 1's angle"),
    "q2": ("rad", "joint 2's angle"),
    "qd1": ("rad/s", "joint 1's Euler velocity estimate"),
    "qd2": ("rad/s", "joint 2's Euler velocity estimate"),
    "x1": ("m", "the tip's x1"),
    "x2": ("m", "the tip's x2"),
    "xd1": ("m/s", "the tip's velocity, x1"),
    "xd2": ("m/s", "the tip's velocity, x2"),
    "v1": ("m/s", "the velocity field v(x), x1"),
    "v2": ("m/s", "the velocity field v(x), x2"),
    "e_c": ("m", "the signed contouring error, positive inside the contour"),
    "speed": ("m/s", "the tip's speed"),
    "tau1": ("N m", "joint 1's commanded torque, as the drive received it"),
    "tau2": ("N m", "joint 2's commanded torque, as the drive received it"),
}
INTEGER_COLUMNS = frozenset({"cycle"})


class ExportError(UsageError):
    """The run directory cannot be exported, or the file not written; one line for the user."""


def sample_schema() -> dict[str, Any]:
    """The JSON Schema of /vfc/sample: one property per samples.csv column, with its unit."""
    props = {
        name: {
            "type": "integer" if name in INTEGER_COLUMNS else "number",
            "description": f"{COLUMN_DOC[name][1]} [{COLUMN_DOC[name][0]}]",
        }
        for name in COLUMNS
    }
    return {
        "title": SAMPLE_SCHEMA,
        "description": "One control cycle's sample, a row of samples.csv (SI units)",
        "type": "object",
        "properties": props,
        "required": list(COLUMNS),
    }


def summary_schema() -> dict[str, Any]:
    """The JSON Schema of /vfc/summary: the outcome, and the document it came from in full."""
    return {
        "title": SUMMARY_SCHEMA,
        "description": "How the run ended, at its end: outcome and stop reason, and the whole "
        "summary.json (vfc-hil/summary/1) or, for a recording, recording.json",
        "type": "object",
        "properties": {
            "outcome": {"type": "string", "description": "completed, stopped, interrupted, ..."},
            "stop_reason": {"type": ["string", "null"], "description": "why it stopped"},
            "source": {"type": "string", "description": "the file the summary is"},
            "summary": {"type": "object", "description": "that file's content"},
        },
        "required": ["outcome", "stop_reason", "source", "summary"],
    }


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


def event_schema() -> dict[str, Any]:
    """The JSON Schema of /vfc/events: a vfc-hil/event/1 object as the service published it."""
    return {
        "title": EVENT_SCHEMA_NAME,
        "description": "What the service said, when (vfc-hil/event/1, docs/telemetry.md)",
        "type": "object",
        "properties": {
            "schema": {"const": EVENT_SCHEMA},
            "kind": {"enum": list(EVENT_KINDS), "description": "a change of state, a fault, "
                     "or a stop (requested or happened)"},
            "t": {"type": ["number", "null"], "description": "time in the run, if known [s]"},
            "cycle": {"type": ["integer", "null"], "description": "cycle, when it applies"},
            "message": {"type": "string", "description": "one line for a person"},
            "seq": {"type": "integer", "minimum": 0,
                    "description": "the event's number in the run, in the order said"},
        },
        "required": ["schema", "kind", "t", "cycle", "message"],
    }  # fmt: skip


def can_frame_schema() -> dict[str, Any]:
    """The JSON Schema of /can/frames: a frame as the log has it, and what it means."""
    return {
        "title": CAN_SCHEMA,
        "description": "One CAN frame of the run's log (vfc-hil run --can-log), decoded in the "
        "run's drive protocol",
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "time on the run's clock, negative before "
                  "the first cycle [s]"},
            "timestamp": {"type": "number", "description": "the log's own timestamp [s]"},
            "arbitration_id": {"type": "integer", "description": "the CAN identifier"},
            "is_extended_id": {"type": "boolean", "description": "a 29-bit identifier"},
            "dlc": {"type": "integer", "description": "data length code"},
            "data": {"type": "string", "description": "the data bytes, hex"},
            "is_error_frame": {"type": "boolean", "description": "an error frame"},
            "is_remote_frame": {"type": "boolean", "description": "a remote frame (RTR)"},
            "kind": {"type": "string", "description": "SYNC, RPDO1, TPDO1, Set_Input_Torque, "
                     "reply, ..., unknown, malformed"},
            "node": {"type": ["integer", "null"], "description": "the drive it is from or for"},
            "meaning": {"type": "string", "description": "one line for a person"},
            "values": {"type": "object", "description": "the decoded fields, by name and unit"},
        },
        "required": ["t", "timestamp", "arbitration_id", "is_extended_id", "dlc", "data",
                     "is_error_frame", "is_remote_frame", "kind", "node", "meaning", "values"],
    }  # fmt: skip


def time_ns(t: float) -> int:
    """A sample time in seconds as the file's nanoseconds (see the module's docstring)."""
    return round(t * NS_PER_S)


def event_ns(
    ev: Mapping[str, Any],
    cycles: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64],
    period_s: float | None,
) -> int:
    """An event's time in the file (see the module's docstring); `cycles` and `t` samples.csv's
    columns, ascending."""
    own = ev.get("t")
    if own is not None:
        return max(0, time_ns(own))
    end = time_ns(float(t[-1])) if t.size else 0
    cycle = ev.get("cycle")
    if not isinstance(cycle, int):
        return end
    i = int(np.searchsorted(cycles, cycle, side="right")) - 1
    if i < 0:
        return end
    if cycles[i] == cycle:
        return time_ns(float(t[i]))
    if period_s is None:
        return end
    return time_ns(float(t[i]) + (cycle - int(cycles[i])) * period_s)


def json_bytes(obj: Any) -> bytes:
    """Compact JSON, as every JSON channel carries it (here and live, vfc_hil.view.foxglove)."""
    return json.dumps(obj, separators=(",", ":")).encode("utf-8")


def _text(value: Any) -> str:
    """A diagnostic value: a string as it is, anything else as JSON (null, true, 592)."""
    return value if isinstance(value, str) else json.dumps(value)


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


class RosMessages:
    """The ROS 2 messages we write, built and serialised with the rosbags type store; the file's
    and the live bridge's (vfc_hil.view.foxglove), so that both carry the same bytes."""

    def __init__(self) -> None:
        self.store = get_typestore(TYPESTORE)
        self.types = self.store.types

    def msgdef(self, typename: str) -> bytes:
        return self.store.generate_msgdef(typename, ros_version=2)[0].encode("utf-8")

    def header(self, ns: int) -> Any:
        sec, nanosec = divmod(ns, NS_PER_S)
        stamp = self.types[TIME_TYPE](sec=sec, nanosec=nanosec)
        return self.types[HEADER_TYPE](stamp=stamp, frame_id=FRAME_ID)

    def cdr(self, msg: Any, typename: str) -> bytes:
        return bytes(self.store.serialize_cdr(msg, typename))

    def joint_state(self, ns: int, q: list[float], qd: list[float], tau: list[float]) -> bytes:
        msg = self.types[JOINT_STATE_TYPE](
            header=self.header(ns),
            name=list(JOINT_NAMES),
            position=np.array(q, dtype=np.float64),
            velocity=np.array(qd, dtype=np.float64),
            effort=np.array(tau, dtype=np.float64),
        )
        return self.cdr(msg, JOINT_STATE_TYPE)

    def diagnostics(
        self,
        ns: int,
        drives: Mapping[str, Any],
        ok: bool,
        keys: Sequence[str] = SUMMARY_DRIVE_KEYS,
    ) -> bytes:
        """A status `drive N` per drive (node -> its dict), its message the state's name and its
        values those of `keys`, OK or ERROR for all."""
        kv = self.types[KEY_VALUE_TYPE]
        status = [
            self.types[DIAGNOSTIC_STATUS_TYPE](
                level=np.uint8(LEVEL_OK if ok else LEVEL_ERROR),
                name=DRIVE_NAME.format(node=node),
                message=str(d.get("state") or "unknown"),
                hardware_id=str(node),
                values=[kv(key=key, value=_text(d.get(key))) for key in keys],
            )
            for node, d in drives.items()
            if isinstance(d, dict)
        ]
        msg = self.types[DIAGNOSTIC_ARRAY_TYPE](header=self.header(ns), status=status)
        return self.cdr(msg, DIAGNOSTIC_ARRAY_TYPE)


def _write(stream: Any, run_dir: Path, samples: dict[str, npt.NDArray[np.float64]]) -> None:
    ros = RosMessages()
    doc = _read_document(run_dir)
    w = Writer(stream)
    w.start()
    js_schema = w.register_schema(JOINT_STATE_TYPE, ROS2MSG, ros.msgdef(JOINT_STATE_TYPE))
    js = w.register_channel(JOINT_STATES_TOPIC, CDR, js_schema)
    sample_id = w.register_schema(SAMPLE_SCHEMA, JSONSCHEMA, json_bytes(sample_schema()))
    sample_ch = w.register_channel(SAMPLE_TOPIC, JSON, sample_id)
    end_ns = 0
    for row in sample_rows(samples):
        ns = time_ns(row["t"])
        end_ns = ns
        seq = row["cycle"]
        data = joint_state(ros, ns, row)
        w.add_message(js, log_time=ns, publish_time=ns, data=data, sequence=seq)
        w.add_message(sample_ch, log_time=ns, publish_time=ns, data=json_bytes(row), sequence=seq)
    events_source, events = read_events_from(run_dir)
    if events:
        ev_schema = w.register_schema(EVENT_SCHEMA_NAME, JSONSCHEMA, json_bytes(event_schema()))
        ev_ch = w.register_channel(EVENTS_TOPIC, JSON, ev_schema)
        period = None if doc is None else doc[1].get("period_s")
        period = float(period) if isinstance(period, (int, float)) and period > 0 else None
        for i, ev in enumerate(events):
            ns = event_ns(ev, samples["cycle"], samples["t"], period)
            w.add_message(ev_ch, log_time=ns, publish_time=ns, data=json_bytes(ev), sequence=i)
    if doc is not None:
        source, content = doc
        outcome = str(content.get("outcome"))
        summary_id = w.register_schema(SUMMARY_SCHEMA, JSONSCHEMA, json_bytes(summary_schema()))
        summary_ch = w.register_channel(SUMMARY_TOPIC, JSON, summary_id)
        message = {
            "outcome": outcome,
            "stop_reason": content.get("stop_reason"),
            "source": source,
            "summary": content,
        }
        w.add_message(summary_ch, log_time=end_ns, publish_time=end_ns, data=json_bytes(message))
        drives = content.get("drives")
        if isinstance(drives, dict) and drives:
            diag_schema = w.register_schema(
                DIAGNOSTIC_ARRAY_TYPE, ROS2MSG, ros.msgdef(DIAGNOSTIC_ARRAY_TYPE)
            )
            diag = w.register_channel(DIAGNOSTICS_TOPIC, CDR, diag_schema)
            data = ros.diagnostics(end_ns, drives, ok=outcome == COMPLETED)
            w.add_message(diag, log_time=end_ns, publish_time=end_ns, data=data)
    metadata = {"time_base": "run-relative: t = 0 s at the Unix epoch"}
    metadata["can_frames"], can_path = _write_can(w, run_dir, doc, samples, end_ns)
    if doc is not None:
        content = doc[1]
        metadata.update({k: str(content[k]) for k in ("command", "mode", "controller")
                         if k in content})  # fmt: skip
    metadata["events_source"] = "none" if events_source is None else EVENTS_SOURCES[events_source]
    w.add_metadata(METADATA_NAME, metadata)
    for name, kind in ATTACHMENTS.items():
        path = run_dir / name
        if path.is_file():
            created = path.stat().st_mtime_ns
            w.add_attachment(
                create_time=created,
                log_time=end_ns,
                name=name,
                media_type=kind,
                data=path.read_bytes(),
            )
    if can_path is not None:
        w.add_attachment(
            create_time=can_path.stat().st_mtime_ns,
            log_time=end_ns,
            name=can_path.name,
            media_type=media_type(can_path),
            data=can_path.read_bytes(),
        )
    w.finish()  # type: ignore[no-untyped-call]  # mcap 1.6 leaves it unannotated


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
    w: Writer,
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
        schema = w.register_schema(CAN_SCHEMA, JSONSCHEMA, json_bytes(can_frame_schema()))
        channel = w.register_channel(CAN_TOPIC, JSON, schema)
        for i, (msg, d, ft) in enumerate(zip(frames, described, times, strict=True)):
            message = {
                "t": ft,
                "timestamp": msg.timestamp,
                "arbitration_id": msg.arbitration_id,
                "is_extended_id": msg.is_extended_id,
                "dlc": msg.dlc,
                "data": bytes(msg.data).hex(),
                "is_error_frame": msg.is_error_frame,
                "is_remote_frame": msg.is_remote_frame,
                **d,
            }
            ns = max(0, time_ns(ft))
            # encode_json: a NaN an ODrive sends for a missing estimate becomes null.
            w.add_message(channel, log_time=ns, publish_time=ns, data=encode_json(message),
                          sequence=i)  # fmt: skip
    note = f"{len(frames)} frames of {named} ({protocol or 'protocol unknown'})"
    if log.error is not None:
        note += f"; the log is read up to there: {log.error}"
    if frames and not starts:
        note += "; no cycle start in it: times from its first frame"
    return note, path


def check_out(out: Path, force: bool) -> str | None:
    """Why `out` cannot be written, or None; creates nothing."""
    if out.is_dir():  # before --force's advice: it would not help
        return f"{out} is a directory: give the file to write, e.g. {out / MCAP_FILENAME}"
    if out.exists() and not force:
        return f"{out} exists: --force overwrites it"
    parent = out.absolute().parent
    if not parent.is_dir():
        return f"cannot write {out}: no directory {parent}"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot write {out}: permission denied"
    return None


def export_mcap(run_dir: Path, out: Path | None = None, *, force: bool = False) -> Path:
    """Write the run directory `run_dir` as one MCAP file `out` (default run_dir/run.mcap).

    Written to `out`.tmp and renamed, so that `out` is whole or absent: a failure leaves
    nothing. Raises ExportError for a directory that is not a run, or an `out` refused.
    """
    run_dir = Path(run_dir)
    out = run_dir / MCAP_FILENAME if out is None else Path(out)
    if not run_dir.is_dir() or not is_run_dir(run_dir):
        raise ExportError(
            f"{run_dir}: not a vfc-hil run directory (no summary.json, recording.json or "
            "samples.csv of ours)"
        )
    problem = check_out(out, force)
    if problem is not None:
        raise ExportError(problem)
    try:
        samples = read_samples(run_dir / SAMPLES_FILENAME)
    except LogReadError as exc:
        raise ExportError(str(exc)) from None
    tmp = out.with_name(out.name + TMP_SUFFIX)
    try:
        with tmp.open("wb") as f:
            _write(f, run_dir, samples)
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
