"""sweep.json: how to run the sweep again, the versions it ran with, and what each case
gave."""

from __future__ import annotations

import contextlib
import json
import platform
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ... import __version__
from .planning import Plan
from .shared import JSON_TMP_FILENAME, SWEEP_SCHEMA, CaseResult
from .worst import described_worst, rank


def describe(
    p: Plan,
    results: Mapping[str, CaseResult],
    *,
    workers: int | None,
    scheduler: str | None,
    wall_s: float,
    interrupted: bool,
) -> dict[str, Any]:
    """sweep.json: how to run this sweep again, and what each case gave."""
    return {
        "schema": SWEEP_SCHEMA,
        "base": p.base,
        "suite": None if p.suite is None else p.suite.source,
        "grid": [{"key": a.key, "values": list(a.values)} for a in p.grid],
        "set": list(p.sets),
        "workers": workers,
        "scheduler": scheduler,
        "interrupted": interrupted,
        "wall_s": wall_s,
        "versions": versions(scheduler is not None),
        "cases": [
            {
                "name": c.name,
                "set": dict(c.sets),
                "run_dir": c.name,
                "outcome": results[c.name].outcome,
                "detail": results[c.name].detail,
                "figures": results[c.name].figures,
            }
            for c in p.cases
        ],
        "worst_and_median": described_worst(rank(p.cases, results)),
    }


def versions(dask: bool) -> dict[str, str]:
    """The versions the cases ran with (Dask's too, on a cluster), for sweep.json."""
    found = {"vfc-hil": __version__, "python": platform.python_version(), "numpy": np.__version__}
    if dask:
        for package in ("dask", "distributed"):
            with contextlib.suppress(metadata.PackageNotFoundError):
                found[package] = metadata.version(package)
    return found


def write_json(path: Path, description: Mapping[str, Any]) -> None:
    """Through sweep.json.tmp: a sweep ended while writing never leaves half a sweep.json."""
    tmp = path.with_name(JSON_TMP_FILENAME)
    tmp.write_text(json.dumps(description, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
