"""`vfc-hil view`'s page in a real browser, against a real service: it loads with nothing
leaving 127.0.0.1, draws a lockstep run as it publishes, shows the drives' states and an
injected fault, stops a real-time run with its button (then shows the drives as the stop left
them, to a page opened after the run too, and no live controls), greys what a killed service
last said, and draws a finished run's replay: the arm, the e_C plot in the steady state's
millimetres once the approach is over, the zoom and its way back, and counts that say what
they count."""

from __future__ import annotations

import json
import math
import re
import signal
from pathlib import Path
from typing import Final

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import Arm, PageWatch, Processes, watched_page
from tests.conftest import SimulateFn
from vfc_hil.exitcodes import EXIT_FAULT
from vfc_hil.rundir.samples import read_samples
from vfc_hil.view.feed import replay_stride

pytestmark = pytest.mark.browser

PLOTS: Final = ("xy", "ec", "speed", "tau", "lateness")
TIME_PLOTS: Final = PLOTS[1:]
# Playwright's timeouts are in ms. The service's start-up (SDO configuration of both drives)
# and a loaded machine make the first data take seconds.
FIRST_DATA_MS: Final = 30_000
STEP_MS: Final = 15_000
RUN_EXIT_S: Final = 30.0
NO_VALUE: Final = "\N{EN DASH}"  # what the page shows before it knows a value
STOP_REASON: Final = "stop button of vfc-hil view"  # view.js' STOP_REASON
# Lockstep runs ~10x faster than real time: 60 s of run time last seconds, long enough for the
# page to be read twice while they publish, and ended by SIGTERM after.
LOCKSTEP_S: Final = "60"
FAULT_AT_S: Final = 30.0
MAX_EVENTS: Final = 200  # view.js' MAX_EVENTS: the page lists and marks the newest this many
REAL_TIME_S: Final = "5"  # 2000 samples at 400 Hz, every one drawn
SWITCHED_OFF: Final = "switch on disabled"  # CiA 402: what the stop leaves a drive in
NO_ANSWER: Final = "unknown (no answer to the stop)"  # view.js' NO_ANSWER
LAST_KNOWN: Final = " (last known)"  # view.js' LAST_KNOWN
OK_COLOUR: Final = "rgb(21, 128, 61)"  # view.css' --ok (#15803d): a live "operation enabled"
MUTED_COLOUR: Final = "rgb(107, 114, 128)"  # view.css' --muted (#6b7280)
SILENT_AT_S: Final = "2"  # drive 1 of a real-time run falls silent then, well after the view came
ZOOM_HINT: Final = (  # view.js' ZOOM_HINT
    "time plots: drag across one to zoom all of them in time; double-click to follow the data again"
)
LINK_COLOUR: Final = [51, 65, 85, 255]  # view.js' COLOURS.link (#334155), opaque
LINK_LENGTHS_M: Final = (0.45, 0.45)  # arm.yaml's arm.link_length_m
BAND_M: Final = 0.005  # arm.yaml's run.settle_band_m
Y_RANGE_PAD: Final = 0.05  # view.js' Y_RANGE_PAD: the margin of a y range, of its span
# A steady state's e_C is millimetres; the approach starts 250 mm off the contour.
STEADY_SPAN_MM: Final = 20.0
APPROACH_MM: Final = -200.0


def colour(page: Page, selector: str) -> str:
    return str(page.eval_on_selector(selector, "(el) => getComputedStyle(el).color"))


def expect_gone_with_drives(page: Page, states: dict[int, str], words: dict[int, str]) -> None:
    """The page of a service that stopped and went: its outcome, each drive's state after the
    stop (none greyed as last known), and no live control."""
    expect(page.locator("#alive")).to_have_text("service: gone", timeout=STEP_MS)
    expect(page.locator("#state")).to_have_text("stopped")
    expect(page.locator("#outcome")).to_have_text("stopped")
    for node, text in states.items():
        expect(page.locator(f"#drive-{node}-state")).to_have_text(text)
        expect(page.locator(f"#drive-{node}-word")).to_have_text(words[node])
        expect(page.locator(f"#drive-{node}")).to_have_attribute("data-stale", "false")
        assert colour(page, f"#drive-{node}-state") != OK_COLOUR, node
    expect(page.locator("#stop")).to_be_disabled()


def points(page: Page) -> dict[str, int]:
    """Every plot's point count, read at one instant (between two of the page's redraws)."""
    counts = page.evaluate(
        "(plots) => plots.map((p) => +document.querySelector(`#plot-${p}`).dataset.points)",
        list(PLOTS),
    )
    return dict(zip(PLOTS, counts, strict=True))


def y_range(page: Page, plot: str) -> tuple[float, float]:
    """The y range uPlot drew the plot with (its scale, as the page tells it)."""
    el = page.locator(f"#plot-{plot}")
    return float(el.get_attribute("data-y-min") or "nan"), float(
        el.get_attribute("data-y-max") or "nan"
    )


def arm_drawn(page: Page) -> list[list[float]]:
    """The arm the x-y plot drew: base, elbow, tip in m."""
    return json.loads(page.get_attribute("#plot-xy", "data-arm") or "null")  # type: ignore[no-any-return]


def open_page(watch: PageWatch, url: str) -> Page:
    page = watch.page
    page.goto(url)
    expect(page.locator("#conn")).to_have_attribute("data-state", "open", timeout=STEP_MS)
    return page


def test_the_page_loads_with_nothing_leaving_the_machine(
    watch: PageWatch, procs: Processes, arm: Arm
) -> None:
    """No service yet: the page has its info, its stream, its plots, and loads only its own."""
    _, url = procs.view(*arm.view_args())
    page = open_page(watch, url)
    expect(page.locator("#mode")).to_have_text("live")
    expect(page.locator("#key")).to_have_text(f"vfc/{arm.name}")
    expect(page.locator("#source")).to_have_text(arm.endpoint)
    expect(page.locator("#stop")).to_be_visible()
    expect(page.locator("#stop")).to_be_enabled()
    expect(page.locator("#band")).to_have_text("±5.0 mm")  # run.settle_band_m: 0.005 m
    expect(page.locator("#tau-limits")).to_have_text("±150.00, ±15.00 N·m")  # limits.torque_nm
    for node in (1, 2):
        expect(page.locator(f"#drive-{node}-state")).to_have_text(NO_VALUE)
    assert points(page) == dict.fromkeys(PLOTS, 0)
    # uPlot made its plots (it would not without its script, or under a CSP it breaks).
    expect(page.locator("#plot-ec .uplot canvas")).to_have_count(1)
    paths = {re.sub(r"^http://127\.0\.0\.1:\d+", "", u) for u in watch.requests}
    static = ["view.js", "view.css", "vendor/uplot/uPlot.iife.min.js", "vendor/uplot/uPlot.min.css"]
    assert {"/", "/api/info", "/api/stream", *(f"/static/{f}" for f in static)} <= paths, paths
    watch.assert_clean()


def test_the_guard_refuses_and_records_a_request_off_the_machine(browser: Browser) -> None:
    """The instrument of the test above: a request elsewhere is refused and recorded."""
    with watched_page(browser) as w:
        w.page.set_content("<p>nothing</p>")
        w.page.evaluate("fetch('http://192.0.2.1/x').catch(() => null)")
        w.page.wait_for_timeout(200)
        assert w.refused == ["http://192.0.2.1/x"]


def test_the_plots_update_while_a_lockstep_run_publishes(
    tmp_path: Path, watch: PageWatch, procs: Processes, arm: Arm
) -> None:
    # A history longer than the run: the point counts then grow as long as it publishes.
    _, url = procs.view(*arm.view_args("--set", "view.history_s=600"))
    page = open_page(watch, url)
    run = procs.start("run", *arm.run_args(tmp_path / "run", "--lockstep", "--duration",
                                           LOCKSTEP_S))  # fmt: skip
    page.wait_for_function(
        "() => +document.querySelector('#plot-ec').dataset.points > 0", timeout=FIRST_DATA_MS
    )
    first = points(page)
    page.wait_for_function(
        f"() => +document.querySelector('#plot-ec').dataset.points > {first['ec']}",
        timeout=STEP_MS,
    )
    second = points(page)
    assert run.popen.poll() is None, run.describe()  # still publishing: this was live
    # One window of time drawn in every plot, and a larger one the second time.
    assert len(set(first.values())) == len(set(second.values())) == 1, (first, second)
    assert 0 < first["ec"] < second["ec"], (first, second)
    expect(page.locator("#state")).to_have_text("running")
    expect(page.locator("#alive")).to_have_attribute("data-alive", "true")
    expect(page.locator("#controller")).not_to_have_text(NO_VALUE)
    assert int(page.text_content("#received") or "0") > 0
    # Once the approach is over the e_C plot's y range is the steady state's millimetres.
    expect(page.locator("#ec-range")).to_have_attribute("data-follows", "true", timeout=STEP_MS)
    page.wait_for_function(
        f"""() => {{
            const d = document.querySelector('#plot-ec').dataset;
            return d.yMax - d.yMin < {STEADY_SPAN_MM};
        }}""",
        timeout=STEP_MS,
    )
    lo, hi = y_range(page, "ec")
    assert lo <= -BAND_M * 1e3, lo  # the band stays in view
    assert hi >= BAND_M * 1e3, hi
    # The arm is drawn, its links as long as the configuration's.
    base, elbow, tip = arm_drawn(page)
    assert base == [0, 0]
    assert math.dist(base, elbow) == pytest.approx(LINK_LENGTHS_M[0], abs=1e-12)
    assert math.dist(elbow, tip) == pytest.approx(LINK_LENGTHS_M[1], abs=1e-12)
    counts = page.text_content("#counts") or ""
    assert re.fullmatch(r"\d+ samples received by the view, \d+ shown here \(1 in 8 cycles: "
                        r"view\.display_rate_hz 50\)\.", counts), counts  # fmt: skip
    watch.assert_clean()


def test_drive_states_and_an_injected_fault_appear(
    tmp_path: Path, watch: PageWatch, procs: Processes, arm: Arm
) -> None:
    _, url = procs.view(*arm.view_args())
    page = open_page(watch, url)
    run = procs.start("run", *arm.run_args(tmp_path / "run", "--lockstep", "--duration",
                      LOCKSTEP_S, "--inject", f"drive-fault:2@{FAULT_AT_S}"))  # fmt: skip
    # Checked at every frame: a fast lockstep run is in operation for a second or two only.
    words = page.wait_for_function(
        """() => {
            const cell = (n, what) => document.getElementById(`drive-${n}-${what}`).textContent;
            const on = [1, 2].every((n) => cell(n, "state") === "operation enabled");
            return on && [1, 2].map((n) => cell(n, "word"));
        }""",
        timeout=FIRST_DATA_MS,
    ).json_value()
    for word in words:  # CiA 402: operation enabled is statusword xxxx xxxx x01x 0111
        assert re.fullmatch(r"0x[0-9a-f]{4}", word), word
        assert int(word, 16) & 0x6F == 0x27, word
    fault = page.locator("#events li", has_text="drive 2: EMCY 0x5000")
    expect(fault).to_have_count(1, timeout=STEP_MS)
    expect(fault).to_have_attribute("data-kind", "stop")
    expect(fault.locator(".t")).to_have_text(f"t {FAULT_AT_S:.3f} s")
    assert run.popen.wait(RUN_EXIT_S) == EXIT_FAULT, run.describe()
    expect(page.locator("#state")).to_have_text("stopped", timeout=STEP_MS)
    expect(page.locator("#outcome")).to_have_text("stopped")
    for p in TIME_PLOTS:  # the stop is marked on each time plot, though after its last point
        assert int(page.get_attribute(f"#plot-{p}", "data-markers") or "0") >= 1, p
    watch.assert_clean()


def test_the_stop_button_stops_a_real_time_run(
    tmp_path: Path, watch: PageWatch, procs: Processes, arm: Arm
) -> None:
    out = tmp_path / "run"
    run = procs.start("run", *arm.run_args(out, "--duration", "30"))
    _, url = procs.view(*arm.view_args())
    page = open_page(watch, url)
    expect(page.locator("#state")).to_have_text("running", timeout=FIRST_DATA_MS)
    assert run.popen.poll() is None, run.describe()
    page.click("#stop")
    result = page.locator("#stop-result")
    expect(result).to_have_text(re.compile(r"^stop sent"), timeout=STEP_MS)
    expect(result).to_have_attribute("data-ok", "true")
    assert run.popen.wait(RUN_EXIT_S) == EXIT_FAULT, run.describe()
    reason = f"remote stop ({STOP_REASON})"
    assert reason in run.err(), run.describe()
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["outcome"], summary["stop_reason"]) == ("stopped", reason)
    expect(page.locator("#state")).to_have_text("stopped", timeout=STEP_MS)
    expect(page.locator("#events li[data-kind=stop]").first).to_contain_text(STOP_REASON)
    # The drives as the stop left them (both answered it), no longer "operation enabled"; the
    # button off beside "service: gone".
    switched_off = {1: SWITCHED_OFF, 2: SWITCHED_OFF}
    expect_gone_with_drives(page, switched_off, dict.fromkeys(switched_off, "0x0250"))
    watch.assert_clean()


def test_a_page_opened_after_the_run_shows_the_drives_as_the_stop_left_them(
    tmp_path: Path, watch: PageWatch, procs: Processes, arm: Arm
) -> None:
    """Drive 1 of a real-time run falls silent; the run stops, drive 2 answers the stop and
    drive 1 does not. A page opened once the service has gone shows the outcome, drive 2
    switched off, drive 1's state unknown (not its "operation enabled" of before the stop) and
    the stop button off."""
    _, url = procs.view(*arm.view_args())
    run = procs.start("run", *arm.run_args(tmp_path / "run", "--duration", "30",
                      "--inject", f"silent-drive:1@{SILENT_AT_S}"))  # fmt: skip
    assert run.popen.wait(RUN_EXIT_S) == EXIT_FAULT, run.describe()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    answered = {n: d["answered_stop"] for n, d in summary["drives"].items()}
    assert answered == {"1": False, "2": True}, summary["drives"]
    page = open_page(watch, url)
    expect_gone_with_drives(page, {1: NO_ANSWER, 2: SWITCHED_OFF}, {1: NO_VALUE, 2: "0x0250"})
    expect(page.locator("#events li[data-kind=stop]").last).to_contain_text(summary["stop_reason"])
    watch.assert_clean()


def test_a_killed_service_leaves_its_last_states_greyed_and_no_stop_button(
    tmp_path: Path, watch: PageWatch, procs: Processes, arm: Arm
) -> None:
    """A service killed mid-run sends no final status: the page keeps what it last said, marked
    "last known" and greyed, never a live "operation enabled" in green; its button goes off."""
    _, url = procs.view(*arm.view_args())
    page = open_page(watch, url)
    run = procs.start("run", *arm.run_args(tmp_path / "run", "--duration", "30"))
    for node in (1, 2):
        cell = page.locator(f"#drive-{node}-state")
        expect(cell).to_have_text("operation enabled", timeout=FIRST_DATA_MS)
        assert colour(page, f"#drive-{node}-state") == OK_COLOUR  # live: green
    expect(page.locator("#stop")).to_be_enabled()
    run.popen.send_signal(signal.SIGKILL)
    run.popen.wait(RUN_EXIT_S)
    expect(page.locator("#alive")).to_have_text("service: gone", timeout=STEP_MS)
    expect(page.locator("#state")).to_have_text("running" + LAST_KNOWN)
    for node in (1, 2):
        expect(page.locator(f"#drive-{node}-state")).to_have_text("operation enabled" + LAST_KNOWN)
        expect(page.locator(f"#drive-{node}")).to_have_attribute("data-stale", "true")
        assert colour(page, f"#drive-{node}-state") == MUTED_COLOUR, node
    assert colour(page, "#state") == MUTED_COLOUR
    expect(page.locator("#stop")).to_be_disabled()
    watch.assert_clean()


@pytest.mark.parametrize("config_yaml", ["kept", "removed"])
def test_a_replay_draws_a_finished_run(
    simulate_cli: SimulateFn, watch: PageWatch, procs: Processes, config_yaml: str
) -> None:
    """Removed: the view knows no contour, field or limits, and draws the samples."""
    summary = simulate_cli("arm.yaml", "--duration", "2")
    run_dir = Path(summary["_run_dir"])
    if config_yaml == "removed":
        (run_dir / "config.yaml").unlink()
    rows = len(read_samples(run_dir / "samples.csv")["t"])
    _, url = procs.view(str(run_dir))
    page = watch.page
    page.goto(url)
    expect(page.locator("#conn")).to_have_attribute("data-state", "ended", timeout=STEP_MS)
    # A 2 s run is 800 samples, fewer than view.replay_max_points: every one is drawn.
    page.wait_for_function(
        f"() => +document.querySelector('#plot-ec').dataset.points === {rows}", timeout=STEP_MS
    )
    assert points(page) == dict.fromkeys(PLOTS, rows)
    expect(page.locator("#mode")).to_have_text("replay")
    # The arm needs its link lengths, from the run's config.yaml.
    assert (arm_drawn(page) is None) == (config_yaml == "removed")
    expect(page.locator("#outcome")).to_have_text(summary["outcome"])
    expect(page.locator("#state")).to_have_text(summary["outcome"])
    expect(page.locator("#stop")).to_be_hidden()
    # The run's events (events.jsonl), listed and marked on the time plots.
    events = [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()]
    assert events, "simulate wrote no events"
    expect(page.locator("#events li")).to_have_count(len(events))
    for li, event in zip(page.locator("#events li").all(), events, strict=True):
        assert li.get_attribute("data-kind") == event["kind"]
        assert li.locator(".message").text_content() == event["message"]
    # simulate logs no lateness: the plot says it is not there rather than showing nothing.
    expect(page.locator("#lateness-note")).to_be_visible()
    expect(page.locator("#band")).to_have_text("±5.0 mm")  # summary.json has it too
    limits = "not known" if config_yaml == "removed" else "±150.00, ±15.00 N·m"
    expect(page.locator("#tau-limits")).to_have_text(limits)
    marked = sum(e["t"] is not None or e["cycle"] is not None for e in events)
    for p in TIME_PLOTS:
        assert page.get_attribute(f"#plot-{p}", "data-markers") == str(marked), p
    watch.assert_clean()


def test_the_page_keeps_up_with_every_sample_at_400_hz(
    tmp_path: Path, watch: PageWatch, procs: Processes, arm: Arm
) -> None:
    """Undecimated (view.display_rate_hz = the loop's 400 Hz) a real-time run reaches the page
    whole: nothing dropped for it, every sample the view received is drawn."""
    _, url = procs.view(*arm.view_args("--set", "view.display_rate_hz=400"))
    page = open_page(watch, url)
    run = procs.start("run", *arm.run_args(tmp_path / "run", "--duration", REAL_TIME_S))
    assert run.popen.wait(RUN_EXIT_S) == 0, run.describe()
    expect(page.locator("#state")).to_have_text("completed", timeout=STEP_MS)
    logged = len(read_samples(tmp_path / "run" / "samples.csv")["t"])
    # The last samples reach the page after the final status: wait for them, bounded.
    page.wait_for_function(
        f"() => +document.querySelector('#plot-ec').dataset.points >= {logged}", timeout=STEP_MS
    )
    assert points(page) == dict.fromkeys(PLOTS, logged)
    for counter in ("#received", "#shown"):
        expect(page.locator(counter)).to_have_text(str(logged))
    for counter in ("#client-dropped", "#dropped-before", "#status-dropped"):
        expect(page.locator(counter)).to_have_text("0")
    watch.assert_clean()


def test_the_event_list_keeps_the_newest_ones(
    simulate_cli: SimulateFn, watch: PageWatch, procs: Processes
) -> None:
    """A run that said more than the page keeps: the newest MAX_EVENTS, in order, and no more
    list items or plot markers (a run in trouble can say a lot, for hours)."""
    summary = simulate_cli("arm.yaml", "--duration", "2")
    run_dir = Path(summary["_run_dir"])
    said = MAX_EVENTS + 50
    kinds = ("fault", "state", "stop")
    lines = [
        json.dumps({"schema": "vfc-hil/event/1", "kind": kinds[i % 3], "t": i * 0.005,
                    "cycle": 2 * i, "message": f"event {i}"})
        for i in range(said)
    ]  # fmt: skip
    (run_dir / "events.jsonl").write_text("".join(f"{line}\n" for line in lines))
    _, url = procs.view(str(run_dir))
    page = watch.page
    page.goto(url)
    expect(page.locator("#conn")).to_have_attribute("data-state", "ended", timeout=STEP_MS)
    items = page.locator("#events li")
    expect(items).to_have_count(MAX_EVENTS)
    kept = range(said - MAX_EVENTS, said)
    assert items.locator(".message").all_text_contents() == [f"event {i}" for i in kept]
    assert [li.get_attribute("data-kind") for li in items.all()] == [kinds[i % 3] for i in kept]
    expect(items.first.locator(".t")).to_have_text(f"t {kept[0] * 0.005:.3f} s")
    for p in TIME_PLOTS:  # all within the run's 2 s
        assert page.get_attribute(f"#plot-{p}", "data-markers") == str(MAX_EVENTS), p
    watch.assert_clean()


def test_a_new_run_clears_the_page(
    tmp_path: Path, watch: PageWatch, procs: Processes, arm: Arm
) -> None:
    """Two runs of the arm, one view: after the second, the page holds its points and events
    only (the server's `reset`), not the first run's as well."""
    _, url = procs.view(*arm.view_args("--set", "view.display_rate_hz=400"))
    page = open_page(watch, url)
    rows = []
    # Each long enough (seconds of wall time) for the view to connect before it ends, and its
    # service keeping every batch until the view has (a loaded machine took 0.6 s of a run's
    # 2, beyond the default queue's 64 batches at lockstep speed).
    keep_all = ("--set", "zenoh.queue_batches=400")
    for name, seconds in (("run1", "20"), ("run2", "30")):
        run = procs.start(name, *arm.run_args(tmp_path / name, "--lockstep", "--duration",
                                              seconds, *keep_all))  # fmt: skip
        assert run.popen.wait(RUN_EXIT_S) == 0, run.describe()
        rows.append(len(read_samples(tmp_path / name / "samples.csv")["t"]))
        # Every sample of this run is a point or a cycle the page counts missing: lockstep
        # publishes faster than real time, and a loaded machine's transport may drop a batch.
        page.wait_for_function(
            "(rows) => +document.querySelector('#plot-ec').dataset.points"
            " + +document.querySelector('#missing').textContent === rows",
            arg=rows[-1],
            timeout=STEP_MS,
        )
        completed = page.locator("#events li", has_text="completed")
        expect(completed).to_have_count(1)  # this run's
        expect(completed.locator(".t")).to_have_text(f"t ≈{float(seconds):.3f} s")
    missing = int(page.locator("#missing").text_content() or "")
    assert points(page) == dict.fromkeys(PLOTS, rows[-1] - missing)  # the second run's alone
    expect(page.locator("#shown")).to_have_text(str(rows[-1] - missing))  # and counted alone
    watch.assert_clean()


def test_a_replay_shows_the_steady_state_s_millimetres_the_arm_and_what_its_counts_count(
    simulate_cli: SimulateFn, watch: PageWatch, procs: Processes
) -> None:
    """An 8 s run (3200 samples) shown 1 in 4 (view.replay_max_points 1000): the e_C plot's y
    range is that of the points after the approach, with the band; dragged across the approach
    it holds the approach's -250 mm, and a double click follows the data again. The arm is drawn
    at the last sample, from its joint angles; the counts say what they are."""
    summary = simulate_cli("arm.yaml", "--duration", "8")
    run_dir = Path(summary["_run_dir"])
    summary["telemetry"] = {"published": 2547, "dropped": 0, "events_dropped": 0}
    del summary["_run_dir"]
    (run_dir / "summary.json").write_text(json.dumps(summary))  # as a run's with telemetry
    log = read_samples(run_dir / "samples.csv")
    rows, most = len(log["t"]), 1000
    stride = replay_stride(0, rows - 1, most)
    assert (rows, stride) == (3200, 4)  # whole buckets: the last point is the last row
    _, url = procs.view(str(run_dir), "--set", f"view.replay_max_points={most}")
    page = watch.page
    page.goto(url)
    expect(page.locator("#conn")).to_have_attribute("data-state", "ended", timeout=STEP_MS)
    shown = rows // stride
    page.wait_for_function(
        f"() => +document.querySelector('#plot-ec').dataset.points === {shown}", timeout=STEP_MS
    )
    # The page's points: each bucket's last sample. The approach ends at the first within the band.
    at = range(stride - 1, rows, stride)
    t, e = log["t"][at], log["e_c"][at]
    first = int(next(i for i, v in enumerate(e) if abs(v) <= BAND_M))
    lo = min(float(e[first:].min()), -BAND_M) * 1e3
    hi = max(float(e[first:].max()), BAND_M) * 1e3
    pad = Y_RANGE_PAD * (hi - lo)
    steady = pytest.approx((lo - pad, hi + pad), abs=1e-9)
    assert y_range(page, "ec") == steady
    assert hi - lo < STEADY_SPAN_MM
    expect(page.locator("#ec-range")).to_have_text(f"y: after the approach (t ≥ {t[first]:.2f} s)")
    expect(page.locator("#zoom")).to_have_text(ZOOM_HINT)

    # Dragged across the approach: every plot holds that time, the e_C plot all it shows.
    over = page.locator("#plot-ec .u-over")
    box = over.bounding_box()
    assert box is not None
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + 2, y)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] * 0.25, y, steps=5)
    page.mouse.up()
    zoom = page.locator("#zoom")
    expect(zoom).to_have_attribute("data-zoomed", "true")
    expect(zoom).to_contain_text("double-click a plot to follow the data again")
    zoomed_to = r"time plots zoomed to \d+\.\d\d\N{EN DASH}\d+\.\d\d s: .*"
    assert re.fullmatch(zoomed_to, zoom.text_content() or ""), zoom.text_content()
    expect(page.locator("#ec-range")).to_have_text("y: all in view")
    page.wait_for_function("() => +document.querySelector('#plot-ec').dataset.yMin < -200")
    assert y_range(page, "ec")[0] < APPROACH_MM  # the approach is in view
    over.dblclick(position={"x": box["width"] / 2, "y": box["height"] / 2})
    expect(zoom).to_have_text(ZOOM_HINT)
    expect(zoom).to_have_attribute("data-zoomed", "false")
    page.wait_for_function(
        f"() => +document.querySelector('#plot-ec').dataset.yMin > {lo - 1}", timeout=STEP_MS
    )
    assert y_range(page, "ec") == steady

    # The arm at the last sample: base, elbow from q1, tip from q1 and q2 (where x1, x2 are).
    q1, q2 = float(log["q1"][-1]), float(log["q2"][-1])
    l1, l2 = LINK_LENGTHS_M
    elbow = [l1 * math.sin(q1), -l1 * math.cos(q1)]
    tip = [elbow[0] + l2 * math.sin(q1 + q2), elbow[1] - l2 * math.cos(q1 + q2)]
    assert tip == pytest.approx([float(log["x1"][-1]), float(log["x2"][-1])], abs=1e-12)
    base_drawn, elbow_drawn, tip_drawn = arm_drawn(page)
    assert base_drawn == [0, 0]
    assert elbow_drawn == pytest.approx(elbow, abs=1e-12)
    assert tip_drawn == pytest.approx(tip, abs=1e-12)
    # And on the canvas: the links' colour midway along each.
    pixels = page.evaluate(
        """() => {
            const el = document.querySelector('#plot-xy');
            const ctx = el.querySelector('canvas').getContext('2d');
            const [b, e, t] = JSON.parse(el.dataset.armPx);
            const mid = (p, q) => [(p[0] + q[0]) / 2, (p[1] + q[1]) / 2];
            return [mid(b, e), mid(e, t)].map(([x, y]) => Array.from(ctx.getImageData(
                Math.round(x * devicePixelRatio), Math.round(y * devicePixelRatio), 1, 1).data));
        }"""
    )
    assert pixels == [LINK_COLOUR, LINK_COLOUR]

    # What the counts count.
    expect(page.locator("#counts")).to_have_text(
        f"{rows} samples read from the run's samples.csv, {shown} shown here (1 in {stride} "
        f"cycles: at most view.replay_max_points {most}). The service published 2547 over "
        "Zenoh during the run."
    )
    expect(page.locator("#received-label")).to_have_text("read from samples.csv")
    expect(page.locator("#received")).to_have_text(str(rows))
    expect(page.locator("#shown")).to_have_text(str(shown))
    expect(page.locator("#published-label")).to_have_text("published during the run")
    expect(page.locator("#published")).to_have_text("2547")
    watch.assert_clean()
