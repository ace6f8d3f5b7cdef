"""The exit codes of `vfc-hil` and `firmware-sim`, documented in docs/commands.md."""

from typing import Final

EXIT_OK: Final = 0  # the run completed
# record or stop: not done: no service answered (no telemetry, nobody to stop), or record
# --format mcap could not write its run.mcap (the run directory is kept).
EXIT_NOTHING: Final = 1
EXIT_USAGE: Final = 2  # a usage or configuration error: one line, no traceback, no run directory
EXIT_FAULT: Final = 3  # a safe stop on a fault: of the drives, the bus, the disk, a remote stop
EXIT_BUG: Final = 70  # a bug (sysexits' EX_SOFTWARE): its traceback, after the drives' stop
EXIT_INTERRUPTED: Final = 130  # SIGINT or SIGTERM, after the same safe stop (record: its files)
