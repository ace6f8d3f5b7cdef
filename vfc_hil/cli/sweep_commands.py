"""`vfc-hil sweep`: the command line's own checks, then the sweep planned and run
(vfc_hil.runs.sweep)."""

from __future__ import annotations

import argparse
import math
import sys

from ..errors import UsageError
from ..exitcodes import EXIT_INTERRUPTED, EXIT_OK


def _duration_set(args: argparse.Namespace) -> list[str]:
    """`sweep --duration S` as the --set every case takes (simulate's --duration, for all)."""
    if args.duration is None:
        return []
    if not (math.isfinite(args.duration) and args.duration > 0):  # named as the user gave it
        raise UsageError(f"--duration: run.duration_s: must be > 0, got {args.duration:g}")
    return [f"run.duration_s={args.duration!r}"]


def cmd_sweep(args: argparse.Namespace) -> int:
    """The options checked, every case planned before any runs, then the sweep run."""
    from ..runs.sweep.dask_cluster import check_scheduler
    from ..runs.sweep.planning import plan as plan_sweep
    from ..runs.sweep.run import run_sweep

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: at least 1")
    if args.scheduler is not None and args.workers is not None:
        raise UsageError("--workers: for the local worker processes, not with --scheduler")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    plan = plan_sweep(
        config=args.config,
        grid_items=args.grid,
        suite_name=args.suite,
        sets=[*args.overrides, *_duration_set(args)],
        out=args.out,
        figures=not args.no_figures,
    )
    whole = run_sweep(
        plan, workers=args.workers, scheduler=args.scheduler, stdout=sys.stdout,
        stderr=sys.stderr,
    )  # fmt: skip
    if not whole:
        print(f"vfc-hil: interrupted; the cases that finished are kept in {plan.out}",
              file=sys.stderr)  # fmt: skip
    return EXIT_OK if whole else EXIT_INTERRUPTED
