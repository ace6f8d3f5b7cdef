"""What the figures need of a run directory: samples, names, steady-state window, field, limits.

A run of `run` or `simulate` holds samples.csv, summary.json and config.yaml; a `record`
directory holds samples.csv and recording.json, and maybe no config.yaml. Each item comes from
the first file that says it (summary, then config, then recording). The analysis parameters
(steady-state window, settling band) fall back to the packaged defaults; the facts of the run
(its field, its limits) are left out when no file says them, and so is what is drawn of them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..config import Pair, load_defaults
from ..config.build import build_field
from ..control.contour_field import make_contour_field
from ..control.field_grid import field_speed
from ..control.fields import CircleField, VelocityField
from ..errors import UsageError
from ..rundir.layout import read_json_object, read_run_config
from ..rundir.samples import FILENAME as SAMPLES_FILE
from ..rundir.samples import LogReadError, read_samples
from ..rundir.summary import FILENAME as SUMMARY_FILE
from ..rundir.summary import settling_time, whole_laps

__all__ = ["FigureError", "Run", "Window", "load_run", "share_context"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

CONTROLLER_NAMES = {
    "inverse_dynamics": "inverse-dynamics VFC",
    "two_loop": "two-loop VFC",
    "passive": "passive VFC",
}
MODE_NAMES = {"realtime": "real time", "lockstep": "lockstep"}
# What a run's figures are of, by the command that made it: said in titles and legends.
SOURCE_NAMES = {"simulate": "offline simulation", "record": "recorded telemetry", "run": "over CAN"}
# vfc_hil.cli.telemetry writes it; not imported from there, which would load zenoh.
RECORDING_FILE = "recording.json"
CIRCLE_KEYS = ("radius", "speed", "delta")  # of summary.json's field, beside its centre
CONTOUR_KINDS = ("ellipse", "superellipse", "spline")  # summary.json's field of a ContourField


class FigureError(UsageError):
    """A run directory cannot be plotted; ``str(err)`` is a one-line human message."""


@dataclass(frozen=True)
class Window:
    """The steady-state window, ``start_s <= t <= end_s``; ``laps`` when the summary says."""

    start_s: float
    end_s: float
    laps: int | None = None


@dataclass(frozen=True)
class Run:
    """One loaded run directory; ``None`` where its files do not say."""

    run_dir: Path
    samples: dict[str, FloatArray]
    summary: dict[str, Any] = field(default_factory=dict)
    controller: str | None = None  # the code name: inverse_dynamics, two_loop or passive
    source: str | None = None  # for people: "offline simulation", "over CAN, real time", ...
    field: VelocityField | None = None
    window: Window | None = None
    no_window: str | None = None  # why there is no steady state, when there is none
    window_guessed: bool = False  # the packaged default's: the run's files do not say
    settle_band_m: float | None = None
    settling_time_s: float | None = None
    stop_t_s: float | None = None
    speed_mps: float | None = None  # the field's |v|: the speed the tip should keep
    torque_limit_nm: Pair | None = None
    workspace_m: tuple[Pair, Pair] | None = None

    @property
    def n_rows(self) -> int:
        return int(self.samples["t"].shape[0])

    @property
    def dir_label(self) -> str:
        return self.run_dir.name or self.run_dir.resolve().name or str(self.run_dir)

    @property
    def controller_name(self) -> str | None:
        c = self.controller
        return None if c is None else CONTROLLER_NAMES.get(c, c)

    @property
    def name(self) -> str:
        """The label of titles and legends: controller and source, else the directory."""
        what = self.controller_name
        if what is None:
            return self.dir_label if self.source is None else f"{self.dir_label} ({self.source})"
        return what if self.source is None else f"{what} ({self.source})"

    def steady(self) -> BoolArray:
        """The samples of the steady-state window (none when there is no window)."""
        t = self.samples["t"]
        w = self.window
        if w is None:
            return np.zeros(t.shape, dtype=np.bool_)
        return np.asarray((t >= w.start_s) & (t <= w.end_s), dtype=np.bool_)


# --- reading -------------------------------------------------------------------------------


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _text(value: Any) -> str | None:
    return value if isinstance(value, str) and value else None


def field_from_summary(summary: Mapping[str, Any]) -> VelocityField | None:
    """The field summary.json describes (``CircleField.describe``, ``ContourField.describe``),
    or ``None``."""
    fld = summary.get("field")
    if not isinstance(fld, dict):
        return None
    if fld.get("kind") in CONTOUR_KINDS:
        return _contour_from_summary(fld)
    if fld.get("kind") != "circle":
        return None
    center = fld.get("center")
    if not isinstance(center, list) or len(center) != 2:
        return None
    c1, c2, r, v, d = (_number(x) for x in (*center, *(fld.get(k) for k in CIRCLE_KEYS)))
    if c1 is None or c2 is None or r is None or v is None or d is None:
        return None
    try:
        return CircleField((c1, c2), r, v, d, clockwise=fld.get("direction") == "cw")
    except ValueError:  # not positive
        return None


def _pairs(value: Any, count: int | None = None) -> list[tuple[float, float]] | None:
    """A list of [x, y] numbers (`count` of them, if given), or None."""
    if not isinstance(value, list) or (count is not None and len(value) != count):
        return None
    out = []
    for item in value:
        if not isinstance(item, list) or len(item) != 2:
            return None
        x, y = _number(item[0]), _number(item[1])
        if x is None or y is None:
            return None
        out.append((x, y))
    return out


def _contour_from_summary(fld: Mapping[str, Any]) -> VelocityField | None:
    speed, delta = _number(fld.get("speed")), _number(fld.get("delta"))
    accel = _number(fld.get("max_accel"))
    if speed is None or delta is None or (fld.get("max_accel") is not None and accel is None):
        return None
    kind = str(fld["kind"])
    shape: dict[str, Any] = {}
    if kind == "spline":
        shape["waypoints"] = _pairs(fld.get("waypoints"))
        if shape["waypoints"] is None:
            return None
    else:
        points = _pairs([fld.get("center"), fld.get("semi_axes")], 2)
        rotation = _number(fld.get("rotation_deg", 0.0))
        if points is None or rotation is None:
            return None
        shape.update(center=points[0], semi_axes=points[1], rotation_deg=rotation)
        if kind == "superellipse":
            shape["exponent"] = _number(fld.get("exponent"))
            if shape["exponent"] is None:
                return None
    try:
        return make_contour_field(
            kind,
            speed=speed,
            delta=delta,
            clockwise=fld.get("direction") == "cw",
            max_accel=accel,
            **shape,
        )
    except ValueError:  # not positive, not a curve the field follows (CurveError)
        return None


def _source(summary: Mapping[str, Any], recording: Mapping[str, Any]) -> str | None:
    """How the run's samples came: by a simulation, over CAN (in real time or lockstep), or
    from a service's telemetry."""
    command = _text(summary.get("command")) or _text(recording.get("command"))
    if command is None:
        return None
    words = SOURCE_NAMES.get(command, command)
    mode = _text(summary.get("mode")) if command == "run" else None
    return f"{words}, {MODE_NAMES.get(mode, mode)}" if mode else words


def _recorded_stop(recording: Mapping[str, Any]) -> float | None:
    """When the recorded service decided its stop: its last stop event with a time."""
    events = recording.get("events")
    times = [
        _number(ev.get("t"))
        for ev in (events if isinstance(events, list) else [])
        if isinstance(ev, dict) and ev.get("kind") == "stop"
    ]
    return next((t for t in reversed(times) if t is not None), None)


def _summary_window(
    summary: Mapping[str, Any], t_end: float
) -> tuple[Window | None, str | None] | None:
    """The summary's window, ``(None, why)`` if it says there is none, ``None`` if silent."""
    note = _text(summary.get("steady_state_note"))
    if "steady_state_window_s" in summary:
        span = summary["steady_state_window_s"]
        if span is None:
            return None, note or "no whole lap in the run"
        if isinstance(span, list) and len(span) == 2:
            start, end = (_number(v) for v in span)
            if start is not None and end is not None:
                laps = summary.get("steady_state_laps")
                laps = laps if isinstance(laps, int) and not isinstance(laps, bool) else None
                return Window(start, end, laps), note
    start = _number(summary.get("steady_state_from_s"))
    return None if start is None else (Window(start, t_end), note)


def _no_steady_state(t: FloatArray, window: Window) -> str:
    ended = float(t[-1]) if t.size else 0.0
    return (
        f"the run ended at {ended:.2f} s, before the steady-state window from {window.start_s:g} s"
    )


def with_window(run: Run, window: Window | None, note: str | None = None) -> Run:
    """``run`` with this window, or none (saying why) if none of its samples lie in it."""
    if window is not None:
        run = dataclasses.replace(run, window=window, no_window=None)
        if not run.steady().any():
            return dataclasses.replace(run, window=None, no_window=note or _no_steady_state(
                run.samples["t"], window))  # fmt: skip
        return run
    return dataclasses.replace(run, window=None, no_window=note or "no steady-state window")


def load_run(run_dir: Path) -> Run:
    """Load ``samples.csv`` (required) and whatever else ``run_dir`` holds.

    Raises :class:`FigureError` if ``samples.csv`` is missing, empty or unreadable.
    """
    run_dir = Path(run_dir)
    try:
        samples = read_samples(run_dir / SAMPLES_FILE)
    except LogReadError as exc:
        raise FigureError(str(exc)) from None
    summary = read_json_object(run_dir / SUMMARY_FILE)
    recording = read_json_object(run_dir / RECORDING_FILE)
    cfg = read_run_config(run_dir)
    defaults = load_defaults()["run"]
    t = samples["t"]
    t_end = float(t[-1])

    fld = field_from_summary(summary)
    speed = field_speed(fld)
    if fld is None and cfg is not None:
        fld = build_field(cfg)
        speed = field_speed(fld)

    band = _number(summary.get("settle_band_m"))
    if band is None:
        band = cfg.run.settle_band_m if cfg is not None else float(defaults["settle_band_m"])
    if "settling_time_s" in summary:
        settled = _number(summary["settling_time_s"])  # null: it never settled
    else:
        settled = settling_time(t, samples["e_c"], band)

    stop = _number(summary.get("stop_t_s")) if summary else _recorded_stop(recording)
    controller = (
        _text(summary.get("controller"))
        or _text(recording.get("controller"))
        or (cfg.controller.kind if cfg is not None else None)
    )
    run = Run(
        run_dir=run_dir,
        samples=samples,
        summary=summary,
        controller=controller,
        source=_source(summary, recording),
        field=fld,
        settle_band_m=band,
        settling_time_s=settled,
        stop_t_s=stop,
        speed_mps=speed,
        torque_limit_nm=cfg.limits.torque_nm if cfg is not None else None,
        workspace_m=cfg.limits.workspace_m if cfg is not None else None,
    )
    said = _summary_window(summary, t_end)
    if said is not None:
        return with_window(run, *said)
    if cfg is not None and fld is not None:  # a run killed before its summary: as summarize does
        laps = whole_laps(t, fld.phase(samples["x1"], samples["x2"]), cfg.run.steady_state_from_s)
        if laps is None:
            return with_window(run, None, "no whole lap in the run")
        return with_window(run, Window(float(t[laps.start]), float(t[laps.stop]), laps.laps))
    guess = Window(float(defaults["steady_state_from_s"]), t_end)
    return with_window(dataclasses.replace(run, window_guessed=True), guess)


def share_context(runs: Sequence[Run]) -> list[Run]:
    """Overlaid runs share one time base (a recording's t is the service's): a run whose files
    do not say its field or window (a recording) takes those of the first run that does."""
    given = next((r.window for r in runs if r.window is not None and not r.window_guessed), None)
    fld = next((r.field for r in runs if r.field is not None), None)
    shared = []
    for run in runs:
        if run.field is None and fld is not None:
            run = dataclasses.replace(run, field=fld)
        if given is not None and run.window_guessed:
            run = dataclasses.replace(with_window(run, given), window_guessed=False)
        shared.append(run)
    return shared
