"""The cases on a Dask distributed cluster (`--scheduler`): the optional dependency is
imported here alone, and only for a sweep that asks for it."""

from __future__ import annotations

import importlib
import os
import warnings
from collections.abc import Callable, Sequence
from typing import Any, Final

from .cluster_info import cluster_lines
from .cluster_versions import CASES_PACKAGE, compare_versions
from .interrupts import Interrupted, sigterm_interrupts
from .lost_workers import LostWorkers
from .shared import CaseResult, ResultFn, SweepError, Task
from .worker import one_line, run_case

# Connecting to a Dask scheduler that does not answer gives up after this long.
SCHEDULER_CONNECT_S: Final = 10.0
SCHEDULER_PREFIX: Final = "tcp://"
# The scheduler's events a sweep follows: Dask logs a worker added or removed under this one.
EVENTS_TOPIC: Final = "all"
# The package Dask's dashboard needs: a scheduler without it serves no dashboard page.
DASHBOARD_PACKAGE: Final = "bokeh"

SayFn = Callable[[str], None]


def _distributed() -> Any:
    """Dask distributed, an optional dependency whose API is untyped: used through Any."""
    try:
        return importlib.import_module("distributed")
    except ImportError:
        raise SweepError(
            "--scheduler needs Dask distributed: pip install 'vfc-hil[sweep-dask]'"
        ) from None


def check_scheduler(address: str) -> None:
    """--scheduler's form, checked with the command line: before any case is planned."""
    if not address.startswith(SCHEDULER_PREFIX) or len(address) == len(SCHEDULER_PREFIX):
        raise SweepError(f"--scheduler {address!r}: a Dask scheduler's tcp://HOST:PORT")


def connect(address: str) -> Any:
    """A Dask distributed Client of the scheduler at `address`, before anything is written;
    Dask's warning table of versions that differ is left to `introduce`, which says it in a
    line."""
    distributed = _distributed()
    mismatch = importlib.import_module("distributed.versions").VersionMismatchWarning
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mismatch)
            return distributed.Client(address, timeout=SCHEDULER_CONNECT_S)
    except (OSError, TimeoutError) as exc:
        raise SweepError(f"--scheduler {address}: cannot connect: {exc}") from None


def introduce(client: Any, address: str, say: SayFn) -> dict[str, Any]:
    """Say where the cases will run (the scheduler, its dashboard, the workers) and compare the
    versions there with this client's: a SweepError if the cases cannot run right, a warning
    line if they may differ. The workers' names by address."""
    info = client.scheduler_info()
    workers = info.get("workers") or {}
    versions = client.get_versions(packages=[CASES_PACKAGE, DASHBOARD_PACKAGE])
    error, warning = compare_versions(versions)
    if error is not None:
        raise SweepError(f"--scheduler {address}: {error}")
    scheduler_packages = (versions.get("scheduler") or {}).get("packages") or {}
    has_dashboard = "dashboard" in (info.get("services") or {}) and (
        scheduler_packages.get(DASHBOARD_PACKAGE) is not None
    )
    for line in cluster_lines(address, client.dashboard_link if has_dashboard else None, workers):
        say(line)
    if warning is not None:
        say(f"vfc-hil: warning: --scheduler {address}: {warning}")
    return {a: w.get("name") for a, w in workers.items()}


def run_dask(
    client: Any,
    tasks: Sequence[Task],
    on_result: ResultFn,
    say: SayFn,
    workers: dict[str, Any],
    notes: list[str],
) -> None:
    """The same tasks on a Dask distributed cluster (`run_case` on its workers; a lost worker's
    run again by Dask), results as they complete, each released once it is in, so that a worker
    lost later makes Dask run no finished case again. A worker lost is said as it happens, and
    the cases it made run again end in `notes`. Ctrl-C or SIGTERM cancels the rest and raises
    Interrupted. The client is closed at the end."""
    distributed = _distributed()
    done: set[str] = set()
    prefix = f"vfc-hil-sweep-{os.getpid()}-"
    losses = LostWorkers(workers, {prefix + t.name: t.name for t in tasks},
                         [t.name for t in tasks], say)  # fmt: skip
    subscribed = False
    try:
        client.subscribe_topic(EVENTS_TOPIC, losses.event)
        subscribed = True
        with sigterm_interrupts():
            futures = client.map(
                run_case, list(tasks), key=[prefix + t.name for t in tasks], pure=False, retries=0
            )
            by_key = {f.key: t for f, t in zip(futures, tasks, strict=True)}
            try:
                for future in distributed.as_completed(futures):
                    task = by_key[future.key]
                    result, killed = _result_of(future, task, distributed.KilledWorker)
                    future.release()
                    done.add(result.name)
                    losses.result(result, lost=killed)
                    on_result(result)
            except KeyboardInterrupt:
                client.cancel([f for f in futures if by_key[f.key].name not in done])
                rest = [t.name for t in tasks if t.name not in done]
                raise Interrupted(rest, []) from None
    finally:
        notes.extend(losses.summary())
        if subscribed and client.status == "running":  # else it would send us our own leaving
            client.unsubscribe_topic(EVENTS_TOPIC)
        client.close()


def _result_of(future: Any, task: Task, killed_worker: type[Exception]) -> tuple[CaseResult, bool]:
    """A case's row from its future, and whether Dask gave it up with its workers (lost)."""
    try:
        return future.result(), False
    except killed_worker as exc:
        died = getattr(exc, "allowed_failures", 0) + 1
        detail = f"on the cluster: lost: {died} workers died running it"
        return CaseResult(task.name, "error", detail), True
    except Exception as exc:  # the task could not run there (unpickling it, say)
        return CaseResult(task.name, "error", f"on the cluster: {one_line(exc)}"), False
