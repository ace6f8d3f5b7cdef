"""The adaptive spin before each deadline (vfc_hil.runtime.spin), told its wake-ups as a fake
clock would make them: it settles on what a high quantile of them needs, widens at once for a
burst of wake-ups it did not cover or a stall (not for a lone late one), narrows slowly, and
stays within its bounds."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from vfc_hil.config import load_config
from vfc_hil.config.constraints import ConfigError
from vfc_hil.runtime.lifecycle import _spin_settings
from vfc_hil.runtime.spin import Spin, SpinSettings

US = 1e-6
SETTINGS = SpinSettings(
    max_s=300 * US, adaptive=True, min_s=20 * US, quantile=0.999, margin=1.5,
    window_cycles=1000, narrow_s=5.0, period_s=0.0025,
)  # fmt: skip
# Per window: exp(-window T / narrow_s) of the excess over the need remains.
KEEP = math.exp(-SETTINGS.window_cycles * SETTINGS.period_s / SETTINGS.narrow_s)


def quiet_window(spin: Spin, late_s: float = 30 * US, rare_s: float = 40 * US) -> None:
    """One window of wake-ups: `late_s`, and one in a thousand at `rare_s` (its quantile)."""
    for i in range(SETTINGS.window_cycles):
        spin.woke(rare_s if i % 1000 == 999 else late_s)


def test_it_starts_at_its_bound_and_narrows_to_what_the_quantile_needs_with_its_time_constant() -> (
    None
):
    spin = Spin(SETTINGS)
    assert spin.spin_s == 300 * US  # nothing known yet
    need = 40 * US * SETTINGS.margin  # the window's p99.9 is its one rare wake-up
    excess = spin.spin_s - need
    for _ in range(3):
        quiet_window(spin)
        excess *= KEEP
        assert spin.spin_s == pytest.approx(need + excess, abs=0.5 * US)
    for _ in range(200):
        quiet_window(spin)
    assert spin.spin_s == pytest.approx(need, abs=1 * US)
    assert spin.widened == 0


def test_a_burst_of_wake_ups_it_did_not_cover_widens_it_at_once_a_lone_one_does_not() -> None:
    spin = Spin(SETTINGS)
    for _ in range(200):
        quiet_window(spin)
    settled = spin.spin_s
    # The window's 0.1 % the quantile leaves out: one a thousand, late (the deadline passed).
    allowed = math.floor((1 - SETTINGS.quantile) * SETTINGS.window_cycles)
    assert allowed == 1
    spin.woke(settled + 100 * US)
    assert (spin.spin_s, spin.widened) == (settled, 0)
    spin.woke(settled + 10 * US)  # one more than it allows: a burst, widened at once
    assert spin.spin_s == pytest.approx((settled + 10 * US) * SETTINGS.margin)
    assert spin.widened == 1
    spin.woke(settled)  # covered now: nothing changes before the window ends
    assert spin.spin_s == pytest.approx((settled + 10 * US) * SETTINGS.margin)


def test_a_stall_of_a_period_widens_it_to_its_bound_at_once() -> None:
    spin = Spin(SETTINGS)
    for _ in range(200):
        quiet_window(spin)
    spin.woke(0.005)  # two periods: no spin covers it, the bound is all it can do
    assert (spin.spin_s, spin.widened) == (SETTINGS.max_s, 1)
    quiet_window(spin)  # the window that holds it needs its bound at its quantile
    assert spin.spin_s == SETTINGS.max_s
    quiet_window(spin)  # a quiet one narrows it again, with its time constant
    assert spin.spin_s == pytest.approx(60 * US + (SETTINGS.max_s - 60 * US) * KEEP, abs=0.5 * US)


def test_a_window_that_needs_more_raises_it_at_its_end_without_waiting() -> None:
    spin = Spin(SETTINGS)
    for _ in range(200):
        quiet_window(spin)
    before = spin.spin_s
    # Many wake-ups later than before, each still covered: the window's end raises it at once.
    quiet_window(spin, late_s=before * 0.9, rare_s=before * 0.95)
    assert spin.spin_s == pytest.approx(before * 0.95 * SETTINGS.margin, abs=0.5 * US)
    assert spin.widened == 0


def test_it_stays_within_its_bounds() -> None:
    spin = Spin(SETTINGS)
    for _ in range(400):
        quiet_window(spin, late_s=1 * US, rare_s=2 * US)  # needs 3 us: the floor is 20
    assert spin.spin_s == pytest.approx(SETTINGS.min_s, abs=0.01 * US)
    quiet_window(spin, late_s=400 * US, rare_s=500 * US)
    assert spin.spin_s == SETTINGS.max_s


def test_a_fixed_spin_is_its_length_whatever_the_wake_ups() -> None:
    spin = Spin(replace(SETTINGS, adaptive=False))
    for _ in range(3):
        quiet_window(spin, late_s=1 * US)
    spin.woke(0.005)
    assert (spin.spin_s, spin.widened) == (SETTINGS.max_s, 0)


def test_the_configuration_gives_the_loop_its_spin_and_refuses_crossed_bounds() -> None:
    cfg = load_config(None, ["loop.spin_s=0.0002", "loop.spin_min_s=0.00001"])
    got = _spin_settings(cfg)
    assert (got.max_s, got.min_s, got.adaptive, got.period_s) == (0.0002, 0.00001, True, 0.0025)
    with pytest.raises(ConfigError, match=r"loop\.spin_min_s.*must be at most loop\.spin_s"):
        load_config(None, ["loop.spin_min_s=0.0004"])
    # Not adaptive, the lower bound is not used: not refused.
    load_config(None, ["loop.spin_min_s=0.0004", "loop.spin_adaptive=false"])
