"""What a sweep on Dask says of the cluster before its cases: the scheduler's address, its
dashboard, the workers; from Dask's own description of them (`Client.scheduler_info`), so
that a reader knows where the cases run."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Final

from ...rundir.summary import counted

# A line names this many workers (or cases); past that, how many more: a cluster of hundreds.
NAMES_LISTED: Final = 8


def worker_label(address: str, name: Any) -> str:
    """`tcp://10.0.0.2:40123 (w1)`, or the address alone when it is the worker's name."""
    return address if name is None or str(name) == address else f"{address} ({name})"


def listed(items: Sequence[str]) -> str:
    """Up to NAMES_LISTED items, then how many more: one line however large the cluster."""
    shown = ", ".join(items[:NAMES_LISTED])
    more = len(items) - NAMES_LISTED
    return shown + (f" and {more} more" if more > 0 else "")


def cluster_lines(
    address: str, dashboard: str | None, workers: Mapping[str, Mapping[str, Any]]
) -> list[str]:
    """The lines said before the cases: the scheduler, its dashboard if it has one, the
    workers (`workers` as scheduler_info gives them, by address)."""
    lines = [f"sweep: on the Dask scheduler {address}"]
    if dashboard is not None:
        lines.append(f"sweep: its dashboard: {dashboard}")
    if not workers:
        lines.append(
            "vfc-hil: warning: the scheduler has no workers yet: the cases wait until one "
            "joins (Ctrl-C ends the sweep)"
        )
        return lines
    threads = sum(int(w.get("nthreads") or 0) for w in workers.values())
    labels = [worker_label(a, w.get("name")) for a, w in sorted(workers.items())]
    count = f"{counted(len(workers), 'worker')}, {counted(threads, 'thread')}"
    lines.append(f"sweep: {count}: {listed(labels)}")
    return lines
