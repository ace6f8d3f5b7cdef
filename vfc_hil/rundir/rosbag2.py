"""rosbag2's conventions for an MCAP file and a bag's metadata, as its MCAP storage plugin
writes them (ros2/rosbag2: rosbag2_storage_mcap/src/mcap_storage.cpp, rosbag2_storage's
yaml.hpp and qos.cpp), so that `ros2 bag` and rosbags read a run's recordings.

- The header's profile is `ros2` (rosbags refuses any other).
- A schema per message type, its encoding `ros2msg` (vfc_hil.rundir.rosmsgs), a channel per
  topic, its encoding `cdr` and its metadata `offered_qos_profiles` (the YAML of the publishers'
  QoS) and `topic_type_hash` (REP 2011's RIHS01 hash).
- A metadata record `rosbag2` whose `serialized_metadata` is the bag's metadata, the document
  that is also a bag directory's metadata.yaml (under `rosbag2_bagfile_information`).

The version is 9, what rosbag2 writes since Jazzy (its QoS policies by name, its topics' QoS a
YAML list in metadata.yaml); Humble's rosbag2 (version 5) does not read it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

PROFILE = "ros2"
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
METADATA_FILENAME = "metadata.yaml"
METADATA_ROOT = "rosbag2_bagfile_information"  # metadata.yaml's one key
RECORD_NAME = "rosbag2"  # the MCAP metadata record rosbag2 reads, and its one key
RECORD_KEY = "serialized_metadata"
QOS_KEY = "offered_qos_profiles"
TYPE_HASH_KEY = "topic_type_hash"
ROS_DISTRO = ""  # rosbag2's value when ROS_DISTRO is unset: the file names none
# A bag without messages starts at the largest time (rosbag2's time_point::max()).
NO_START_NS = 2**63 - 1
# RMW_DURATION_INFINITE as rmw reports a duration the publisher left unset.
INFINITE = {"sec": 9_223_372_036, "nsec": 854_775_807}
# The QoS rosbag2 records of a default rclcpp publisher (reliable, volatile): what discovery
# tells of it, history and depth unknown.
OFFERED_QOS: dict[str, Any] = {
    "history": "unknown",
    "depth": 0,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": INFINITE,
    "lifespan": INFINITE,
    "liveliness": "automatic",
    "liveliness_lease_duration": INFINITE,
    "avoid_ros_namespace_conventions": False,
}


@dataclass(frozen=True)
class Topic:
    """A topic of a bag: its name, type, type hash and message count."""

    name: str
    type: str
    type_hash: str
    message_count: int = 0


@dataclass(frozen=True)
class BagInfo:
    """What a bag's metadata says of its one MCAP file (`file_name`): its topics and messages,
    the log times of its first and last, and `custom` strings (custom_data)."""

    file_name: str
    topics: tuple[Topic, ...]
    start_ns: int | None
    end_ns: int | None
    custom: Mapping[str, str]

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics)


class _Dumper(yaml.SafeDumper):
    """YAML without anchors: the same times and durations are written out at each place."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _yaml(obj: Any) -> str:
    """Block-style YAML in the order given, as yaml-cpp writes it (no final newline)."""
    text: str = yaml.dump(obj, Dumper=_Dumper, sort_keys=False, default_flow_style=False)
    return text.rstrip("\n")


def qos_profiles(profiles: Sequence[Mapping[str, Any]] = (OFFERED_QOS,)) -> list[dict[str, Any]]:
    """A topic's offered QoS profiles, as metadata.yaml lists them."""
    return [dict(p) for p in profiles]


def channel_metadata(type_hash: str) -> dict[str, str]:
    """A channel's metadata: its QoS profiles (YAML text) and its type's hash."""
    return {QOS_KEY: _yaml(qos_profiles()), TYPE_HASH_KEY: type_hash}


def bag_metadata(info: BagInfo) -> dict[str, Any]:
    """The bag's metadata, rosbag2's keys in rosbag2's order."""
    count = info.message_count
    start = NO_START_NS if info.start_ns is None or not count else info.start_ns
    duration = 0 if info.start_ns is None or info.end_ns is None else info.end_ns - info.start_ns
    starting_time = {"nanoseconds_since_epoch": start}
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": duration},
        "starting_time": starting_time,
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": SERIALIZATION_FORMAT,
                    QOS_KEY: qos_profiles(),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in info.topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [info.file_name],
        "files": [
            {
                "path": info.file_name,
                "starting_time": starting_time,
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": dict(info.custom) or None,
        "ros_distro": ROS_DISTRO,
    }


def serialized_metadata(info: BagInfo) -> str:
    """The `rosbag2` record's text: the metadata itself."""
    return _yaml(bag_metadata(info))


def metadata_yaml(info: BagInfo) -> str:
    """A bag directory's metadata.yaml."""
    return _yaml({METADATA_ROOT: bag_metadata(info)}) + "\n"
