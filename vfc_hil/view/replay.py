"""A run directory → the messages a live view would have sent, for `vfc-hil view RUN_DIR`.

A directory of `run` or `simulate` (samples.csv, summary.json, config.yaml) or of `record`
(samples.csv, telemetry.csv, recording.json): its samples decimated (feed.Decimator, at most
`view.replay_max_points` points) in a few `samples` messages, its events
(vfc_hil.rundir.events.read_events), a final status, then `end`. samples.csv has no lateness or
drive words: those come from a recording's telemetry.csv, and are null for a run directory
without one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..config import Config
from ..errors import UsageError
from ..rundir.events import read_events
from ..rundir.layout import (
    RECORDING_FILENAME,
    SUMMARY_FILENAME,
    is_run_dir,
    read_json_object,
    read_run_config,
)
from ..runs.figure_data import FigureError, load_run
from ..telemetry.schema import STATUS_SCHEMA
from . import feed
from .feed import END, EVENT, SAMPLES, STATUS, Decimator, Message
from .scene import MODE_REPLAY, Scene

# vfc_hil.cli.telemetry writes it; not imported from there, which would load zenoh.
TELEMETRY_FILE = "telemetry.csv"
TELEMETRY_FIELDS = ("lateness", "drive_word1", "drive_word2")
CHUNK_POINTS = 5000  # points per `samples` message: a few messages, each a few hundred kB


class ReplayError(UsageError):
    """The directory cannot be replayed; one line for the user."""


@dataclass(frozen=True)
class Replay:
    scene: Scene
    messages: tuple[Message, ...]


def _telemetry_columns(run_dir: Path, cycles: npt.NDArray[Any]) -> dict[str, npt.NDArray[Any]]:
    """Lateness and drive words for each of `cycles` from telemetry.csv; NaN where it says
    nothing (no such file: a run of `run` or `simulate`)."""
    out = {name: np.full(cycles.shape, np.nan) for name in TELEMETRY_FIELDS}
    path = run_dir / TELEMETRY_FILE
    if not path.is_file():
        return out
    try:
        with path.open(encoding="ascii") as f:
            names = f.readline().strip().split(",")
            table = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64)
    except (OSError, UnicodeDecodeError, ValueError):
        return out
    if table.size == 0 or "cycle" not in names:
        return out
    at = {int(c): i for i, c in enumerate(table[:, names.index("cycle")].tolist())}
    rows = np.array([at.get(int(c), -1) for c in cycles.tolist()], dtype=np.intp)
    known = rows >= 0
    for name in TELEMETRY_FIELDS:
        if name in names:
            out[name][known] = table[rows[known], names.index(name)]
    return out


def _period(cfg: Config | None, summary: dict[str, Any], cycle: Any, t: Any) -> float | None:
    if cfg is not None:
        return cfg.loop.period_s
    period = summary.get("period_s")
    if isinstance(period, int | float) and not isinstance(period, bool) and period > 0:
        return float(period)
    if len(cycle) >= 2 and cycle[-1] > cycle[0]:
        return float((t[-1] - t[0]) / (cycle[-1] - cycle[0]))
    return None


def _mapping(obj: dict[str, Any], key: str) -> dict[str, Any]:
    value = obj.get(key)
    return value if isinstance(value, dict) else {}


def _drive(node: int, d: Mapping[str, Any]) -> dict[str, Any]:
    """A drive of summary.json as the service's last status has it: one that did not answer
    the stop has no state (what it said before the stop is no longer known to hold)."""
    answered = d.get("answered_stop")
    if answered is False:
        return {"node": node, "state": None, "word": None, "answered_stop": False}
    out = {"node": node, "state": d.get("state"), "word": d.get("word")}
    if isinstance(answered, bool):
        out["answered_stop"] = answered
    return out


def _status(
    summary: dict[str, Any], recording: dict[str, Any], samples: dict[str, Any]
) -> dict[str, Any] | None:
    """The run's last status: a recording's last one; a run's built from its summary, its
    state the outcome and its values the last sample's."""
    if not summary:
        last = recording.get("last_status")
        return last if isinstance(last, dict) else None
    n = int(samples["t"].shape[0])

    def final(name: str) -> Any:
        return float(samples[name][-1]) if n else None

    timing, telemetry, drives = (_mapping(summary, k) for k in ("timing", "telemetry", "drives"))
    return {
        "schema": STATUS_SCHEMA,
        "state": summary.get("outcome"),
        "controller": summary.get("controller"),
        "cycle": int(samples["cycle"][-1]) if n else None,
        "t": final("t"),
        "e_c": final("e_c"),
        "speed": final("speed"),
        "tau": [final("tau1"), final("tau2")] if n else None,
        "lateness_us": timing.get("lateness_us"),
        "deadline_misses": timing.get("deadline_misses"),
        "drives": [
            _drive(int(node), d)
            for node, d in sorted(drives.items(), key=lambda kv: int(kv[0]))
            if isinstance(d, dict) and str(node).isdigit()
        ],
        "published": telemetry.get("published"),
        "dropped": telemetry.get("dropped"),
        "events_dropped": telemetry.get("events_dropped"),
    }


def load_replay(run_dir: Path, cfg: Config) -> Replay:
    """The scene and every message of `run_dir`; ReplayError if it is not a run directory.

    `cfg` is the view's configuration: only its `view` section is used; the run's own
    config.yaml says the rest (a recording without one has no contour and no limits)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir() or not is_run_dir(run_dir):
        raise ReplayError(
            f"{run_dir}: not a run directory (no summary.json, recording.json or samples.csv "
            "of vfc-hil)"
        )
    try:
        run = load_run(run_dir)
    except FigureError as exc:
        raise ReplayError(str(exc)) from None
    summary = read_json_object(run_dir / SUMMARY_FILENAME)
    recording = read_json_object(run_dir / RECORDING_FILENAME)
    run_cfg = read_run_config(run_dir)
    s = run.samples
    cycle = s["cycle"].astype(np.int64)
    rows: dict[str, npt.NDArray[Any]] = {n: s[n] for n in feed.SOURCE_FIELDS if n in s}
    rows.update(_telemetry_columns(run_dir, cycle))
    rows["cycle"] = cycle
    n = int(cycle.shape[0])
    first, last = (int(cycle[0]), int(cycle[-1])) if n else (0, 0)
    stride = feed.replay_stride(first, last, cfg.view.replay_max_points)
    decimator = Decimator(stride)
    cols = feed.concat([decimator.add(rows), decimator.flush()])
    steps = np.diff(cycle)
    missing = int(np.sum(steps[steps > 1] - 1)) if n > 1 else 0
    gaps = _mapping(recording, "gaps")
    dropped = gaps.get("publisher_dropped", 0)
    messages: list[Message] = []
    total = feed.points(cols)
    for start in range(0, total, CHUNK_POINTS):
        chunk = {name: v[start : start + CHUNK_POINTS] for name, v in cols.items()}
        data = {
            **feed.samples_data(chunk),
            "received": n,
            "dropped_before": dropped if isinstance(dropped, int) else 0,
            "missing": missing,
        }
        messages.append(Message(SAMPLES, data, feed.points(chunk)))
    messages.extend(Message(EVENT, ev) for ev in read_events(run_dir))
    status = _status(summary, recording, s)
    if status is not None:
        messages.append(Message(STATUS, status))
    messages.append(Message(END, {}))
    arm = summary.get("arm") if isinstance(summary.get("arm"), str) else None
    arm = arm or (run_cfg.arm.name if run_cfg is not None else None)
    key = recording.get("key")
    key = key.removesuffix("/telemetry") if isinstance(key, str) else None
    if key is None and run_cfg is not None:
        key = f"{run_cfg.zenoh.key_prefix}/{run_cfg.arm.name}"
    if arm is None and key is not None:  # a recording names its arm only in its key
        arm = key.rsplit("/", 1)[-1]
    protocol = run_cfg.drives.protocol if run_cfg is not None else None
    nodes = tuple(run_cfg.drives.node_ids) if run_cfg is not None else None
    if status is not None and isinstance(status.get("drives"), list) and status["drives"]:
        nodes = nodes or tuple(int(d["node"]) for d in status["drives"] if "node" in d)
    period = _period(run_cfg, summary, cycle, s["t"])
    scene = Scene(
        mode=MODE_REPLAY,
        source=str(run_dir),
        arm=arm,
        key=key,
        controller=run.controller,
        protocol=protocol,
        nodes=nodes,
        period_s=period if period is None or math.isfinite(period) else None,
        field=run.field,
        settle_band_m=run.settle_band_m,
        torque_limits_nm=run.torque_limit_nm,
        workspace_m=run.workspace_m,
        # A replay's time plots hold the whole run.
        history_s=max(cfg.view.history_s, float(s["t"][-1] - s["t"][0]) if n else 0.0),
        max_points=cfg.view.replay_max_points,
        link_lengths_m=run_cfg.arm.params.link_length_m if run_cfg is not None else None,
        stride=stride,
        display_rate_hz=None,
    )
    return Replay(scene, tuple(messages))
