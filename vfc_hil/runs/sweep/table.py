"""sweep.csv (a row per case: its varied keys as it sets them, its outcome, its figures of
merit) and the table printed at the end (the figures a case is judged by, in 100 columns)."""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Final

from .cases import varied_keys
from .shared import FIGURES, TRUTH_FIGURES, Case, CaseResult

# The printed table fits a terminal this wide, a common editor's and terminal's width.
TABLE_WIDTH: Final = 100
GAP: Final = "  "  # between the printed table's columns


def cell(value: Any) -> str:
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
                *(cell(sets.get(k)) for k in keys),
                r.outcome,
                *(cell(v) for v in figures),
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


def mm(v: float | None) -> str:
    """A length in metres as the tables print it: millimetres, 3 significant digits."""
    return "" if v is None else f"{v * 1e3:.3g}"


def _num(v: float | None, digits: int = 3) -> str:
    return "" if v is None else f"{v:.{digits}g}"


def _pair(a: float | None, b: float | None) -> str:
    """Two joints' figures in one cell, `45.6/5.67`, as the README's tables pair them."""
    return "" if a is None and b is None else f"{_num(a)}/{_num(b)}"


def printed_table(cases: Sequence[Case], results: Mapping[str, CaseResult], truth: bool) -> str:
    """The table for a person, at most TABLE_WIDTH wide: each case's outcome and the figures it
    is judged by (sweep.csv keeps every key and figure). A name longer than the room the
    figures leave is a line of its own, its figures on the next, so that no name is cut."""
    head = ["case", "outcome", "peak mm", "rms mm", *(["true peak"] if truth else []),
            "std mm/s", "tau1/2 Nm"]  # fmt: skip
    rows = [head]
    for case in cases:
        r = results[case.name]
        f = r.figures
        rows.append(
            [case.name, r.outcome, mm(f.get("e_c_peak_ss_m")), mm(f.get("e_c_rms_ss_m")),
             *([mm(f.get("true_e_c_peak_ss_m"))] if truth else []),
             mm(f.get("speed_std_ss_mps")), _pair(f.get("tau1_peak_nm"), f.get("tau2_peak_nm"))]
        )  # fmt: skip
    return "\n".join(laid_out(rows))


def laid_out(rows: Sequence[Sequence[str]]) -> list[str]:
    """A header and rows in columns, at most TABLE_WIDTH wide where the first column allows:
    a first cell longer than the room the others leave is a line of its own, the rest of its
    row on the next, so that no name is cut."""
    widths = [max(len(row[i]) for row in rows) for i in range(1, len(rows[0]))]
    room = TABLE_WIDTH - sum(len(GAP) + w for w in widths)
    name_width = max(len(rows[0][0]), min(room, max(len(row[0]) for row in rows)))
    lines = []
    for name, *cells in rows:
        if len(name) > name_width:
            lines.append(name)
            name = ""
        padded = [name.ljust(name_width), *(c.ljust(w) for c, w in zip(cells, widths, strict=True))]
        lines.append(GAP.join(padded).rstrip())
    return lines
