"""A sweep checked before anything runs or is written: every case's configuration loaded, the
checks before motion asked, --out checked, each case's task made."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ...config import Config, ConfigError, Override, load_config
from .cases import case_overrides, load_suite, make_cases, parse_grid
from .out_dir import default_out, earlier_sweep
from .shared import REFUSED, Case, CaseResult, GridAxis, Suite, SweepError, Task
from .worker import case_task


@dataclass(frozen=True)
class Plan:
    """A sweep, checked: every case's configuration loaded, what each will run."""

    base: str | None
    suite: Suite | None
    grid: tuple[GridAxis, ...]
    sets: tuple[str, ...]  # --set, for every case before its own
    cases: tuple[Case, ...]
    refused: dict[str, CaseResult]  # cases whose task the checks before motion refused
    tasks: tuple[Task, ...]
    out: Path


def _absolute_base(base: str | None) -> str | None:
    """A file as an absolute path (the workers' working directory may differ), a name as is."""
    if base is not None and Path(base).is_file():
        return str(Path(base).resolve())
    return base


def plan(
    *,
    config: str | None,
    grid_items: Sequence[str],
    suite_name: str | None,
    sets: Sequence[str],
    out: Path | None,
    figures: bool,
) -> Plan:
    """Everything checked before anything runs: a SweepError or a ConfigError is the sweep's."""
    from ...runtime.precheck import check_before_motion

    grid = parse_grid(grid_items)
    suite = load_suite(suite_name) if suite_name is not None else None
    if suite is None and not grid:
        raise SweepError("nothing to sweep: give --grid KEY=V1,V2 or --suite FILE")
    base = _absolute_base(config if config is not None else (suite.base if suite else None))
    cases = make_cases(suite, grid)
    first: Config | None = None
    refused: dict[str, CaseResult] = {}
    for case in cases:
        overrides: list[Override] = [*sets, *((case.label, item) for item in case_overrides(case))]
        try:
            cfg = load_config(base, overrides)
        except ConfigError as exc:  # named by the suite case's label, or here by the grid's
            named = exc.source == case.label and case.label != "--grid"
            raise SweepError(str(exc) if named else f"case {case.name}: {exc}") from None
        first = first or cfg
        try:
            check_before_motion(cfg)
        except ConfigError as exc:
            refused[case.name] = CaseResult(case.name, REFUSED, str(exc))
    assert first is not None
    if out is None:
        out = default_out(first.run.out_dir)
    earlier_sweep(out)  # new, empty or an earlier sweep's: checked, nothing removed yet
    tasks = tuple(case_task(c, base, sets, out, figures) for c in cases if c.name not in refused)
    return Plan(base, suite, grid, tuple(sets), cases, refused, tasks, out)
