#!/usr/bin/env python3
"""Writes configs/robustness-box.yaml: the box of plants the controller is not told about, as a
`vfc-hil sweep` suite (docs/sweep.md, The box of plants).

The controller keeps the CICESE model (`arm`); each case changes the simulated plant
(`plant.*`) and the field's speed within the box below. The cases are the nominal plant, 32
corners of the box and a seeded space-filling sample of 64 points inside it:

- The corners: all 2^11 = 2048 of them (256 even with the box's 8 groups) are too many for a
  sweep of minutes, so they are a regular fraction, a 2^(11-6) two-level fractional factorial
  of resolution IV: each dimension at each of its two ends in 16 corners, each pair of
  dimensions at each of their four combinations in 8, no dimension's effect confounded with
  another's or with any two dimensions' interaction; and, every generator being the product of
  an odd number of base columns, the all-low and the all-high corners among them.
- The sample: a Latin hypercube (each dimension's range cut into 64 equal strata, one point in
  each), the one of CANDIDATES seeded draws whose closest two points are farthest apart
  (maximin). numpy alone: the draws use only `Generator.random` (uniform doubles from PCG64's
  bits, a stream numpy keeps across versions) and a stable argsort, so the file is the same
  wherever it is regenerated; scipy.stats.qmc would add a dependency for this one file.

    python tools/make_box_suite.py             # writes configs/robustness-box.yaml
    python tools/make_box_suite.py --check     # exit 1 if the shipped file is not what it writes
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from vfc_hil.config import load_config
from vfc_hil.control.arm import CICESE

REPO: Final = Path(__file__).resolve().parent.parent
SUITE_FILE: Final = REPO / "configs" / "robustness-box.yaml"
SEED: Final = 23  # the issue that defines the box
SAMPLES: Final = 64  # space-filling points: the "at least 64"
CANDIDATES: Final = 256  # Latin hypercubes drawn; the maximin one is kept
FACTOR_DIGITS: Final = 3  # significant digits of a drawn factor: finer than any effect it has
VALUE_DIGITS: Final = 6  # significant digits of a factor times a preset's number
BASE: Final = "arm"  # the suite's base: the controller's model, the CICESE preset


@dataclass(frozen=True)
class Dimension:
    """One side of the box: a factor from `low` to `high`; `log` draws it evenly in log scale,
    `integer` takes whole values (each equally likely in the sample)."""

    name: str  # the comment's short label
    low: float
    high: float
    log: bool = False
    integer: bool = False

    def at(self, u: float) -> float:
        """The factor at u in [0, 1]: low at 0, high at 1."""
        if self.integer:
            span = int(self.high - self.low) + 1  # whole values low..high, equal strata of u
            return float(min(int(self.low) + math.floor(u * span), int(self.high)))
        if self.log:
            value = self.low * (self.high / self.low) ** u
        else:
            value = self.low + u * (self.high - self.low)
        return float(f"{value:.{FACTOR_DIGITS}g}")


# The box (issue 23): a factor per side, applied to the CICESE preset's numbers by case_keys.
DIMENSIONS: Final = (
    Dimension("Fc x", 0.25, 3.0),  # Coulomb friction, both joints scaled
    Dimension("Fs/Fc", 1.0, 2.5),  # Stribeck static level over Coulomb's (1: Coulomb's curve)
    Dimension("vs", 0.005, 0.05, log=True),  # Stribeck velocity, rad/s, both joints
    Dimension("ripple", 0.0, 0.4),  # position ripple of the dry friction, a fraction
    Dimension("n", 1, 30, integer=True),  # ripple cycles a revolution, both joints
    Dimension("m2 x", 1.0, 1.5),  # link 2's mass: a payload
    Dimension("I x", 1.0, 1.6),  # both links' inertias scaled alike
    Dimension("Fv x", 0.5, 3.0),  # viscous friction, both joints scaled
    Dimension("delay", 0, 3, integer=True),  # actuation delay, control periods
    Dimension("enc /", 1.0, 16.0, log=True),  # encoders' resolution divided (1024000 -> 64000)
    Dimension("V0", 0.1, 0.3),  # the field's speed, m/s
)
# The fractional factorial's generators: each of the 6 columns after the 5 base ones is the
# product of these base columns, an odd number of them each, each base column in 4.
GENERATORS: Final = ((0, 1, 2, 3, 4), (0, 1, 2), (0, 1, 3), (0, 2, 4), (1, 3, 4), (2, 3, 4))
BASE_COLUMNS: Final = 5
FRICTION_DIMENSIONS: Final = 5  # the dry friction's sides, first: a case's first comment line


def _round(value: float) -> float:
    return float(f"{value:.{VALUE_DIGITS}g}")


def _pair(values: Sequence[float], factors: Sequence[float]) -> list[float]:
    return [_round(v * f) for v, f in zip(values, factors, strict=True)]


def case_keys(factors: Sequence[float], encoders: Sequence[int]) -> dict[str, Any]:
    """The keys a case sets for one point of the box (factors in DIMENSIONS' order)."""
    fc, ratio, vs, ripple, cycles, m2, inertia, fv, delay, enc, speed = factors
    return {
        "plant.arm.coulomb_friction_nm": _pair(CICESE.coulomb_friction_nm, (fc, fc)),
        "plant.friction.model": "stribeck",
        "plant.friction.static_ratio": ratio,
        "plant.friction.stribeck_velocity_rad_s": [vs, vs],
        "plant.friction.ripple_fraction": ripple,
        "plant.friction.ripple_cycles_per_rev": [int(cycles), int(cycles)],
        "plant.arm.mass_kg": _pair(CICESE.mass_kg, (1.0, m2)),
        "plant.arm.inertia_kgm2": _pair(CICESE.inertia_kgm2, (inertia, inertia)),
        "plant.arm.viscous_friction_nms": _pair(CICESE.viscous_friction_nms, (fv, fv)),
        "plant.actuation_delay_cycles": int(delay),
        "plant.encoder_counts_per_rev": [round(c / enc) for c in encoders],
        "field.speed_mps": speed,
    }


def corners() -> npt.NDArray[np.int64]:
    """The fractional factorial's 32 corners as 0 (low) or 1 (high), the base columns in
    standard order (the first varying fastest): the all-low corner first, the all-high last."""
    base = np.array(
        [bits[::-1] for bits in itertools.product((-1, 1), repeat=BASE_COLUMNS)], dtype=np.int64
    )
    generated = [np.prod(base[:, list(g)], axis=1) for g in GENERATORS]
    signs: npt.NDArray[np.int64] = np.column_stack([base, *generated])
    return (signs + 1) // 2


def latin_hypercube(seed: int, samples: int, candidates: int) -> npt.NDArray[np.float64]:
    """The maximin one of `candidates` seeded Latin hypercubes of `samples` points in [0, 1)^d."""
    rng = np.random.Generator(np.random.PCG64(seed))
    best: npt.NDArray[np.float64] | None = None
    best_distance = -1.0
    d = len(DIMENSIONS)
    for _ in range(candidates):
        strata = np.argsort(rng.random((d, samples)), axis=1, kind="stable").T
        points = (strata + rng.random((samples, d))) / samples
        gaps = points[:, None, :] - points[None, :, :]
        distances = np.sqrt((gaps**2).sum(axis=-1))
        closest = float(distances[np.triu_indices(samples, k=1)].min())
        if closest > best_distance:
            best, best_distance = points, closest
    assert best is not None
    return best


def _comment(factors: Sequence[float]) -> list[str]:
    """A case's factors, as the header names them: the dry friction's line, then the rest."""
    parts = []
    for dim, value in zip(DIMENSIONS, factors, strict=True):
        text = f"{int(value)}" if dim.integer else f"{value:g}"
        parts.append(f"{dim.name}{'' if dim.name.endswith(('x', '/')) else ' '}{text}")
    return [", ".join(parts[:FRICTION_DIMENSIONS]), ", ".join(parts[FRICTION_DIMENSIONS:])]


def _yaml(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_yaml(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


HEADER: Final = """\
# The box of plants: the controller's model kept, the plant anywhere in a box about it
#
#   vfc-hil sweep --suite robustness-box [--config arm-robust] [--grid controller.kind=...]
#
# A suite for `vfc-hil sweep` (docs/sweep.md, The box of plants), not a configuration: each
# case is `simulate` of the base with the case's keys set. The controller keeps the CICESE
# model it is told (arm); the simulated plant (plant.*) and the field's speed range over the
# box, each side a factor on the CICESE preset's numbers (vfc_hil/control/arm.py):
#   Coulomb friction [7.17, 1.734] N m       x0.25 to x3          (Fc x)
#   Stribeck static level over Coulomb's     1 to 2.5             (Fs/Fc; 1: Coulomb's curve)
#   Stribeck velocity, both joints           0.005 to 0.05 rad/s  (vs, even in log scale)
#   position ripple of the dry friction      0 to 0.4             (ripple)
#   ripple cycles a revolution, both joints  1 to 30              (n)
#   link 2's mass 3.880 kg (a payload)       x1 to x1.5           (m2 x)
#   inertias [1.266, 0.093] kg m^2, alike    x1 to x1.6           (I x)
#   viscous friction [2.288, 0.175] N m s    x0.5 to x3           (Fv x)
#   actuation delay                          0 to 3 periods       (delay; the base's is 1)
#   encoders [1024000, 655360] counts/rev    /1 to /16, alike     (enc /, even in log scale)
#   the field's speed                        0.1 to 0.3 m/s       (V0; the base's is 0.1)
# Every case but the nominal one sets them all (plant.friction.model stribeck: with Fs/Fc 1
# it is Coulomb's). corner-00 .. corner-31: a two-level fractional factorial of the 11
# sides, 2^(11-6) of resolution IV, the all-low corner first and the all-high one last.
# lhs-00 .. lhs-63: a maximin Latin hypercube, seed {seed}. Each case's comment gives its
# factors. Generated, do not edit: tools/make_box_suite.py (its docstring says how), seed {seed}:
#
#   python tools/make_box_suite.py
"""


def suite_text(seed: int = SEED) -> str:
    """The whole suite file the generator writes."""
    encoders = load_config(BASE).plant.encoder_counts_per_rev
    design: list[tuple[str, list[float]]] = []
    for i, row in enumerate(corners()):
        factors = [dim.high if bit else dim.low for dim, bit in zip(DIMENSIONS, row, strict=True)]
        design.append((f"corner-{i:02d}", [float(f) for f in factors]))
    for i, u in enumerate(latin_hypercube(seed, SAMPLES, CANDIDATES)):
        factors = [dim.at(float(x)) for dim, x in zip(DIMENSIONS, u, strict=True)]
        design.append((f"lhs-{i:02d}", factors))
    lines = [
        HEADER.format(seed=seed).rstrip("\n"),
        "schema: vfc-hil/suite/1",
        f"base: {BASE}",
        "cases:",
        "  - name: nominal  # the base itself: the plant is the controller's arm",
    ]
    for name, factors in design:
        lines.append(f"  - name: {name}")
        lines.extend(f"    # {line}" for line in _comment(factors))
        lines.append("    set:")
        for key, value in case_keys(factors, encoders).items():
            lines.append(f"      {key}: {_yaml(value)}")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None, write: Callable[[str], object] = print) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument(
        "--check", action="store_true", help="exit 1 if the file is not what would be written"
    )
    parser.add_argument("--out", type=Path, default=SUITE_FILE, help="the file to write")
    args = parser.parse_args(argv)
    text = suite_text()
    if args.check:
        current = args.out.read_text(encoding="utf-8") if args.out.is_file() else ""
        if current != text:
            write(f"{args.out}: not what tools/make_box_suite.py writes: run it")
            return 1
        return 0
    args.out.write_text(text, encoding="utf-8")
    write(f"wrote {args.out}: {text.count('- name: ')} cases")
    return 0


if __name__ == "__main__":
    sys.exit(main())
