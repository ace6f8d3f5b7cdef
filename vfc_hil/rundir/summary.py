"""summary.json: the figures of merit of one run, the same for every command that runs the loop."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from .atomic import write_text
from .host import platform_record

SCHEMA = "vfc-hil/summary/1"
LAP = 2.0 * math.pi  # one lap of the contour, in the units of a field's phase
US_PER_S = 1e6
FILENAME = "summary.json"

Columns = dict[str, npt.NDArray[np.float64]]


def settling_time(
    t: npt.NDArray[np.float64], e_c: npt.NDArray[np.float64], band: float
) -> float | None:
    """The time after which |e_C| stays inside `band`; None if the last sample is outside it."""
    outside = np.flatnonzero(np.abs(e_c) >= band)
    if outside.size == 0:
        return float(t[0]) if t.size else None
    last = int(outside[-1])
    return float(t[last + 1]) if last + 1 < t.size else None


class Window(NamedTuple):
    """The samples [start, stop) of whole laps of the contour."""

    start: int
    stop: int
    laps: int


def whole_laps(
    t: npt.NDArray[np.float64], phase: npt.NDArray[np.float64], not_before_s: float
) -> Window | None:
    """As many whole laps as the run holds from `not_before_s` on; None if not one.

    `phase`: each sample's place along the contour (a field's `phase`, modulo a lap).

    The error peaks once a lap (at the elbow's reversal), so figures over a part of a lap
    depend on where the part falls; over whole laps they are comparable between runs.
    """
    start = int(np.searchsorted(t, not_before_s))
    if start >= t.size:
        return None
    # A sample period moves the tip a small part of a lap: unwrapped, the phase is its travel.
    travel = np.unwrap(phase[start:]) - phase[start]
    laps = int(np.max(travel) // LAP) if travel.size else 0
    if laps < 1:
        return None
    # The first sample that has gone round `laps` times ends the window (exclusive).
    stop = start + int(np.argmax(travel >= laps * LAP))
    return Window(start, stop, laps)


def _stat(values: npt.NDArray[np.float64], fn: Any) -> float | None:
    return float(fn(values)) if values.size else None


def torque_steps(samples: Columns, window: Window | None) -> dict[str, list[float | None]]:
    """Per joint, the largest and the 99th percentile of |tau_k - tau_(k-1)| over the window's
    samples (each against the one before it): how smooth the commanded torque is, chattering
    friction compensation showing as steps near the per-cycle bound limits.torque_step_nm."""
    out: dict[str, list[float | None]] = {"max_ss": [], "p99_ss": []}
    for name in ("tau1", "tau2"):
        tau = samples[name]
        if window is None:
            steps = np.empty(0)
        else:  # the first sample's step is against the one before it, if the run has one
            steps = np.abs(np.diff(tau[max(window.start - 1, 0) : window.stop]))
        out["max_ss"].append(_stat(steps, np.max))
        out["p99_ss"].append(_stat(steps, lambda a: np.percentile(a, 99)))
    return out


def contour_error_stats(e: npt.NDArray[np.float64], ss: slice) -> dict[str, float | None]:
    """e_C's figures: at the start and the end, and over the steady-state samples `ss`."""
    e_ss = e[ss]
    return {
        "initial": _stat(e, lambda a: a[0]),
        "peak_abs_ss": _stat(e_ss, lambda a: np.max(np.abs(a))),
        "rms_ss": _stat(e_ss, lambda a: math.sqrt(float(np.mean(a * a)))),
        "final": _stat(e, lambda a: a[-1]),
    }


def speed_stats(speed: npt.NDArray[np.float64], ss: slice) -> dict[str, float | None]:
    """The tip speed's figures over the steady-state samples `ss`; std: its ripple."""
    speed_ss = speed[ss]
    return {
        "mean_ss": _stat(speed_ss, np.mean),
        "min_ss": _stat(speed_ss, np.min),
        "max_ss": _stat(speed_ss, np.max),
        "std_ss": _stat(speed_ss, np.std),
    }


def truth_section(truth: Columns, ss: slice) -> dict[str, Any]:
    """The plant's true figures (truth.csv), over the same samples as the measured ones."""
    return {
        "file": "truth.csv",
        "contour_error_m": contour_error_stats(truth["e_c"], ss),
        "speed_mps": speed_stats(truth["speed"], ss),
    }


def summarize(
    samples: Columns,
    *,
    command: str,
    mode: str,
    controller: str,
    period_s: float,
    steady_state_from_s: float,
    settle_band_m: float,
    phase: npt.NDArray[np.float64],
    nominal_lap_s: float,
    outcome: str,
    stop_reason: str | None,
    extra: dict[str, Any] | None = None,
    truth: Columns | None = None,
    truth_note: str | None = None,
    platform: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """`phase`: each sample's place along the contour (the field's `phase`), for whole laps.
    `truth`: the plant's truth at each sample (`vfc_hil.rundir.truth`), row for row, or None and
    why. `platform`: what the run ran on (`vfc_hil.rundir.host.platform_record`); None: this
    process's."""
    t = samples["t"]
    e = samples["e_c"]
    window = whole_laps(t, phase, steady_state_from_s)
    ss = slice(0, 0) if window is None else slice(window.start, window.stop)
    peak_tau = [_stat(samples[name], lambda a: np.max(np.abs(a))) for name in ("tau1", "tau2")]
    note = None
    if window is None:  # a short run, or one stopped early: the figures are absent, not zero
        ended = float(t[-1] + period_s) if t.size else 0.0
        note = (
            f"the run ended at {ended:.2f} s, before one whole lap of the contour (about "
            f"{nominal_lap_s:.1f} s) from run.steady_state_from_s ({steady_state_from_s:g} s)"
        )
    return {
        "schema": SCHEMA,
        "command": command,
        "mode": mode,
        "controller": controller,
        "period_s": period_s,
        "duration_s": float(t[-1] + period_s) if t.size else 0.0,
        "cycles": int(t.size),
        "steady_state_from_s": steady_state_from_s,
        "steady_state_note": note,  # why the *_ss figures are null, when they are
        # The *_ss figures are over these whole laps: [first sample, end of the last lap).
        "steady_state_laps": 0 if window is None else window.laps,
        "steady_state_window_s": None if window is None else [float(t[ss][0]), float(t[ss.stop])],
        "contour_error_m": contour_error_stats(e, ss),
        "settling_time_s": settling_time(t, e, settle_band_m),
        "settle_band_m": settle_band_m,
        "speed_mps": speed_stats(samples["speed"], ss),
        # The simulated plant's own figures (simulate, lockstep runs): null, and why, if none.
        "truth": None if truth is None else truth_section(truth, ss),
        "truth_note": truth_note if truth is None else None,
        "torque_nm": {"peak_abs": peak_tau},
        "torque_step_nm": torque_steps(samples, window),
        # The kernel (PREEMPT_RT or not), the Python and the CAN stack the run ran on.
        "platform": platform_record() if platform is None else platform,
        "outcome": outcome,
        "stop_reason": stop_reason,
        **(extra or {}),
    }


def samples_not_used(timing: dict[str, Any]) -> int:
    """Cycles with a SYNC whose sample the controller did not get (missing, uncertain, refused)."""
    return int(
        timing["feedback_misses"] + timing["uncertain_syncs"] + timing["implausible_samples"]
        + timing.get("ambiguous_answers", 0)
    )  # fmt: skip


def timing_warning(
    timing: dict[str, Any],
    cycles: int,
    period_s: float,
    *,
    fraction: float,
    p99_periods: float,
) -> str | None:
    """Why a real-time run's timing changed its figures, or None when it did not much.

    A missed deadline holds the torque a period longer and an unused sample stretches the next
    Euler interval: beyond a small fraction of the cycles the figures are not the controller's
    alone. So are they when the SYNCs, hence the torques, are late by much of a period. A run
    without a cycle has no figures to change.
    """
    if not cycles:
        return None
    why = []
    affected = (
        timing["deadline_misses"] + timing["uncertain_syncs"] + timing["implausible_samples"]
        + timing.get("ambiguous_answers", 0)
    )  # fmt: skip
    if affected > fraction * cycles:
        why.append(
            f"{affected} cycles ({100 * affected / cycles:.2g} %) missed their deadline or "
            f"sample (more than run.timing_warning_fraction, {100 * fraction:g} %)"
        )
    p99 = timing["lateness_us"]["p99"]
    if p99 is not None and p99 / US_PER_S > p99_periods * period_s:
        why.append(
            f"p99 SYNC lateness {_duration(p99 / US_PER_S)} is more than "
            f"run.timing_warning_p99_periods ({p99_periods:g}) of the period"
        )
    if not why:
        return None
    return "timing changed this run's figures: " + "; ".join(why)


def _duration(seconds: float) -> str:
    return f"{seconds * 1e3:.3g} ms" if seconds >= 1e-3 else f"{seconds * US_PER_S:.3g} us"


def counted(n: int, noun: str) -> str:
    """'1 sample', '2 samples', '1 deadline miss', '3 deadline misses'."""
    plural = noun + ("es" if noun.endswith("s") else "s")
    return f"{n} {noun if n == 1 else plural}"


def _timing_line(summary: dict[str, Any]) -> str:
    timing = summary["timing"]
    unused = samples_not_used(timing)
    if summary["mode"] != "realtime":
        return f"  timing         {summary['mode']} clock, {counted(unused, 'sample')} not used"
    cycles = summary["cycles"]
    misses = timing["deadline_misses"]
    share = f" ({100 * misses / cycles:.2g} %)" if cycles and misses else ""
    late = timing["lateness_us"]
    lateness = (
        "n/a" if late["p99"] is None
        else f"p99 {_duration(late['p99'] / US_PER_S)}, max {_duration(late['max'] / US_PER_S)}"
    )  # fmt: skip
    realtime = summary.get("realtime") or {}
    scheduler = realtime.get("scheduler", "unknown scheduler")
    if "memory_locked" in realtime:  # summaries before loop.lock_memory have none
        scheduler += ", memory locked" if realtime["memory_locked"] else ", memory not locked"
    return (
        f"  timing         {counted(misses, 'deadline miss')}{share}, "
        f"{counted(unused, 'sample')} not used, "
        f"SYNC lateness {lateness}; {scheduler}"
    )


def write_summary(run_dir: Path, summary: dict[str, Any]) -> Path:
    """Atomically (vfc_hil.rundir.atomic: a reader never sees half a summary, a full disk leaves no
    temp file); DiskFault when the disk refuses it."""
    path = run_dir / FILENAME
    write_text(path, json.dumps(summary, indent=2) + "\n")
    return path


def _mm(v: float | None) -> str:
    return "n/a" if v is None else f"{v * 1e3:.3g} mm"


def _speed(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4f}"


def _mm_s(v: float | None) -> str:
    return "n/a" if v is None else f"{v * 1e3:.3g} mm/s"


def _truth_line(e: dict[str, Any], s: dict[str, Any], truth: dict[str, Any]) -> str:
    """The plant's true steady-state figures, each with the measured one beside it."""
    te, ts = truth["contour_error_m"], truth["speed_mps"]
    return (
        f"  true (plant)   peak |e_C| {_mm(te['peak_abs_ss'])} (measured {_mm(e['peak_abs_ss'])}), "
        f"rms {_mm(te['rms_ss'])} ({_mm(e['rms_ss'])}), speed std {_mm_s(ts['std_ss'])} "
        f"({_mm_s(s['std_ss'])})"
    )


def describe(summary: dict[str, Any], run_dir: Path) -> str:
    """A few lines for a person: what ran, how well it followed the contour, where it went."""
    e = summary["contour_error_m"]
    s = summary["speed_mps"]
    settle = summary["settling_time_s"]
    taus = summary["torque_nm"]["peak_abs"]
    band = summary["settle_band_m"]
    note = summary.get("steady_state_note")
    if note is None:
        laps = summary["steady_state_laps"]
        start, end = summary["steady_state_window_s"]
        steady = (
            f"over {counted(laps, 'lap')} ({start:.2f}-{end:.2f} s) peak |e_C| "
            f"{_mm(e['peak_abs_ss'])}, rms {_mm(e['rms_ss'])}"
        )
        speed = (
            f"  tip speed      mean {_speed(s['mean_ss'])} m/s, min {_speed(s['min_ss'])}, "
            f"max {_speed(s['max_ss'])}"
        )
    else:
        steady = f"no steady state: {note}"
        speed = "  tip speed      no steady state"
    cycles = counted(summary["cycles"], "cycle")
    # Deadlines the loop skipped after overrunning whole periods: cycles the run was to have.
    skipped = (summary.get("timing") or {}).get("skipped_cycles", 0)
    if skipped:
        cycles += f" and {skipped} skipped"
    lines = [
        f"{summary['command']} {summary['controller']} ({summary['mode']}): {cycles}, "
        f"{summary['duration_s']:.2f} s, {summary['outcome']}",
        f"  contour error  e_C(0) {_mm(e['initial'])}; {steady}",
        "  settling       "
        + (f"|e_C| < {_mm(band)} after {settle:.2f} s" if settle is not None else "never settled"),
        speed,
        "  peak torque    " + ", ".join("n/a" if t is None else f"{t:.1f} N m" for t in taus),
    ]
    truth = summary.get("truth")
    if truth is not None and note is None:
        lines.append(_truth_line(e, s, truth))
    if summary.get("timing") is not None:
        lines.append(_timing_line(summary))
    if summary.get("config_source"):  # which file, or which shipped config, the run used
        lines.append(f"  configuration  {summary['config_source']}")
    lines.append(f"  run directory  {run_dir}")
    return "\n".join(lines)
