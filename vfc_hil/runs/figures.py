"""Plots of logged runs: contouring error, tip path, velocity field, tip speed, joint torques.

The figures mirror Figs. 4-10 of Moreno & Kelly (2002): the velocity field with the contour,
the contouring error against time, the tip path in the x1-x2 plane and the tip speed against
time, plus the joint torques. Each carries the references a reader checks it against: the
settling band and time, the steady-state window and its peak, the field's speed, the torque
limits, the workspace box, the stop.

:func:`write_figures` plots one run into its own directory; :func:`write_overlay` draws several
runs on shared axes. :func:`build_figures` returns the figures unsaved (the tests look at their
artists). What a run directory says is read by :mod:`vfc_hil.runs.figure_data`.

Matplotlib is used through :class:`matplotlib.figure.Figure` with the Agg canvas, so no global
pyplot state (and no display) is involved.
"""

from __future__ import annotations

import functools
import math
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.offsetbox import DrawingArea
from matplotlib.patches import FancyArrow, Rectangle
from matplotlib.quiver import Quiver

from ..control.contour_field import ContourField
from ..control.field_grid import contour_points, field_arrows, field_box
from ..control.fields import CircleField, VelocityField
from ..rundir.atomic import DiskFault, write_atomically
from ..rundir.estimates import FILENAME as ESTIMATES_FILE
from ..rundir.estimates import read_estimates
from ..rundir.layout import read_run_config
from ..rundir.summary import counted
from .figure_data import FigureError, Run, Window, load_run, share_context

__all__ = [
    "FigureError",
    "Run",
    "build_figures",
    "load_run",
    "write_figures",
    "write_overlay",
]

FloatArray = npt.NDArray[np.float64]

CONTOUR_ERROR_PNG = "contour_error.png"
PATH_PNG = "path.png"
VELOCITY_FIELD_PNG = "velocity_field.png"
SPEED_PNG = "speed.png"
TORQUES_PNG = "torques.png"
FRICTION_ESTIMATES_PNG = "friction_estimates.png"  # only with estimates.csv
FLYWHEEL_PNG = "flywheel.png"  # only with the passive law's columns in estimates.csv
FLYWHEEL_COLUMNS = ("qd_f", "energy_j", "arm_energy_j")  # PassiveVFC.names

# Axes labels (Axes.get_label), to find a panel again.
WHOLE_RUN_AX = "whole run"
STEADY_STATE_AX = "steady state"
PATH_AX = "path"
AROUND_AX = "around the contour"
FIELD_AX = "velocity field"
SPEED_AX = "speed"
TORQUE_AXES = ("tau1", "tau2")

# --- styling -------------------------------------------------------------------------------
DPI = 120
# Time plots (width, height) in inches, as wide as the x1-x2 plots: their legends are beside too.
FIG_SIZE_IN: tuple[float, float] = (8.0, 4.0)
TWO_PANEL_FIG_SIZE_IN: tuple[float, float] = (8.0, 5.6)  # two stacked time plots
PATH_FIG_SIZE_IN: tuple[float, float] = (8.0, 5.4)  # equal-aspect x1-x2 plot, legend beside
PATH_TWO_PANEL_FIG_SIZE_IN: tuple[float, float] = (8.0, 7.6)  # the path over e_C(angle)
PATH_HEIGHT_RATIOS = (2.6, 1.0)
LINE_WIDTH = 1.2
REFERENCE_LINE_WIDTH = 1.0  # desired contour, bands, limits, markers' lines, zero line
REFERENCE_COLOR = "0.35"
CONTOUR_COLOR = "black"
CONTOUR_STYLE = "--"
ZERO_LINE_COLOR = "0.75"
BAND_COLOR = "0.2"  # a grey of its own: no run's colour (RUN_COLORS), nor the other references'
BAND_STYLE = ":"
SETTLE_STYLE = ":"
LIMIT_COLOR = "tab:red"
LIMIT_STYLE = "--"
STOP_COLOR = "tab:red"
STOP_STYLE = "-."
STOP_MARKER = "X"
PEAK_MARKER = "v"
PEAK_COLOR = "tab:red"
START_MARKER = "o"
CENTRE_MARKER = "+"
MARKER_SIZE = 7.0
WORKSPACE_COLOR = "0.5"
WINDOW_COLOR = "0.5"
WINDOW_ALPHA = 0.12
RUN_COLORS = tuple(f"C{i}" for i in range(10))  # matplotlib's cycle, fixed per run
DIRECTION_ARROWS = 4  # arrows along the desired contour, showing the direction of travel
DIRECTION_ARROW_FIRST_RAD = math.pi / 4  # where the first one sits (away from the start)
DIRECTION_ARROW_LENGTH = 0.16  # of the contour's radius
DIRECTION_ARROW_WIDTH = 0.008  # of the axes' width
FIELD_ARROW_FILL = 0.8  # the longest arrow over the grid spacing
FIELD_ARROW_COLOR = "0.55"
STEADY_MARGIN = 0.08  # of the steady-state data's span, added above and below it
STEADY_MIN_MARGIN_MM = 1e-3  # a flat steady state still gets a visible range
ANGLE_TICK_DEG = 45
GRID_ALPHA = 0.3
REFERENCE_ZORDER = 3.0  # desired contour and markers above the measured path (lines: 2)
LEGEND_FONT_SIZE = 7.5
# The legend's arrow for a quiver's entry, of the legend's handle box: its shaft's width and its
# head's width and length.
LEGEND_ARROW_WIDTH = 0.15
LEGEND_ARROW_HEAD_WIDTH = 0.7
LEGEND_ARROW_HEAD_LENGTH = 0.35
TITLE_FONT_SIZE = 10.0
TITLE_WRAP_CHARS = 64
NOTE_WRAP_CHARS = 72  # the notes under a title (why a panel is left out)
M_TO_MM = 1e3
RAD_TO_DEG = 180.0 / math.pi


# --- titles and names ----------------------------------------------------------------------


def _unique_labels(runs: Sequence[Run]) -> list[str]:
    """Each run's name, with its directory appended where two runs would share one."""
    counts: dict[str, int] = {}
    for run in runs:
        counts[run.name] = counts.get(run.name, 0) + 1
    return [f"{run.name} ({run.dir_label})" if counts[run.name] > 1 else run.name for run in runs]


def _compared(runs: Sequence[Run], labels: Sequence[str]) -> str:
    """What the figure shows: one run's name, or what differs between the runs."""
    if len(runs) == 1:
        return labels[0]
    controllers = {r.controller_name for r in runs}
    sources = {r.source for r in runs}
    if len(controllers) == 1 and None not in controllers:
        (ctrl,) = controllers
        if len(sources) == 1:  # the same controller and source: the directories differ
            where = f" ({next(iter(sources))})" if None not in sources else ""
            return f"{ctrl}{where}: " + " vs ".join(r.dir_label for r in runs)
        return f"{ctrl}: " + " vs ".join(r.source or r.dir_label for r in runs)
    if len(sources) == 1 and None not in sources and len(set(labels)) == len(labels):
        names = " vs ".join(r.controller_name or r.dir_label for r in runs)
        return f"{names} ({next(iter(sources))})"
    return " vs ".join(labels)


def _title(ax: Axes, what: str, compared: str, notes: Sequence[str] = ()) -> None:
    """The title says what is compared; notes under it say what is left out and why."""
    head = textwrap.fill(f"{what}: {compared}", TITLE_WRAP_CHARS, break_on_hyphens=False)
    ax.set_title("\n".join([head, *notes]), fontsize=TITLE_FONT_SIZE)


def _steady_notes(runs: Sequence[Run], labels: Sequence[str]) -> list[str]:
    single = len(runs) == 1
    return [
        textwrap.fill(
            f"no steady state{'' if single else f' of {label}'}: {run.no_window}",
            NOTE_WRAP_CHARS,
            break_on_hyphens=False,
        )
        for run, label in zip(runs, labels, strict=True)
        if run.window is None
    ]


# --- drawing helpers -----------------------------------------------------------------------


def _new_figure(size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _style(ax: Axes, xlabel: str, ylabel: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=GRID_ALPHA)


class _ArrowHandler:
    """A quiver's legend entry as an arrow in its colour (matplotlib's own is a filled box)."""

    def legend_artist(
        self, legend: Legend, orig_handle: Artist, fontsize: float, handlebox: DrawingArea
    ) -> FancyArrow:
        assert isinstance(orig_handle, Quiver)
        x0, y0 = handlebox.xdescent, handlebox.ydescent
        w, h = handlebox.width, handlebox.height
        arrow = FancyArrow(
            x0,
            y0 + h / 2,
            w,
            0.0,
            width=LEGEND_ARROW_WIDTH * h,
            head_width=LEGEND_ARROW_HEAD_WIDTH * h,
            head_length=LEGEND_ARROW_HEAD_LENGTH * w,
            length_includes_head=True,
            color=orig_handle.get_facecolor()[0],
            transform=handlebox.get_transform(),
        )
        handlebox.add_artist(arrow)
        return arrow


def _legend(ax: Axes) -> None:
    """Beside the axes, where it hides no data whatever the runs drew (loc="best" can find no
    free corner in an overlay, and costs a pass over every point)."""
    if not ax.get_legend_handles_labels()[0]:
        return
    ax.legend(
        fontsize=LEGEND_FONT_SIZE,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0,
        handler_map={Quiver: _ArrowHandler()},
    )


def _colors(runs: Sequence[Run]) -> list[str]:
    return [RUN_COLORS[i % len(RUN_COLORS)] for i in range(len(runs))]


def _span_words(w: Window, guessed: bool) -> str:
    laps = "" if w.laps is None else f", {counted(w.laps, 'lap')}"
    default = " (the default window)" if guessed else ""
    return f"{w.start_s:g}-{w.end_s:.4g} s{laps}{default}"


def _draw_windows(ax: Axes, runs: Sequence[Run]) -> None:
    """Each run's steady-state window once, shaded alike: one legend entry names them all."""
    spans: dict[tuple[float, float], str] = {}
    for run in runs:
        w = run.window
        if w is not None and (w.start_s, w.end_s) not in spans:
            spans[(w.start_s, w.end_s)] = _span_words(w, run.window_guessed)
    for i, (start, end) in enumerate(spans):
        ax.axvspan(
            start,
            end,
            color=WINDOW_COLOR,
            alpha=WINDOW_ALPHA,
            linewidth=0,
            label=f"steady state {'; '.join(spans.values())}" if i == 0 else None,
        )


def _stop_index(run: Run) -> int | None:
    """The last sample at or before the stop: where the tip was when it was decided."""
    if run.stop_t_s is None:
        return None
    i = int(np.searchsorted(run.samples["t"], run.stop_t_s, side="right")) - 1
    return max(i, 0)


def _draw_stops(
    ax: Axes, runs: Sequence[Run], colors: Sequence[str], span: tuple[float, float] | None = None
) -> None:
    single = len(runs) == 1
    for run, color in zip(runs, colors, strict=True):
        t = run.stop_t_s
        if t is None or (span is not None and not span[0] <= t <= span[1]):
            continue
        ax.axvline(
            t,
            color=STOP_COLOR if single else color,
            linestyle=STOP_STYLE,
            linewidth=REFERENCE_LINE_WIDTH,
            label=f"stop at {t:.2f} s",
        )


def _steady(run: Run, column: str) -> FloatArray:
    return run.samples[column][run.steady()]


def _steady_range_mm(runs: Sequence[Run]) -> tuple[float, float] | None:
    """The steady-state panel's y-range: that of the steady-state samples alone, with a margin
    (the transient of any run, or a window that reaches back into it, would flatten it)."""
    parts = [_steady(run, "e_c") * M_TO_MM for run in runs if run.window is not None]
    values = np.concatenate(parts) if parts else np.empty(0)
    values = values[np.isfinite(values)]
    if not values.size:
        return None
    lo, hi = float(values.min()), float(values.max())
    margin = max((hi - lo) * STEADY_MARGIN, STEADY_MIN_MARGIN_MM)
    return lo - margin, hi + margin


def _peak(run: Run) -> tuple[int, float] | None:
    """The index (into the whole run) and value in mm of the steady state's peak |e_C|."""
    idx = np.flatnonzero(run.steady())
    e = run.samples["e_c"][idx]
    finite = np.isfinite(e)
    if not finite.any():
        return None
    k = int(np.argmax(np.where(finite, np.abs(e), -1.0)))
    return int(idx[k]), float(e[k] * M_TO_MM)


def _direction(fld: VelocityField) -> str:
    d = fld.describe().get("direction")
    return {"ccw": "counter-clockwise", "cw": "clockwise"}.get(str(d), str(d))


def _draw_contours(ax: Axes, runs: Sequence[Run]) -> None:
    """The desired contour(s), their centres and direction of travel, once each."""
    drawn: list[VelocityField] = []
    for run in runs:
        fld = run.field
        points = contour_points(fld)
        if fld is None or points is None or any(fld.describe() == d.describe() for d in drawn):
            continue
        first = not drawn
        drawn.append(fld)
        ax.plot(
            *points,
            color=CONTOUR_COLOR,
            linestyle=CONTOUR_STYLE,
            linewidth=REFERENCE_LINE_WIDTH,
            zorder=REFERENCE_ZORDER,
            label="desired contour" if first else None,
        )
        centre = _centre(fld)
        if centre is not None:
            ax.plot(
                *centre,
                marker=CENTRE_MARKER,
                markersize=MARKER_SIZE,
                color=CONTOUR_COLOR,
                linestyle="none",
                zorder=REFERENCE_ZORDER,
                label=f"centre ({centre[0]:g}, {centre[1]:g}) m",
            )
        a1, a2, size = _arrow_places(fld, points)
        v = np.array([fld.evaluate(float(p), float(q))[0] for p, q in zip(a1, a2, strict=True)])
        unit = v / np.linalg.norm(v, axis=1, keepdims=True) * size * DIRECTION_ARROW_LENGTH
        ax.quiver(
            a1,
            a2,
            unit[:, 0],
            unit[:, 1],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            color=CONTOUR_COLOR,
            zorder=REFERENCE_ZORDER,
            pivot="mid",
            width=DIRECTION_ARROW_WIDTH,
            label=f"direction of travel ({_direction(fld)})",
        )


def _centre(fld: VelocityField) -> tuple[float, float] | None:
    """The contour's centre, for the kinds that have one (a spline has none)."""
    if isinstance(fld, CircleField):
        return fld.xc1, fld.xc2
    centre = fld.describe().get("center")
    return None if centre is None else (float(centre[0]), float(centre[1]))


def _arrow_places(
    fld: VelocityField, points: tuple[FloatArray, FloatArray]
) -> tuple[FloatArray, FloatArray, float]:
    """Where the direction-of-travel arrows sit on the contour, and the contour's size that
    scales them: the circle's radius; another contour's equivalent one (its length / 2 pi),
    the arrows equally spaced along it from an eighth of a lap on."""
    if isinstance(fld, CircleField):
        angles = DIRECTION_ARROW_FIRST_RAD + np.arange(DIRECTION_ARROWS) * (
            2.0 * math.pi / DIRECTION_ARROWS
        )
        return fld.xc1 + fld.r0 * np.cos(angles), fld.xc2 + fld.r0 * np.sin(angles), fld.r0
    x1, x2 = points
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x1), np.diff(x2)))))
    first = DIRECTION_ARROW_FIRST_RAD / (2.0 * math.pi)
    at = (first + np.arange(DIRECTION_ARROWS) / DIRECTION_ARROWS) * arc[-1]
    return np.interp(at, arc, x1), np.interp(at, arc, x2), float(arc[-1]) / (2.0 * math.pi)


def _draw_workspaces(ax: Axes, runs: Sequence[Run]) -> None:
    drawn: set[tuple[tuple[float, float], tuple[float, float]]] = set()
    for run in runs:
        box = run.workspace_m
        if box is None or box in drawn:
            continue
        (x_lo, x_hi), (y_lo, y_hi) = box
        ax.add_patch(
            Rectangle(
                (x_lo, y_lo),
                x_hi - x_lo,
                y_hi - y_lo,
                fill=False,
                edgecolor=WORKSPACE_COLOR,
                linestyle=LIMIT_STYLE,
                linewidth=REFERENCE_LINE_WIDTH,
                label="workspace limits" if not drawn else None,
            )
        )
        drawn.add(box)


def _draw_tip_paths(ax: Axes, runs: Sequence[Run], labels: Sequence[str]) -> None:
    single = len(runs) == 1
    for run, label, color in zip(runs, labels, _colors(runs), strict=True):
        s = run.samples
        ax.plot(s["x1"], s["x2"], linewidth=LINE_WIDTH, color=color, label=label)
        ax.plot(
            s["x1"][0],
            s["x2"][0],
            marker=START_MARKER,
            markersize=MARKER_SIZE,
            color=color,
            linestyle="none",
            zorder=REFERENCE_ZORDER,
            label="start" if single else None,
        )
        i = _stop_index(run)
        if i is not None:
            ax.plot(
                s["x1"][i],
                s["x2"][i],
                marker=STOP_MARKER,
                markersize=MARKER_SIZE,
                color=STOP_COLOR if single else color,
                linestyle="none",
                zorder=REFERENCE_ZORDER,
                label=f"stop at {run.stop_t_s:.2f} s",
            )


# --- the figures ---------------------------------------------------------------------------


def _draw_whole_run(ax: Axes, runs: Sequence[Run], labels: Sequence[str]) -> None:
    single = len(runs) == 1
    colors = _colors(runs)
    ax.axhline(0.0, color=ZERO_LINE_COLOR, linewidth=REFERENCE_LINE_WIDTH)
    _draw_windows(ax, runs)
    bands: set[float] = set()
    for run in runs:
        band = run.settle_band_m
        if band is None or band in bands:
            continue
        bands.add(band)
        for sign in (1.0, -1.0):
            ax.axhline(
                sign * band * M_TO_MM,
                color=BAND_COLOR,
                linestyle=BAND_STYLE,
                linewidth=REFERENCE_LINE_WIDTH,
                label=f"band ±{band * M_TO_MM:g} mm" if sign > 0 else None,
            )
    for run, label, color in zip(runs, labels, colors, strict=True):
        s = run.samples
        ax.plot(s["t"], s["e_c"] * M_TO_MM, linewidth=LINE_WIDTH, color=color, label=label)
        if run.settling_time_s is not None:
            ax.axvline(
                run.settling_time_s,
                color=BAND_COLOR if single else color,
                linestyle=SETTLE_STYLE,
                linewidth=REFERENCE_LINE_WIDTH,
                label=f"settled at {run.settling_time_s:.2f} s",
            )
    _draw_stops(ax, runs, colors)
    _style(ax, "time t [s]", "contouring error $e_C$ [mm]")


def _draw_steady_state(ax: Axes, runs: Sequence[Run], y_range: tuple[float, float]) -> None:
    """The steady-state windows alone, where the millimetre peaks of the paper show."""
    single = len(runs) == 1
    colors = _colors(runs)
    ax.axhline(0.0, color=ZERO_LINE_COLOR, linewidth=REFERENCE_LINE_WIDTH)
    starts, ends = [], []
    for run, color in zip(runs, colors, strict=True):
        if run.window is None:
            continue
        starts.append(run.window.start_s)
        ends.append(run.window.end_s)
        keep = run.steady()
        s = run.samples
        ax.plot(s["t"][keep], s["e_c"][keep] * M_TO_MM, linewidth=LINE_WIDTH, color=color)
        peak = _peak(run)
        if peak is not None:
            i, value = peak
            ax.plot(
                s["t"][i],
                value,
                marker=PEAK_MARKER,
                markersize=MARKER_SIZE,
                color=PEAK_COLOR if single else color,
                linestyle="none",
                zorder=REFERENCE_ZORDER,
                label=f"peak |$e_C$| {abs(value):.3g} mm at {s['t'][i]:.2f} s",
            )
    bands = {r.settle_band_m for r in runs if r.settle_band_m is not None}
    for band in sorted(bands):  # visible when the steady state reaches them
        for sign in (1.0, -1.0):
            ax.axhline(
                sign * band * M_TO_MM,
                color=BAND_COLOR,
                linestyle=BAND_STYLE,
                linewidth=REFERENCE_LINE_WIDTH,
            )
    span = (min(starts), max(ends))
    _draw_stops(ax, runs, colors, span)
    if span[1] > span[0]:
        ax.set_xlim(*span)
    ax.set_ylim(*y_range)
    _style(ax, "time t [s]", "$e_C$, steady state [mm]")


def contour_error_figure(runs: Sequence[Run], labels: Sequence[str]) -> Figure:
    """The whole run and, below it, the steady state; a run without one is said, not drawn."""
    y_range = _steady_range_mm(runs)
    fig = _new_figure(TWO_PANEL_FIG_SIZE_IN if y_range is not None else FIG_SIZE_IN)
    if y_range is not None:
        whole, steady = fig.subplots(2, 1)
        steady.set_label(STEADY_STATE_AX)
        _draw_steady_state(steady, runs, y_range)
        _legend(steady)
    else:
        whole = fig.subplots()
    whole.set_label(WHOLE_RUN_AX)
    _draw_whole_run(whole, runs, labels)
    _title(whole, "Contouring error", _compared(runs, labels), _steady_notes(runs, labels))
    _legend(whole)
    return fig


def _split_at_wraps(angle_deg: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """NaN between laps, so that a line does not jump back across the plot at 360 deg."""
    wraps = np.flatnonzero(np.diff(angle_deg) < -180.0) + 1
    return np.insert(angle_deg, wraps, np.nan), np.insert(values, wraps, np.nan)


def _draw_around(ax: Axes, runs: Sequence[Run], y_range: tuple[float, float]) -> None:
    """e_C against the angle along the contour, steady state only: friction's dips, lap on lap."""
    single = len(runs) == 1
    direction = ""
    ax.axhline(0.0, color=ZERO_LINE_COLOR, linewidth=REFERENCE_LINE_WIDTH)
    for run, color in zip(runs, _colors(runs), strict=True):
        fld = run.field
        if fld is None or run.window is None:
            continue
        direction = direction or _direction(fld)
        keep = run.steady()
        s = run.samples
        angle = fld.phase(s["x1"][keep], s["x2"][keep]) * RAD_TO_DEG
        ax.plot(
            *_split_at_wraps(angle, s["e_c"][keep] * M_TO_MM), linewidth=LINE_WIDTH, color=color
        )
        peak = _peak(run)
        if peak is not None:
            i, value = peak
            at = float(fld.phase(s["x1"][i], s["x2"][i])) * RAD_TO_DEG
            ax.plot(
                at,
                value,
                marker=PEAK_MARKER,
                markersize=MARKER_SIZE,
                color=PEAK_COLOR if single else color,
                linestyle="none",
                zorder=REFERENCE_ZORDER,
                label=f"peak |$e_C$| {abs(value):.3g} mm at {at:.0f}°",
            )
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(np.arange(0.0, 360.0 + ANGLE_TICK_DEG, ANGLE_TICK_DEG))
    ax.set_ylim(*y_range)
    if all(r.field is None or isinstance(r.field, CircleField) for r in runs):
        along = f"angle along the contour from $+x_1$, {direction} [deg]"
    else:  # a ContourField's phase: the arc length from its start, 360 a lap
        along = f"arc length along the contour from its start, {direction} [deg of a lap]"
    _style(ax, along, "$e_C$, steady [mm]")


def path_figure(runs: Sequence[Run], labels: Sequence[str]) -> Figure:
    """The tip path over the contour and, below it, e_C around the contour (the path alone
    cannot show errors under a millimetre at this scale)."""
    around = [r for r in runs if r.field is not None and r.window is not None]
    y_range = _steady_range_mm(around)
    if y_range is not None:
        fig = _new_figure(PATH_TWO_PANEL_FIG_SIZE_IN)
        ax, low = fig.subplots(2, 1, height_ratios=PATH_HEIGHT_RATIOS)
        low.set_label(AROUND_AX)
        _draw_around(low, runs, y_range)
        _legend(low)
    else:
        fig = _new_figure(PATH_FIG_SIZE_IN)
        ax = fig.subplots()
    ax.set_label(PATH_AX)
    _draw_workspaces(ax, runs)
    _draw_tip_paths(ax, runs, labels)
    _draw_contours(ax, runs)
    ax.set_aspect("equal", adjustable="datalim")
    _style(ax, "$x_1$ [m]", "$x_2$ [m]")
    notes = _steady_notes(runs, labels)
    if not any(r.field is not None for r in runs):
        notes.append("the contour is not known: no summary.json or config.yaml")
    _title(ax, "Tip path", _compared(runs, labels), notes)
    _legend(ax)
    return fig


def velocity_field_figure(run: Run, label: str) -> Figure | None:
    """The paper's figure 4: v(x) over the workspace, the contour and the tip's path on it."""
    fld = run.field
    if fld is None:
        return None
    box = field_box(fld, run.workspace_m, run.samples["x1"], run.samples["x2"])
    if box is None:  # nowhere to draw it: no contour, no workspace, no finite sample
        return None
    fig = _new_figure(PATH_FIG_SIZE_IN)
    ax = fig.subplots()
    ax.set_label(FIELD_AX)
    grid, v, spacing = field_arrows(fld, box)
    longest = float(np.nanmax(np.hypot(*v))) if np.isfinite(v).any() else 0.0
    if longest > 0.0:
        ax.quiver(
            *grid,
            *v,
            angles="xy",
            scale_units="xy",
            scale=longest / (FIELD_ARROW_FILL * spacing),
            pivot="mid",
            color=FIELD_ARROW_COLOR,
            label="$v(x)$",
        )
    _draw_workspaces(ax, [run])
    _draw_tip_paths(ax, [run], [label])
    _draw_contours(ax, [run])
    ax.set_aspect("equal", adjustable="datalim")
    _style(ax, "$x_1$ [m]", "$x_2$ [m]")
    what = "Velocity field"
    if isinstance(fld, CircleField):
        what += (
            f" (circle r = {fld.r0:g} m, $V_0$ = {fld.v0:g} m/s, blend {fld.delta:g} m,"
            f" {_direction(fld)})"
        )
    elif isinstance(fld, ContourField):
        slows = "" if fld.max_accel is None else f" slowing to {fld.min_speed_mps:.3g} m/s in bends"
        what += (
            f" ({fld.kind}, $V_0$ = {fld.v0:g} m/s{slows}, blend {fld.delta:g} m,"
            f" {_direction(fld)})"
        )
    _title(ax, what, label)
    _legend(ax)
    return fig


def speed_figure(runs: Sequence[Run], labels: Sequence[str]) -> Figure:
    fig = _new_figure(FIG_SIZE_IN)
    ax = fig.subplots()
    ax.set_label(SPEED_AX)
    colors = _colors(runs)
    _draw_windows(ax, runs)
    for speed in sorted({r.speed_mps for r in runs if r.speed_mps is not None}):
        ax.axhline(
            speed,
            color=REFERENCE_COLOR,
            linestyle=CONTOUR_STYLE,
            linewidth=REFERENCE_LINE_WIDTH,
            zorder=REFERENCE_ZORDER,
            label=f"field speed $V_0$ = {speed:g} m/s",
        )
    for run, label, color in zip(runs, labels, colors, strict=True):
        s = run.samples
        ax.plot(s["t"], s["speed"], linewidth=LINE_WIDTH, color=color, label=label)
        fld = run.field
        if isinstance(fld, ContourField) and fld.max_accel is not None:  # V0 is only the most
            ax.plot(
                s["t"],
                np.hypot(s["v1"], s["v2"]),
                color=color,
                linestyle=CONTOUR_STYLE,
                linewidth=REFERENCE_LINE_WIDTH,
                label="field speed $|v(x)|$ at the tip, slowing in bends"
                + (f" ({label})" if len(runs) > 1 else ""),
            )
    _draw_stops(ax, runs, colors)
    _style(ax, "time t [s]", "tip speed $\\|\\dot{x}\\|$ [m/s]")
    _title(ax, "Tip speed", _compared(runs, labels))
    _legend(ax)
    return fig


def torques_figure(runs: Sequence[Run], labels: Sequence[str]) -> Figure:
    fig = _new_figure(TWO_PANEL_FIG_SIZE_IN)
    axes = fig.subplots(2, 1, sharex=True)
    colors = _colors(runs)
    for joint, (ax, column) in enumerate(zip(axes, TORQUE_AXES, strict=True)):
        ax.set_label(column)
        for limit in sorted({r.torque_limit_nm[joint] for r in runs if r.torque_limit_nm}):
            for sign in (1.0, -1.0):
                ax.axhline(
                    sign * limit,
                    color=LIMIT_COLOR,
                    linestyle=LIMIT_STYLE,
                    linewidth=REFERENCE_LINE_WIDTH,
                    label=f"limit ±{limit:g} N m" if sign > 0 else None,
                )
        for run, label, color in zip(runs, labels, colors, strict=True):
            s = run.samples
            ax.plot(
                s["t"],
                s[column],
                linewidth=LINE_WIDTH,
                color=color,
                label=label if joint == 0 and len(runs) > 1 else None,
            )
        _draw_stops(ax, runs, colors)
        _style(ax, "time t [s]" if joint else "", f"$\\tau_{joint + 1}$ [N m]")
        _legend(ax)
    _title(axes[0], "Joint torques", _compared(runs, labels))
    return fig


def friction_estimates_figure(
    run: Run, estimates: dict[str, FloatArray], levels: Sequence[float] | None
) -> Figure:
    """Each joint's estimate against time; `levels`: the plant's Coulomb levels, drawn as
    the value an adaptive estimate should reach and the band an observer's should swing over."""
    fig = _new_figure(TWO_PANEL_FIG_SIZE_IN)
    axes = fig.subplots(2, 1, sharex=True)
    # One panel a joint: the gravity correction's dth_hat (a model parameter's) are in the CSV;
    # the levels by position are drawn on the Coulomb level they add to.
    names = [
        n
        for n in estimates
        if n not in ("t", "cycle") and not n.startswith("dth") and not n.startswith("fc_pos")
    ]
    adaptive = all(n.startswith("fc_hat") for n in names)
    for joint, (ax, name) in enumerate(zip(axes, names, strict=False)):
        ax.set_label(name)
        _draw_windows(ax, [run])
        if levels is not None:
            for sign in (1.0,) if adaptive else (1.0, -1.0):
                ax.axhline(
                    sign * levels[joint],
                    color=REFERENCE_COLOR,
                    linestyle=CONTOUR_STYLE,
                    linewidth=REFERENCE_LINE_WIDTH,
                    label=f"plant's Fc {levels[joint]:g} N m" if sign > 0 else None,
                )
        ax.plot(estimates["t"], estimates[name], linewidth=LINE_WIDTH, color=RUN_COLORS[0])
        by_position = estimates.get(f"fc_pos{joint + 1}")
        if adaptive and by_position is not None:
            ax.plot(
                estimates["t"],
                estimates[name] + by_position,
                linewidth=LINE_WIDTH,
                color=RUN_COLORS[1],
                label="with the level by position",
            )
        symbol = "\\hat{F}_{c" if adaptive else "\\hat{d}_{"
        _style(ax, "time t [s]" if joint else "", f"${symbol}{joint + 1}}}$ [N m]")
        _legend(ax)
    what = "Coulomb level estimates" if adaptive else "Observed unmodelled torque"
    _title(axes[0], what, run.name)
    return fig


def flywheel_figure(run: Run, estimates: dict[str, FloatArray]) -> Figure:
    """The passive law's flywheel: its speed, and the augmented kinetic energy's change since the
    start beside the arm's own share of it (what the flywheel lent the arm)."""
    fig = _new_figure(TWO_PANEL_FIG_SIZE_IN)
    top, bottom = fig.subplots(2, 1, sharex=True)
    t = estimates["t"]
    top.set_label("qd_f")
    _draw_windows(top, [run])
    top.plot(t, estimates["qd_f"], linewidth=LINE_WIDTH, color=RUN_COLORS[0])
    top.ticklabel_format(axis="y", useOffset=False)  # its offset would sit on the title
    _style(top, "", r"flywheel $\dot{q}_F$ [rad/s]")
    bottom.set_label("energy")
    _draw_windows(bottom, [run])
    energy = estimates["energy_j"]
    label = f"augmented, from its start ({energy[0]:.6g} J)"
    bottom.plot(t, energy - energy[0], linewidth=LINE_WIDTH, color=RUN_COLORS[0], label=label)
    arm = estimates["arm_energy_j"]
    bottom.plot(t, arm, linewidth=LINE_WIDTH, color=RUN_COLORS[1], label="the arm's")
    _style(bottom, "time t [s]", "kinetic energy [J]")
    _legend(bottom)
    _title(top, "Flywheel and energy", run.name)
    return fig


def _flywheel(
    figures: dict[str, Figure], run: Run, estimates: dict[str, FloatArray] | None
) -> dict[str, FloatArray] | None:
    """Add flywheel.png when `estimates` has the passive law's columns; return the friction
    compensation's estimates alone (None when there are none)."""
    if estimates is None or not all(c in estimates for c in FLYWHEEL_COLUMNS):
        return estimates
    figures[FLYWHEEL_PNG] = flywheel_figure(run, estimates)
    rest = {k: a for k, a in estimates.items() if k not in FLYWHEEL_COLUMNS}
    return rest if len(rest) > 2 else None  # more than t and cycle: an observer's too


def build_figures(runs: Sequence[Run], labels: Sequence[str] | None = None) -> dict[str, Figure]:
    """Every figure of these runs by file name, unsaved; the velocity field for one run only
    (and only when its field is known)."""
    labels = list(labels) if labels is not None else _unique_labels(runs)
    figures = {
        CONTOUR_ERROR_PNG: contour_error_figure(runs, labels),
        PATH_PNG: path_figure(runs, labels),
    }
    if len(runs) == 1:
        field_fig = velocity_field_figure(runs[0], labels[0])
        if field_fig is not None:
            figures[VELOCITY_FIELD_PNG] = field_fig
    figures[SPEED_PNG] = speed_figure(runs, labels)
    figures[TORQUES_PNG] = torques_figure(runs, labels)
    return figures


def _save_all(build: Callable[[], dict[str, Figure]], out_dir: Path) -> list[Path]:
    """Each figure atomically (vfc_hil.rundir.atomic); one the disk refuses does not keep the
    others, which may fit, from being written: the DiskFault, naming them all, comes after."""
    paths = []
    faults: list[DiskFault] = []
    for name, fig in build().items():
        path = out_dir / name
        try:
            write_atomically(path, functools.partial(fig.savefig, dpi=DPI, format=path.suffix[1:]))
        except DiskFault as fault:
            faults.append(fault)
        else:
            paths.append(path)
        finally:
            fig.clear()  # Figure objects are not registered with pyplot; drop artists eagerly.
    if faults:
        first = faults[0]
        raise DiskFault(first.path, first.error, also=[f.path for f in faults[1:]])
    return paths


# --- public --------------------------------------------------------------------------------


def write_figures(run_dir: Path, out_dir: Path | None = None) -> list[Path]:
    """Write the per-run PNGs into ``out_dir`` (default ``run_dir``); return their paths.

    Files: ``contour_error.png``, ``path.png``, ``velocity_field.png`` (when the field is
    known: summary.json or config.yaml), ``speed.png``, ``torques.png``, and
    ``friction_estimates.png`` when the run has an ``estimates.csv`` with friction estimates,
    ``flywheel.png`` when it has the passive law's flywheel.
    Raises :class:`FigureError` if the run's samples cannot be loaded.
    """
    run = load_run(Path(run_dir))
    out = Path(run_dir) if out_dir is None else Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    def build() -> dict[str, Figure]:
        figures = build_figures([run])
        estimates = _flywheel(figures, run, read_estimates(Path(run_dir) / ESTIMATES_FILE))
        if estimates is not None:
            cfg = read_run_config(Path(run_dir))
            levels = (  # the plant's own level (plant.arm), which the estimates approach
                cfg.plant_arm.coulomb_friction_nm
                if cfg is not None and cfg.plant.coulomb_friction
                else None
            )
            figures[FRICTION_ESTIMATES_PNG] = friction_estimates_figure(run, estimates, levels)
        return figures

    return _save_all(build, out)


def write_overlay(run_dirs: Sequence[Path], out_dir: Path) -> list[Path]:
    """Draw every run on shared axes; write the figures but the velocity field into ``out_dir``.

    Legend labels are the runs' names (controller and source, else the directory), with the
    directory appended where two runs would share one. ``out_dir`` is created if needed.
    Raises :class:`FigureError` if ``run_dirs`` is empty or any run cannot be loaded.
    """
    if not run_dirs:
        raise FigureError("overlay needs at least one run directory")
    runs = share_context([load_run(Path(d)) for d in run_dirs])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return _save_all(lambda: build_figures(runs), out)
