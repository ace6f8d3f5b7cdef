"""The cases on a Dask distributed cluster (`--scheduler`): the optional dependency is
imported here alone, and only for a sweep that asks for it."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, Final

from .interrupts import Interrupted, sigterm_interrupts
from .shared import CaseResult, ResultFn, SweepError, Task
from .worker import one_line, run_case

# Connecting to a Dask scheduler that does not answer gives up after this long.
SCHEDULER_CONNECT_S: Final = 10.0
SCHEDULER_PREFIX: Final = "tcp://"


def check_scheduler(address: str) -> None:
    """--scheduler's form, checked with the command line: before any case is planned."""
    if not address.startswith(SCHEDULER_PREFIX) or len(address) == len(SCHEDULER_PREFIX):
        raise SweepError(f"--scheduler {address!r}: a Dask scheduler's tcp://HOST:PORT")


def connect(address: str) -> Any:
    """A Dask distributed Client of the scheduler at `address`, before anything is written."""
    import importlib

    try:  # an optional dependency, its API untyped: used through Any
        distributed: Any = importlib.import_module("distributed")
    except ImportError:
        raise SweepError(
            "--scheduler needs Dask distributed: pip install 'vfc-hil[sweep-dask]'"
        ) from None
    try:
        return distributed.Client(address, timeout=SCHEDULER_CONNECT_S)
    except (OSError, TimeoutError) as exc:
        raise SweepError(f"--scheduler {address}: cannot connect: {exc}") from None


def run_dask(client: Any, tasks: Sequence[Task], on_result: ResultFn) -> None:
    """The same tasks on a Dask distributed cluster (`run_case` on its workers, each once),
    results as they complete; Ctrl-C or SIGTERM cancels them and raises Interrupted. The
    client is closed at the end."""
    import importlib

    completed: Any = importlib.import_module("distributed").as_completed
    done: set[str] = set()
    try:
        with sigterm_interrupts():
            futures = client.map(
                run_case, list(tasks), key=[f"vfc-hil-sweep-{os.getpid()}-{t.name}" for t in tasks],
                pure=False, retries=0,
            )  # fmt: skip
            by_key = {f.key: t for f, t in zip(futures, tasks, strict=True)}
            try:
                for future in completed(futures):
                    task = by_key[future.key]
                    try:
                        result = future.result()
                    except Exception as exc:  # the worker died or the task was lost
                        result = CaseResult(task.name, "error", f"on the cluster: {one_line(exc)}")
                    done.add(result.name)
                    on_result(result)
            except KeyboardInterrupt:
                client.cancel(futures)
                rest = [t.name for t in tasks if t.name not in done]
                raise Interrupted(rest, []) from None
    finally:
        client.close()
