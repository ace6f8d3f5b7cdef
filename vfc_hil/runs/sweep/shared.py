"""What the sweep's modules share: its error, its files' names, the outcomes it adds, and the
cases, tasks and results that planning, running and reporting pass on."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

from ...errors import UsageError

SWEEP_SCHEMA: Final = "vfc-hil/sweep/1"
CSV_FILENAME: Final = "sweep.csv"
JSON_FILENAME: Final = "sweep.json"
FIGURE_FILENAME: Final = "sweep.png"
JSON_TMP_FILENAME: Final = JSON_FILENAME + ".tmp"  # sweep.json while it is written
# A case's name is its run directory's: no separators, nothing a shell must quote but `,`.
NAME_RE: Final = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+=,-]*$")

COMPLETED: Final = "completed"  # simulate's outcome of a case that ran its whole duration
INTERRUPTED: Final = "interrupted"  # simulate's, or running when the sweep was ended
# Outcomes of a case besides simulate's own (completed, stopped, interrupted, error).
REFUSED: Final = "refused"  # the checks before motion refused its task: it was not run
NOT_RUN: Final = "not run"  # the sweep was interrupted before the case started
FAILED: Final = "failed"  # simulate could not run it (exit 2: its run directory, say)

# sweep.csv's columns after the name and the varied keys; SI units, empty where absent.
FIGURES: Final = (
    "e_c_peak_ss_m",
    "e_c_rms_ss_m",
    "settling_time_s",
    "speed_mean_ss_mps",
    "speed_std_ss_mps",
    "tau1_peak_nm",
    "tau2_peak_nm",
)
TRUTH_FIGURES: Final = ("true_e_c_peak_ss_m", "true_speed_std_ss_mps")


class SweepError(UsageError):
    """A mistake in the sweep's command line or suite file: one line, nothing run."""


@dataclass(frozen=True)
class GridAxis:
    """One --grid KEY=V1,V2,...: the cases are the product of every axis's values."""

    key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class SuiteCase:
    """One case of a suite file: its name and its overrides, as the file orders them."""

    name: str
    sets: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class Suite:
    """A --suite file, checked: where it came from, its base, its cases."""

    source: str  # the file, or `robustness.yaml (shipped)`
    base: str | None  # the suite's base configuration, a file path resolved or a shipped name
    cases: tuple[SuiteCase, ...]


@dataclass(frozen=True)
class Case:
    """One `simulate`: its name (its run directory under OUT) and its overrides, in order."""

    name: str
    sets: tuple[tuple[str, Any], ...]
    label: str  # where its overrides come from, for errors: `--grid`, `suite.yaml case x`
    suite_case: str = ""  # the suite case it runs, '' without a suite
    point: tuple[tuple[str, Any], ...] = ()  # the grid point it runs, () without a grid


@dataclass(frozen=True)
class Task:
    """What a worker needs for one case (picklable: a process pool's or Dask's)."""

    name: str
    run_dir: str  # absolute
    base: str | None  # the configuration the case's overrides are laid over (a file or a name)
    sets: tuple[str, ...]  # `key.path=value`: the sweep's --set, then the case's own
    figures: bool = True


@dataclass(frozen=True)
class CaseResult:
    """A case's row in sweep.csv, whether it ran, stopped, failed or never started."""

    name: str
    outcome: str
    detail: str  # the stop reason, or why it did not run; '' if it completed
    figures: dict[str, float | None] = field(default_factory=dict)
    exit_code: int | None = None
    # Its run directory was there when it started: begun by an earlier attempt of this case,
    # on a Dask worker lost since (a sweep starts with no case's directory), which it replaced.
    again: bool = False


ResultFn = Callable[[CaseResult], None]
