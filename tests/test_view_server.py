"""`vfc-hil view`'s server, without a browser: decimation, the scene, replay, live, the stop,
the request checks and the command line (docs/view.md)."""

from __future__ import annotations

import contextlib
import http.client
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tests.test_telemetry as tt
from tests.conftest import REPO
from tests.pipes import first_line
from tests.test_run_telemetry import config, start_run
from tests.test_telemetry import free_port
from vfc_hil.cli import telemetry as commands
from vfc_hil.cli.main import main
from vfc_hil.config import Config, load_config
from vfc_hil.control.field_grid import field_arrows, field_box
from vfc_hil.control.fields import CircleField
from vfc_hil.rundir.events import read_events
from vfc_hil.rundir.samples import read_samples
from vfc_hil.telemetry.publisher import TelemetryPublisher
from vfc_hil.telemetry.schema import STATUS_SCHEMA, encode_json
from vfc_hil.telemetry.session import Keys, close_quietly, open_session, undeclare_quietly
from vfc_hil.view import feed, scene
from vfc_hil.view.feed import (
    SOURCE_FIELDS,
    ClientQueue,
    Decimator,
    Hub,
    LiveFeed,
    Message,
    display_stride,
    replay_stride,
)
from vfc_hil.view.replay import load_replay
from vfc_hil.view.server import CSP, ViewApp, ViewServer, make_server, zenoh_stop

WAIT_S = 20.0
CONNECT_TIMEOUT_S = 10.0  # a stream's request and headers; its body is read blocking
QUIET_S = 1.5  # a stream saying nothing this long must still be read on (a slow start)


# --- helpers ------------------------------------------------------------------------------
def rows(cycles: Any, **values: Any) -> dict[str, np.ndarray[Any, Any]]:
    """Source columns for these cycles: x1 = cycle (to see which sample a point took), the
    rest zeros unless given."""
    c = np.asarray(cycles, dtype=np.int64)
    cols: dict[str, np.ndarray[Any, Any]] = {name: np.zeros(c.shape) for name in SOURCE_FIELDS}
    cols["cycle"] = c
    cols["t"] = c * 0.0025
    cols["x1"] = c.astype(np.float64)
    for name, v in values.items():
        cols[name] = np.asarray(v, dtype=np.float64)
    return cols


@contextlib.contextmanager
def serving(app: ViewApp) -> Iterator[ViewServer]:
    server = make_server("127.0.0.1", 0, app)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05})
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        server.close()
        thread.join(5)


def request(
    server: ViewServer,
    method: str,
    path: str,
    body: bytes | None = None,
    headers: dict[str, str] | None = None,
) -> tuple[int, http.client.HTTPResponse, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    try:
        conn.request(method, path, body=body, headers=headers or {})
        resp = conn.getresponse()
        return resp.status, resp, resp.read()
    finally:
        conn.close()


def post_stop(server: ViewServer, reason: str, **headers: str) -> tuple[int, dict[str, Any]]:
    body = json.dumps({"reason": reason}).encode()
    hdrs = {"Content-Type": "application/json", **headers}
    status, _, data = request(server, "POST", "/api/stop", body, hdrs)
    return status, json.loads(data)


class Stream:
    """An /api/stream reader in a thread of its own, keeping every (event, data) it reads."""

    def __init__(self, server: ViewServer) -> None:
        self.conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=CONNECT_TIMEOUT_S)
        self.conn.connect()
        self.sock = self.conn.sock  # the response keeps it; the connection lets it go
        assert self.sock is not None
        self.conn.request("GET", "/api/stream")
        self.resp = self.conn.getresponse()
        assert self.resp.status == 200
        assert self.resp.getheader("Content-Type") == "text/event-stream; charset=utf-8"
        # Blocking from here: after one timeout a socket file refuses every read ("cannot read
        # from timed out object"), so a timeout would end the reader at the stream's first
        # quiet spell. `close` shuts the socket down, which ends the read.
        self.sock.settimeout(None)
        self.messages: list[tuple[str, dict[str, Any]]] = []
        self.ended = ""  # why the reader stopped reading, once it has
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            self._read_messages()
        except Exception as exc:  # a closed socket, or a message that is not SSE: say which
            self.ended = repr(exc)
        else:
            self.ended = "the server closed the stream"

    def _read_messages(self) -> None:
        event = None
        while not self._done.is_set():
            line = self.resp.fp.readline()
            if not line:
                return
            text = line.decode("utf-8").rstrip("\n")
            if text.startswith("event: "):
                event = text[len("event: ") :]
            elif text.startswith("data: "):
                assert event is not None, f"data without an event: {text}"
                self.messages.append((event, json.loads(text[len("data: ") :])))
                event = None

    def of(self, event: str) -> list[dict[str, Any]]:
        return [data for name, data in list(self.messages) if name == event]

    def wait(self, what: Any, timeout: float = WAIT_S, explain: Any = lambda: "") -> None:
        """Until `what()`; on a timeout the names of the messages read, and `explain()`."""
        deadline = time.monotonic() + timeout
        while not what():
            assert time.monotonic() < deadline, (
                f"timed out; got {[n for n, _ in self.messages]}"
                f"{'; the reader ended: ' + self.ended if self.ended else ''} {explain()}"
            )
            time.sleep(0.01)

    def close(self) -> None:
        self._done.set()
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_RDWR)  # ends a read in progress
        self._thread.join(5)
        self.resp.close()
        self.conn.close()


def joined(samples: Sequence[Mapping[str, Any]], name: str) -> list[Any]:
    return [v for s in samples for v in s[name]]


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished `vfc-hil simulate` run of 3 s (1200 rows)."""
    out = tmp_path_factory.mktemp("view") / "sim"
    assert main(["simulate", "--duration", "3", "--no-figures", "--out", str(out)]) == 0
    return out


# --- decimation ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("period_s", "rate_hz", "stride"),
    [(0.0025, 50, 8), (0.0025, 400, 1), (0.0025, 1000, 1), (0.0025, 60, 7), (0.001, 30, 34),
     (0.01, 10, 10)],
)  # fmt: skip
def test_the_stride_is_the_fewest_cycles_that_keep_the_display_rate(
    period_s: float, rate_hz: float, stride: int
) -> None:
    assert display_stride(period_s, rate_hz) == stride
    assert 1 / (stride * period_s) <= rate_hz * (1 + 1e-9)
    assert stride == 1 or 1 / ((stride - 1) * period_s) > rate_hz


def test_replay_stride_keeps_at_most_max_points() -> None:
    assert replay_stride(0, 7999, 20000) == 1
    assert replay_stride(0, 19999, 20000) == 1
    assert replay_stride(0, 20000, 20000) == 2
    assert replay_stride(0, 1199, 150) == 8
    assert replay_stride(1, 300, 150) == 3  # by 2: 1, 2-3, ..., 300: 151 buckets


@settings(max_examples=200, deadline=None, database=None)
@given(
    first=st.integers(min_value=0, max_value=10_000),
    length=st.integers(min_value=1, max_value=100_000),
    most=st.integers(min_value=1, max_value=30_000),
)
def test_a_replay_never_has_more_points_than_asked(first: int, length: int, most: int) -> None:
    last = first + length - 1
    k = replay_stride(first, last, most)
    d = Decimator(k)
    got = feed.points(d.add(rows(range(first, last + 1)))) + feed.points(d.flush())
    assert got == feed.buckets(first, last, k) <= most
    assert k == 1 or feed.buckets(first, last, k - 1) > most  # and no coarser than needed


def test_a_bucket_gives_its_last_sample_and_its_largest_lateness() -> None:
    d = Decimator(4)
    late = [0.1, 0.9, 0.2, 0.3, 0.0, 0.0, 0.5, 0.0, 0.7, 0.1]
    out = d.add(rows(range(10), lateness=late, v1=[3.0] * 10, v2=[4.0] * 10))
    assert out["cycle"].tolist() == [3, 7]  # buckets 0-3, 4-7 complete; 8-9 open
    assert out["x1"].tolist() == [3.0, 7.0]
    assert out["lateness"].tolist() == [0.9, 0.5]
    assert out["v_speed"].tolist() == [5.0, 5.0]
    assert list(out) == list(feed.DISPLAY_FIELDS)
    rest = d.flush()
    assert rest["cycle"].tolist() == [9]
    assert rest["lateness"].tolist() == [0.7]
    assert feed.points(d.flush()) == 0  # nothing open any more


def test_buckets_go_by_cycle_number_across_batches_and_gaps() -> None:
    d = Decimator(4)
    got = [d.add(rows([0, 1])), d.add(rows([2])), d.add(rows([3, 4, 5])), d.add(rows([9, 10, 11]))]
    # 0-3 completes at 3; 4-5 ends when 9 (bucket 2) arrives, the gap 6-8 lost; 8-11 at 11.
    assert [g["cycle"].tolist() for g in got] == [[], [], [3], [5, 11]]


def test_an_unknown_lateness_does_not_hide_a_known_one() -> None:
    d = Decimator(3)
    out = d.add(rows(range(6), lateness=[math.nan, 2e-5, math.nan, math.nan, math.nan, math.nan]))
    assert out["lateness"][0] == 2e-5
    assert math.isnan(out["lateness"][1])
    assert feed.samples_data(out)["lateness"] == [2e-5, None]


@settings(max_examples=60, deadline=None, database=None)
@given(
    splits=st.lists(st.integers(min_value=1, max_value=97), min_size=1, max_size=60),
    rate=st.sampled_from([10.0, 33.0, 50.0, 100.0, 400.0]),
)
def test_however_the_batches_fall_the_points_are_the_same_and_within_the_rate(
    splits: list[int], rate: float
) -> None:
    period = 0.0025
    k = display_stride(period, rate)
    n = sum(splits)
    d = Decimator(k)
    parts, start = [], 0
    for size in splits:
        parts.append(d.add(rows(range(start, start + size))))
        start += size
    parts.append(d.flush())
    cycles = np.concatenate([p["cycle"] for p in parts]).tolist()
    expected = list(range(k - 1, n, k)) + ([n - 1] if n % k else [])
    assert cycles == expected
    # At most `rate` points a second of run time: one per k cycles, the last bucket perhaps short.
    run_time = n * period
    assert len(cycles) <= math.ceil(run_time * rate * (1 + 1e-9))


def test_a_full_queue_drops_its_oldest_samples_and_says_so() -> None:
    q = ClientQueue(3)
    q.put(Message(feed.STATUS, {"state": "running"}))
    q.put(Message(feed.SAMPLES, {"t": [1, 2]}, 2))
    q.put(Message(feed.SAMPLES, {"t": [3]}, 1))
    q.put(Message(feed.EVENT, {"kind": "fault"}))  # full: the oldest samples go
    got = q.get(0.0)
    assert got is not None
    assert [m.event for m in got] == ["status", "samples", "event"]
    assert q.dropped == 2
    data = json.loads(q.encode(got[1]).decode().split("data: ")[1])
    assert data == {"t": [3], "shown": 1, "client_dropped": 2}
    q.put(Message(feed.SAMPLES, {"t": [4]}, 1))
    again = q.get(0.0)
    assert again is not None
    data = json.loads(q.encode(again[0]).decode().split("data: ")[1])
    assert data == {"t": [4], "shown": 2, "client_dropped": 0}  # told once, not again
    q.close()
    assert q.get(0.0) is None


def test_a_late_page_gets_the_status_the_events_and_the_history() -> None:
    hub = Hub(stride=4, history_s=0.045, client_queue=100)
    hub.set_alive(True)
    hub.add_status({"schema": STATUS_SCHEMA, "state": "running"})
    hub.add_event({"kind": "state", "message": "running"})
    for start in range(0, 80, 8):  # 80 cycles, 0.2 s
        hub.add_batch(rows(range(start, start + 8)), dropped_before=1)
        hub.flush()
    page = hub.subscribe()
    got = page.get(0.0)
    assert got is not None
    assert [m.event for m in got] == ["alive", "status", "event", "samples"]
    history = got[-1].data
    # The points of the last 0.045 s of run time (from 0.1525 s, cycle 61), every 4th: the
    # push of cycles 56..63 is cut at that time.
    assert history["cycle"] == [63, 67, 71, 75, 79]
    assert (history["received"], history["dropped_before"], history["missing"]) == (80, 10, 0)


ENABLED = [{"node": n, "state": "operation enabled", "word": 0x0637} for n in (1, 2)]
AFTER_STOP = [  # the service's last status (publisher.drives_after_stop): drive 2 was silent
    {"node": 1, "state": "switch on disabled", "word": 0x0250, "answered_stop": True},
    {"node": 2, "state": None, "word": None, "answered_stop": False},
]


def test_a_page_opened_after_the_run_gets_the_service_gone_and_its_last_status() -> None:
    """What a page needs to show a finished run: the token gone, then the last status (its
    outcome, the drives after the stop) as the service sent it; a page open all along got the
    same in the order it came."""
    hub = Hub(stride=4, history_s=10.0, client_queue=100)
    hub.set_alive(True)
    along = hub.subscribe()
    hub.add_status({"schema": STATUS_SCHEMA, "state": "running", "drives": ENABLED})
    final = {"schema": STATUS_SCHEMA, "state": "stopped", "drives": AFTER_STOP}
    hub.add_status(final)
    hub.set_alive(False)
    after = hub.subscribe()
    got = after.get(0.0)
    assert got is not None
    assert [(m.event, m.data) for m in got] == [("alive", {"alive": False}), ("status", final)]
    seen = along.get(0.0)
    assert seen is not None
    assert [(m.event, m.data.get("state", m.data.get("alive"))) for m in seen] == [
        ("alive", True), ("status", "running"), ("status", "stopped"), ("alive", False)
    ]  # fmt: skip


def test_a_replay_s_last_status_has_no_state_for_a_drive_that_did_not_answer_the_stop(
    sim_dir: Path, tmp_path: Path
) -> None:
    """summary.json keeps a silent drive's last state with `answered_stop` false; the replay's
    last status, as the service's, has none for it."""
    run = tmp_path / "run"
    shutil.copytree(sim_dir, run)
    summary = json.loads((run / "summary.json").read_text())
    summary["outcome"] = "stopped"
    summary["drives"] = {
        "1": {"protocol": "cia402", "state": "switch on disabled", "word": 0x0250,
              "answered_stop": True},
        "2": {"protocol": "cia402", "state": "operation enabled", "word": 0x0637,
              "answered_stop": False},
    }  # fmt: skip
    (run / "summary.json").write_text(json.dumps(summary))
    r = load_replay(run, load_config(None, []))
    (status,) = [m.data for m in r.messages if m.event == "status"]
    assert (status["state"], status["drives"]) == ("stopped", AFTER_STOP)


def test_the_open_bucket_is_shown_when_the_service_goes() -> None:
    hub = Hub(stride=8, history_s=10.0, client_queue=100)
    page = hub.subscribe()
    hub.add_batch(rows(range(0, 13)), 0)  # 8-12 open: the run ended mid-bucket
    hub.flush()
    hub.set_alive(False)
    hub.flush()
    got = page.get(0.0)
    assert got is not None
    assert [(m.event, m.data.get("cycle")) for m in got] == [
        ("samples", [7]), ("alive", None), ("samples", [12])]  # fmt: skip


def test_cycles_that_start_again_reset_the_pages() -> None:
    hub = Hub(stride=2, history_s=10.0, client_queue=100)
    page = hub.subscribe()
    hub.add_event({"kind": "state", "message": "completed"})
    hub.add_batch(rows(range(0, 10)), 0)
    hub.add_batch(rows(range(12, 15)), 0)  # 2 missing, 14 open
    hub.flush()
    hub.add_batch(rows(range(0, 4)), 0)  # a new run
    hub.flush()
    got = page.get(0.0)
    assert got is not None
    events = [m.event for m in got]
    # The old run's open bucket (14) goes out before the reset.
    assert events == ["event", "samples", "samples", "reset", "samples"]
    assert got[1].data["cycle"] == [1, 3, 5, 7, 9, 13]
    before, last = got[2].data, got[4].data
    assert before["cycle"] == [14]
    assert before["missing"] == 2
    assert last["cycle"] == [1, 3]
    assert (last["received"], last["missing"]) == (4, 0)
    late = hub.subscribe().get(0.0)
    assert late is not None
    assert [m.event for m in late] == ["samples"]  # the old run's events and points are gone
    assert late[0].data["cycle"] == [1, 3]


def test_a_new_runs_start_up_events_before_its_first_sample_survive_the_reset() -> None:
    hub = Hub(stride=2, history_s=10.0, client_queue=100)
    hub.add_event({"kind": "state", "message": "running two_loop"})  # the old run's
    hub.add_batch(rows(range(0, 10)), 0)
    hub.add_event({"kind": "state", "message": "completed"})  # the old run's end
    hub.set_alive(False)  # its service goes
    hub.set_alive(True)  # the next one comes
    page = hub.subscribe()
    starting = {"kind": "state", "message": "starting: drives being configured"}
    running = {"kind": "state", "message": "running inverse_dynamics"}
    hub.add_event(starting)  # the new run's, before its first telemetry
    hub.add_event(running)
    hub.add_batch(rows(range(0, 4)), 0)  # the new run's cycles: a reset
    hub.flush()
    # The page cleared its list on reset: the new run's events, after the old service went,
    # come again; the old run's last one (before it went) does not.
    assert events_after_reset(hub, page) == [starting, running]


def events_after_reset(hub: Hub, page: Any) -> list[dict[str, Any]]:
    """The events `page` was sent after its reset; a page that comes now gets the same."""
    got = page.get(0.0)
    assert got is not None
    after = [m.data for m in got[[m.event for m in got].index("reset") + 1 :] if m.event == "event"]
    late = hub.subscribe().get(0.0)
    assert late is not None
    assert [m.data for m in late if m.event == "event"] == after
    return after


def test_the_old_runs_last_event_heard_after_its_service_went_is_not_the_new_runs() -> None:
    """The token's going and the events come on two key expressions: the old run's
    "completed" is often heard after its service went. Its `run` says whose it is."""
    hub = Hub(stride=2, history_s=10.0, client_queue=100)
    old = {"kind": "state", "message": "running two_loop", "seq": 1, "run": "a"}
    hub.add_event(old)
    hub.add_batch(rows(range(0, 10)), 0)
    hub.set_alive(False)  # heard first
    hub.add_event({"kind": "state", "message": "completed", "seq": 2, "run": "a"})
    hub.set_alive(True)
    page = hub.subscribe()
    starting = {"kind": "state", "message": "starting: drives", "seq": 0, "run": "b"}
    running = {"kind": "state", "message": "running inverse_dynamics", "seq": 1, "run": "b"}
    hub.add_event(starting)
    hub.add_event(running)
    hub.add_batch(rows(range(0, 4)), 0)  # the new run's cycles: a reset
    assert events_after_reset(hub, page) == [starting, running]


def test_a_page_counts_what_it_was_shown_from_the_reset() -> None:
    hub = Hub(stride=1, history_s=10.0, client_queue=100)
    page = hub.subscribe()
    hub.add_batch(rows(range(0, 10)), 0)
    hub.flush()
    hub.add_batch(rows(range(0, 4)), 0)  # a new run
    hub.flush()
    got = page.get(0.0)
    assert got is not None
    said = [page.encode(m) for m in got]
    assert [m.event for m in got] == ["samples", "reset", "samples"]
    assert [json.loads(b.split(b"data: ", 1)[1])["shown"] for b in (said[0], said[2])] == [10, 4]


# --- the scene ----------------------------------------------------------------------------
def test_info_draws_the_configured_field_and_limits() -> None:
    cfg = load_config(None, ["field.radius_m=0.15", "field.speed_mps=0.07",
                             "limits.torque_nm=[30, 4]", "view.history_s=12"])  # fmt: skip
    got = scene.info(scene.live_scene(cfg, "vfc/cicese", ["tcp/127.0.0.1:7447"]))
    got = json.loads(json.dumps(got))  # as served
    assert got["schema"] == "vfc-hil/view-info/1"
    assert (got["mode"], got["source"], got["arm"], got["key"]) == (
        "live", "tcp/127.0.0.1:7447", "cicese", "vfc/cicese")  # fmt: skip
    assert (got["controller"], got["protocol"], got["nodes"]) == (
        "inverse_dynamics", "cia402", [1, 2])  # fmt: skip
    assert got["period_s"] == 0.0025
    contour = np.array(got["contour"])
    assert cfg.field.center_m is not None
    c1, c2 = cfg.field.center_m
    np.testing.assert_allclose(np.hypot(contour[:, 0] - c1, contour[:, 1] - c2), 0.15, rtol=1e-12)
    assert contour[0].tolist() == pytest.approx(contour[-1].tolist(), abs=1e-15)  # closed
    arrows = np.array(got["arrows"])
    speed = np.hypot(arrows[:, 2], arrows[:, 3])
    np.testing.assert_allclose(speed, 0.07, rtol=1e-12)  # the circle field: |v| = V0 everywhere
    assert got["field_speed_mps"] == 0.07
    # The figure's grid over the same box: the same arrows.
    fld = CircleField(cfg.field.center_m, 0.15, 0.07, cfg.field.blend_width_m)
    box = field_box(fld, cfg.limits.workspace_m)
    assert box is not None
    grid, v, _ = field_arrows(fld, box)
    finite = np.isfinite(v[0])
    assert len(arrows) == int(finite.sum())
    np.testing.assert_array_equal(arrows[:, 0], grid[0][finite])
    np.testing.assert_array_equal(arrows[:, 2], v[0][finite])
    assert got["torque_limits_nm"] == [30.0, 4.0]
    assert got["settle_band_m"] == cfg.run.settle_band_m
    (a, b), (c, d) = cfg.limits.workspace_m
    assert got["workspace_m"] == {"x1": [a, b], "x2": [c, d]}
    assert got["history_s"] == 12.0
    assert got["max_points"] >= 12 * cfg.view.display_rate_hz
    assert got["can_stop"] is True
    # The arm the page draws: the controller's model's links (samples' x1, x2 come from them),
    # and what the page says of its decimation: 400 Hz shown at 50 points a second.
    assert got["link_lengths_m"] == list(cfg.arm.params.link_length_m) == [0.45, 0.45]
    assert (got["stride"], got["display_rate_hz"]) == (8, 50.0)


# --- replay -------------------------------------------------------------------------------
def replay_app(run_dir: Path, cfg: Config) -> ViewApp:
    r = load_replay(run_dir, cfg)
    return ViewApp(scene.info(r.scene), replay=r.messages)


def read_replay(server: ViewServer) -> list[tuple[str, dict[str, Any]]]:
    stream = Stream(server)
    try:
        stream.wait(lambda: stream.of("end"))
        return list(stream.messages)
    finally:
        stream.close()


def test_a_replay_streams_the_run_s_rows_at_the_stride(sim_dir: Path) -> None:
    cfg = load_config(None, ["view.replay_max_points=150"])
    log = read_samples(sim_dir / "samples.csv")
    n = len(log["t"])
    k = replay_stride(0, n - 1, 150)
    assert k == 8  # 1200 rows
    with serving(replay_app(sim_dir, cfg)) as server:
        status, _, body = request(server, "GET", "/api/info")
        messages = read_replay(server)
    info = json.loads(body)
    assert status == 200
    assert (info["mode"], info["source"], info["can_stop"]) == ("replay", str(sim_dir), False)
    assert info["field_speed_mps"] == 0.1
    assert info["torque_limits_nm"] is not None
    assert (info["stride"], info["display_rate_hz"]) == (k, None)
    assert info["link_lengths_m"] == [0.45, 0.45]  # the run's config.yaml's arm
    names = [name for name, _ in messages]
    samples = [d for name, d in messages if name == "samples"]
    assert names == ["samples"] * len(samples) + ["event"] * (len(names) - len(samples) - 2) + [
        "status", "end"]  # fmt: skip
    at = list(range(k - 1, n, k))  # 1200 = 150 x 8: no short bucket at the end
    for name in ("t", "q1", "q2", "x1", "x2", "e_c", "speed", "tau1", "tau2"):
        assert joined(samples, name) == log[name][at].tolist(), name
    assert joined(samples, "cycle") == at
    assert joined(samples, "v_speed") == np.hypot(log["v1"][at], log["v2"][at]).tolist()
    assert set(joined(samples, "lateness")) == {None}  # samples.csv has none
    assert samples[-1]["received"] == n
    assert samples[-1]["shown"] == len(at)
    events = [d for name, d in messages if name == "event"]
    assert events == read_events(sim_dir)
    final = messages[-2][1]
    assert final["schema"] == STATUS_SCHEMA
    assert final["state"] == "completed"
    assert final["cycle"] == n - 1
    assert final["e_c"] == log["e_c"][-1]


def test_a_recording_s_lateness_is_the_bucket_s_largest(sim_dir: Path, tmp_path: Path) -> None:
    run = tmp_path / "rec"
    shutil.copytree(sim_dir, run)
    n = len(read_samples(run / "samples.csv")["t"])
    rng = np.random.default_rng(7)
    late = rng.uniform(0, 1e-4, n)
    lines = ["t,cycle,lateness,drive_word1,drive_word2"]
    lines += [f"{i * 0.0025!r},{i},{float(late[i])!r},{i % 5},39" for i in range(n)]
    (run / "telemetry.csv").write_text("\n".join(lines) + "\n")
    cfg = load_config(None, ["view.replay_max_points=300"])  # stride 4
    with serving(replay_app(run, cfg)) as server:
        samples = [d for name, d in read_replay(server) if name == "samples"]
    assert joined(samples, "lateness") == late.reshape(-1, 4).max(axis=1).tolist()
    assert joined(samples, "drive_word1") == [(i * 4 + 3) % 5 for i in range(n // 4)]
    assert set(joined(samples, "drive_word2")) == {39}


def test_a_recording_replays_with_its_lateness_events_and_last_status(tmp_path: Path) -> None:
    port = free_port()
    cfg = config(port, "run.duration_s=2")
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    session = open_session([], [f"tcp/127.0.0.1:{port}"])
    out = tmp_path / "rec"
    code: list[int] = []
    recorder = threading.Thread(target=lambda: code.append(
        commands.record(session, keys, out, None, None)))  # fmt: skip
    try:
        recorder.start()
        thread, _ = start_run(cfg, tmp_path / "run", lockstep=True)
        thread.join(60)
        recorder.join(60)
    finally:
        close_quietly(session)
    assert code == [0]
    recording = json.loads((out / "recording.json").read_text())
    r = load_replay(out, load_config(None, ["view.replay_max_points=100"]))
    info = scene.info(r.scene)
    assert (info["arm"], info["key"], info["controller"]) == (cfg.arm.name, keys.base,
                                                              "inverse_dynamics")  # fmt: skip
    assert info["contour"] == []
    assert info["torque_limits_nm"] is None
    assert info["link_lengths_m"] is None  # no config.yaml: the page draws no arm
    samples = [m.data for m in r.messages if m.event == "samples"]
    log = read_samples(out / "samples.csv")
    extra = np.loadtxt(out / "telemetry.csv", delimiter=",", skiprows=1, ndmin=2)
    first, last = int(log["cycle"][0]), int(log["cycle"][-1])
    k = replay_stride(first, last, 100)
    ends = [i for i, c in enumerate(log["cycle"].astype(int)) if c % k == k - 1 or c == last]
    assert joined(samples, "cycle") == log["cycle"][ends].astype(int).tolist()
    assert joined(samples, "x1") == log["x1"][ends].tolist()
    starts = [0, *[e + 1 for e in ends[:-1]]]
    late = [float(extra[a : b + 1, 2].max()) for a, b in zip(starts, ends, strict=True)]
    assert joined(samples, "lateness") == late
    assert joined(samples, "drive_word2") == extra[ends, 4].astype(int).tolist()
    assert [m.data for m in r.messages if m.event == "event"] == recording["events"]
    assert [m.data for m in r.messages if m.event == "status"] == [recording["last_status"]]
    assert r.messages[-1].event == "end"


# --- the request checks -------------------------------------------------------------------
def test_files_are_served_with_their_type_and_the_csp(sim_dir: Path) -> None:
    with serving(replay_app(sim_dir, load_config(None))) as server:
        status, resp, body = request(server, "GET", "/")
        assert status == 200
        assert b"<html" in body
        assert resp.getheader("Content-Type") == "text/html; charset=utf-8"
        assert resp.getheader("Content-Security-Policy") == CSP
        assert resp.getheader("Cache-Control") == "no-cache"
        status, resp, body = request(server, "GET", "/static/index.html")
        assert status == 200
        assert b"<html" in body
        for path in (
            "/static/../server.py",
            "/static/%2e%2e/server.py",
            "/static/..%2fserver.py",
            "/static/",
            "/static//etc/passwd",
            "/nothing",
            "/static/nothing.js",
        ):
            status, _, _ = request(server, "GET", path)
            assert status == 404, path
        status, _, _ = request(server, "GET", "/api/info", headers={"Host": "evil.example:80"})
        assert status == 403
        status, _, _ = request(server, "GET", "/", headers={"Host": f"evil.example:{server.port}"})
        assert status == 403
        for host in (f"localhost:{server.port}", f"[::1]:{server.port}"):
            status, _, _ = request(server, "GET", "/api/info", headers={"Host": host})
            assert status == 200, host


def test_the_stop_takes_same_origin_json_only(sim_dir: Path) -> None:
    with serving(replay_app(sim_dir, load_config(None))) as server:
        origin = f"http://127.0.0.1:{server.port}"
        status, _, _ = request(server, "POST", "/api/stop", b"reason=x",
                               {"Content-Type": "application/x-www-form-urlencoded"})  # fmt: skip
        assert status == 415
        status, body = post_stop(server, "x", Origin="http://evil.example")
        assert status == 403
        assert not body["ok"]
        status, _, _ = request(server, "POST", "/api/stop", b"not json",
                               {"Content-Type": "application/json"})  # fmt: skip
        assert status == 400
        status, _ = post_stop(server, "")
        assert status == 400
        status, body = post_stop(server, "x", Origin=origin)
        assert status == 409
        assert body == {"ok": False, "message": "a replay has no run to stop"}


def test_the_stop_says_when_no_service_listens() -> None:
    port = free_port()
    session = open_session([f"tcp/127.0.0.1:{port}"], [])
    keys = Keys("vfc", "nobody")
    try:
        stop = zenoh_stop(session, keys, wait_s=0.2)
        app = ViewApp({}, hub=Hub(8, 1.0, 8), stop=stop)
        with serving(app) as server:
            status, body = post_stop(server, "x")
    finally:
        close_quietly(session)
    assert status == 503
    assert body == {"ok": False, "message": "no service subscribed to vfc/nobody/cmd/stop within "
                    "0.2 s"}  # fmt: skip


# --- live ---------------------------------------------------------------------------------
@contextlib.contextmanager
def live_view(cfg: Config, port: int, *also: str) -> Iterator[tuple[ViewServer, Hub, Keys]]:
    """A view of the service on `port` (and connected to the endpoints `also`)."""
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    ep = f"tcp/127.0.0.1:{port}"
    session = open_session([], [ep, *also])
    v = cfg.view
    hub = Hub(display_stride(cfg.loop.period_s, v.display_rate_hz), v.history_s, v.client_queue)
    live = LiveFeed(session, keys, hub, v.push_interval_s)
    try:
        live.start()
        app = ViewApp(scene.info(scene.live_scene(cfg, keys.base, [ep])), hub=hub,
                      stop=zenoh_stop(session, keys))  # fmt: skip
        with serving(app) as server:
            yield server, hub, keys
    finally:
        live.close()
        close_quietly(session)


def test_the_reader_goes_on_reading_a_stream_quiet_for_longer_than_its_socket_timeout() -> None:
    """The live tests' reader must outlast a slow start: a run on a loaded machine may say
    nothing for seconds before its first status."""
    hub = Hub(8, 1.0, 8)
    with serving(ViewApp({}, hub=hub)) as server:
        stream = Stream(server)
        try:
            time.sleep(QUIET_S)
            hub.add_status({"schema": STATUS_SCHEMA, "state": "running"})
            stream.wait(lambda: stream.of("status"))
        finally:
            stream.close()


def test_a_live_page_gets_every_published_sample_decimated_and_the_status_as_is(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sent: list[dict[str, Any]] = []
    original = TelemetryPublisher.status_message

    def spy(self: TelemetryPublisher) -> dict[str, Any]:
        status = original(self)
        sent.append(json.loads(encode_json(status)))  # as it goes on the wire
        return status

    monkeypatch.setattr(TelemetryPublisher, "status_message", spy)
    port = free_port()
    # 4 s lockstep: 1600 samples, fewer than the publisher keeps for its first subscriber, so
    # the view (the only one) gets them all.
    cfg = config(port, "run.duration_s=4", "zenoh.status_interval_s=0.02",
                 "view.client_queue=100000", "view.history_s=1")  # fmt: skip
    with live_view(cfg, port) as (server, hub, _):
        stream = Stream(server)
        try:
            thread, result = start_run(cfg, tmp_path / "run", lockstep=True)
            thread.join(60)
            assert not thread.is_alive()
            outcome = result[0]
            assert outcome.result.outcome == "completed"
            assert outcome.telemetry is not None
            published = outcome.telemetry["published"]
            stream.wait(lambda: any(s["received"] == published for s in stream.of("samples")))
            stream.wait(lambda: stream.of("alive") and not stream.of("alive")[-1]["alive"])
            stream.wait(lambda: joined(stream.of("samples"), "cycle")[-1:] == [published - 1])
            stream.wait(lambda: stream.of("status")[-1:] == sent[-1:])
            # A page opened after the run: what it missed, at once.
            late = Stream(server)
            try:
                late.wait(lambda: late.of("samples"))
            finally:
                late.close()
        finally:
            stream.close()
    assert [name for name, _ in late.messages][:2] == ["alive", "status"]
    assert late.of("alive") == [{"alive": False}]
    assert late.of("status") == stream.of("status")[-1:]
    assert late.of("event") == stream.of("event")
    history = late.of("samples")[0]
    t = joined(stream.of("samples"), "t")
    kept = [x for x in t if x >= t[-1] - cfg.view.history_s]  # the last second, exactly
    assert history["t"] == kept
    assert len(kept) < len(t)
    assert history["cycle"] == joined(stream.of("samples"), "cycle")[-len(kept) :]
    log = read_samples(tmp_path / "run" / "samples.csv")
    assert published == len(log["t"]) == 1600
    samples = stream.of("samples")
    k = display_stride(cfg.loop.period_s, cfg.view.display_rate_hz)
    at = list(range(k - 1, published, k))
    assert joined(samples, "cycle") == at
    for name in ("t", "q1", "q2", "x1", "x2", "e_c", "speed", "tau1", "tau2"):
        assert joined(samples, name) == log[name][at].tolist(), name
    assert all(w is not None for w in joined(samples, "drive_word1"))
    last = samples[-1]
    assert (last["received"], last["dropped_before"], last["missing"]) == (published, 0, 0)
    assert last["shown"] == len(at)
    assert last["client_dropped"] == 0
    assert hub.received == published
    # Status and events as the service sent them: all of them since the view matched.
    statuses = stream.of("status")
    assert len(statuses) >= 2
    assert statuses == sent[-len(statuses) :]
    events = stream.of("event")
    kept = outcome.events.events
    assert events
    assert events == kept[-len(events) :]
    assert events[-1]["message"] == "completed"


def test_the_stop_button_stops_a_real_time_run(tmp_path: Path) -> None:
    port = free_port()
    cfg = config(port, "run.duration_s=30")
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    # A second listener on cmd/stop, that the view connects to too (peers do not relay).
    spy_ep = f"tcp/127.0.0.1:{free_port()}"
    spy = open_session([spy_ep], [])
    heard: list[bytes] = []
    sub = spy.declare_subscriber(keys.cmd_stop, lambda s: heard.append(s.payload.to_bytes()))
    try:
        with live_view(cfg, port, spy_ep) as (server, _, _):
            stream = Stream(server)
            thread, result = start_run(cfg, tmp_path / "run", lockstep=False)
            try:
                stream.wait(
                    lambda: any(s["state"] == "running" for s in stream.of("status")),
                    explain=lambda: (
                        f"(the run {'runs' if thread.is_alive() else 'ended'}: {result}; "
                        f"the view's threads: {sorted(t.name for t in threading.enumerate())})"
                    ),
                )
                origin = f"http://127.0.0.1:{server.port}"
                status, body = post_stop(server, "view test", Origin=origin)
            finally:
                thread.join(60)
                stream.close()
    finally:
        undeclare_quietly(sub)
        close_quietly(spy)
    assert status == 200
    assert body["ok"]
    assert body["message"].startswith("stop sent: ")
    assert not thread.is_alive()
    r = result[0].result
    assert (r.outcome, r.stop_reason) == ("stopped", "remote stop (view test)")
    assert heard == [b"view test"]  # the payload `vfc-hil stop --reason 'view test'` puts


# --- the command line ---------------------------------------------------------------------
def test_a_port_in_use_is_one_line_and_exit_2(
    sim_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["view", str(sim_dir), "--port", str(port)]) == 2
    err = capsys.readouterr().err
    why = "Address already in use"
    assert err == f"vfc-hil: error: cannot serve on 127.0.0.1 (--port {port}): {why}\n"


def test_not_a_run_directory_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vfc-hil: error: {tmp_path}: not a run directory")
    assert err.count("\n") == 1


def test_a_configured_host_that_is_not_loopback_is_refused(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["view", "--set", "view.host=192.168.1.5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vfc-hil: error: --set: view.host: '192.168.1.5' is not a loopback")
    assert err.count("\n") == 1


def test_a_wildcard_host_is_refused(sim_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", str(sim_dir), "--host", "0.0.0.0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vfc-hil: error: --host '0.0.0.0': give the address others reach")
    assert err.count("\n") == 1


@pytest.mark.parametrize("mode", ["replay", "live"])
def test_sigterm_ends_the_view_with_130_and_frees_the_port(
    mode: str, sim_dir: Path, tmp_path: Path
) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"  # nobody there: the view waits for a service
    where = [str(sim_dir)] if mode == "replay" else ["--zenoh-connect", ep]
    argv = [sys.executable, "-m", "vfc_hil", "view", *where, "--port", "0"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert proc.stdout is not None
        line = first_line(proc.stdout, WAIT_S)
        assert line.startswith("vfc-hil view: http://127.0.0.1:"), line
        port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        text = f"({'replay ' + str(sim_dir) if mode == 'replay' else 'live vfc/cicese via'}"
        assert text in line
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", "/api/stream")  # an open stream must not hold the process
        assert conn.getresponse().status == 200
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(15) == 130
        conn.close()
        with socket.socket() as probe, pytest.raises(ConnectionRefusedError):
            probe.connect(("127.0.0.1", port))
        assert proc.stderr is not None
        assert "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


# --- the live feed on its own -------------------------------------------------------------
def test_a_late_view_lists_what_was_said_before_it_and_a_bug_does_not_freeze_it() -> None:
    """The service said two events before the view came: the view lists them first. A hub
    that fails once is reported, one line, and the next status still reaches the page."""
    a, ep = tt.listen_session()
    b = open_session([], [ep])
    assert tt.wait_for(lambda: bool(a.info.peers_zid()) and bool(b.info.peers_zid()))
    pub = TelemetryPublisher(a, tt.KEYS, tt.settings())
    pub.start()
    pub.event("state", "starting: drives being configured")
    pub.event("state", "running two_loop", t=0.0, cycle=0)

    class Flaky(Hub):
        failed = False

        def add_status(self, status: dict[str, Any]) -> None:
            if not Flaky.failed:
                Flaky.failed = True
                raise RuntimeError("a bug")
            super().add_status(status)

    hub = Flaky(1, 10.0, 64)
    said: list[str] = []
    live = LiveFeed(b, tt.KEYS, hub, 0.05, on_reject=said.append)
    live.start()
    try:
        page = hub.subscribe()
        got: list[Message] = []

        def has(name: str) -> bool:
            got.extend(page.get(0.05) or [])
            return any(m.event == name for m in got)

        assert tt.wait_for(lambda: has(feed.STATUS), 10.0)  # the one after the failed one
        events = [m.data["message"] for m in got if m.event == feed.EVENT]
        assert events == ["starting: drives being configured", "running two_loop"]
        assert said == ["skipping a message on the view's feed: a bug"]
    finally:
        live.close()
        pub.close()
        close_quietly(b)
        close_quietly(a)
