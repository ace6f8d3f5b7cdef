"""What a protocol's drives make of the plant and of a torque, for the offline loop
(vfc_hil.runs.offline): the positions they report and the torques they receive, quantised as
their wire carries them, so that `simulate` and a lockstep run compute the same trajectory."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

Counts = tuple[float, float]
Torques = tuple[float, ...]


class Plant(Protocol):
    """What a wire reads of the simulated arm (vfc_hil.plant.rigid_body.ArmPlant): the drives
    sit below the plant and do not import it."""

    @property
    def state(self) -> Sequence[float]:
        """q1, q2 (rad), then the joint speeds."""
        ...

    def encoder_counts(self) -> tuple[int, int]: ...


@dataclass(frozen=True)
class Wire:
    """What the drives of a protocol make of the plant and of a torque."""

    counts_per_rev: Counts  # the controller's position unit
    read: Callable[[Plant], Counts]  # the positions the drives report, in that unit
    quantise: Callable[[Torques], Torques]  # the torques the drives receive
    # The smallest position change they report, in that unit (CiA 402: a count, 1); 0: finer
    # than anything the controller bounds by it (a float the drive interpolates).
    position_step: Counts = (0.0, 0.0)
