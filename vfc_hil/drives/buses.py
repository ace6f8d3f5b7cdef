"""The CAN bus a configuration names, as both command lines (vfc-hil, firmware-sim) judge it:
whether it reaches beyond this process, and what to say when it cannot serve, worded once.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Mapping
from typing import Any, Final

from ..config import Config, ConfigError
from .inproc import INTERFACE

# Buses that carry frames between the buses of one process only: ours, and python-can's.
IN_PROCESS_INTERFACES: Final = (INTERFACE, "virtual")
# What serves drives in another process instead, where the kernel has CAN or not.
ACROSS_PROCESSES: Final = (
    "a SocketCAN bus such as vcan0 (--config arm-socketcan; run inside tools/uml-vcan where "
    "the kernel has no CAN)"
)
EMBEDDED_ARM: Final = f"simulator.embedded: true (bus.interface: {INTERFACE})"


def in_process(bus: Mapping[str, Any]) -> bool:
    """Whether the bus is one that no other process reaches."""
    return bus.get("interface") in IN_PROCESS_INTERFACES


def check_drives_reachable(cfg: Config) -> None:
    """`vfc-hil run`'s: drives that are not the embedded arm answer from another process (a
    firmware-sim, real drives' adapter), which an in-process bus never reaches: the run would
    wait out the boot-up and leave an empty run directory."""
    if cfg.simulator.embedded or not in_process(cfg.bus):
        return
    label, key = cfg.blame(["simulator.embedded", "bus.interface"])
    interface = cfg.bus["interface"]
    if key == "bus.interface":
        why = (
            f"{interface!r} is a bus inside this process alone, and with simulator.embedded "
            "false the drives must answer from outside it"
        )
    else:
        why = (
            f"false, so the drives must answer from outside this process, and bus.interface "
            f"{interface!r} is a bus inside it alone"
        )
    raise ConfigError(label, key, f"{why}: use {ACROSS_PROCESSES}, or {EMBEDDED_ARM}")


def check_served_across_processes(cfg: Config) -> None:
    """firmware-sim's: its drives are for a service in another process, which an in-process
    bus never reaches."""
    if not in_process(cfg.bus):
        return
    label, key = cfg.blame(["bus.interface"])
    raise ConfigError(
        label,
        key,
        f"{cfg.bus['interface']!r} is a bus inside this process alone: no service in another "
        f"process reaches the drives on it; use {ACROSS_PROCESSES}, or no firmware-sim: "
        f"vfc-hil run with {EMBEDDED_ARM}",
    )


def no_socketcan_hint(exc: BaseException) -> str:
    """What to do where the kernel has no CAN (EAFNOSUPPORT, this machine's and CI's), as a
    clause to append to the error; '' for any other error."""
    no_can = errno.EAFNOSUPPORT
    if getattr(exc, "errno", None) != no_can and os.strerror(no_can) not in str(exc):
        return ""  # the errno itself, or its words in an error that wraps it
    return (
        "; this kernel has no SocketCAN: run the command inside tools/uml-vcan (user-mode Linux "
        f"with vcan0 up), or the simulated arm embedded in vfc-hil run, {EMBEDDED_ARM}"
    )
