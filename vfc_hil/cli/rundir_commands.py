"""`vfc-hil report` and `vfc-hil export`: a finished run directory's figures, or its MCAP
file or rosbag2 directory."""

from __future__ import annotations

import argparse

from ..errors import UsageError
from ..exitcodes import EXIT_OK
from ..rundir.atomic import DiskFault
from .parser import DBC_DEFAULT, MCAP_DEFAULT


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
    """`export --mcap [OUT]`, `--rosbag2 DIR` or `--dbc [OUT]`: the run directory as one MCAP
    file, as a rosbag2 directory, or its CAN log's DBC; the path written printed."""
    if args.dbc is not None:
        from ..rundir.dbc import export_dbc

        out = None if args.dbc is DBC_DEFAULT else args.dbc
        path = export_dbc(args.run_dir, out, force=args.force)
    elif args.rosbag2 is not None:
        from ..rundir.rosbag2dir import export_rosbag2

        path = export_rosbag2(args.run_dir, args.rosbag2, force=args.force)
    else:
        from ..rundir.mcap import export_mcap

        out = None if args.mcap is MCAP_DEFAULT else args.mcap
        path = export_mcap(args.run_dir, out, force=args.force)
    print(path)
    return EXIT_OK
