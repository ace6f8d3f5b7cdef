"""The `vfc-hil` command line: each command to its handler (the *_commands modules), and the
one place that turns the project's errors (VfcHilError) into a line on stderr and an exit code.

Exit codes (vfc_hil.exitcodes): 0 the run completed; 1 (record, stop) no service answered, or
record's MCAP file not written; 2 a usage or configuration error (one line on stderr, never a
traceback); 3 a safe stop on a fault; 70 a bug, its traceback printed after the drives were
stopped; 130 interrupted.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Sequence

from ..errors import VfcHilError
from ..exitcodes import EXIT_INTERRUPTED, EXIT_OK
from .completion import cmd_completion
from .configs_commands import cmd_configs
from .parser import parser
from .run_commands import cmd_run, cmd_simulate
from .rundir_commands import cmd_export, cmd_report
from .subscriber_commands import cmd_subscriber
from .sweep_commands import cmd_sweep
from .view_commands import cmd_view

# canopen logs again what start-up's error says (an SDO timeout's abort, at ERROR); with no
# handler anywhere, Python's last resort would print it as a stray line beside vfc-hil's own.
# A logging configuration of the user's (on the root logger) still receives its records.
logging.getLogger("canopen").addHandler(logging.NullHandler())

COMMANDS = {
    "simulate": cmd_simulate,
    "run": cmd_run,
    "report": cmd_report,
    "monitor": cmd_subscriber,
    "record": cmd_subscriber,
    "stop": cmd_subscriber,
    "configs": cmd_configs,
    "export": cmd_export,
    "view": cmd_view,
    "sweep": cmd_sweep,
    "completion": cmd_completion,
}


def main(argv: Sequence[str] | None = None) -> int:
    """The command's exit code; a VfcHilError is one line on stderr, never a traceback."""
    args, unknown = parser().parse_known_args(argv)
    if unknown:  # said by the command's parser, with the command's usage, not the top level's
        args.command_parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        return COMMANDS[args.command](args)
    except VfcHilError as exc:  # a usage or configuration error, exit 2; a disk's fault, 3
        print(f"vfc-hil: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("vfc-hil: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # stdout closed early (`| head`): the run's files are complete
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
