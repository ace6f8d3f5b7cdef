"""The run as live ROS 2 topics on the service's Zenoh session, the way rmw_zenoh carries them.

A node (`zenoh.ros2.node_name` in `zenoh.ros2.namespace`) with two publishers, each an rmw_zenoh
entity with its liveliness token, so that `ros2 node list` and `ros2 topic list` on an
rmw_zenoh machine show them, and `ros2 topic echo` decodes them (vfc_hil.telemetry.rmw says
the conventions, docs/ros2.md what a user sees):

    joint_states  sensor_msgs/msg/JointState        one per sample: q, qd and the torques
    diagnostics   diagnostic_msgs/msg/DiagnosticArray  one per status: a status per drive

The telemetry publisher's thread hands them what it has (TelemetryPublisher's `ros2`): a batch
of samples, a status. Nothing is serialised while no subscriber matches a topic (a ROS 2 topic
keeps nothing for a subscriber to come, and the run's CPU is better spent); a message's
sequence number is its sample's number in the run from 1 (a status's number, for the
diagnostics), so that the samples a subscriber did not get, dropped while the thread could not
keep up, show as a gap, which an rmw_zenoh subscriber reports as messages lost.

Times: a message's source timestamp is the wall clock when it is put; a JointState's
header.stamp is its sample's t laid on the wall clock (the wall clock when the first batch came,
minus its last sample's t: the samples keep their own spacing); a DiagnosticArray's, the wall
clock when it is put. A lockstep run runs faster than the clock, its stamps ahead of it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import zenoh
from rosbags.typesys import Stores, get_typestore

from ..config.schema import Ros2Config
from ..rosnames import fully_qualified
from . import rmw
from .schema import FIELD_INDEX, SampleRow
from .session import TelemetryError, is_matching, undeclare_quietly

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
# The type hashes come from the type store the MCAP export builds the messages with (rosbags'
# humble one: both messages are the same in every ROS 2 distribution since).
TYPESTORE = Stores.ROS2_HUMBLE
NS_PER_S = 1_000_000_000
# A status's states in which its drives are OK, and what a drive's diagnostic says beside its
# state: as the Foxglove bridge's /diagnostics (vfc_hil.view.foxglove).
OK_STATES = frozenset({"starting", "running", "completed"})
STATUS_DRIVE_KEYS = ("word",)

NODE_ID = 0  # rmw_zenoh numbers a context's entities from 0: the node first,
JOINT_STATES_ID = 1  # then its publishers in the order they are made
DIAGNOSTICS_ID = 2
QOS = rmw.DEFAULT_PUBLISHER
# A message is some 30 us of Python (rosbags' serialiser mostly): between two the thread sleeps
# this long, the GIL free, so that a batch does not hold the loop's thread off for a millisecond
# (a 400 Hz run's p99 SYNC lateness, its subscriber in the same process: 1.3 ms without, 6 us with).
YIELD_S = 50e-6
_T = FIELD_INDEX["t"]
_Q = (FIELD_INDEX["q1"], FIELD_INDEX["q2"])
_QD = (FIELD_INDEX["qd1"], FIELD_INDEX["qd2"])
_TAU = (FIELD_INDEX["tau1"], FIELD_INDEX["tau2"])


class Messages(Protocol):
    """What the topics need of the ROS 2 messages' builder: the MCAP export's
    (vfc_hil.rundir.rosmsgs.RosMessages, which the service gives), so that the bytes are the
    file's; telemetry sits below the run directory's modules and does not import them."""

    def joint_state(self, ns: int, q: list[float], qd: list[float], tau: list[float]) -> bytes: ...

    def diagnostics(
        self, ns: int, drives: Mapping[str, Any], ok: bool, keys: Sequence[str]
    ) -> bytes: ...


def type_hash(typename: str) -> str:
    """A type's RIHS01 hash (REP 2011), as a ROS 2 publisher of it announces it."""
    return str(get_typestore(TYPESTORE).hash_rihs01(typename))


def status_diagnostics(ros: Messages, ns: int, status: Mapping[str, Any]) -> bytes | None:
    """A status object's drives as diagnostics (OK while the service starts, runs or has
    completed, ERROR otherwise); None when it names none."""
    drives = status.get("drives")
    if not isinstance(drives, list) or not drives:
        return None
    by_node = {str(d["node"]): d for d in drives if isinstance(d, dict) and "node" in d}
    return ros.diagnostics(ns, by_node, status.get("state") in OK_STATES, STATUS_DRIVE_KEYS)


class _Topic:
    """One publisher: its key, token, GID and what it has sent."""

    def __init__(self, topic: str, type_hash: str, token: str, key: str) -> None:
        self.topic = topic
        self.type_hash = type_hash
        self.token = token
        self.key = key
        self.gid = rmw.gid(token)
        self.publisher: zenoh.Publisher | None = None
        self.sent = 0  # messages put
        self.unheard = 0  # messages not made: no subscriber matched


class Ros2Topics:
    """The node and its publishers, declared on `session` until close()."""

    def __init__(
        self,
        session: zenoh.Session,
        settings: Ros2Config,
        ros: Messages,
        *,
        wall_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.ros = ros
        self._wall_ns = wall_ns
        self._anchor_ns: int | None = None  # header.stamp - t, for the run
        self._statuses = 0  # statuses given so far
        self.send_errors = 0
        domain, ns, node = settings.domain_id, settings.namespace, settings.node_name
        zid = str(session.zid())
        self.node_token = rmw.node_token(domain, zid, NODE_ID, ns, node)

        def topic(name: str, typename: str, entity_id: int) -> _Topic:
            full = fully_qualified(ns, name)
            dds = rmw.dds_type_name(typename)
            hashed = type_hash(typename) if settings.type_hash else rmw.NO_TYPE_HASH
            token = rmw.publisher_token(
                domain, zid, NODE_ID, entity_id, ns, node, full, dds, hashed, QOS
            )
            return _Topic(full, hashed, token, rmw.topic_key(domain, full, dds, hashed))

        self.joint_states_topic = topic(
            settings.joint_states_topic, JOINT_STATE_TYPE, JOINT_STATES_ID
        )
        self.diagnostics_topic = topic(
            settings.diagnostics_topic, DIAGNOSTIC_ARRAY_TYPE, DIAGNOSTICS_ID
        )
        self._entities: list[Any] = []
        try:
            self._entities.append(session.liveliness().declare_token(self.node_token))
            for t in (self.joint_states_topic, self.diagnostics_topic):
                # rmw_zenoh's reliable KEEP_LAST publisher: reliable, congestion control DROP
                # (a stuck subscriber must not hold the telemetry's thread up either).
                t.publisher = session.declare_publisher(
                    t.key,
                    congestion_control=zenoh.CongestionControl.DROP,
                    reliability=zenoh.Reliability.RELIABLE,
                )
                self._entities.append(t.publisher)
                self._entities.append(session.liveliness().declare_token(t.token))
        except zenoh.ZError as exc:
            self.close()
            raise TelemetryError(f"cannot declare the ROS 2 topics of node {node}: {exc}") from None

    def _put(self, t: _Topic, seq: int, data: bytes) -> None:
        if t.publisher is None:
            return
        try:
            t.publisher.put(data, attachment=rmw.attachment(seq, self._wall_ns(), t.gid))
        except zenoh.ZError:
            self.send_errors += 1
            return
        t.sent += 1

    def joint_states(self, first: int, rows: Sequence[SampleRow]) -> None:
        """A batch of consecutive samples, `first` the number (from 0) of its first in the run."""
        if not rows:
            return
        if self._anchor_ns is None:
            self._anchor_ns = self._wall_ns() - round(float(rows[-1][_T]) * NS_PER_S)
        t = self.joint_states_topic
        if t.publisher is None or not is_matching(t.publisher):
            t.unheard += len(rows)
            return
        anchor, ros = self._anchor_ns, self.ros
        for i, row in enumerate(rows):
            stamp = anchor + round(float(row[_T]) * NS_PER_S)
            data = ros.joint_state(
                stamp, [row[j] for j in _Q], [row[j] for j in _QD], [row[j] for j in _TAU]
            )
            self._put(t, first + i + 1, data)
            time.sleep(YIELD_S)

    def diagnostics(self, status: Mapping[str, Any]) -> None:
        """A status object: its drives as diagnostics, when it names them."""
        self._statuses += 1
        t = self.diagnostics_topic
        if t.publisher is None or not is_matching(t.publisher):
            t.unheard += 1
            return
        data = status_diagnostics(self.ros, self._wall_ns(), status)
        if data is not None:
            self._put(t, self._statuses, data)

    @property
    def stats(self) -> dict[str, int]:
        """What was sent, and what was not made for want of a subscriber, per topic."""
        js, diag = self.joint_states_topic, self.diagnostics_topic
        return {
            "joint_states": js.sent,
            "joint_states_unheard": js.unheard,
            "diagnostics": diag.sent,
            "diagnostics_unheard": diag.unheard,
            "send_errors": self.send_errors,
        }

    def close(self) -> None:
        """Undeclare, publishers' tokens first and the node's last (idempotent)."""
        for entity in reversed(self._entities):
            undeclare_quietly(entity)
        self._entities.clear()
        self.joint_states_topic.publisher = None
        self.diagnostics_topic.publisher = None
