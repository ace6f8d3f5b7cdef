"""Steady-state figures over whole laps of the contour (vfc_hil.rundir.summary), on synthetic
phases."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vfc_hil.control.fields import CircleField
from vfc_hil.rundir.host import platform_record
from vfc_hil.rundir.summary import (
    Window,
    describe,
    summarize,
    timing_warning,
    torque_steps,
    whole_laps,
)

T = 0.01


def _lap_every(seconds: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(round(duration / T)) * T
    return t, 2 * math.pi * t / seconds


def test_the_window_is_as_many_whole_laps_as_fit() -> None:
    t, phase = _lap_every(4.0, 10.0)  # laps end at 5 s and 9 s after 1 s
    w = whole_laps(t, phase, 1.0)
    assert w == Window(start=100, stop=900, laps=2)


def test_from_means_not_before() -> None:
    t, phase = _lap_every(4.0, 10.0)
    assert whole_laps(t, phase, 0.995) == Window(start=100, stop=900, laps=2)


def test_less_than_a_lap_is_none() -> None:
    t, phase = _lap_every(4.0, 10.0)
    assert whole_laps(t, phase, 6.5) is None  # 3.5 s left
    assert whole_laps(t, phase, 10.0) is None  # nothing left
    assert whole_laps(t[:0], phase[:0], 0.0) is None


def test_laps_are_counted_by_travel_not_time() -> None:
    """A tip that stops for a second finishes its laps a second later: the window follows it
    (without the stop, two laps from 0 s end at 8 s)."""
    t, phase = _lap_every(4.0, 10.0)
    phase = np.where(t < 2.0, phase, np.where(t < 3.0, phase[200], phase - phase[300] + phase[200]))
    w = whole_laps(t, phase, 0.0)
    assert w == Window(start=0, stop=900, laps=2)


@pytest.mark.parametrize(("clockwise", "sign"), [(False, 1.0), (True, -1.0)])
def test_a_circle_s_laps_are_counted_in_its_direction(clockwise: bool, sign: float) -> None:
    field = CircleField((0.3, 0.3), 0.2, 0.1, 0.02, clockwise=clockwise)
    angle = sign * np.linspace(0.0, 5 * math.pi, 501)  # two and a half turns
    x1 = 0.3 + 0.2 * np.cos(angle)
    x2 = 0.3 + 0.2 * np.sin(angle)
    phase = field.phase(x1, x2)
    t = np.arange(angle.size, dtype=np.float64) * T
    assert whole_laps(t, phase, 0.0) == Window(start=0, stop=400, laps=2)  # 4 pi at 400
    assert field.contour_length() == pytest.approx(2 * math.pi * 0.2)


def _timing(**counts: float) -> dict[str, Any]:
    t: dict[str, Any] = {"deadline_misses": 0, "feedback_misses": 0, "uncertain_syncs": 0,
         "implausible_samples": 0, "skipped_cycles": 0,
         "lateness_us": {"p50": 5.0, "p99": 20.0, "max": 90.0}}  # fmt: skip
    p99 = counts.pop("p99_us", None)
    if p99 is not None:
        t["lateness_us"]["p99"] = p99
    t.update(counts)
    return t


WARN = {"fraction": 0.001, "p99_periods": 0.1}


def test_good_timing_gives_no_warning() -> None:
    assert timing_warning(_timing(deadline_misses=8), 8000, 0.0025, **WARN) is None


def test_missed_deadlines_and_unused_samples_beyond_the_fraction_are_warned() -> None:
    t = _timing(deadline_misses=5, feedback_misses=4, uncertain_syncs=3, implausible_samples=1)
    assert timing_warning(t, 8000, 0.0025, **WARN) == (
        "timing changed this run's figures: 9 cycles (0.11 %) missed their deadline or sample "
        "(more than run.timing_warning_fraction, 0.1 %)"
    )


def test_late_syncs_are_warned() -> None:
    t = _timing(p99_us=2500.0)
    assert timing_warning(t, 8000, 0.0025, **WARN) == (
        "timing changed this run's figures: p99 SYNC lateness 2.5 ms is more than "
        "run.timing_warning_p99_periods (0.1) of the period"
    )
    assert timing_warning(_timing(p99_us=250.0), 8000, 0.0025, **WARN) is None


def test_a_run_without_a_cycle_has_no_timing_warning() -> None:
    """Its SYNCs may have been late, but there are no figures for the timing to change."""
    t = _timing(deadline_misses=3, feedback_misses=3, p99_us=2500.0)
    assert timing_warning(t, 0, 0.0025, **WARN) is None


def test_the_printed_summary_has_the_timing_line() -> None:
    summary: dict[str, Any] = {
        "command": "run", "controller": "two_loop", "mode": "realtime", "cycles": 7800,
        "duration_s": 19.5, "outcome": "completed", "steady_state_note": "short",
        "contour_error_m": {"initial": -0.25}, "speed_mps": {}, "settling_time_s": None,
        "settle_band_m": 0.005, "torque_nm": {"peak_abs": [40.0, 3.0]},
        "timing": _timing(deadline_misses=291, feedback_misses=290, p99_us=2500.0)
        | {"lateness_us": {"p50": 3.0, "p99": 2500.0, "max": 4100.0}},
        "realtime": {"scheduler": "normal (SCHED_FIFO 50 refused)"},
    }  # fmt: skip
    lines = describe(summary, Path("runs/x")).splitlines()
    assert lines[0] == "run two_loop (realtime): 7800 cycles, 19.50 s, completed"
    assert lines[-2] == (
        "  timing         291 deadline misses (3.7 %), 290 samples not used, SYNC lateness p99 "
        "2.5 ms, max 4.1 ms; normal (SCHED_FIFO 50 refused)"
    )
    for locked, said in ((True, "memory locked"), (False, "memory not locked")):
        summary["realtime"] = {"scheduler": "SCHED_FIFO 50", "memory_locked": locked}
        line = describe(summary, Path("runs/x")).splitlines()[-2]
        assert line.endswith(f"; SCHED_FIFO 50, {said}")
    # The deadlines the loop skipped are the cycles short of duration / period: said first.
    summary["timing"]["skipped_cycles"] = 200
    line = describe(summary, Path("runs/x")).splitlines()[0]
    assert line == "run two_loop (realtime): 7800 cycles and 200 skipped, 19.50 s, completed"


def _summarize(**kwargs: Any) -> dict[str, Any]:
    t = np.arange(400) * T
    zeros = np.zeros_like(t)
    samples = {"t": t, "e_c": zeros, "speed": zeros, "tau1": zeros, "tau2": zeros}
    return summarize(
        samples, command="simulate", mode="offline", controller="two_loop", period_s=T,
        steady_state_from_s=0.0, settle_band_m=0.005, phase=2 * math.pi * t, nominal_lap_s=1.0,
        outcome="completed", stop_reason=None, **kwargs,
    )  # fmt: skip


def test_the_summary_records_the_platform_it_ran_on(tmp_path: Path) -> None:
    """By default this process's platform; a record given (another machine's) as it is."""
    assert _summarize()["platform"] == platform_record()
    other = platform_record(realtime_file=tmp_path / "realtime")
    other["preempt_rt"] = "given"
    assert _summarize(platform=other)["platform"] is other


def test_torque_steps_are_over_the_window_each_against_the_sample_before() -> None:
    """The window's first sample counts its step from the sample before the window; the
    steps after the window do not count, however large."""
    tau1 = np.array([0.0, 5.0, 5.5, 5.0, 5.25, 5.25, 90.0])
    samples = {"tau1": tau1, "tau2": -tau1 / 10}
    steps = torque_steps(samples, Window(2, 6, 1))  # samples 2..5: steps 0.5, 0.5, 0.25, 0
    assert steps["max_ss"] == pytest.approx([0.5, 0.05], abs=1e-15)
    assert steps["p99_ss"] == pytest.approx([0.5, 0.05])
    assert torque_steps(samples, Window(0, 3, 1))["max_ss"] == pytest.approx([5.0, 0.5])  # first
    assert torque_steps(samples, None) == {"max_ss": [None, None], "p99_ss": [None, None]}


@pytest.mark.parametrize(
    ("n", "noun", "said"),
    [(1, "sample", "1 sample"), (0, "sample", "0 samples"), (1, "deadline miss", "1 deadline miss"),
     (3, "deadline miss", "3 deadline misses")],
)  # fmt: skip
def test_counts_are_said_in_the_singular_for_one(n: int, noun: str, said: str) -> None:
    from vfc_hil.rundir.summary import counted

    assert counted(n, noun) == said
