"""The `firmware-sim` command: the simulated arm's two drives on a CAN bus, in their own process.

This is how the simulation meets the service across processes (SocketCAN, socketcand, ...), as
real drives would. Exit codes: 0 stopped by SIGINT or SIGTERM; 2 a usage, configuration or bus
error (one line on stderr, never a traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from types import FrameType
from typing import Any, Final

import can

from vfc_hil import __version__
from vfc_hil.cli.args import add_config_arguments, add_inject_argument
from vfc_hil.config import Clock, Config, ConfigError, load_config, with_injection
from vfc_hil.drives.buses import check_served_across_processes, no_socketcan_hint
from vfc_hil.drives.simulators import simulated_arm

PROG: Final = "firmware-sim"
EXIT_OK: Final = 0
EXIT_USAGE: Final = 2
STOP_SIGNALS: Final = (signal.SIGINT, signal.SIGTERM)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Simulate the arm's two drives (CiA 402 servo drives in cyclic synchronous "
        "torque, ODrive axes over CANSimple, or MIT mini-cheetah actuators: drives.protocol) and "
        "its rigid-body dynamics on "
        "the CAN bus of the configuration, until SIGINT or SIGTERM. Start it before `vfc-hil "
        "run` with `simulator.embedded: false`, on a bus both processes reach (socketcan: "
        "--config arm-socketcan; vfc-inproc and virtual are inside one process).",
        epilog="Exit codes: 0 stopped by a signal, 2 usage, configuration or bus error.",
    )
    add_config_arguments(
        p,
        default="the defaults alone; the sections used are bus, drives, plant, arm, loop and "
        "simulator",
        set_example="--set bus.channel=vcan0",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="advance the arm exactly loop.period_s per SYNC (deterministic) instead of by the "
        "wall-clock time between SYNCs; default: loop.clock of the configuration",
    )
    add_inject_argument(p, into="the drives")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p


@contextlib.contextmanager
def _log_to_stderr() -> Iterator[None]:
    """The simulation's own INFO lines (injected faults, EMCY, watchdogs) on stderr while it
    runs; not canopen's."""
    logger = logging.getLogger(__package__)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"{PROG}: %(message)s"))
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


def _describe_bus(bus: dict[str, Any]) -> str:
    return " ".join(str(bus[k]) for k in ("interface", "channel") if bus.get(k) is not None)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        cfg: Config = with_injection(load_config(args.config, args.overrides), args.inject)
        check_served_across_processes(cfg)  # before the bus opens
    except ConfigError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    clock: Clock = "lockstep" if args.lockstep else cfg.loop.clock
    try:
        bus = can.Bus(**cfg.bus)
    except (can.CanError, ImportError, OSError, TypeError, ValueError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(
            f"{PROG}: error: cannot open the CAN bus ({_describe_bus(cfg.bus)}): {message}"
            f"{no_socketcan_hint(exc)}",
            file=sys.stderr,
        )
        return EXIT_USAGE

    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in STOP_SIGNALS}
    arm = simulated_arm(cfg.drives.protocol)(
        cfg, bus, clock
    )  # owns the bus from here: stop() shuts it down
    try:
        with _log_to_stderr():
            _serve(arm, cfg, clock, stop)
    except can.CanError as exc:  # e.g. the boot-up could not be sent: the interface is down
        print(f"{PROG}: error: CAN bus ({_describe_bus(cfg.bus)}): {exc}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        arm.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return EXIT_OK


def _serve(arm: Any, cfg: Config, clock: Clock, stop: threading.Event) -> None:
    """Start the arm, say so in one line, and wait for a stop signal."""
    arm.start()
    ids = ", ".join(str(i) for i in cfg.drives.node_ids)
    injecting = ", ".join(str(spec) for spec in cfg.simulator.inject)
    faults = f", injecting {injecting}" if injecting else ""
    print(
        f"{PROG}: drives {ids} on {_describe_bus(cfg.bus)}, {clock} clock{faults}; Ctrl-C to stop",
        file=sys.stderr,
        flush=True,
    )
    stop.wait()  # a signal's handler sets it


if __name__ == "__main__":
    sys.exit(main())
