"""The project's errors a user may see, under one root: each says what went wrong in one line,
and carries the exit code the command ends with, so that the command line catches the root
alone (vfc_hil.cli.main) and never shows a traceback for a user's mistake.

Families, by package: configuration (vfc_hil.config.ConfigError), a run directory
(rundir.layout.RunDirError, rundir.mcap.ExportError, runs.figure_data.FigureError), telemetry
(telemetry.session.TelemetryError), a sweep (runs.sweep.shared.SweepError), the view's replay;
each a `UsageError` (exit 2: nothing moved). The disk (rundir.atomic.DiskFault) and the drives'
start-up (drives.session.DriveError) are a `FaultError` (exit 3: a safe stop's).
"""

from __future__ import annotations

from typing import ClassVar

from .exitcodes import EXIT_FAULT, EXIT_USAGE


class VfcHilError(Exception):
    """The root: an error worded for the user, and its exit code."""

    exit_code: ClassVar[int] = EXIT_USAGE


class UsageError(VfcHilError):
    """A usage or configuration mistake, found before anything moved."""

    exit_code: ClassVar[int] = EXIT_USAGE


class FaultError(VfcHilError):
    """A fault of the disk, the bus or the drives, met by a safe stop."""

    exit_code: ClassVar[int] = EXIT_FAULT
