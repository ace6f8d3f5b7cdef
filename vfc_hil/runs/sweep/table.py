"""sweep.csv and the table printed at the end: a row per case, its varied keys as it sets
them, its outcome and its figures of merit."""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .cases import short_keys, varied_keys
from .shared import FIGURES, TRUTH_FIGURES, Case, CaseResult


def _cell(value: Any) -> str:
    """A value as a table shows it: as --set and --grid take it (`[150,15]`), '' for None."""
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    return json.dumps(value, separators=(",", ":"))


def table_columns(keys: Sequence[str], truth: bool) -> list[str]:
    """sweep.csv's header; the truth's columns only where a case has the plant's truth."""
    return ["name", *keys, "outcome", *FIGURES, *(TRUTH_FIGURES if truth else ()), "detail"]


def table_rows(
    cases: Sequence[Case], results: Mapping[str, CaseResult], truth: bool
) -> list[list[str]]:
    """sweep.csv's rows: a case's varied keys as it sets them (empty: the base's value)."""
    keys = varied_keys(cases)
    rows = []
    for case in cases:
        sets = dict(case.sets)
        r = results[case.name]
        figures = [r.figures.get(name) for name in (*FIGURES, *(TRUTH_FIGURES if truth else ()))]
        rows.append(
            [
                case.name,
                *(_cell(sets.get(k)) for k in keys),
                r.outcome,
                *(_cell(v) for v in figures),
                r.detail,
            ]
        )
    return rows


def has_truth(results: Iterable[CaseResult]) -> bool:
    """Whether any case has the plant's true figures (its summary's `truth`)."""
    return any("true_e_c_peak_ss_m" in r.figures for r in results)


def write_csv(path: Path, columns: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    """sweep.csv with LF line ends, not the csv module's default CRLF."""
    with path.open("w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows(rows)


def _mm(v: float | None) -> str:
    return "" if v is None else f"{v * 1e3:.3g}"


def _num(v: float | None, digits: int = 3) -> str:
    return "" if v is None else f"{v:.{digits}g}"


def printed_table(cases: Sequence[Case], results: Mapping[str, CaseResult], truth: bool) -> str:
    """The table for a person: millimetres, and the varied keys' values."""
    keys = varied_keys(cases)
    short = short_keys(keys)
    head = ["case", *(short[k] for k in keys), "outcome", "peak mm", "rms mm", "settle s",
            "v mm/s", "std mm/s", "tau1 Nm", "tau2 Nm"]  # fmt: skip
    if truth:
        head += ["true peak mm", "true std mm/s"]
    lines = [head]
    for case in cases:
        sets = dict(case.sets)
        r = results[case.name]
        f = r.figures
        line = [case.name, *(_cell(sets.get(k)) for k in keys), r.outcome,
                _mm(f.get("e_c_peak_ss_m")), _mm(f.get("e_c_rms_ss_m")),
                _num(f.get("settling_time_s")), _mm(f.get("speed_mean_ss_mps")),
                _mm(f.get("speed_std_ss_mps")), _num(f.get("tau1_peak_nm")),
                _num(f.get("tau2_peak_nm"))]  # fmt: skip
        if truth:
            line += [_mm(f.get("true_e_c_peak_ss_m")), _mm(f.get("true_speed_std_ss_mps"))]
        lines.append(line)
    widths = [max(len(row[i]) for row in lines) for i in range(len(head))]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
        for row in lines
    )
