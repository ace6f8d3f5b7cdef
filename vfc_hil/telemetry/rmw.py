"""How rmw_zenoh, ROS 2's Zenoh middleware, names and frames a topic on Zenoh (docs/ros2.md).

Pure (no zenoh): the live ROS 2 topics (vfc_hil.telemetry.ros2) are built from it, and a decoder
can check them against it. Read from rmw_zenoh_cpp's source (rolling, 2025: liveliness_utils.cpp,
attachment_helpers.cpp, rmw_publisher_data.cpp, qos.cpp), which its docs/design.md summarises:

- a topic's data: key `<domain>/<full name without its leading />/<DDS type name>/<type hash>`,
  its payload CDR, its attachment the sequence number, the source timestamp and the publisher's
  GID as zenoh-ext's serializer writes an int64, an int64 and a std::array of 16 bytes;
- the ROS graph: a liveliness token per entity, `@ros2_lv/<domain>/<session zid>/<node id>/
  <entity id>/<kind>/<enclave>/<namespace>/<node name>`, a publisher's followed by
  `/<topic>/<type>/<type hash>/<QoS>`, each name's slashes written as `%`;
- an entity's GID: XXH3-128 of its token's key expression, its low 64 bits then its high 64
  bits, little-endian.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import xxhash

ADMIN_SPACE = "@ros2_lv"  # the key space of rmw_zenoh's liveliness tokens
NODE = "NN"
PUBLISHER = "MP"
SLASH = "%"  # a name's / in a token, where a / would separate its parts
ENCLAVE = "/"  # the root enclave: the one a process without ROS security has
NO_TYPE_HASH = "TypeHashNotSupported"  # rmw_zenoh on Humble, whose types have no hash
GID_SIZE = 16  # RMW_GID_STORAGE_SIZE
# zenoh-ext's serializer: an int64 little-endian, another, and a 16-byte array as a sequence (its
# length as a LEB128 varint, one byte for 16, then the bytes).
ATTACHMENT = struct.Struct(f"<qqB{GID_SIZE}s")

# rmw's QoS policy values (rmw/types.h), and the profile rmw_zenoh takes for the unset ones.
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
RMW_ZENOH_DEPTH = 42  # rmw_zenoh's depth for a profile of depth 0


class AttachmentError(ValueError):
    """Bytes that are not an rmw_zenoh attachment; the message is one line."""


@dataclass(frozen=True)
class Qos:
    """The QoS a token says, deadline, lifespan and liveliness at rmw_zenoh's defaults."""

    reliability: int
    durability: int
    history: int
    depth: int


RMW_ZENOH_DEFAULT = Qos(RELIABLE, VOLATILE, KEEP_LAST, RMW_ZENOH_DEPTH)
# rclcpp's default publisher profile (rmw_qos_profile_default: create_publisher(topic, 10))
DEFAULT_PUBLISHER = Qos(RELIABLE, VOLATILE, KEEP_LAST, 10)


def dds_type_name(typename: str) -> str:
    """A type's name as ROS 2's DDS-derived type support writes it, and rmw_zenoh's keys:
    sensor_msgs/msg/JointState is sensor_msgs::msg::dds_::JointState_."""
    package, kind, name = typename.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    """A name as one part of a token."""
    return name.replace("/", SLASH)


def topic_key(domain_id: int, topic: str, dds_type: str, type_hash: str) -> str:
    """The key expression a topic's messages are put on; `topic` its full name."""
    return f"{domain_id}/{topic.strip('/')}/{dds_type}/{type_hash}"


def qos_key(qos: Qos) -> str:
    """The QoS part of a token: each policy's value where it differs from rmw_zenoh's profile,
    else nothing, as `reliability:durability:history,depth:deadline:lifespan:liveliness`."""
    base = RMW_ZENOH_DEFAULT

    def given(value: int, default: int) -> str:
        return "" if value == default else str(value)

    return (
        f"{given(qos.reliability, base.reliability)}:{given(qos.durability, base.durability)}:"
        f"{given(qos.history, base.history)},{given(qos.depth, base.depth)}:,:,:,,"
    )


def node_token(domain_id: int, zid: str, node_id: int, namespace: str, node: str) -> str:
    """A node's liveliness token (its node id is its entity id)."""
    return "/".join(
        (ADMIN_SPACE, str(domain_id), zid, str(node_id), str(node_id), NODE, mangle(ENCLAVE),
         mangle(namespace), mangle(node))
    )  # fmt: skip


def publisher_token(
    domain_id: int,
    zid: str,
    node_id: int,
    entity_id: int,
    namespace: str,
    node: str,
    topic: str,
    dds_type: str,
    type_hash: str,
    qos: Qos,
) -> str:
    """A publisher's liveliness token; `topic` its full name."""
    return "/".join(
        (ADMIN_SPACE, str(domain_id), zid, str(node_id), str(entity_id), PUBLISHER,
         mangle(ENCLAVE), mangle(namespace), mangle(node), mangle(topic), mangle(dds_type),
         mangle(type_hash), qos_key(qos))
    )  # fmt: skip


def gid(token: str) -> bytes:
    """The GID of the entity whose liveliness token is `token`."""
    return xxhash.xxh3_128_intdigest(token.encode("utf-8")).to_bytes(GID_SIZE, "little")


def attachment(sequence_number: int, source_timestamp_ns: int, source_gid: bytes) -> bytes:
    """A message's attachment: its number from 1, when it was published (ns since the Unix
    epoch) and its publisher's GID."""
    if len(source_gid) != GID_SIZE:
        raise ValueError(f"a GID is {GID_SIZE} bytes, got {len(source_gid)}")
    return ATTACHMENT.pack(sequence_number, source_timestamp_ns, GID_SIZE, source_gid)


def read_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp, GID) of an attachment; AttachmentError if it is not
    one."""
    if len(data) != ATTACHMENT.size:
        raise AttachmentError(
            f"an rmw_zenoh attachment is {ATTACHMENT.size} bytes, got {len(data)}"
        )
    seq, stamp, length, source_gid = ATTACHMENT.unpack(data)
    if length != GID_SIZE:
        raise AttachmentError(f"the GID's length says {length}, not {GID_SIZE}")
    return seq, stamp, source_gid
