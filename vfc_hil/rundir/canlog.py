"""A run's CAN log (`vfc-hil run --can-log FILE`) read back, each frame described in the run's
protocol (`vfc_hil.drives.framedesc`) and placed on the run's clock, the one samples.csv's t is on.

The log's timestamps are its own clock's (python-can's: wall-clock seconds). The run's clock
starts with its first cycle, whose cycle start is found in the log: CiA 402's first SYNC once
every drive was sent "enable operation" (start-up's own SYNCs, its proof, come before); with
ODrive the first Get_Encoder_Estimates request to the first drive once every drive was sent
CLOSED_LOOP_CONTROL; with MIT the first frame to the first actuator once every actuator was sent
enter motor mode (start-up's enable), its first command. That frame is at cycle 0's time, the
first sample's t when the sample is cycle 0's (0 in lockstep, the SYNC's measured time in real
time), else 0.

In real time the two clocks run at the same rate: a frame is at that time plus its timestamp's
distance from the first cycle start. In lockstep the run's clock is nominal (cycle k at k *
period) and the loop runs faster than it: cycle start k is at k * period, and a frame between
two cycle starts at its place between them; a frame after the last, at its distance from it.
Frames before the first cycle (start-up) come out before 0: negative times.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import can

from .. import registry
from ..drives.framedesc import FrameContext

LOCKSTEP: Final = "lockstep"
# A log's media type, by its suffix (python-can's formats: can.Logger picks one by the suffix).
MEDIA_TYPES: Final = {
    ".log": "text/plain",  # candump -L
    ".asc": "text/plain",  # Vector ASCII
    ".trc": "text/plain",  # PEAK trace
    ".csv": "text/csv",
    ".txt": "text/plain",
    ".blf": "application/octet-stream",  # Vector binary logging format
    ".mf4": "application/octet-stream",  # ASAM MDF 4
    ".db": "application/vnd.sqlite3",
}
DEFAULT_MEDIA_TYPE: Final = "application/octet-stream"


@dataclass(frozen=True)
class CanLog:
    """The frames of a log, as far as it could be read, and why it ends where it does."""

    frames: list[can.Message]
    error: str | None  # None: read to its end


def media_type(path: Path) -> str:
    return MEDIA_TYPES.get(path.suffix.lower(), DEFAULT_MEDIA_TYPE)


def read_can_log(path: Path) -> CanLog:
    """Every frame of a log python-can reads (can.LogReader: candump -L .log, .asc, .blf, ...).
    A log cut short (a run killed mid-line) gives the frames before the cut and the reason."""
    frames: list[can.Message] = []
    try:
        with can.LogReader(path) as reader:
            for msg in reader:
                frames.append(msg)
    # python-can's readers raise whatever their parsers do (ValueError, IndexError, struct...).
    except Exception as exc:
        return CanLog(frames, f"{type(exc).__name__}: {exc}")
    return CanLog(frames, None)


def cycle_starts(
    protocol: str, ctx: FrameContext, described: Sequence[dict[str, Any]]
) -> list[int]:
    """The indexes of the frames that start cycles, from the first cycle's on (see the
    module's docstring, and each protocol's plugin); [] when the log has none (a start-up that
    failed, or a protocol not installed here)."""
    try:
        plugin = registry.plugin(protocol)
    except registry.UnknownProtocol:
        return []
    return plugin.cycle_starts(ctx, described)


def run_times(
    timestamps: Sequence[float],
    starts: Sequence[int],
    *,
    lockstep: bool,
    period_s: float,
    t0: float,
) -> list[float]:
    """Each frame's time on the run's clock (see the module's docstring); `starts` from
    cycle_starts, `t0` cycle 0's time. Without a cycle start, times count from the first frame."""
    if not timestamps:
        return []
    if not starts:
        origin = timestamps[0]
        return [t0 + (ts - origin) for ts in timestamps]
    anchor = timestamps[starts[0]]
    if not lockstep:
        return [t0 + (ts - anchor) for ts in timestamps]
    out: list[float] = []
    k = -1  # the last cycle start at or before frame i
    last = len(starts) - 1
    for i, ts in enumerate(timestamps):
        while k < last and starts[k + 1] <= i:
            k += 1
        if k < 0:
            out.append(t0 + (ts - anchor))
            continue
        start_t = t0 + k * period_s
        here = timestamps[starts[k]]
        if k == last:
            out.append(start_t + (ts - here))
            continue
        span = timestamps[starts[k + 1]] - here
        frac = (ts - here) / span if span > 0 else 0.0
        out.append(start_t + min(max(frac, 0.0), 1.0) * period_s)
    return out
