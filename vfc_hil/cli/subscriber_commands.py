"""`vfc-hil monitor`, `record` and `stop`: a Zenoh session that connects to the running
service, its command's values checked before the session opens."""

from __future__ import annotations

import argparse
import signal
from typing import TYPE_CHECKING

from ..errors import UsageError
from ..exitcodes import EXIT_INTERRUPTED
from .config_options import config_of, subscriber_endpoints, zenoh_overrides

if TYPE_CHECKING:  # zenoh is imported only by the commands that use it
    import zenoh

    from ..telemetry.session import Keys


def cmd_subscriber(args: argparse.Namespace) -> int:
    """monitor, record and stop: a Zenoh session that connects to the service."""
    import threading

    from ..telemetry.session import Keys, close_quietly, open_session
    from . import telemetry as commands

    # The command line's values first: a mistake opens no session and creates nothing.
    if args.command == "record":
        problem = commands.check_duration(args.duration) or commands.check_out(
            args.out, args.format
        )
    elif args.command == "stop":
        problem = commands.check_wait(args.wait)
    else:
        problem = None
    if problem is not None:
        raise UsageError(problem)
    cfg = config_of(args, zenoh_overrides(args))
    z = cfg.zenoh
    listen, connect = subscriber_endpoints(args, cfg)
    session = open_session(listen, connect, z.shared_memory)
    keys = Keys(z.key_prefix, cfg.arm.name)
    stop = threading.Event()
    # monitor and stop end on SIGTERM as on Ctrl-C, session closed (record has its own).
    previous = signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        if args.command == "monitor":
            return commands.monitor(session, keys, stop, z.status_interval_s)
        if args.command == "record":
            return _record(session, keys, args)
        return commands.stop(session, keys, args.reason, args.wait)
    except KeyboardInterrupt:
        stop.set()
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
        close_quietly(session)


def raise_interrupt(signum: int, frame: object) -> None:
    """A SIGTERM handler: the command ends as on Ctrl-C, its session closed."""
    raise KeyboardInterrupt


def _record(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    """`record` with SIGINT and SIGTERM ending the recording, not the process: the files are
    closed and recording.json written (outcome "interrupted"), exit 130. A second signal
    raises KeyboardInterrupt where the recorder is, should it be stuck."""
    from . import telemetry as commands

    stop = commands.Stop()

    def on_signal(signum: int, frame: object) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set("interrupted", signal.Signals(signum).name)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return commands.record(session, keys, args.out, args.duration, stop, fmt=args.format)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
