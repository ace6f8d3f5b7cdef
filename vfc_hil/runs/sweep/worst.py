"""The worst case of a sweep and its median, by the steady-state peak |e_C|: over all its
cases, or per grid point when a grid crosses a suite (an option over the suite's plants)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from .cases import grid_name, short_keys
from .shared import COMPLETED, INTERRUPTED, NOT_RUN, Case, CaseResult
from .table import cell, laid_out, mm

PEAK: Final = "e_c_peak_ss_m"  # what a case is ranked by: summary.json's steady-state peak |e_C|
# Outcomes that say nothing of the case's plant or controller: the sweep ended before them.
UNFINISHED: Final = (INTERRUPTED, NOT_RUN)
ALL: Final = "all"  # the one group's label where no grid crosses a suite


@dataclass(frozen=True)
class Group:
    """One option's cases ranked: a case that did not complete (stopped, error, failed,
    refused) is worse than any that did; one without the figure is left out."""

    option: str  # the grid point's name, or ALL
    point: tuple[tuple[str, Any], ...]
    cases: int
    median_m: float | None  # None where no case is ranked or the median is one not completed
    worst: Case | None
    worst_result: CaseResult | None
    not_completed: dict[str, int]  # outcome: how many, in the order first met
    # (name, outcome) of each case completed without the figure, interrupted or not run
    left_out: tuple[tuple[str, str], ...]


def _groups(cases: Sequence[Case]) -> list[tuple[tuple[tuple[str, Any], ...], list[Case]]]:
    """Per grid point when a grid crosses a suite, else one group of every case."""
    if not is_crossed(cases):
        return [((), list(cases))]
    by_point: dict[str, tuple[tuple[tuple[str, Any], ...], list[Case]]] = {}
    for case in cases:
        key = json.dumps(case.point, sort_keys=True, default=str)
        by_point.setdefault(key, (case.point, []))[1].append(case)
    return list(by_point.values())


def rank(cases: Sequence[Case], results: Mapping[str, CaseResult]) -> list[Group]:
    """Each group's worst case and median peak |e_C|."""
    keys = [key for key, _ in cases[0].point] if cases else []
    short = short_keys(keys)
    groups = []
    for point, members in _groups(cases):
        ranked: list[tuple[tuple[int, float], Case]] = []
        not_completed: dict[str, int] = {}
        left_out = []
        for i, case in enumerate(members):
            r = results[case.name]
            peak = r.figures.get(PEAK)
            if r.outcome == COMPLETED and peak is not None:
                ranked.append(((0, peak), case))
            elif r.outcome == COMPLETED or r.outcome in UNFINISHED:
                left_out.append((case.name, r.outcome))
            else:  # the first in the sweep's order is the worst of them
                ranked.append(((1, -i), case))
                not_completed[r.outcome] = not_completed.get(r.outcome, 0) + 1
        ranked.sort(key=lambda item: item[0])
        worst = ranked[-1][1] if ranked else None
        groups.append(
            Group(
                grid_name(point, short) if point else ALL,
                point,
                len(members),
                _median([k for k, _ in ranked]),
                worst,
                None if worst is None else results[worst.name],
                not_completed,
                tuple(left_out),
            )
        )
    return groups


def _median(keys: Sequence[tuple[int, float]]) -> float | None:
    """The median of the sorted keys' peaks; None if it falls on a case not completed."""
    if not keys:
        return None
    n = len(keys)
    middle = [keys[n // 2]] if n % 2 else [keys[n // 2 - 1], keys[n // 2]]
    if any(done for done, _ in middle):
        return None
    return sum(peak for _, peak in middle) / len(middle)


def _suite_sets(case: Case) -> tuple[tuple[str, Any], ...]:
    """The keys the worst case's own suite case sets, but those its grid point sets again (the
    grid's value wins, and the group's row names it)."""
    if not case.suite_case:
        return case.sets
    own = case.sets[: len(case.sets) - len(case.point)]
    again = {key for key, _ in case.point}
    return tuple((key, value) for key, value in own if key not in again)


def _counts(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{n} {outcome}" for outcome, n in counts.items()) or "none"


def printed_worst(groups: Sequence[Group], crossed: bool) -> list[str]:
    """The lines after the table: each group's median and worst, then what the worst sets."""
    if not groups:
        return []
    over = f"each grid point's {groups[0].cases} suite cases" if crossed else (
        f"the {groups[0].cases} cases")  # fmt: skip
    lines = [f"sweep: the steady-state peak |e_C| of {over}:"]
    rows = [["grid point" if crossed else "cases", "median mm", "worst mm", "not completed",
             "worst case"]]  # fmt: skip
    for g in groups:
        worst_name = "" if g.worst is None else (g.worst.suite_case or g.worst.name)
        r = g.worst_result
        worst = "" if r is None else (mm(r.figures.get(PEAK)) if r.outcome == COMPLETED
                                      else r.outcome)  # fmt: skip
        median = mm(g.median_m) if g.median_m is not None or g.worst is None else "not completed"
        rows.append([g.option, median, worst, _counts(g.not_completed), worst_name])
    lines.extend(laid_out(rows))
    for g in groups:
        if g.left_out:
            counts: dict[str, int] = {}
            for _, outcome in g.left_out:
                counts[outcome] = counts.get(outcome, 0) + 1
            lines.append(f"sweep: {g.option + ': ' if crossed else ''}left out, without a "
                         f"steady-state peak: {_counts(counts)}")  # fmt: skip
    said: set[str] = set()
    for g in groups:
        if g.worst is None or (g.worst.suite_case or g.worst.name) in said:
            continue
        name = g.worst.suite_case or g.worst.name
        said.add(name)
        sets = _suite_sets(g.worst)
        if not sets:
            lines.append(f"sweep: {name} sets no key: the base")
            continue
        lines.append(f"sweep: {name} sets:")
        lines.extend(f"  {key}={cell(value)}" for key, value in sets)
    return lines


def described_worst(groups: Sequence[Group]) -> list[dict[str, Any]]:
    """sweep.json's `worst_and_median`: each group's median and worst case with its keys."""
    return [
        {
            "option": g.option,
            "grid_point": dict(g.point),
            "cases": g.cases,
            "median_e_c_peak_ss_m": g.median_m,
            "worst": None
            if g.worst is None or g.worst_result is None
            else {
                "name": g.worst.name,
                "suite_case": g.worst.suite_case or None,
                "outcome": g.worst_result.outcome,
                "detail": g.worst_result.detail,
                PEAK: g.worst_result.figures.get(PEAK),
                "set": dict(_suite_sets(g.worst)),
            },
            "not_completed": dict(g.not_completed),
            "left_out": [name for name, _ in g.left_out],
        }
        for g in groups
    ]


def is_crossed(cases: Sequence[Case]) -> bool:
    """Whether a grid crosses a suite: the groups are then the grid points."""
    return any(c.point for c in cases) and any(c.suite_case for c in cases)
