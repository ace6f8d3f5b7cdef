"""One case, in a worker process or on a Dask worker: simulated into its run directory, then
its row read back from what it wrote there."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import signal
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from ...config import load_config
from ...errors import VfcHilError
from ...exitcodes import EXIT_USAGE
from .cases import case_overrides
from .shared import FAILED, Case, CaseResult, Task

TRUTH_FILENAME: Final = "truth.csv"  # the plant's true state, where `simulate` writes it


def case_task(case: Case, base: str | None, sets: Sequence[str], out: Path, figures: bool) -> Task:
    """A case's task, its run directory absolute: a worker's working directory may differ."""
    run_dir = (out / case.name).resolve()
    return Task(case.name, str(run_dir), base, (*sets, *case_overrides(case)), figures)


def worker_init() -> None:
    """A pool worker leaves Ctrl-C to the sweep, which ends the workers itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_case(task: Task) -> CaseResult:
    """One case simulated into its run directory (vfc_hil.runs.simulate), its printing kept from
    the sweep's; then its figures of merit, read back from its run directory (so that the sweep
    itself needs no access to it). A case that cannot start is a row with the reason; one whose
    run directory is there already is an attempt after a lost Dask worker's (`again`)."""
    from ..simulate import simulate_into

    again = Path(task.run_dir).exists()
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            code = simulate_into(
                load_config(task.base, task.sets), Path(task.run_dir), figures=task.figures
            )
    except VfcHilError as exc:  # it could not start: a configuration's mistake, a full disk
        result = CaseResult(task.name, FAILED, str(exc), exit_code=exc.exit_code)
    except Exception as exc:  # a bug in the case: a row, not the end of the sweep
        result = CaseResult(task.name, "error", f"{type(exc).__name__}: {one_line(exc)}")
    else:
        result = read_result(task.name, Path(task.run_dir), code, out.getvalue())
    return dataclasses.replace(result, again=again)


def one_line(exc: BaseException) -> str:
    """An exception in one line, for a row: its message's first line, or its type's name."""
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def read_result(name: str, run_dir: Path, code: int, stderr: str = "") -> CaseResult:
    """A case's row from its run directory (summary.json, the logs for the speed's spread);
    exit 2 is a case simulate did not start, whatever summary an earlier sweep left there."""
    try:
        if code == EXIT_USAGE:
            raise ValueError("not started")
        summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        lines = [ln for ln in stderr.splitlines() if ln.strip()]
        why = lines[-1].removeprefix("vfc-hil: error: ") if lines else f"exit code {code}"
        return CaseResult(name, FAILED, why, exit_code=code)
    return CaseResult(
        name,
        str(summary.get("outcome")),
        summary.get("stop_reason") or "",
        figures_of_merit(summary, run_dir),
        exit_code=code,
    )


def figures_of_merit(summary: Mapping[str, Any], run_dir: Path) -> dict[str, float | None]:
    """sweep.csv's figures of one run; the truth's only where its summary has them."""
    e = summary.get("contour_error_m") or {}
    speed = summary.get("speed_mps") or {}
    taus = (summary.get("torque_nm") or {}).get("peak_abs") or [None, None]
    window = summary.get("steady_state_window_s")
    figures: dict[str, float | None] = {
        "e_c_peak_ss_m": e.get("peak_abs_ss"),
        "e_c_rms_ss_m": e.get("rms_ss"),
        "settling_time_s": summary.get("settling_time_s"),
        "speed_mean_ss_mps": speed.get("mean_ss"),
        "speed_std_ss_mps": (
            speed["std_ss"] if "std_ss" in speed else _std_in(run_dir / "samples.csv", window)
        ),
        "tau1_peak_nm": taus[0],
        "tau2_peak_nm": taus[1],
    }
    truth = summary.get("truth")
    if isinstance(truth, dict):
        true_e = truth.get("contour_error_m") or {}
        true_speed = truth.get("speed_mps") or {}
        figures["true_e_c_peak_ss_m"] = true_e.get("peak_abs_ss")
        figures["true_speed_std_ss_mps"] = (
            true_speed["std_ss"]
            if "std_ss" in true_speed
            else _std_in(run_dir / TRUTH_FILENAME, window)
        )
    return figures


def _std_in(path: Path, window: Sequence[float] | None) -> float | None:
    """The standard deviation of a log's `speed` over the steady-state window [start, end)."""
    if window is None:
        return None
    columns = _read_columns(path, ("t", "speed"))
    if columns is None:
        return None
    t, speed = columns
    inside = speed[(t >= window[0]) & (t < window[1])]
    return float(np.std(inside)) if inside.size else None


def _read_columns(path: Path, names: Sequence[str]) -> tuple[npt.NDArray[np.float64], ...] | None:
    try:
        with path.open(encoding="ascii") as f:
            header = f.readline().strip().split(",")
            index = [header.index(n) for n in names]
            rows = [ln.split(",") for ln in f.read().splitlines() if ln.strip()]
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    rows = [r for r in rows if len(r) == len(header)]  # a writer killed mid-row
    data = np.array([[float(r[i]) for i in index] for r in rows], dtype=np.float64)
    if data.size == 0:
        return None
    return tuple(data[:, j] for j in range(len(names)))
