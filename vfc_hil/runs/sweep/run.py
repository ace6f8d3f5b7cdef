"""A planned sweep, run: its cases on the process pool or on Dask, then its files written
(sweep.csv, sweep.json, sweep.png) and its table printed."""

from __future__ import annotations

import contextlib
import os
import time
from typing import Any, TextIO

from ...rundir.summary import counted
from .cases import varied_keys
from .dask_cluster import connect, introduce, run_dask
from .description import describe, write_json
from .figure import write_figure
from .interrupts import Interrupted
from .out_dir import replace_earlier_sweep
from .planning import Plan
from .pool import run_pool
from .progress import Progress
from .shared import CSV_FILENAME, FIGURE_FILENAME, JSON_FILENAME, NOT_RUN, CaseResult, SweepError
from .table import has_truth, printed_table, table_columns, table_rows, write_csv
from .worst import is_crossed, printed_worst, rank


def run_sweep(
    p: Plan,
    *,
    workers: int | None,
    scheduler: str | None,
    stdout: TextIO,
    stderr: TextIO,
) -> bool:
    """Run the plan's tasks, then write the sweep's files; False if it was interrupted."""
    results: dict[str, CaseResult] = dict(p.refused)
    progress = Progress(len(p.cases), stderr)
    client = connect(scheduler) if scheduler is not None and p.tasks else None
    worker_names: dict[str, Any] = {}
    try:
        if client is not None and scheduler is not None:
            worker_names = introduce(client, scheduler, progress.say)
        replace_earlier_sweep(p.out)  # after the scheduler answers: a sweep that cannot run
        p.out.mkdir(parents=True, exist_ok=True)  # removes nothing
    except SweepError:
        if client is not None:
            client.close()
        raise
    except OSError as exc:
        if client is not None:
            client.close()
        raise SweepError(f"--out {p.out}: cannot create: {exc.strerror or exc}") from None

    def on_result(result: CaseResult) -> None:
        results[result.name] = result
        progress.case(result)

    started = time.monotonic()
    interrupted = False
    notes: list[str] = []  # how the cases ran, said after the table: those a lost worker re-ran
    progress.start()
    for refused in p.refused.values():
        progress.case(refused)
    try:
        if client is not None:
            run_dask(client, p.tasks, on_result, progress.say, worker_names, notes)
        elif p.tasks:
            run_pool(p.tasks, workers or os.cpu_count() or 1, on_result)
    except Interrupted as exc:
        interrupted = True
        for name in exc.running:
            results[name] = CaseResult(name, "interrupted", "running when the sweep was ended")
        for name in exc.not_started:
            results[name] = CaseResult(name, NOT_RUN, "the sweep was ended before it started")
    finally:
        progress.end()
    wall = time.monotonic() - started
    truth = has_truth(results.values())
    write_csv(p.out / CSV_FILENAME, table_columns(varied_keys(p.cases), truth),
              table_rows(p.cases, results, truth))  # fmt: skip
    write_json(p.out / JSON_FILENAME, describe(p, results, workers=workers, scheduler=scheduler,
                                               wall_s=wall, interrupted=interrupted))  # fmt: skip
    if not interrupted:  # after a signal the sweep ends at once: the table is what counts
        write_figure(p.out / FIGURE_FILENAME, p.cases, results)
    with contextlib.suppress(OSError):
        print(printed_table(p.cases, results, truth), file=stdout)
        for line in printed_worst(rank(p.cases, results), is_crossed(p.cases)):
            print(line, file=stdout)
        for note in notes:
            print(note, file=stdout)
        print(f"sweep: {counted(len(p.cases), 'case')} in {wall:.1f} s, {p.out / CSV_FILENAME}",
              file=stdout)  # fmt: skip
    return not interrupted
