"""Tests for vfc_hil.runs.figures on synthetic run directories: what each figure draws (its artists:
labelled lines, markers, panels, limits, titles), not its pixels."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrow, Rectangle
from matplotlib.quiver import Quiver

from vfc_hil.config import load_config
from vfc_hil.control.fields import CircleField
from vfc_hil.rundir.samples import COLUMNS
from vfc_hil.runs import figure_data
from vfc_hil.runs.figure_data import field_from_summary, share_context
from vfc_hil.runs.figures import (
    AROUND_AX,
    CONTOUR_ERROR_PNG,
    FIELD_AX,
    PATH_AX,
    PATH_PNG,
    RUN_COLORS,
    SPEED_AX,
    SPEED_PNG,
    STEADY_STATE_AX,
    TORQUES_PNG,
    VELOCITY_FIELD_PNG,
    WHOLE_RUN_AX,
    FigureError,
    _unique_labels,
    build_figures,
    flywheel_figure,
    load_run,
    write_figures,
    write_overlay,
)

N_ROWS = 2000
DT = 0.005  # 10 s of samples
CENTER = (0.318, 0.318)
RADIUS = 0.2
SPEED = 0.25
FROM_S = 5.0
BAND_M = 0.005
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
RUN_FIGURES = ("contour_error.png", "path.png", "velocity_field.png", "speed.png", "torques.png")
OVERLAY_FIGURES = ("contour_error.png", "path.png", "speed.png", "torques.png")


def _samples(n: int = N_ROWS, gain: float = 1.0) -> np.ndarray:
    """Tip spiralling in onto the circle from 80 mm outside it, counter-clockwise."""
    t = np.arange(n) * DT
    c1, c2 = CENTER
    omega = SPEED / RADIUS
    radial = RADIUS + 0.08 * np.exp(-gain * t)
    phi = omega * t
    x1 = c1 + radial * np.cos(phi)
    x2 = c2 + radial * np.sin(phi)
    xd1 = np.gradient(x1, DT)
    xd2 = np.gradient(x2, DT)
    cols = {
        "t": t,
        "cycle": np.arange(n, dtype=float),
        "q1": 0.5 + 0.3 * np.sin(phi),
        "q2": 1.0 + 0.2 * np.cos(phi),
        "qd1": 0.3 * omega * np.cos(phi),
        "qd2": -0.2 * omega * np.sin(phi),
        "x1": x1,
        "x2": x2,
        "xd1": xd1,
        "xd2": xd2,
        "v1": -SPEED * np.sin(phi),
        "v2": SPEED * np.cos(phi),
        "e_c": RADIUS - np.hypot(x1 - c1, x2 - c2),
        "speed": np.hypot(xd1, xd2),
        "tau1": 20.0 * np.sin(phi) + 5.0,
        "tau2": 2.0 * np.cos(phi),
    }
    return np.column_stack([cols[c] for c in COLUMNS])


def _write_samples(run_dir: Path, rows: np.ndarray) -> None:
    np.savetxt(run_dir / "samples.csv", rows, delimiter=",", header=",".join(COLUMNS),
               comments="", fmt="%.17g")  # fmt: skip


def _summary(controller: str | None = "inverse_dynamics", **extra: Any) -> dict[str, Any]:
    obj: dict[str, Any] = {
        "command": "simulate",
        "mode": "offline",
        "steady_state_from_s": FROM_S,
        "steady_state_note": None,
        "settling_time_s": 1.5,
        "settle_band_m": BAND_M,
        "stop_t_s": None,
        "field": CircleField(CENTER, RADIUS, SPEED, 0.02).describe(),
    }
    if controller is not None:
        obj["controller"] = controller
    return {**obj, **extra}


def _make_run(
    root: Path,
    name: str,
    summary: dict[str, Any] | None = None,
    *,
    rows: np.ndarray | None = None,
    config: bool = False,
    gain: float = 1.0,
) -> Path:
    run_dir = root / name
    run_dir.mkdir()
    _write_samples(run_dir, _samples(gain=gain) if rows is None else rows)
    if summary is not None:
        (run_dir / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    if config:
        cfg = load_config(None, ["field.speed_mps=0.25", "limits.torque_nm=[40,4]"])
        (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict()), encoding="utf-8")
    return run_dir


def _make_recording(root: Path, name: str, first_row: int, **info: Any) -> Path:
    """What `vfc-hil record` leaves: samples.csv from where it joined, recording.json."""
    rec = root / name
    rec.mkdir()
    _write_samples(rec, _samples()[first_row:])
    recording = {"schema": "vfc-hil/recording/1", "command": "record",
                 "controller": "inverse_dynamics", "events": [], **info}  # fmt: skip
    (rec / "recording.json").write_text(json.dumps(recording), encoding="utf-8")
    return rec


def _figures(*run_dirs: Path) -> dict[str, Figure]:
    return build_figures(share_context([load_run(d) for d in run_dirs]))


def _ax(figs: dict[str, Figure], name: str, label: str) -> Axes:
    found = [ax for ax in figs[name].axes if ax.get_label() == label]
    assert len(found) == 1, [ax.get_label() for ax in figs[name].axes]
    return found[0]


def _labels(fig: Figure) -> set[str]:
    return {str(ax.get_label()) for ax in fig.axes}


def _line(ax: Axes, label: str) -> Line2D:
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(found) == 1, [ln.get_label() for ln in ax.get_lines()]
    return found[0]


def _line_labels(ax: Axes) -> list[str]:
    labels = [str(ln.get_label()) for ln in ax.get_lines()]
    return [label for label in labels if not label.startswith("_")]


def _xy(line: Line2D) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)


def _traces(ax: Axes) -> list[tuple[np.ndarray, np.ndarray]]:
    """The data lines (more than the two points of a reference line or one of a marker)."""
    return [xy for xy in map(_xy, ax.get_lines()) if xy[0].size > 2]


def _titles(figs: dict[str, Figure]) -> list[str]:
    """Each title as one line (a long one is wrapped)."""
    return [
        ax.get_title().replace("\n", " ")
        for fig in figs.values()
        for ax in fig.axes
        if ax.get_title()
    ]


# --- files ---------------------------------------------------------------------------------


def test_write_figures_writes_five_pngs(tmp_path: Path) -> None:
    run_dir = _make_run(tmp_path, "run_id", _summary())
    paths = write_figures(run_dir)
    assert [p.name for p in paths] == list(RUN_FIGURES)
    for p in paths:
        assert p.parent == run_dir
        assert p.read_bytes()[:8] == PNG_MAGIC, p


def test_overlay_writes_no_velocity_field(tmp_path: Path) -> None:
    a = _make_run(tmp_path, "a", _summary())
    b = _make_run(tmp_path, "b", _summary("two_loop"), gain=2.0)
    out = tmp_path / "overlay"  # does not exist yet: write_overlay creates it
    paths = write_overlay([a, b], out)
    assert [p.name for p in paths] == list(OVERLAY_FIGURES)
    assert all(p.parent == out and p.read_bytes()[:8] == PNG_MAGIC for p in paths)


def test_overlay_needs_runs(tmp_path: Path) -> None:
    with pytest.raises(FigureError):
        write_overlay([], tmp_path)


def test_missing_samples_raises(tmp_path: Path) -> None:
    run_dir = tmp_path / "empty_run"
    run_dir.mkdir()
    with pytest.raises(FigureError) as info:
        write_figures(run_dir)
    message = str(info.value)
    assert str(run_dir) in message
    assert "\n" not in message


def test_empty_samples_raises(tmp_path: Path) -> None:
    run_dir = tmp_path / "blank"
    run_dir.mkdir()
    (run_dir / "samples.csv").write_text("", encoding="utf-8")
    with pytest.raises(FigureError, match="empty"):
        load_run(run_dir)
    (run_dir / "samples.csv").write_text(",".join(COLUMNS) + "\n", encoding="utf-8")
    with pytest.raises(FigureError, match="no complete rows"):
        load_run(run_dir)


def test_truncated_last_line(tmp_path: Path) -> None:
    run_dir = _make_run(tmp_path, "crashed", _summary())
    with (run_dir / "samples.csv").open("a", encoding="utf-8") as fh:
        fh.write("10.0,2000,0.1,0.2,0.3")  # partial row, no newline: writer died mid-line
    run = load_run(run_dir)
    assert all(col.shape == (N_ROWS,) for col in run.samples.values())


# --- loading -------------------------------------------------------------------------------


def test_load_run_names_and_window(tmp_path: Path) -> None:
    run = load_run(_make_run(tmp_path, "run_id", _summary("two_loop", mode="lockstep",
                                                          command="run")))  # fmt: skip
    assert run.name == "two-loop VFC (over CAN, lockstep)"
    assert run.samples["t"].shape == (N_ROWS,)
    assert run.window is not None
    assert (run.window.start_s, run.window.end_s) == (FROM_S, run.samples["t"][-1])
    assert run.steady().sum() == N_ROWS - round(FROM_S / DT)
    assert run.settle_band_m == BAND_M
    assert run.speed_mps == SPEED
    assert run.torque_limit_nm is None  # no config.yaml


def test_missing_summary_still_plots(tmp_path: Path) -> None:
    run_dir = _make_run(tmp_path, "no_summary")
    run = load_run(run_dir)
    assert run.name == "no_summary"
    assert run.summary == {}
    assert run.field is None
    assert [p.name for p in write_figures(run_dir)] == list(OVERLAY_FIGURES)  # no field known


def test_field_only_for_circle_fields() -> None:
    fld = field_from_summary(_summary())
    assert isinstance(fld, CircleField)
    assert (fld.xc1, fld.xc2, fld.r0, fld.v0) == (*CENTER, RADIUS, SPEED)
    assert field_from_summary({"field": {"kind": "line"}}) is None
    assert field_from_summary({"field": {**_summary()["field"], "radius": -1}}) is None
    assert field_from_summary({}) is None


def test_recording_file_name_is_the_recorders() -> None:
    from vfc_hil.cli.telemetry import RECORDING_FILE

    assert figure_data.RECORDING_FILE == RECORDING_FILE


def test_unique_labels(tmp_path: Path) -> None:
    runs = [
        load_run(_make_run(tmp_path, "a", _summary("two_loop"))),
        load_run(_make_run(tmp_path, "b", _summary("two_loop"))),
        load_run(_make_run(tmp_path, "c", _summary("inverse_dynamics"))),
        load_run(_make_run(tmp_path, "d")),
    ]
    assert _unique_labels(runs) == [
        "two-loop VFC (offline simulation) (a)",
        "two-loop VFC (offline simulation) (b)",
        "inverse-dynamics VFC (offline simulation)",
        "d",
    ]


# --- what each figure shows ----------------------------------------------------------------


def test_contouring_error_has_band_settling_window_and_peak(tmp_path: Path) -> None:
    figs = _figures(_make_run(tmp_path, "run", _summary()))
    whole = _ax(figs, CONTOUR_ERROR_PNG, WHOLE_RUN_AX)
    assert _xy(_line(whole, "band ±5 mm"))[1].tolist() == [5.0, 5.0]
    assert _xy(_line(whole, "settled at 1.50 s"))[0].tolist() == [1.5, 1.5]
    spans = [p for p in whole.patches if str(p.get_label()).startswith("steady state")]
    assert [p.get_label() for p in spans] == ["steady state 5-9.995 s"]
    steady = _ax(figs, CONTOUR_ERROR_PNG, STEADY_STATE_AX)
    e = _samples()[:, COLUMNS.index("e_c")] * 1e3
    i = round(FROM_S / DT)  # the peak |e_C| of the window: its first sample, the spiral closes
    peak = _line(steady, f"peak |$e_C$| {abs(e[i]):.3g} mm at 5.00 s")
    assert _xy(peak)[1].tolist() == [e[i]]
    assert steady.get_xlim() == pytest.approx((FROM_S, 9.995))


def test_steady_state_window_from_the_summary(tmp_path: Path) -> None:
    """The lap-based window of newer summaries is the one used; null means no steady state."""
    laps = _summary(steady_state_window_s=[6.0, 8.5], steady_state_laps=1)
    figs = _figures(_make_run(tmp_path, "laps", laps))
    whole = _ax(figs, CONTOUR_ERROR_PNG, WHOLE_RUN_AX)
    assert [p.get_label() for p in whole.patches] == ["steady state 6-8.5 s, 1 lap"]
    steady = _ax(figs, CONTOUR_ERROR_PNG, STEADY_STATE_AX)
    assert steady.get_xlim() == (6.0, 8.5)
    t = np.concatenate([x for x, _ in _traces(steady)])
    assert t.min() == pytest.approx(6.0)
    assert t.max() == pytest.approx(8.5)

    none = _summary(steady_state_window_s=None, steady_state_note="no whole lap after 5 s")
    figs = _figures(_make_run(tmp_path, "none", none))
    assert _labels(figs[CONTOUR_ERROR_PNG]) == {WHOLE_RUN_AX}
    assert _labels(figs[PATH_PNG]) == {PATH_AX}
    assert "no steady state: no whole lap after 5 s" in figs[CONTOUR_ERROR_PNG].axes[0].get_title()


def test_path_shows_contour_centre_direction_workspace_and_the_error_around_it(
    tmp_path: Path,
) -> None:
    figs = _figures(_make_run(tmp_path, "run", _summary(), config=True))
    path = _ax(figs, PATH_PNG, PATH_AX)
    assert {"desired contour", "centre (0.318, 0.318) m", "start"} <= set(_line_labels(path))
    (arrows,) = [c for c in path.collections if isinstance(c, Quiver)]
    assert arrows.get_label() == "direction of travel (counter-clockwise)"
    (box,) = [p for p in path.patches if isinstance(p, Rectangle)]
    assert box.get_label() == "workspace limits"
    assert (box.get_x(), box.get_y(), box.get_width(), box.get_height()) == pytest.approx(
        (0.0, -0.1, 0.75, 0.75)  # limits.workspace_m of the defaults
    )
    around = _ax(figs, PATH_PNG, AROUND_AX)
    assert around.get_xlim() == (0.0, 360.0)
    ((angle, e),) = _traces(around)
    s = _samples()
    keep = s[:, 0] >= FROM_S
    assert np.count_nonzero(np.isfinite(angle)) == np.count_nonzero(keep)  # steady state only
    assert np.nanmin(angle) >= 0.0
    assert np.nanmax(angle) < 360.0
    np.testing.assert_allclose(e[np.isfinite(e)], s[keep, COLUMNS.index("e_c")] * 1e3)
    # The synthetic tip turns at SPEED / RADIUS rad/s: the angle at 5 s, counter-clockwise.
    assert angle[0] == pytest.approx(math.degrees(SPEED / RADIUS * FROM_S) % 360.0, abs=1.0)


def test_speed_reference_and_torque_limits(tmp_path: Path) -> None:
    figs = _figures(_make_run(tmp_path, "run", _summary(), config=True))
    speed = _ax(figs, SPEED_PNG, SPEED_AX)
    assert _xy(_line(speed, "field speed $V_0$ = 0.25 m/s"))[1].tolist() == [SPEED, SPEED]
    tau1 = _ax(figs, TORQUES_PNG, "tau1")
    tau2 = _ax(figs, TORQUES_PNG, "tau2")
    assert _xy(_line(tau1, "limit ±40 N m"))[1].tolist() == [40.0, 40.0]
    assert _xy(_line(tau2, "limit ±4 N m"))[1].tolist() == [4.0, 4.0]
    assert {tuple(_xy(ln)[1]) for ln in tau1.get_lines()} >= {(40.0, 40.0), (-40.0, -40.0)}


def test_velocity_field_figure(tmp_path: Path) -> None:
    figs = _figures(_make_run(tmp_path, "run", _summary(), config=True))
    ax = _ax(figs, VELOCITY_FIELD_PNG, FIELD_AX)
    quivers = [c for c in ax.collections if isinstance(c, Quiver)]
    (field_arrows,) = [q for q in quivers if q.get_label() == "$v(x)$"]
    fld = CircleField(CENTER, RADIUS, SPEED, 0.02)
    x = np.asarray(field_arrows.XY)
    uv = np.column_stack([np.ravel(field_arrows.U), np.ravel(field_arrows.V)])
    expected = np.array([fld.evaluate(float(a), float(b))[0] for a, b in x])
    np.testing.assert_allclose(uv, expected)  # every arrow is v(x) where it stands
    assert (x[:, 0].min(), x[:, 0].max(), x[:, 1].min(), x[:, 1].max()) == pytest.approx(
        (0.0, 0.75, -0.1, 0.65)  # over the workspace box
    )
    assert "inverse-dynamics VFC (offline simulation)" in _line_labels(ax)  # the tip's path on it
    assert "desired contour" in _line_labels(ax)
    assert ax.get_title().startswith("Velocity field (circle r = 0.2 m, $V_0$ = 0.25 m/s")


# --- a stopped run ---------------------------------------------------------------------------


def test_a_run_stopped_before_its_steady_state(tmp_path: Path) -> None:
    """Stop markers at the stop on every time plot and on the path; no steady-state panel
    (empty axes say nothing): the title says why instead."""
    rows = _samples()[:601]  # to t = 3 s, before the window from 5 s
    note = "the run ended at 3.00 s, before run.steady_state_from_s (5 s)"
    summary = _summary(stop_t_s=3.0, steady_state_note=note, outcome="stopped")
    figs = _figures(_make_run(tmp_path, "stopped", summary, rows=rows))
    assert _labels(figs[CONTOUR_ERROR_PNG]) == {WHOLE_RUN_AX}
    assert _labels(figs[PATH_PNG]) == {PATH_AX}
    assert _titles({"": figs[CONTOUR_ERROR_PNG]})[0].endswith(f" no steady state: {note}")
    for name, label in [(CONTOUR_ERROR_PNG, WHOLE_RUN_AX), (SPEED_PNG, SPEED_AX),
                        (TORQUES_PNG, "tau1"), (TORQUES_PNG, "tau2")]:  # fmt: skip
        assert _xy(_line(_ax(figs, name, label), "stop at 3.00 s"))[0].tolist() == [3.0, 3.0]
    marker = _line(_ax(figs, PATH_PNG, PATH_AX), "stop at 3.00 s")
    x1, x2 = COLUMNS.index("x1"), COLUMNS.index("x2")
    assert _xy(marker)[0].tolist() == [rows[600, x1]]
    assert _xy(marker)[1].tolist() == [rows[600, x2]]
    assert marker.get_marker() == "X"


# --- a run with its recording ----------------------------------------------------------------


def test_a_run_overlaid_with_its_recording(tmp_path: Path) -> None:
    """The recording (no summary, no config) takes the run's window: the steady-state panels'
    range is the steady state's, not the transient's (the recording once drew from t = 0)."""
    run = _make_run(tmp_path, "run", _summary())
    rec = _make_recording(tmp_path, "rec", first_row=200)  # joined at t = 1 s, e_C -29 mm
    figs = _figures(run, rec)
    steady = _ax(figs, CONTOUR_ERROR_PNG, STEADY_STATE_AX)
    traces = _traces(steady)
    assert len(traces) == 2
    np.testing.assert_array_equal(traces[0][1], traces[1][1])  # the same window, same samples
    e_ss = _samples()[round(FROM_S / DT) :, COLUMNS.index("e_c")] * 1e3
    lo, hi = steady.get_ylim()
    span = e_ss.max() - e_ss.min()
    assert e_ss.min() - 0.2 * span < lo < e_ss.min()
    assert e_ss.max() < hi < e_ss.max() + 0.2 * span
    assert _ax(figs, PATH_PNG, AROUND_AX).get_ylim() == (lo, hi)
    whole = _ax(figs, CONTOUR_ERROR_PNG, WHOLE_RUN_AX)
    assert _line_labels(whole)[:1] == ["band ±5 mm"]
    assert "inverse-dynamics VFC (offline simulation)" in _line_labels(whole)
    assert "inverse-dynamics VFC (recorded telemetry)" in _line_labels(whole)
    assert _titles({"": figs[CONTOUR_ERROR_PNG]}) == [
        "Contouring error: inverse-dynamics VFC: offline simulation vs recorded telemetry"
    ]


def test_a_recording_alone(tmp_path: Path) -> None:
    """No config.yaml: no workspace box, contour or velocity field, and no error; the name and
    the stop come from recording.json; the window is the packaged default's (from 5 s)."""
    events = [{"kind": "stop", "t": None, "cycle": None, "message": "remote stop requested: x"},
              {"kind": "stop", "t": 7.5, "cycle": 1500, "message": "remote stop (x)"}]  # fmt: skip
    rec = _make_recording(tmp_path, "rec", first_row=0, events=events)
    paths = write_figures(rec)
    assert [p.name for p in paths] == list(OVERLAY_FIGURES)
    figs = _figures(rec)
    path = _ax(figs, PATH_PNG, PATH_AX)
    assert _line_labels(path) == [
        "inverse-dynamics VFC (recorded telemetry)", "start", "stop at 7.50 s"]  # fmt: skip
    assert not path.patches
    assert not path.collections
    assert path.get_title().splitlines()[-1] == (
        "the contour is not known: no summary.json or config.yaml"
    )
    # 10 s of samples: the default window from 5 s is drawn (no contour, so no whole laps).
    assert _labels(figs[CONTOUR_ERROR_PNG]) == {WHOLE_RUN_AX, "steady state"}


# --- overlay titles --------------------------------------------------------------------------


def test_overlay_titles_say_what_is_compared(tmp_path: Path) -> None:
    a = _make_run(tmp_path, "a", _summary("inverse_dynamics"))
    b = _make_run(tmp_path, "b", _summary("two_loop"))
    c = _make_run(tmp_path, "c", _summary("two_loop", command="run", mode="realtime"))
    d = _make_run(tmp_path, "ideal", _summary("two_loop"))
    cases = [
        ((a, b), "inverse-dynamics VFC vs two-loop VFC (offline simulation)"),
        ((c, b), "two-loop VFC: over CAN, real time vs offline simulation"),
        ((b, d), "two-loop VFC (offline simulation): b vs ideal"),
        ((a, c), "inverse-dynamics VFC (offline simulation) vs two-loop VFC (over CAN, real time)"),
    ]
    for dirs, compared in cases:
        figs = _figures(*dirs)
        titles = _titles(figs)
        whats = ["Contouring error", "Tip path", "Tip speed", "Joint torques"]
        assert titles == [f"{w}: {compared}" for w in whats]
    legend = _ax(_figures(a, c), SPEED_PNG, SPEED_AX).get_legend()
    assert legend is not None
    assert [t.get_text() for t in legend.get_texts()][-2:] == [
        "inverse-dynamics VFC (offline simulation)",
        "two-loop VFC (over CAN, real time)",
    ]


def test_a_run_killed_before_its_summary_gets_the_summary_s_whole_laps(tmp_path: Path) -> None:
    """Without summary.json the figures count the laps from config.yaml as the summary would
    have (a circle of 5 cm radius: one lap of about 3.1 s from 5 s in 9 s)."""
    from vfc_hil.cli.main import main

    run = tmp_path / "run"
    args = ["--duration", "9", "--set", "field.radius_m=0.05", "--no-figures"]
    assert main(["simulate", "--out", str(run), *args]) == 0
    said = json.loads((run / "summary.json").read_text())
    (run / "summary.json").unlink()
    window = figure_data.load_run(run).window
    assert window is not None
    assert [window.start_s, window.end_s] == said["steady_state_window_s"]
    assert window.laps == said["steady_state_laps"] == 1


# --- the figures' words and looks ----------------------------------------------------------

COMMAND_WORDS = ("simulate", "record)", "(run", ": run", "run, ")  # what made a run, not what it is


def _legend_texts(fig: Figure) -> list[list[str]]:
    return [
        [t.get_text() for t in leg.get_texts()]
        for ax in fig.axes
        if (leg := ax.get_legend()) is not None
    ]


def test_titles_and_legends_say_what_the_runs_are_not_which_command_made_them(
    tmp_path: Path,
) -> None:
    """Three runs, two steady-state windows: one legend entry shades them both; the band is
    a grey of its own, no run's colour; the direction of travel is an arrow in the legend; every
    legend beside its axes, over no data."""
    a = _make_run(tmp_path, "a", _summary("inverse_dynamics"))
    b = _make_run(tmp_path, "b", _summary("two_loop", command="run", mode="lockstep",
                                          steady_state_window_s=[6.0, 8.5],
                                          steady_state_laps=1), gain=2.0)  # fmt: skip
    c = _make_run(tmp_path, "c", _summary("passive", command="run", mode="realtime"), gain=0.5)
    figs = _figures(a, b, c)
    names = [
        "inverse-dynamics VFC (offline simulation)",
        "two-loop VFC (over CAN, lockstep)",
        "passive VFC (over CAN, real time)",
    ]
    compared = " vs ".join(names)
    assert _titles(figs) == [
        f"{what}: {compared}"
        for what in ("Contouring error", "Tip path", "Tip speed", "Joint torques")
    ]
    texts = [t for fig in figs.values() for leg in _legend_texts(fig) for t in leg]
    texts += _titles(figs)
    for text in texts:
        assert not any(word in text for word in COMMAND_WORDS), text
    windows = "steady state 5-9.995 s; 6-8.5 s, 1 lap"
    for name in (CONTOUR_ERROR_PNG, SPEED_PNG):
        (said, *_) = _legend_texts(figs[name])
        assert [t for t in said if "steady state" in t] == [windows], said
    whole = _ax(figs, CONTOUR_ERROR_PNG, WHOLE_RUN_AX)
    assert _legend_texts(figs[CONTOUR_ERROR_PNG])[0] == [
        windows, "band ±5 mm", names[0], "settled at 1.50 s", names[1], "settled at 1.50 s",
        names[2], "settled at 1.50 s",
    ]  # fmt: skip
    band = to_rgba(_line(whole, "band ±5 mm").get_color())
    runs = {to_rgba(_line(whole, n).get_color()) for n in names}
    assert len(runs) == 3
    assert band not in runs | {to_rgba(c) for c in RUN_COLORS}
    (steady_band, *_) = [ln for ln in _ax(figs, CONTOUR_ERROR_PNG, STEADY_STATE_AX).get_lines()
                         if _xy(ln)[1].tolist() == [BAND_M * 1e3] * 2]  # fmt: skip
    assert to_rgba(steady_band.get_color()) == band

    path = _ax(figs, PATH_PNG, PATH_AX)
    legend = path.get_legend()
    assert legend is not None
    entries = dict(zip([t.get_text() for t in legend.get_texts()], legend.legend_handles,
                       strict=True))  # fmt: skip
    arrow = entries["direction of travel (counter-clockwise)"]
    assert isinstance(arrow, FancyArrow)  # not the filled box of matplotlib's own
    assert to_rgba(arrow.get_facecolor()) == to_rgba("black")

    for name, fig in figs.items():
        fig.canvas.draw()
        for ax in fig.axes:
            leg = ax.get_legend()
            if leg is not None:  # beside the axes: over none of its data
                assert leg.get_window_extent().x0 >= ax.get_window_extent().x1, (name, ax)


def test_the_flywheel_s_title_says_what_it_shows(tmp_path: Path) -> None:
    run = load_run(_make_run(tmp_path, "passive", _summary("passive")))
    t = run.samples["t"]
    estimates = {"t": t, "cycle": run.samples["cycle"], "qd_f": 63.0 - 0.01 * t,
                 "energy_j": 2000.0 - t, "arm_energy_j": 0.1 * np.sin(t)}  # fmt: skip
    fig = flywheel_figure(run, estimates)
    assert _titles({"": fig}) == ["Flywheel and energy: passive VFC (offline simulation)"]
    assert _legend_texts(fig) == [
        ["steady state 5-9.995 s", "augmented, from its start (2000 J)", "the arm's"]
    ]
