"""The dry friction levels by joint position (`controller.adaptive.position_*`): interpolation,
the update at the two bins about the position, the projection and the anti-windup's cut."""

from __future__ import annotations

import math

import pytest

from vfc_hil.control.friction import PositionLevels, PositionLevelSettings

IDENTITY = (1.0, 0.0, 0.0, 1.0)  # M: M^-1 y = y
BINS = 360
STEP = 2 * math.pi / BINS


def levels(gain: tuple[float, float] = (1.0, 1.0), bound: float = 10.0) -> PositionLevels:
    return PositionLevels(PositionLevelSettings(BINS, gain, (bound, bound), 0.001))


def test_the_level_is_linear_between_the_bins_and_wraps_round_a_revolution() -> None:
    p = levels()
    p.levels[0][10], p.levels[0][11] = 1.0, 3.0
    p.levels[1][BINS - 1], p.levels[1][0] = 2.0, 4.0
    q = (10.25 * STEP, -0.5 * STEP)  # joint 2 half a bin below zero: between the last and 0
    tau = p.torque(q, (1.0, -1.0))
    assert p.applied == pytest.approx((1.5, 3.0))
    assert tau == pytest.approx((1.5, -3.0))  # in the smooth sign


def test_an_update_moves_the_two_bins_by_their_weights() -> None:
    p = levels(gain=(2.0, 1.0))
    p.update((10.25 * STEP, 5.0 * STEP), (1.0, -1.0), IDENTITY, (0.5, 1.0), 0.1, (0.0, 0.0))
    # dt gain s (M^-1 y): joint 1 0.1 * 2 * 1 * 0.5 = 0.1, shared 0.75 / 0.25
    assert p.levels[0][10] == pytest.approx(0.075)
    assert p.levels[0][11] == pytest.approx(0.025)
    assert p.levels[1][5] == pytest.approx(-0.1)  # on the bin: all of it
    assert sum(abs(x) for x in p.levels[0]) == pytest.approx(0.1)


def test_the_levels_stay_within_the_projection() -> None:
    p = levels(gain=(1e6, 1e6), bound=3.0)
    p.update((0.0, 0.0), (1.0, 1.0), IDENTITY, (1.0, -1.0), 0.1, (0.0, 0.0))
    assert (p.levels[0][0], p.levels[1][0]) == (3.0, -3.0)


def test_a_joint_a_limit_cut_keeps_what_would_ask_more_of_it() -> None:
    """Joint 1 cut from above (+), the update would raise its torque: kept out; joint 2 cut
    from above too, its update lowers the torque: applied."""
    p = levels()
    p.update((0.0, 0.0), (1.0, 1.0), IDENTITY, (1.0, -1.0), 0.1, (0.5, 0.5))
    assert p.levels[0][0] == 0.0
    assert p.levels[1][0] == pytest.approx(-0.1)


def test_reset_forgets_them() -> None:
    p = levels()
    p.update((0.0, 0.0), (1.0, 1.0), IDENTITY, (1.0, 1.0), 0.1, (0.0, 0.0))
    p.torque((0.0, 0.0), (1.0, 1.0))
    p.reset()
    assert not any(p.levels[0])
    assert not any(p.levels[1])
    assert p.applied == (0.0, 0.0)
