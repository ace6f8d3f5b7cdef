"""The ROS 2 messages the service's data becomes: the arm's joint states and the drives' states.

Pure (rosbags, no zenoh): the MCAP export (vfc_hil.rundir.mcap), the Foxglove bridge
(vfc_hil.view.foxglove) and the live ROS 2 topics (vfc_hil.telemetry.ros2) build the same bytes
here. The definitions and CDR are rosbags' (its humble type store: both messages are the same in
every ROS 2 distribution since), and so is each type's RIHS01 hash (REP 2011), which rmw_zenoh
puts in its key expressions.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

TYPESTORE = Stores.ROS2_HUMBLE
NS_PER_S = 1_000_000_000

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
JOINT_NAMES = ("joint1", "joint2")
DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
DIAGNOSTIC_STATUS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
KEY_VALUE_TYPE = "diagnostic_msgs/msg/KeyValue"
TIME_TYPE = "builtin_interfaces/msg/Time"
HEADER_TYPE = "std_msgs/msg/Header"
FRAME_ID = ""  # joint space: no tf frame
DRIVE_NAME = "drive {node}"
LEVEL_OK = 0  # diagnostic_msgs/DiagnosticStatus.OK
LEVEL_ERROR = 2  # diagnostic_msgs/DiagnosticStatus.ERROR
STATUS_DRIVE_KEYS = ("word",)  # of a status's drives, beside node and state
# A service in these states has its drives OK (the status's `state`: docs/telemetry.md).
OK_STATES = frozenset({"starting", "running", "completed"})


def _text(value: Any) -> str:
    """A diagnostic value: a string as it is, anything else as JSON (null, true, 592)."""
    return value if isinstance(value, str) else json.dumps(value)


def dds_type_name(typename: str) -> str:
    """A type's name as ROS 2's DDS-derived type support writes it (and rmw_zenoh's keys):
    sensor_msgs/msg/JointState is sensor_msgs::msg::dds_::JointState_."""
    package, kind, name = typename.split("/")
    return f"{package}::{kind}::dds_::{name}_"


class RosMessages:
    """The ROS 2 messages we write, built and serialised with the rosbags type store."""

    def __init__(self) -> None:
        self.store = get_typestore(TYPESTORE)
        self.types = self.store.types

    def msgdef(self, typename: str) -> bytes:
        return self.store.generate_msgdef(typename, ros_version=2)[0].encode("utf-8")

    def type_hash(self, typename: str) -> str:
        """The type's RIHS01 hash (REP 2011), `RIHS01_` and 64 hex digits."""
        return self.store.hash_rihs01(typename)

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
        self, ns: int, drives: Mapping[str, Any], ok: bool, keys: Sequence[str]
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

    def status_diagnostics(self, ns: int, status: Mapping[str, Any]) -> bytes | None:
        """A status object's drives as diagnostics (OK while the service starts, runs or has
        completed, ERROR otherwise; each drive's word its value); None when it names none."""
        drives = status.get("drives")
        if not isinstance(drives, list) or not drives:
            return None
        by_node = {str(d.get("node")): d for d in drives if isinstance(d, Mapping) and "node" in d}
        ok = status.get("state") in OK_STATES
        return self.diagnostics(ns, by_node, ok, STATUS_DRIVE_KEYS)
