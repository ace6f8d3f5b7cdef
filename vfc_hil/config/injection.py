"""Fault injection specs for the simulated arm: `FAULT[:NODE]@SECONDS`, parsed and checked.

Pure, and in `vfc_hil` rather than `firmware_sim`: the configuration validates the specs, and
`vfc_hil` never imports the simulation. What each fault does is `firmware_sim.faults`' business;
the times are the arm's own time since the start of its cyclic phase.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Final


class FaultKind(enum.StrEnum):
    """What an injected fault does to a drive (firmware_sim.faults has the details)."""

    SILENT_DRIVE = "silent-drive"  # sends nothing more; still hears the bus
    DROPPED_TPDO = "dropped-tpdo"  # its TPDOs are not sent
    DELAYED_TPDO = "delayed-tpdo"  # its TPDOs leave simulator.tpdo_delay_s after their SYNC
    ENCODER_GLITCH = "encoder-glitch"  # its position jumps by simulator.encoder_glitch_counts
    DRIVE_FAULT = "drive-fault"  # it faults once, with an EMCY
    LOST_SYNC = "lost-sync"  # it stops hearing SYNC; its SYNC watchdog then stops it


FAULT_NAMES: Final = ", ".join(kind.value for kind in FaultKind)
SYNTAX: Final = "FAULT[:NODE]@SECONDS"
NODE_SEPARATOR: Final = ":"
TIME_SEPARATOR: Final = "@"
# A spec as parse_fault reads one (white space around each part), for the configuration's
# JSON Schema: a regular expression that ECMA 262 and Python read alike (the fault names and
# the separators are letters, hyphens and punctuation that stand for themselves unescaped).
_SECONDS = r"\+?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][-+]?[0-9]+)?"
PATTERN: Final = (
    rf"^\s*({'|'.join(kind.value for kind in FaultKind)})\s*"
    rf"({NODE_SEPARATOR}\s*[0-9]+\s*)?{TIME_SEPARATOR}\s*{_SECONDS}\s*$"
)


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault: `kind` on drive `node` (None: every drive) from `at_s` seconds on."""

    kind: FaultKind
    node: int | None
    at_s: float

    def applies_to(self, node_id: int) -> bool:
        return self.node is None or self.node == node_id

    def __str__(self) -> str:
        """The spec as it is written, so that a run's config.yaml can be loaded again."""
        node = "" if self.node is None else f"{NODE_SEPARATOR}{self.node}"
        return f"{self.kind.value}{node}{TIME_SEPARATOR}{self.at_s!r}"


def parse_fault(text: str) -> FaultSpec:
    """`FAULT[:NODE]@SECONDS` -> FaultSpec; a ValueError's message is one line for the user."""
    head, sep, when = text.strip().partition(TIME_SEPARATOR)
    name, colon, node_text = head.partition(NODE_SEPARATOR)
    if not sep or not name or (colon and not node_text) or TIME_SEPARATOR in when:
        raise ValueError(f"expected {SYNTAX}, got {text!r}")
    try:
        kind = FaultKind(name.strip())
    except ValueError:
        raise ValueError(f"unknown fault {name.strip()!r} (one of: {FAULT_NAMES})") from None
    node: int | None = None
    if colon:
        node_text = node_text.strip()
        if not node_text.isdecimal():
            raise ValueError(f"NODE is a drive's node id, got {node_text!r} in {text!r}")
        node = int(node_text)
    try:
        at_s = float(when)
    except ValueError:
        at_s = math.nan
    if not (math.isfinite(at_s) and at_s >= 0.0):
        raise ValueError(f"SECONDS is a finite number >= 0, got {when.strip()!r} in {text!r}")
    return FaultSpec(kind, node, at_s + 0.0)  # + 0.0: -0 is 0
