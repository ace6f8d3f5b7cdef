"""The configuration's one error, and the constraints attached to the schema's fields.

Every mistake becomes a `ConfigError` naming the source (file or ``--set``), the key path and
what is wrong, so that the command line can print one line and exit 2 instead of a traceback.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterable
from typing import Any

from .. import registry
from ..control.model import Mat2
from ..errors import UsageError


class ConfigError(UsageError):
    """A configuration mistake, worded for the user: ``source: key.path: what is wrong``."""

    def __init__(self, source: str, path: str, message: str) -> None:
        self.source = source
        self.path = path
        self.message = message
        super().__init__(": ".join(p for p in (source, path, message) if p))


# --- constraints, attached to fields as metadata ---------------------------------------------
Check = Callable[[Any], str | None]


def known_protocol(v: str) -> str | None:
    """A drive protocol installed or registered here (vfc_hil.registry)."""
    names = registry.names()
    if v in names:
        return None
    return f"must be one of {', '.join(repr(n) for n in names)}, got {v!r}"


def positive(v: Any) -> str | None:
    values = v if isinstance(v, tuple) else (v,)
    return None if all(x > 0 for x in values) else "must be > 0"


def non_negative(v: Any) -> str | None:
    return None if v >= 0 else "must be >= 0"


def positive_definite(m: Mat2) -> str | None:
    a, b, c, d = m
    if b != c:
        return f"gain matrix must be symmetric, got [[{a:g}, {b:g}], [{c:g}, {d:g}]]"
    # Eigenvalues of a symmetric 2x2 matrix in closed form.
    mean = 0.5 * (a + d)
    radius = math.hypot(0.5 * (a - d), b)
    low, high = mean - radius, mean + radius
    if low <= 0.0:
        return f"gain matrix must be positive definite, eigenvalues are {low:g} and {high:g}"
    return None


def below_one(v: float) -> str | None:
    return None if 0.0 <= v < 1.0 else "must be in [0, 1)"


def non_negative_all(v: tuple[int, ...]) -> str | None:
    return None if all(x >= 0 for x in v) else "must be >= 0"


def non_negative_pair(v: Any) -> str | None:
    return None if all(x >= 0 for x in v) else "must be >= 0"


def valid_priority(v: int) -> str | None:
    return (
        None if 0 <= v <= 99 else "must be 0 (no real-time priority) or a SCHED_FIFO priority 1..99"
    )


def valid_node_id(v: int) -> str | None:
    return None if 1 <= v <= 127 else "a CANopen node id is 1..127"


def valid_node_ids(v: tuple[int, int]) -> str | None:
    if any(valid_node_id(x) for x in v):
        return "a CANopen node id is 1..127"
    return "the two drives need different node ids" if v[0] == v[1] else None


def u16(v: int) -> str | None:
    return None if 0 <= v <= 0xFFFF else "must be 0..65535 (an UNSIGNED16)"


def u16_positive(v: int) -> str | None:
    return None if 0 < v <= 0xFFFF else "must be 1..65535 (ms)"


def valid_abort_option(v: int) -> str | None:
    # 0x6007: 0 no action, 1 fault, 2 disable voltage, 3 quick stop
    return None if 0 <= v <= 3 else "0x6007 abort connection option is 0..3"


def valid_quick_stop_option(v: int) -> str | None:
    # 0x605A: 0 disable drive, 1-2 stop then switch on disabled, 5-6 stop and stay
    return None if v in (0, 1, 2, 5, 6) else "0x605A quick stop option is 0, 1, 2, 5 or 6"


def checks(*fns: Check) -> dict[str, tuple[Check, ...]]:
    """Field metadata: the constraints a value must meet beyond its type."""
    return {"checks": fns}


def unknown_key(key: str, known: Iterable[str]) -> str:
    """'unknown key', with the nearest known one when a typo is likely."""
    close = difflib.get_close_matches(key.rsplit(".", 1)[-1], list(known), n=1)
    return f"unknown key (did you mean '{close[0]}'?)" if close else "unknown key"


def finite(x: float) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an int too large for a float
        return False


def directions(v: tuple[int, int]) -> str | None:
    return None if all(x in (1, -1) for x in v) else "each is 1 or -1"
