"""How long the loop spins before each deadline: as long as its recent wake-ups need.

A sleep returns late, by tens of microseconds on a quiet machine and by more on a busy one; the
spin that follows it takes up that lateness, and burns the core while it does. A fixed spin
must cover the worst wake-up the machine has; this one is told each wake-up (how long after the
spin was meant to begin the sleep returned and the drain after it was done) and spins as long as
a high quantile of the recent ones needs, times a margin, within `min_s` and `max_s`:

- every `window_cycles` wake-ups it goes to what their quantile needs: up at once, down by the
  fraction that gives the narrowing a time constant of `narrow_s`;
- within a window, the quantile leaves (1 - quantile) of the wake-ups uncovered (the deadline
  had passed when the spin would begin: that cycle starts late). More of them than that (a
  burst), or one a whole period late (the loop stalled), widen it at once, to that wake-up
  times the margin. A lone late wake-up is the machine's noise the quantile leaves out: on a
  VM, one in a thousand comes hundreds of microseconds late, and widening for each kept the
  spin at its bound.

Pure: it is told the wake-ups; the clock is the loop's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from .histogram import DurationHistogram

# Bins of the wake-ups' histogram: finer than the spin's microseconds. Those beyond `max_s` fall
# in its overflow, the quantile then saying `max_s` or more, which is all the spin can use.
RESOLUTION_S: Final = 0.5e-6


@dataclass(frozen=True)
class SpinSettings:
    max_s: float  # loop.spin_s: the bound, or the fixed spin when not adaptive
    adaptive: bool
    min_s: float
    quantile: float
    margin: float
    window_cycles: int
    narrow_s: float
    period_s: float


class Spin:
    """`spin_s` now; `woke(late_s)` after each sleep. Starts at `max_s`: nothing is known yet."""

    __slots__ = ("_allowed", "_narrow", "_uncovered", "_window", "s", "spin_s", "widened")

    def __init__(self, s: SpinSettings) -> None:
        self.s = s
        self.spin_s = s.max_s
        self.widened = 0  # times a late wake-up widened it at once
        self._window = DurationHistogram(RESOLUTION_S, s.max_s + RESOLUTION_S)
        self._uncovered = 0  # of this window's wake-ups
        self._allowed = math.floor((1.0 - s.quantile) * s.window_cycles)
        # The narrowing's step a window: exp(-window/time constant) of the excess remains.
        self._narrow = -math.expm1(-s.window_cycles * s.period_s / s.narrow_s)

    def woke(self, late_s: float) -> None:
        """A wake-up `late_s` after the spin was meant to begin (its sleep's end, and the drain
        before the spin)."""
        s = self.s
        if not s.adaptive:
            return
        if late_s > self.spin_s:
            self._uncovered += 1
            wider = min(s.max_s, late_s * s.margin)
            if wider > self.spin_s and (self._uncovered > self._allowed or late_s >= s.period_s):
                self.widened += 1
                self.spin_s = wider
        window = self._window
        window.add(late_s)
        if window.count >= s.window_cycles:
            self._settle(window.quantile(s.quantile) or 0.0)
            self._window = DurationHistogram(RESOLUTION_S, s.max_s + RESOLUTION_S)
            self._uncovered = 0

    def _settle(self, late_s: float) -> None:
        s = self.s
        need = min(s.max_s, max(s.min_s, late_s * s.margin))
        if need >= self.spin_s:
            self.spin_s = need
        else:
            self.spin_s -= (self.spin_s - need) * self._narrow
