"""The MIT mini-cheetah section of the configuration (`mit`): its keys, their types and each
key's own constraints, as its plugin gives it to the configuration (Config.protocols);
checks.py has the checks across keys.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ...config.constraints import Choice, Range, checks, directions, finite, non_negative, positive
from ...config.schema import Config
from . import codec as mit

Pair = tuple[float, float]
IntPair = tuple[int, int]


MIT_RANGE_KEYS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(mit.Ranges))
# Katz's firmware counts its CAN timeout in cycles of its 25 us loop, up to 100000 (fsm.c menu).
MIT_MAX_CAN_TIMEOUT_S = 100000 * 25e-6


_mit_presets = Choice(
    tuple(mit.PRESETS), f"unknown preset {{value!r}} (one of: {', '.join(mit.PRESETS)})"
)
# A range as `mit.ranges` takes it: null (the presets'), or a pair with null for a preset's.
RangePair = tuple[float | None, float | None] | None


def _mit_ranges(v: dict[str, Any]) -> str | None:
    for key, value in v.items():
        if key not in MIT_RANGE_KEYS:
            return f"unknown range {key!r} (one of: {', '.join(MIT_RANGE_KEYS)})"
        if value is None:
            continue
        if not isinstance(value, list) or len(value) != 2:
            return f"{key}: null (the presets') or a pair [joint1, joint2], got {value!r}"
        for x in value:
            ok = x is None or (isinstance(x, (int, float)) and not isinstance(x, bool))
            if not ok or (x is not None and not finite(x)):
                return f"{key}: each is null (the preset's) or a finite number, got {x!r}"
    return None


_mit_can_timeout = Range(
    low=0,
    high=MIT_MAX_CAN_TIMEOUT_S,
    open_low=True,
    message=f"must be > 0 and at most {MIT_MAX_CAN_TIMEOUT_S:g} s (the firmware's 100000 cycles)",
)


@dataclass(frozen=True)
class MitConfig:
    """The MIT mini-cheetah actuators (`drives.protocol: mit`); defaults.yaml beside this module."""

    preset: tuple[str, str] = field(metadata=checks(_mit_presets))
    # Each a RangePair, checked by _mit_ranges (so that an error names the range at fault).
    ranges: dict[str, Any] = field(metadata={**checks(_mit_ranges), "values": RangePair})
    gear_ratio: Pair = field(metadata=checks(positive))
    direction: IntPair = field(metadata=checks(directions))
    torque_tolerance_nm: Pair = field(metadata=checks(non_negative))
    can_timeout_s: float = field(metadata=checks(_mit_can_timeout))
    state_timeout_s: float = field(metadata=checks(positive))

    def joint_ranges(self) -> tuple[mit.Ranges, mit.Ranges]:
        """Each joint's actuator ranges: its preset's, with the overrides of `ranges`
        (ValueError for an empty or non-finite one)."""
        out = []
        for j in range(2):
            values = dataclasses.asdict(mit.PRESETS[self.preset[j]])
            for key, pair in self.ranges.items():
                if pair is not None and pair[j] is not None:
                    values[key] = float(pair[j])
            out.append(mit.Ranges(**values))
        return out[0], out[1]


def settings_of(cfg: Config) -> MitConfig:
    """The `mit` section of a loaded configuration."""
    return cfg.section("mit", MitConfig)
