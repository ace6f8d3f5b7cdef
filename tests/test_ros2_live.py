"""The live ROS 2 topics (zenoh.ros2) as an rmw_zenoh machine's subscribers find them.

What rmw_zenoh's design and source say (vfc_hil/telemetry/rmw.py has the references), written
out here again by hand rather than through the module under test: the key expressions with the
type hashes a ROS 2 installation publishes, the liveliness tokens `ros2 node list` and `ros2
topic list` read, the attachment as zenoh-ext's deserializer (zenoh-cpp's, which rmw_zenoh uses)
reads it, and the CDR payloads decoded with rosbags' Jazzy type store (the service writes with
its Humble one) and compared with the run's samples.csv.

The service joins a Zenoh router as a client (zenoh.mode), as it joins rmw_zenohd; a router
session of the test's stands for rmw_zenohd, and the ROS side is a peer linked to the router
only, as an rmw_zenoh node is. Every session has multicast scouting and gossip off and loopback
endpoints (vfc_hil.telemetry.session).
"""

from __future__ import annotations

import argparse
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import xxhash
import zenoh
import zenoh.ext
from rosbags.typesys import Stores, get_typestore

from tests.test_run_telemetry import config, start_run
from tests.test_telemetry import free_port
from vfc_hil.cli.config_options import subscriber_endpoints
from vfc_hil.cli.main import main
from vfc_hil.config import ConfigError, load_config
from vfc_hil.exitcodes import EXIT_USAGE
from vfc_hil.rosnames import fully_qualified
from vfc_hil.rundir.samples import read_samples
from vfc_hil.telemetry import rmw
from vfc_hil.telemetry.ros2 import type_hash
from vfc_hil.telemetry.schema import STATUS_SCHEMA, decode_json
from vfc_hil.telemetry.session import (
    Keys,
    TelemetryError,
    close_quietly,
    open_session,
    session_config,
)

# Published by ROS 2 itself (`ros2 topic info --verbose` on a Jazzy machine), not computed here.
JOINT_STATE_HASH = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
DIAGNOSTIC_ARRAY_HASH = "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e"
JOINT_STATE_DDS = "sensor_msgs::msg::dds_::JointState_"
DIAGNOSTIC_ARRAY_DDS = "diagnostic_msgs::msg::dds_::DiagnosticArray_"
QOS = "::,10:,:,:,,"  # reliable, volatile, keep last 10: only the depth differs from rmw_zenoh's
JAZZY = get_typestore(Stores.ROS2_JAZZY)
DOMAIN = 7
WAIT_S = 10.0
GID_SIZE = 16
# What rmw_zenoh's AttachmentData reads with zenoh-cpp's Deserializer: int64, int64, a 16-byte
# std::array (a sequence, its length first); zenoh-python reads the same as int64, int64, bytes.
ATTACHMENT: Any = tuple[zenoh.ext.Int64, zenoh.ext.Int64, bytes]


def wait(what: Any, timeout: float = WAIT_S) -> None:
    deadline = time.monotonic() + timeout
    while not what():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.01)


def deserialized(attachment: bytes) -> tuple[int, int, bytes]:
    seq, stamp, gid = zenoh.ext.z_deserialize(ATTACHMENT, zenoh.ZBytes(attachment))
    return int(seq), int(stamp), bytes(gid)


def gid_of(token: str) -> bytes:
    """XXH3-128 of the token, low 64 bits then high, little-endian: rmw_zenoh's memcpy."""
    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(GID_SIZE, "little")


# --- the pure parts ---------------------------------------------------------------------------
def test_the_type_hashes_are_those_ros2_publishes() -> None:
    assert type_hash("sensor_msgs/msg/JointState") == JOINT_STATE_HASH
    assert type_hash("diagnostic_msgs/msg/DiagnosticArray") == DIAGNOSTIC_ARRAY_HASH
    assert rmw.dds_type_name("sensor_msgs/msg/JointState") == JOINT_STATE_DDS
    assert rmw.dds_type_name("diagnostic_msgs/msg/DiagnosticArray") == DIAGNOSTIC_ARRAY_DDS


def test_the_gid_is_xxh3_128_low_half_first() -> None:
    # XXH3-128 of nothing is 99aa06d3014798d8 6001c324468d497f (xxHash's known answer):
    # the low half's bytes first, each half little-endian.
    assert rmw.gid("").hex() == "7f498d4624c30160" + "d8984701d306aa99"
    token = "@ros2_lv/0/1234/0/0/NN/%/%/vfc_hil"
    assert rmw.gid(token) == gid_of(token)


def test_the_attachment_is_what_zenoh_cpps_serializer_writes() -> None:
    gid = bytes(range(1, 17))
    data = rmw.attachment(3, 1_700_000_000_123_456_789, gid)
    expected = zenoh.ext.z_serialize(
        (zenoh.ext.Int64(3), zenoh.ext.Int64(1_700_000_000_123_456_789), gid)
    ).to_bytes()
    assert data == expected
    assert data.hex() == "0300000000000000" + "15cd853dfe9c9717" + "10" + gid.hex()
    assert deserialized(data) == (3, 1_700_000_000_123_456_789, gid)
    assert rmw.read_attachment(data) == (3, 1_700_000_000_123_456_789, gid)
    with pytest.raises(rmw.AttachmentError, match=r"^an rmw_zenoh attachment is 33 bytes, got 32$"):
        rmw.read_attachment(data[:-1])


def test_the_qos_part_names_what_differs_from_rmw_zenohs_profile() -> None:
    assert rmw.qos_key(rmw.RMW_ZENOH_DEFAULT) == "::,:,:,:,,"
    assert rmw.qos_key(rmw.DEFAULT_PUBLISHER) == QOS
    best_effort = rmw.Qos(rmw.BEST_EFFORT, rmw.TRANSIENT_LOCAL, rmw.KEEP_ALL, 5)
    assert rmw.qos_key(best_effort) == "2:1:2,5:,:,:,,"


def test_names_resolve_as_rcl_resolves_them() -> None:
    assert fully_qualified("/", "joint_states") == "/joint_states"
    assert fully_qualified("/lab/arm1", "joint_states") == "/lab/arm1/joint_states"
    assert fully_qualified("/lab", "/diagnostics") == "/diagnostics"
    key = rmw.topic_key(0, "/lab/arm1/joint_states", JOINT_STATE_DDS, JOINT_STATE_HASH)
    assert key == f"0/lab/arm1/joint_states/{JOINT_STATE_DDS}/{JOINT_STATE_HASH}"


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("zenoh.ros2.namespace=lab", "namespace 'lab' must be absolute (start with /)"),
        ("zenoh.ros2.namespace=/lab/", "namespace '/lab/' has an empty part (a leading, "
         "trailing or doubled /)"),
        ("zenoh.ros2.node_name=vfc/hil", "node name 'vfc/hil' is one part, without / (the "
         "namespace is apart)"),
        ("zenoh.ros2.node_name=2arm", "node name '2arm': each part is letters, digits and _, "
         "not starting with a digit (got '2arm')"),
        ("zenoh.ros2.joint_states_topic=~/joints", "topic '~/joints': private names (~) and "
         "substitutions ({}) are not resolved here; give the name relative to the namespace, "
         "or absolute"),
        ("zenoh.ros2.diagnostics_topic=/diag-nostics", "topic '/diag-nostics': each part is "
         "letters, digits and _, not starting with a digit (got 'diag-nostics')"),
        ("zenoh.ros2.domain_id=233", "must be 0..232"),
    ],
)  # fmt: skip
def test_a_wrong_ros_name_is_one_line(override: str, message: str) -> None:
    key = override.split("=")[0]
    with pytest.raises(ConfigError) as err:
        load_config(None, [override])
    assert str(err.value) == f"--set: {key}: {message}"


def test_a_client_joins_a_router_and_listens_nowhere() -> None:
    config = session_config(["tcp/127.0.0.1:7448"], ["tcp/127.0.0.1:7447"], mode="client")
    assert config.get_json("mode") == '"client"'
    assert config.get_json("listen/endpoints") == "[]"
    with pytest.raises(TelemetryError) as err:
        session_config(["tcp/127.0.0.1:7448"], [], mode="client")
    assert str(err.value) == (
        "zenoh.mode client joins a Zenoh router: give its endpoint in zenoh.connect "
        "(rmw_zenohd's: tcp/127.0.0.1:7447)"
    )


def test_subscribers_of_a_client_service_connect_to_its_router() -> None:
    args = argparse.Namespace(zenoh_connect=None, zenoh_listen=None)
    router = "tcp/127.0.0.1:7447"
    peer = load_config(None)
    assert subscriber_endpoints(args, peer) == ([], ["tcp/127.0.0.1:7448"])
    client = load_config(None, ["zenoh.mode=client", f"zenoh.connect=['{router}']"])
    assert subscriber_endpoints(args, client) == ([], [router])


def test_a_client_without_its_router_is_one_line_and_no_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)  # a default run directory would appear under ./runs
    nobody = f"tcp/127.0.0.1:{free_port()}"
    argv = ["run", "--lockstep", "--set", "zenoh.mode=client", "--zenoh-connect", nobody,
            "--set", "zenoh.ros2.enabled=true"]  # fmt: skip
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert err.splitlines() == [
        f"vfc-hil: error: cannot open zenoh session (connect {nobody}): Unable to connect to any "
        f"of [Single({nobody})]! (is the router running there? or --set zenoh.enabled=false)"
    ]
    assert not (tmp_path / "runs").exists()


# --- a run --------------------------------------------------------------------------------
class Router:
    """A Zenoh router on a free loopback port, standing for rmw_zenohd; it keeps the ids of
    the clients that joined it (the service, whose id its tokens carry)."""

    def __init__(self) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        cfg = session_config([self.endpoint], [])  # the safe settings, then a router
        cfg.insert_json5("mode", '"router"')
        self.session = zenoh.open(cfg)
        self.clients: list[str] = []
        self._listener = self.session.info.declare_transport_events_listener(self._on_transport)

    def _on_transport(self, event: zenoh.TransportEvent) -> None:
        t = event.transport
        if event.kind == zenoh.SampleKind.PUT and t.whatami == zenoh.WhatAmI.CLIENT:
            self.clients.append(str(t.zid))


class RosSide:
    """An rmw_zenoh node's view: a peer linked to the router only, hearing the domain's data
    and the graph's tokens (history too), and the service's own status through the router."""

    def __init__(self, router: Router, keys: Keys | None = None, everything: bool = False) -> None:
        self.session = open_session([], [router.endpoint])
        self.data: list[tuple[str, bytes, bytes | None]] = []
        self.tokens: list[tuple[zenoh.SampleKind, str]] = []
        self.status: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        space = "**" if everything else f"{DOMAIN}/**"
        tokens = "**" if everything else f"{rmw.ADMIN_SPACE}/{DOMAIN}/**"
        s = self.session
        self._entities: list[Any] = [
            s.declare_subscriber(space, self._on_data),
            s.liveliness().declare_subscriber(tokens, self._on_token, history=True),
        ]
        if keys is not None:
            self._entities.append(s.declare_subscriber(keys.status, self._on_status))

    def _on_data(self, sample: zenoh.Sample) -> None:
        att = sample.attachment
        with self._lock:
            self.data.append((str(sample.key_expr), sample.payload.to_bytes(),
                              None if att is None else att.to_bytes()))  # fmt: skip

    def _on_token(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.tokens.append((sample.kind, str(sample.key_expr)))

    def _on_status(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.status.append(decode_json(sample.payload.to_bytes(), STATUS_SCHEMA))

    def on(self, key: str) -> list[tuple[bytes, tuple[int, int, bytes]]]:
        """The messages put on `key`, each with its attachment decoded as rmw_zenoh does."""
        with self._lock:
            got = [(p, a) for k, p, a in self.data if k == key]
        return [(p, deserialized(a or b"")) for p, a in got]

    def kinds(self, kind: zenoh.SampleKind) -> set[str]:
        with self._lock:
            return {k for sk, k in self.tokens if sk == kind}


@pytest.fixture
def router() -> Iterator[Router]:
    r = Router()
    yield r
    close_quietly(r.session)


@pytest.fixture
def ros_sides() -> Iterator[list[RosSide]]:
    made: list[RosSide] = []
    yield made
    for side in made:
        close_quietly(side.session)


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def test_a_run_is_ros2_topics_through_the_router(
    tmp_path: Path, router: Router, ros_sides: list[RosSide]
) -> None:
    cfg = config(
        free_port(), "run.duration_s=1.5", "zenoh.status_interval_s=0.02", "zenoh.mode=client",
        f"zenoh.connect=['{router.endpoint}']", "zenoh.ros2.enabled=true",
        f"zenoh.ros2.domain_id={DOMAIN}", "zenoh.ros2.namespace=/lab",
    )  # fmt: skip
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    ros = RosSide(router, keys)
    ros_sides.append(ros)
    wait(lambda: bool(router.session.info.peers_zid()))
    before = time.time_ns()
    thread, result = start_run(cfg, tmp_path, lockstep=True)
    thread.join(60)
    assert not thread.is_alive()
    after = time.time_ns()
    (zid,) = router.clients  # the service, the router's one client
    outcome = result[0]
    assert outcome.result.outcome == "completed"

    # The graph: a node and its two publishers, gone with the run.
    node = f"@ros2_lv/{DOMAIN}/{zid}/0/0/NN/%/%lab/vfc_hil"
    js_token = (f"@ros2_lv/{DOMAIN}/{zid}/0/1/MP/%/%lab/vfc_hil/%lab%joint_states/"
                f"{JOINT_STATE_DDS}/{JOINT_STATE_HASH}/{QOS}")  # fmt: skip
    diag_token = (f"@ros2_lv/{DOMAIN}/{zid}/0/2/MP/%/%lab/vfc_hil/%diagnostics/"
                  f"{DIAGNOSTIC_ARRAY_DDS}/{DIAGNOSTIC_ARRAY_HASH}/{QOS}")  # fmt: skip
    tokens = {node, js_token, diag_token}
    wait(lambda: ros.kinds(zenoh.SampleKind.DELETE) == tokens)
    assert ros.kinds(zenoh.SampleKind.PUT) == tokens

    # The data, on the two topics' keys and nowhere else in the domain.
    js_key = f"{DOMAIN}/lab/joint_states/{JOINT_STATE_DDS}/{JOINT_STATE_HASH}"
    diag_key = f"{DOMAIN}/diagnostics/{DIAGNOSTIC_ARRAY_DDS}/{DIAGNOSTIC_ARRAY_HASH}"
    stats = outcome.telemetry
    assert stats is not None
    counts = stats["ros2"]
    wait(lambda: len(ros.on(js_key)) == counts["joint_states"])
    wait(lambda: len(ros.on(diag_key)) == counts["diagnostics"])
    assert {k for k, _, _ in ros.data} == {js_key, diag_key}
    assert counts["dropped"] == 0
    assert counts["send_errors"] == 0

    # Joint states: every sample from the first the subscriber matched to the last, each the
    # row of samples.csv its sequence number says, stamped on one time base.
    log = read_samples(tmp_path / "samples.csv")
    rows = len(log["t"])
    assert stats["offered"] == rows
    joint_states = ros.on(js_key)
    seqs = [a[0] for _, a in joint_states]
    first = counts["joint_states_unheard"] + 1  # the samples before it had nobody to hear them
    assert seqs == list(range(first, rows + 1))
    assert counts["joint_states"] == rows - first + 1 > 0
    stamps = [a[1] for _, a in joint_states]
    assert stamps == sorted(stamps)
    assert before <= stamps[0]
    assert stamps[-1] <= after
    assert {a[2] for _, a in joint_states} == {gid_of(js_token)}
    offsets = set()
    for payload, (seq, _, _) in joint_states:
        msg: Any = JAZZY.deserialize_cdr(payload, "sensor_msgs/msg/JointState")
        i = seq - 1
        assert msg.name == ["joint1", "joint2"]
        assert msg.position.tolist() == [log["q1"][i], log["q2"][i]]
        assert msg.velocity.tolist() == [log["qd1"][i], log["qd2"][i]]
        assert msg.effort.tolist() == [log["tau1"][i], log["tau2"][i]]
        assert msg.header.frame_id == ""
        offsets.add(stamp_ns(msg) - round(float(log["t"][i]) * 1e9))
    assert len(offsets) == 1  # the run's t laid on the wall clock, as it was when the run began
    assert before <= offsets.pop() <= after

    # Diagnostics: one per status, the last the service's last status, drive by drive.
    diagnostics = ros.on(diag_key)
    dseqs = [a[0] for _, a in diagnostics]
    assert dseqs == sorted(set(dseqs))
    assert {a[2] for _, a in diagnostics} == {gid_of(diag_token)}
    wait(lambda: bool(ros.status) and ros.status[-1]["state"] == "completed")
    last_status = ros.status[-1]
    last: Any = JAZZY.deserialize_cdr(diagnostics[-1][0], "diagnostic_msgs/msg/DiagnosticArray")
    assert [(s.level, s.name, s.message, s.hardware_id, [(v.key, v.value) for v in s.values])
            for s in last.status] == [
        (0, f"drive {d['node']}", d["state"], str(d["node"]), [("word", str(d["word"]))])
        for d in last_status["drives"]
    ]  # fmt: skip
    assert before <= stamp_ns(last) <= after


def test_no_ros2_topics_unless_enabled(
    tmp_path: Path, router: Router, ros_sides: list[RosSide]
) -> None:
    assert load_config(None).zenoh.ros2.enabled is False
    cfg = config(free_port(), "run.duration_s=0.5", "zenoh.mode=client",
                 f"zenoh.connect=['{router.endpoint}']")  # fmt: skip
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    ros = RosSide(router, everything=True)
    ros_sides.append(ros)
    wait(lambda: bool(router.session.info.peers_zid()))
    thread, result = start_run(cfg, tmp_path, lockstep=True)
    thread.join(60)
    assert not thread.is_alive()
    outcome = result[0]
    assert outcome.result.outcome == "completed"
    wait(lambda: keys.alive in ros.kinds(zenoh.SampleKind.DELETE))
    # Everything said, said under the arm's keys: its telemetry reached the ROS side (the
    # last status at least, sent whatever subscribes), and nothing under ROS 2's key space.
    wait(lambda: any(k == keys.status for k, _, _ in ros.data))
    assert {k.split("/", 2)[-1] for k, _, _ in ros.data} <= {"telemetry", "status", "events"}
    assert all(k.startswith(keys.base + "/") for k, _, _ in ros.data)
    assert ros.kinds(zenoh.SampleKind.PUT) == {keys.alive}
    assert outcome.telemetry is not None
    assert "ros2" not in outcome.telemetry
