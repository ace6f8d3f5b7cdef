"""The configuration's one error, and the constraints attached to the schema's fields.

Every mistake becomes a `ConfigError` naming the source (the file at the key's line and column,
or ``--set``), the key path and what is wrong, so that the command line can print one line and
exit 2 instead of a traceback. A constraint that JSON Schema can state is data (`Range`,
`Choice`), so that the schema of the configuration file states it from the same numbers.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from .. import registry
from ..control.model import Mat2
from ..errors import UsageError


class ConfigError(UsageError):
    """A configuration mistake, worded for the user: ``source: key.path: what is wrong``, the
    source a file at the place of the key (``arm.yaml:12:14``, vfc_hil.config.origins) or the
    option that gave it (``--set``)."""

    def __init__(self, source: str, path: str, message: str) -> None:
        self.source = source
        self.path = path
        self.message = message
        super().__init__(": ".join(p for p in (source, path, message) if p))


# --- constraints, attached to fields as metadata ---------------------------------------------
Check = Callable[[Any], str | None]


@runtime_checkable
class Stated(Protocol):
    """A constraint that JSON Schema can state too (vfc_hil.config.json_schema): the schema of
    each scalar the value holds (both numbers of a pair, each value of a mapping), or, where
    `each` is false, of the value as a whole."""

    @property
    def each(self) -> bool: ...

    def json_schema(self) -> dict[str, Any]: ...


def _scalars(v: Any) -> tuple[Any, ...]:
    """The scalars a value holds, for a check of each: a pair's numbers, or the value itself."""
    return v if isinstance(v, tuple) else (v,)


@dataclass(frozen=True)
class Range:
    """Each number of the value within bounds (null ones let through: the type says whether
    null is allowed)."""

    low: float | None = None
    high: float | None = None
    open_low: bool = False  # low itself is out
    open_high: bool = False
    message: str = ""
    each: bool = True

    def holds(self, x: float) -> bool:
        above = self.low is None or (x > self.low if self.open_low else x >= self.low)
        below = self.high is None or (x < self.high if self.open_high else x <= self.high)
        return above and below

    def __call__(self, v: Any) -> str | None:
        ok = all(x is None or self.holds(x) for x in _scalars(v))
        return None if ok else self.message

    def json_schema(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.low is not None:
            out["exclusiveMinimum" if self.open_low else "minimum"] = self.low
        if self.high is not None:
            out["exclusiveMaximum" if self.open_high else "maximum"] = self.high
        return out


@dataclass(frozen=True)
class Choice:
    """Each scalar of the value one of `values`; `message` may name the one at fault as
    ``{value!r}``."""

    values: tuple[Any, ...]
    message: str
    each: bool = True

    def __call__(self, v: Any) -> str | None:
        for x in _scalars(v):
            if x not in self.values or isinstance(x, bool) != isinstance(self.values[0], bool):
                return self.message.format(value=x)
        return None

    def json_schema(self) -> dict[str, Any]:
        return {"enum": list(self.values)}


class _KnownProtocol:
    """A drive protocol installed or registered here (vfc_hil.registry), so that the error for
    any other lists those there are."""

    each = True

    def __call__(self, v: str) -> str | None:
        names = registry.names()
        if v in names:
            return None
        return f"must be one of {', '.join(repr(n) for n in names)}, got {v!r}"

    def json_schema(self) -> dict[str, Any]:
        return {"enum": list(registry.names())}


known_protocol = _KnownProtocol()
positive = Range(low=0, open_low=True, message="must be > 0")
non_negative = Range(low=0, message="must be >= 0")
below_one = Range(low=0, high=1, open_high=True, message="must be in [0, 1)")
valid_priority = Range(
    low=0, high=99, message="must be 0 (no real-time priority) or a SCHED_FIFO priority 1..99"
)
valid_node_id = Range(low=1, high=127, message="a CANopen node id is 1..127")
u16 = Range(low=0, high=0xFFFF, message="must be 0..65535 (an UNSIGNED16)")
u16_positive = Range(low=1, high=0xFFFF, message="must be 1..65535 (ms)")
# 0x6007: 0 no action, 1 fault, 2 disable voltage, 3 quick stop
valid_abort_option = Range(low=0, high=3, message="0x6007 abort connection option is 0..3")
# 0x605A: 0 disable drive, 1-2 stop then switch on disabled, 5-6 stop and stay
valid_quick_stop_option = Choice((0, 1, 2, 5, 6), "0x605A quick stop option is 0, 1, 2, 5 or 6")
directions = Choice((1, -1), "each is 1 or -1")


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


class _Different:
    """The two drives' ids apart."""

    each = False

    def __call__(self, v: tuple[Any, Any]) -> str | None:
        return "the two drives need different node ids" if v[0] == v[1] else None

    def json_schema(self) -> dict[str, Any]:
        return {"uniqueItems": True}


different = _Different()


def checks(*fns: Check) -> dict[str, tuple[Check, ...]]:
    """Field metadata: the constraints a value must meet beyond its type."""
    return {"checks": fns}


def unknown_key(key: str, known: Iterable[str], what: str = "key") -> str:
    """'unknown key' (or section), with the nearest known one when a typo is likely."""
    close = difflib.get_close_matches(key.rsplit(".", 1)[-1], list(known), n=1)
    return f"unknown {what} (did you mean '{close[0]}'?)" if close else f"unknown {what}"


def finite(x: float) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an int too large for a float
        return False
