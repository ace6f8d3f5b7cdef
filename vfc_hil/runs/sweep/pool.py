"""The cases in local worker processes (`--workers`), ended within a bound on Ctrl-C or
SIGTERM so that no worker outlives the sweep."""

from __future__ import annotations

import time
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Final

from .interrupts import Interrupted, signals_ignored, sigterm_interrupts
from .shared import CaseResult, ResultFn, Task
from .worker import one_line, run_case, worker_init

# A worker told to end (SIGTERM) that has not within this long is killed (SIGKILL).
WORKER_END_S: Final = 5.0


def run_pool(tasks: Sequence[Task], workers: int, on_result: ResultFn) -> None:
    """Each task once, in up to `workers` spawned processes; on Ctrl-C or SIGTERM the workers
    are ended (SIGTERM, then SIGKILL past `WORKER_END_S`) and Interrupted raised."""
    import multiprocessing

    executor = ProcessPoolExecutor(
        max_workers=max(1, min(workers, len(tasks))),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=worker_init,
    )
    futures: dict[Future[CaseResult], Task] = {}
    done: set[str] = set()
    try:
        with sigterm_interrupts():
            try:
                futures = {executor.submit(run_case, task): task for task in tasks}
                for future in as_completed(futures):
                    result = _result_of(future, futures[future])
                    done.add(result.name)
                    on_result(result)
            except KeyboardInterrupt:
                not_started = [futures[f].name for f in futures if f.cancel()]
                with signals_ignored():  # a second Ctrl-C must not leave workers behind
                    _end_workers(executor)
                running = [t.name for t in tasks if t.name not in done | set(not_started)]
                raise Interrupted(running, not_started) from None
    finally:
        executor.shutdown(wait=True, cancel_futures=True)


def _result_of(future: Future[CaseResult], task: Task) -> CaseResult:
    try:
        return future.result()
    except Exception as exc:  # the worker died (killed, out of memory): that case's row
        return CaseResult(task.name, "error", f"the worker process failed: {one_line(exc)}")


def _end_workers(executor: ProcessPoolExecutor) -> None:
    """End the pool's processes now, bounded: what they were running is given up."""
    processes = list((executor._processes or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + WORKER_END_S
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(WORKER_END_S)
