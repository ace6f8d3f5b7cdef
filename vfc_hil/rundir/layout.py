"""Run directories: where every command that runs the loop leaves its log, summary and figures."""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path
from typing import Any

import yaml

from ..config import Config, ConfigError, load_config
from ..errors import UsageError
from .atomic import DiskFault, write_text
from .samples import COLUMNS
from .samples import FILENAME as SAMPLES_FILENAME
from .truth import COLUMNS as TRUTH_COLUMNS
from .truth import FILENAME as TRUTH_FILENAME

CONFIG_FILENAME = "config.yaml"
SUMMARY_FILENAME = "summary.json"
RECORDING_FILENAME = "recording.json"
EVENTS_FILENAME = "events.jsonl"  # a run's events, vfc-hil/event/1 a line (vfc_hil.rundir.events)
MCAP_FILENAME = "run.mcap"  # `vfc-hil export --mcap` and `record --format mcap` (mcapexport)
# A CAN log's database (vfc_hil.rundir.dbc): beside the log, its name with this suffix instead.
DBC_SUFFIX = ".dbc"
ESTIMATES_FILENAME = (
    "estimates.csv"  # a friction compensation's estimates (vfc_hil.rundir.estimates)
)
TELEMETRY_FILENAME = "telemetry.csv"  # a recording's columns samples.csv has none for (record)
FORMAT_CSV = "csv"  # `record --format`: the run directory alone
FORMAT_MCAP = "mcap"  # the run directory and, from it at the end, run.mcap
RECORD_FORMATS = (FORMAT_CSV, FORMAT_MCAP)
SCHEMA_PREFIX = "vfc-hil/"
# What a run leaves in its directory; a new run in the same directory replaces all of it, so
# that no figure of the previous run stands beside the new summary.
ARTEFACTS = (CONFIG_FILENAME, SAMPLES_FILENAME, SUMMARY_FILENAME, RECORDING_FILENAME,
             EVENTS_FILENAME, MCAP_FILENAME, ESTIMATES_FILENAME, TRUTH_FILENAME,
             TELEMETRY_FILENAME, "*.png", "*.tmp")  # fmt: skip


def read_json_object(path: Path) -> dict[str, Any]:
    """A run directory's JSON object (summary.json, recording.json), or ``{}``: a missing or
    half-written file (a run in progress, a crash) must not stop what reads the rest."""
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return {}
    return obj if isinstance(obj, dict) else {}


def read_run_config(run_dir: Path) -> Config | None:
    """The run's config.yaml, or ``None`` (a recording has none; an old one may not load)."""
    path = run_dir / CONFIG_FILENAME
    if not path.is_file():
        return None
    try:
        return load_config(path)
    except ConfigError:
        return None


class RunDirError(UsageError):
    """The run directory cannot be made or written; one line for the user."""


CONFIG_HEADER_START = "# The configuration of this run, resolved from "  # config.yaml's


def config_header(cfg: Config) -> str:
    """Comment lines that say where a run's configuration came from (YAML ignores them)."""
    return (
        f"{CONFIG_HEADER_START}{cfg.source} and the command line.\n"
        f"# `vfc-hil simulate --config` this file repeats the run.\n"
    )


def create_run_dir(cfg: Config, out: Path | None, label: str) -> Path:
    """`out` if given (created if missing), else a new timestamped directory under run.out_dir.

    An `out` that holds a previous run of ours is emptied of that run's files; one that holds
    anything else is refused, rather than mixed with the new run or overwritten. The resolved
    configuration is written beside the log so that the run can be repeated; a full disk there
    is the run's DiskFault (nothing has run), any other refusal a RunDirError.
    """
    if out is None:
        base = Path(cfg.run.out_dir)
        stem = f"{time.strftime('%Y%m%d-%H%M%S')}-{label}"
        out = base / stem
        n = 1
        while out.exists():
            n += 1
            out = base / f"{stem}-{n}"
    try:
        reuse_run_dir(out)
        out.mkdir(parents=True, exist_ok=True)
        write_text(
            out / CONFIG_FILENAME,
            config_header(cfg) + yaml.safe_dump(cfg.to_dict(), sort_keys=False),
        )
    except DiskFault as fault:
        if fault.full:
            raise
        raise RunDirError(f"cannot write the run directory {out}: {fault.reason}") from None
    except OSError as exc:
        raise RunDirError(f"cannot write the run directory {out}: {exc.strerror or exc}") from None
    return out


def _ours(text: str) -> bool:
    """Whether a JSON document's schema is one of ours."""
    try:
        schema = json.loads(text).get("schema", "")
    except (ValueError, AttributeError):
        return False
    return isinstance(schema, str) and schema.startswith(SCHEMA_PREFIX)


def is_run_dir(path: Path) -> bool:
    """Whether `path` holds a run (or a recording) that vfc-hil wrote."""
    for name in (SUMMARY_FILENAME, RECORDING_FILENAME):
        with contextlib.suppress(OSError, UnicodeDecodeError):
            if _ours((path / name).read_text(encoding="utf-8")):
                return True
    # A run whose summary could not be written: its events are ours.
    with (
        contextlib.suppress(OSError, UnicodeDecodeError),
        (path / EVENTS_FILENAME).open(encoding="utf-8") as f,
    ):
        if _ours(f.readline()):
            return True
    # A run killed before its summary: its log's header is ours (or its truth's, written
    # just before the summary).
    for name, columns in ((SAMPLES_FILENAME, COLUMNS), (TRUTH_FILENAME, TRUTH_COLUMNS)):
        with (
            contextlib.suppress(OSError, UnicodeDecodeError),
            (path / name).open(encoding="utf-8") as f,
        ):
            if f.readline().rstrip("\n") == ",".join(columns):
                return True
    return False


def dbc_beside(can_log: Path) -> Path:
    """Where a run writes its CAN log's DBC: beside it, can.log's can.dbc."""
    return can_log.with_suffix(DBC_SUFFIX)


def _own_can_files(out: Path) -> list[Path]:
    """The CAN log an earlier run in `out` wrote inside it (`run --can-log`) and its DBC, those
    there: ones outside the run directory are the user's to keep."""
    name = read_json_object(out / SUMMARY_FILENAME).get("can_log")
    if not isinstance(name, str) or Path(name).is_absolute():
        return []
    log = out / name
    try:
        log.resolve().relative_to(out.resolve())
    except (OSError, ValueError):
        return []
    return [path for path in (log, dbc_beside(log)) if path.is_file()]


def reuse_run_dir(out: Path) -> None:
    """Make `out` ready for a new run: absent, empty, or a run of ours, whose files go."""
    if not out.exists():
        return
    if not out.is_dir():
        raise RunDirError(f"{out}: exists and is not a directory")
    if not any(out.iterdir()):
        return
    if not is_run_dir(out):
        raise RunDirError(
            f"{out}: not empty and not a vfc-hil run directory (no summary.json, recording.json "
            "or samples.csv of ours): give another --out, or empty it"
        )
    for path in _own_can_files(out):  # named by its summary: a run's, whatever its name
        path.unlink()
    for pattern in ARTEFACTS:
        for stale in out.glob(pattern):
            if stale.is_file():
                stale.unlink()
