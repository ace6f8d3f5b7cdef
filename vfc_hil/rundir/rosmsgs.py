"""The ROS 2 messages of a run's recordings, built and serialised (CDR) with rosbags' type store.

Every channel of the MCAP file is a ROS 2 message, so that rosbag2 and rosbags read the whole
file (both refuse a channel of another encoding): `sensor_msgs/msg/JointState` and
`diagnostic_msgs/msg/DiagnosticArray` (rosbags' humble type store: both are the same in every
ROS 2 distribution since), and the project's own types, package `vfc_hil_msgs` (its
definitions in vfc_hil_msgs/msg/, beside this module: a ROS 2 interface package that a
workspace can build, for `ros2 bag play`), with fields named as the JSON objects of the
telemetry, so that a Foxglove layout's message paths (`/vfc/sample.e_c`) read both.

A schema's definition is written as rosbag2 writes it (docs/message_definition_encoding.md of
ros2/rosbag2): the type's own definition first, then each type it uses, depth first in the
sorted order of the names its fields give them, each after a line of 80 `=` and a line
`MSG: <name>`; the standard types' own definitions are rosbags' (without the comments of their
.msg files, which rosbag2 copies and readers ignore), ours the files as they are.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

TYPESTORE = Stores.ROS2_HUMBLE
NS_PER_S = 1_000_000_000

ROS2MSG, CDR = "ros2msg", "cdr"  # a schema's and a channel's encoding, rosbag2's
PACKAGE = "vfc_hil_msgs"  # our ROS 2 interface package (vfc_hil_msgs/ beside this module)
MSG_DIR = "msg"
SAMPLE_TYPE = f"{PACKAGE}/msg/Sample"
EVENT_TYPE = f"{PACKAGE}/msg/Event"
CAN_FRAME_TYPE = f"{PACKAGE}/msg/CanFrame"
SUMMARY_TYPE = f"{PACKAGE}/msg/Summary"
OWN_TYPES = (SAMPLE_TYPE, EVENT_TYPE, CAN_FRAME_TYPE, SUMMARY_TYPE)  # CMakeLists.txt's order

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
DIAGNOSTIC_STATUS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
KEY_VALUE_TYPE = "diagnostic_msgs/msg/KeyValue"
TIME_TYPE = "builtin_interfaces/msg/Time"
HEADER_TYPE = "std_msgs/msg/Header"

JOINT_NAMES = ("joint1", "joint2")
FRAME_ID = ""  # joint space: no tf frame
DRIVE_NAME = "drive {node}"
LEVEL_OK = 0  # diagnostic_msgs/DiagnosticStatus.OK
LEVEL_ERROR = 2  # diagnostic_msgs/DiagnosticStatus.ERROR
SUMMARY_DRIVE_KEYS = ("protocol", "word", "answered_stop")  # of summary.json's drives
NO_TIME = float("nan")  # Event.t of an event without a time of its own (Event.msg)
NO_NUMBER = -1  # Event.cycle, Event.seq, CanFrame.node when there is none (their .msg files)

# rosbag2's delimiter before each type a definition uses (LocalMessageDefinitionSource).
DELIMITER = "=" * 80 + "\n"
MSG_HEADER = "MSG: {name}\n"
# rosbag2's reading of a .msg's field types (MSG_FIELD_TYPE_REGEX), and of a type's name.
FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
TYPE_NAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                        "uint16", "int32", "uint32", "int64", "uint64", "string"})  # fmt: skip


def own_definition(typename: str) -> str:
    """One of our types' .msg file, as it is (a name of OWN_TYPES)."""
    name = typename.rsplit("/", 1)[-1]
    path = resources.files(__package__).joinpath(PACKAGE, MSG_DIR, f"{name}.msg")
    return path.read_text(encoding="utf-8")


def _full_name(name: str) -> str:
    """A type as a field names it (`std_msgs/Header`) as the type store does (`.../msg/...`)."""
    match = TYPE_NAME.match(name)
    if match is None:
        raise ValueError(f"not a ROS 2 message type: {name}")
    return f"{match[1]}/msg/{match[2]}"


def _uses(text: str, package: str) -> list[str]:
    """The types a .msg's fields use, by the names rosbag2 gives them, sorted as its set."""
    found = set()
    for match in FIELD_TYPE.finditer(text):
        name = match[1]
        if name not in PRIMITIVES:
            found.add(name if "/" in name else f"{package}/{name}")
    return sorted(found)


def text_as_rosbag2_writes(root: str, own_text: Callable[[str], str]) -> str:
    """The definition of `root` with every type it uses (see the module's docstring);
    `own_text(name)` gives one type's own definition, `name` as the type store spells it."""
    seen: set[str] = set()

    def append(name: str) -> str:
        text = own_text(_full_name(name))
        for used in _uses(text, name.split("/", 1)[0]):
            if used not in seen:
                seen.add(used)
                text += "\n" + DELIMITER + MSG_HEADER.format(name=used) + append(used)
        return text

    return append(root)


def _text(value: Any) -> str:
    """A value as a KeyValue's text: a string as it is, anything else as JSON (null, true, 592)."""
    return value if isinstance(value, str) else json.dumps(value)


def _or_none(value: Any) -> int:
    return NO_NUMBER if value is None else int(value)


class RosMessages:
    """The ROS 2 messages we write, and their definitions and type hashes: the file's and the
    live bridge's (vfc_hil.view.foxglove), so that both carry the same bytes."""

    def __init__(self) -> None:
        self.store = _store()
        self.types = self.store.types

    def _own_text(self, typename: str) -> str:
        if typename in OWN_TYPES:
            return own_definition(typename)
        full = str(self.store.generate_msgdef(typename, ros_version=2)[0])
        return full.split(DELIMITER, 1)[0]  # the type's own part, before what it uses

    def msgdef(self, typename: str) -> bytes:
        """The type's definition for a schema, as rosbag2 writes it (UTF-8)."""
        return text_as_rosbag2_writes(typename, self._own_text).encode("utf-8")

    def type_hash(self, typename: str) -> str:
        """The type's hash (REP 2011, RIHS01_...): what a ROS 2 publisher of it announces."""
        return str(self.store.hash_rihs01(typename))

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

    def sample(self, row: Mapping[str, Any]) -> bytes:
        """/vfc/sample: a samples.csv row (column -> value), every column a field."""
        return self.cdr(self.types[SAMPLE_TYPE](**row), SAMPLE_TYPE)

    def event(self, ev: Mapping[str, Any]) -> bytes:
        """/vfc/events: a vfc-hil/event/1 object; what it lacks as Event.msg says."""
        t = ev.get("t")
        msg = self.types[EVENT_TYPE](
            kind=str(ev.get("kind")),
            t=NO_TIME if t is None else float(t),
            cycle=_or_none(ev.get("cycle")),
            message=str(ev.get("message")),
            seq=_or_none(ev.get("seq")),
        )
        return self.cdr(msg, EVENT_TYPE)

    def can_frame(self, frame: Mapping[str, Any]) -> bytes:
        """/can/frames: a frame as the log has it (bytes data) and its description."""
        kv = self.types[KEY_VALUE_TYPE]
        msg = self.types[CAN_FRAME_TYPE](
            t=float(frame["t"]),
            timestamp=float(frame["timestamp"]),
            arbitration_id=int(frame["arbitration_id"]),
            is_extended_id=bool(frame["is_extended_id"]),
            dlc=int(frame["dlc"]),
            data=np.frombuffer(bytes(frame["data"]), dtype=np.uint8),
            is_error_frame=bool(frame["is_error_frame"]),
            is_remote_frame=bool(frame["is_remote_frame"]),
            kind=str(frame["kind"]),
            node=_or_none(frame["node"]),
            meaning=str(frame["meaning"]),
            values=[kv(key=str(k), value=_text(v)) for k, v in frame["values"].items()],
        )
        return self.cdr(msg, CAN_FRAME_TYPE)

    def summary(self, outcome: str, stop_reason: str | None, source: str, content: str) -> bytes:
        """/vfc/summary: the outcome, and the whole document (`content`, its JSON)."""
        msg = self.types[SUMMARY_TYPE](
            outcome=outcome, stop_reason=stop_reason or "", source=source, summary=content
        )
        return self.cdr(msg, SUMMARY_TYPE)


def _store() -> Any:
    """rosbags' type store of the distribution, our types registered in it."""
    store = get_typestore(TYPESTORE)
    for typename in OWN_TYPES:
        store.register(get_types_from_msg(own_definition(typename), typename))
    return store
