"""--out: a new directory, an empty one, or an earlier sweep's, whose files are all checked as
that sweep's before any of them is removed."""

from __future__ import annotations

import csv
import fnmatch
import json
import time
from pathlib import Path

from .shared import (
    CSV_FILENAME,
    FIGURE_FILENAME,
    FIGURES,
    JSON_FILENAME,
    JSON_TMP_FILENAME,
    NAME_RE,
    SWEEP_SCHEMA,
    SweepError,
)


def _json_cases(path: Path) -> list[str] | None:
    """The case directories an earlier sweep.json lists, or None if it is not a sweep's."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("schema") != SWEEP_SCHEMA:
        return None
    cases = data.get("cases")
    if not isinstance(cases, list):
        return None
    return [str(c.get("run_dir", c.get("name"))) for c in cases if isinstance(c, dict)]


def _csv_cases(path: Path) -> list[str] | None:
    """The cases an earlier sweep.csv has rows for, or None if its header is not a sweep's."""
    try:
        with path.open(encoding="utf-8", newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error):
        return None
    head = rows[0] if rows else []
    ours = ["outcome", *FIGURES]  # table_columns: name, the keys, these, the truth's, detail
    sweeps = any(head[i : i + len(ours)] == ours for i in range(len(head)))
    if head[:1] != ["name"] or head[-1:] != ["detail"] or not sweeps:
        return None
    return [row[0] for row in rows[1:] if row]


def _is_png(path: Path) -> bool:
    try:
        with path.open("rb") as f:
            return f.read(8) == b"\x89PNG\r\n\x1a\n"
    except OSError:
        return False


def _plain_file(path: Path) -> bool:
    return path.is_file() and not path.is_symlink()


def _case_files(case_dir: Path) -> tuple[list[Path], str | None]:
    """The files of an earlier sweep's case directory, or the first entry that is not a run's
    (relative to OUT): the directory if it is not a run directory of ours."""
    from ...rundir.layout import ARTEFACTS, CONFIG_FILENAME, CONFIG_HEADER_START, is_run_dir

    if case_dir.is_symlink() or not case_dir.is_dir():
        return [], case_dir.name
    files = sorted(case_dir.iterdir())
    for file in files:
        if not _plain_file(file) or not any(fnmatch.fnmatchcase(file.name, p) for p in ARTEFACTS):
            return [], f"{case_dir.name}/{file.name}"
    if files and not is_run_dir(case_dir):
        # A case killed before its log began: its config.yaml alone, as create_run_dir wrote it.
        config = case_dir / CONFIG_FILENAME
        try:
            started = [f.name for f in files] == [CONFIG_FILENAME] and config.read_text(
                encoding="utf-8"
            ).startswith(CONFIG_HEADER_START)
        except (OSError, UnicodeDecodeError):
            started = False
        if not started:
            return [], case_dir.name
    return files, None


def earlier_sweep(out: Path) -> list[Path]:
    """What must go from `out` before a sweep writes there, in the order it goes: nothing if
    `out` is missing or empty; an earlier sweep's files and the case directories it lists (each
    a run directory of ours: its files, then itself), sweep.json last. A SweepError, and
    nothing removed, if `out` is a file, a single run's directory, any other non-empty
    directory, or an earlier sweep's that holds anything that sweep did not make."""
    from ...rundir.layout import is_run_dir

    if not out.exists():
        return []
    if not out.is_dir():
        raise SweepError(f"--out {out}: exists and is not a directory")
    try:
        entries = sorted(out.iterdir())
    except OSError as exc:
        raise SweepError(f"--out {out}: cannot read: {exc.strerror or exc}") from None
    if not entries:
        return []
    listed = _json_cases(out / JSON_FILENAME)
    rows = _csv_cases(out / CSV_FILENAME)
    if listed is None and rows is None:
        if is_run_dir(out):
            raise SweepError(
                f"--out {out}: a single run's directory, not a vfc-hil sweep directory: "
                "give another --out"
            )
        raise SweepError(
            f"--out {out}: not empty and not a vfc-hil sweep directory (no sweep.json or "
            "sweep.csv of ours): give another --out, or empty it"
        )
    # A name that could leave OUT (`..`, `a/b`) is no case directory of a sweep's.
    cases = {n for n in (*(listed or ()), *(rows or ())) if NAME_RE.match(n)}
    own = {
        JSON_FILENAME: listed is not None,
        CSV_FILENAME: rows is not None,
        FIGURE_FILENAME: _is_png(out / FIGURE_FILENAME),
        JSON_TMP_FILENAME: True,
    }
    doomed: list[Path] = []
    try:
        for entry in entries:
            if own.get(entry.name) and _plain_file(entry):
                continue
            foreign: str | None = entry.name
            if entry.name in cases:
                files, foreign = _case_files(entry)
                doomed += [*files, entry]
            if foreign is not None:
                raise SweepError(
                    f"--out {out}: holds {foreign}, which the earlier sweep there did not make: "
                    "move it, or give another --out"
                )
    except OSError as exc:
        raise SweepError(f"--out {out}: cannot read: {exc.strerror or exc}") from None
    for name in (FIGURE_FILENAME, CSV_FILENAME, JSON_TMP_FILENAME, JSON_FILENAME):
        if own[name] and _plain_file(out / name):
            doomed.append(out / name)
    return doomed


def replace_earlier_sweep(out: Path) -> None:
    """Remove what an earlier sweep left in `out` (checked again, as `earlier_sweep` says)."""
    for path in earlier_sweep(out):
        try:
            if path.is_dir() and not path.is_symlink():
                path.rmdir()
            else:
                path.unlink()
        except OSError as exc:
            where = path.relative_to(out)
            raise SweepError(
                f"--out {out}: cannot remove the earlier sweep's {where}: {exc.strerror or exc}"
            ) from None


def default_out(out_dir: str) -> Path:
    """A new directory under run.out_dir, never an earlier sweep's (which would be replaced)."""
    stem = f"{time.strftime('%Y%m%d-%H%M%S')}-sweep"
    out = Path(out_dir) / stem
    n = 1
    while out.exists():
        n += 1
        out = Path(out_dir) / f"{stem}-{n}"
    return out
