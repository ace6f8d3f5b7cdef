"""Tests for vfc_hil.figures on a synthetic run directory."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vfc_hil.figures import (
    FigureError,
    _circle,
    _unique_labels,
    load_run,
    write_figures,
    write_overlay,
)
from vfc_hil.samplelog import COLUMNS

N_ROWS = 2000
DT = 0.005
CENTER = (0.318, 0.318)
RADIUS = 0.2
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 5_000
MAX_PNG_BYTES = 300_000
FIGURE_NAMES = ("contour_error.png", "path.png", "speed.png", "torques.png")


def _samples(n: int = N_ROWS, gain: float = 1.0) -> np.ndarray:
    """Tip spiralling in onto the circle from outside it, rotating counter-clockwise."""
    t = np.arange(n) * DT
    c1, c2 = CENTER
    omega = 0.25 / RADIUS  # ~0.25 m/s tangential speed
    radial = RADIUS + 0.08 * np.exp(-gain * t)
    phi = omega * t
    x1 = c1 + radial * np.cos(phi)
    x2 = c2 + radial * np.sin(phi)
    xd1 = np.gradient(x1, DT)
    xd2 = np.gradient(x2, DT)
    e_c = RADIUS - np.hypot(x1 - c1, x2 - c2)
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
        "v1": -0.25 * np.sin(phi),
        "v2": 0.25 * np.cos(phi),
        "e_c": e_c,
        "speed": np.hypot(xd1, xd2),
        "tau1": 20.0 * np.sin(phi) + 5.0,
        "tau2": 2.0 * np.cos(phi),
    }
    return np.column_stack([cols[c] for c in COLUMNS])


def _make_run(
    root: Path,
    name: str,
    controller: str | None = "inverse_dynamics",
    summary: bool = True,
    gain: float = 1.0,
    field_kind: str = "circle",
) -> Path:
    run_dir = root / name
    run_dir.mkdir()
    np.savetxt(
        run_dir / "samples.csv",
        _samples(gain=gain),
        delimiter=",",
        header=",".join(COLUMNS),
        comments="",
        fmt="%.9g",
    )
    if summary:
        obj: dict[str, object] = {
            "command": "circle r=0.2",
            "steady_state_from_s": 5.0,
            "field": {"kind": field_kind, "center": list(CENTER), "radius": RADIUS},
        }
        if controller is not None:
            obj["controller"] = controller
        (run_dir / "summary.json").write_text(json.dumps(obj), encoding="utf-8")
    return run_dir


def _assert_pngs(paths: list[Path], directory: Path) -> None:
    assert [p.name for p in paths] == list(FIGURE_NAMES)
    for p in paths:
        assert p.parent == directory
        assert p.is_file()
        data = p.read_bytes()
        assert data[:8] == PNG_MAGIC, p
        assert MIN_PNG_BYTES < len(data) < MAX_PNG_BYTES, (p, len(data))


def test_write_figures(tmp_path: Path) -> None:
    run_dir = _make_run(tmp_path, "run_id")
    _assert_pngs(write_figures(run_dir), run_dir)


def test_load_run(tmp_path: Path) -> None:
    run = load_run(_make_run(tmp_path, "run_id", controller="two_loop"))
    assert run.name == "two_loop"
    assert set(run.samples) == set(COLUMNS)
    assert run.samples["t"].shape == (N_ROWS,)
    # The synthetic tip starts outside the circle, so e_c = r0 - |x - xc| < 0 there.
    assert run.samples["e_c"][0] < 0.0
    assert math.isclose(run.summary["field"]["radius"], RADIUS)


def test_overlay_two_runs(tmp_path: Path) -> None:
    a = _make_run(tmp_path, "a", controller="inverse_dynamics")
    b = _make_run(tmp_path, "b", summary=False, gain=2.0)  # no summary.json: still plots
    out = tmp_path / "overlay"  # does not exist yet: write_overlay creates it
    _assert_pngs(write_overlay([a, b], out), out)


def test_overlay_labels(tmp_path: Path) -> None:
    runs = [
        load_run(_make_run(tmp_path, "a", controller="two_loop")),
        load_run(_make_run(tmp_path, "b", controller="two_loop")),
        load_run(_make_run(tmp_path, "c", controller="inverse_dynamics")),
        load_run(_make_run(tmp_path, "d", summary=False)),
    ]
    assert _unique_labels(runs) == ["two_loop (a)", "two_loop (b)", "inverse_dynamics", "d"]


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
    run_dir = _make_run(tmp_path, "crashed")
    csv = run_dir / "samples.csv"
    with csv.open("a", encoding="utf-8") as fh:
        fh.write("10.0,2000,0.1,0.2,0.3")  # partial row, no newline: writer died mid-line
    run = load_run(run_dir)
    assert run.samples["t"].shape == (N_ROWS,)
    assert all(col.shape == (N_ROWS,) for col in run.samples.values())


def test_missing_summary_still_plots(tmp_path: Path) -> None:
    run_dir = _make_run(tmp_path, "no_summary", summary=False)
    run = load_run(run_dir)
    assert run.name == "no_summary"
    assert run.summary == {}
    _assert_pngs(write_figures(run_dir), run_dir)


def test_contour_only_for_circle_fields(tmp_path: Path) -> None:
    circle = load_run(_make_run(tmp_path, "circle"))
    assert _circle(circle.summary) == (CENTER[0], CENTER[1], RADIUS)
    line = load_run(_make_run(tmp_path, "line", field_kind="line"))
    assert _circle(line.summary) is None
    assert _circle({}) is None
