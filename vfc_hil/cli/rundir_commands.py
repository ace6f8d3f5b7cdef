"""`vfc-hil report` and `vfc-hil export`: a finished run directory's figures, or its MCAP
file or rosbag2 directory."""

from __future__ import annotations

import argparse

from ..errors import UsageError
from ..exitcodes import EXIT_OK
from ..rundir.atomic import DiskFault
from .parser import MCAP_DEFAULT


def cmd_report(args: argparse.Namespace) -> int:
    """One run's figures, into its directory by default, or several runs' overlaid."""
    from ..rundir.layout import is_run_dir
    from ..runs.figures import FigureError, write_figures, write_overlay

    for run in args.runs:
        if not run.is_dir():
            raise UsageError(f"{run}: not a run directory")
    single = len(args.runs) == 1
    out = args.out
    if out is None:
        out = args.runs[0] if single else args.runs[0].parent / "comparison"
    elif out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    elif not single and is_run_dir(out):
        raise UsageError(f"--out {out}: a run directory; the overlay would replace its figures")
    try:
        paths = write_figures(args.runs[0], out) if single else write_overlay(args.runs, out)
    except (FigureError, DiskFault) as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"cannot write the figures into {out}: {exc.strerror or exc}") from None
    for path in paths:
        print(path)
    return EXIT_OK


def cmd_export(args: argparse.Namespace) -> int:
    """`export --mcap [OUT]` or `export --rosbag2 DIR`: the run directory as one MCAP file or
    as a rosbag2 directory, its path printed."""
    from ..rundir.mcap import export_mcap
    from ..rundir.rosbag2dir import export_rosbag2

    if args.rosbag2 is not None:
        path = export_rosbag2(args.run_dir, args.rosbag2, force=args.force)
    else:
        out = None if args.mcap is MCAP_DEFAULT else args.mcap
        path = export_mcap(args.run_dir, out, force=args.force)
    print(path)
    return EXIT_OK
