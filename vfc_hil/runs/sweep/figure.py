"""sweep.png: each case's steady-state |e_C| as bars against the target a friction
compensation must stay under."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Final

import numpy as np

from .shared import Case, CaseResult

# sweep.png's target line: the worst case of peak |e_C| a friction compensation must stay under
# over configs/robustness.yaml (docs/results.md).
TARGET_PEAK_M: Final = 0.5e-3
BAR_INCH: Final = 0.25  # sweep.png: the width of one bar and its share of the gap
NAME_INCH: Final = 0.07  # sweep.png: the height a character of a slanted case name takes


def write_figure(path: Path, cases: Sequence[Case], results: Mapping[str, CaseResult]) -> None:
    """Bars of the steady-state peak and rms |e_C| per case, the target as a line; a case
    without them (stopped before a lap, not run) says its outcome where its bars would be."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..figures import DPI

    names = [c.name for c in cases]
    peak = [results[n].figures.get("e_c_peak_ss_m") for n in names]
    rms = [results[n].figures.get("e_c_rms_ss_m") for n in names]
    true_peak = [results[n].figures.get("true_e_c_peak_ss_m") for n in names]
    truth = any(v is not None for v in true_peak)
    series = [("peak |e_C|", peak, "C0"), ("rms e_C", rms, "C1")]
    if truth:
        series.append(("true peak |e_C|", true_peak, "C2"))
    longest = max(len(n) for n in names)
    size = (max(6.0, BAR_INCH * len(names) * len(series) + 2.0), 4.0 + NAME_INCH * longest)
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    width = 0.8 / len(series)
    x = np.arange(len(names), dtype=np.float64)
    for i, (label, values, color) in enumerate(series):
        heights = [math.nan if v is None else v * 1e3 for v in values]
        ax.bar(x + (i - (len(series) - 1) / 2) * width, heights, width, label=label, color=color)
    ax.axhline(TARGET_PEAK_M * 1e3, color="k", linestyle="--", linewidth=1,
               label=f"target {TARGET_PEAK_M * 1e3:g} mm")  # fmt: skip
    for xi, name in zip(x, names, strict=True):
        r = results[name]
        if r.figures.get("e_c_peak_ss_m") is None:
            ax.text(xi, TARGET_PEAK_M * 1e3 / 2, r.outcome, rotation=90, ha="center",
                    va="center", fontsize=8, color="0.3")  # fmt: skip
    if all(v is None for _, values, _ in series for v in values):
        ax.set_ylim(0.0, 2 * TARGET_PEAK_M * 1e3)  # nothing to scale to: the target's
    ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("steady-state |e_C| (mm)")
    ax.set_title("Contouring error per case (over whole laps)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path)
