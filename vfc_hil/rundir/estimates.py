"""estimates.csv: what a friction compensation estimated at each sample (fc_hat or d_hat, N m),
and the passive law's flywheel (its speed qd_f, rad/s; the augmented energy and the arm's, J).

Written by the sample log (`SampleLog(..., estimates=...)`) with samples.csv, a row for each of
its rows, flushed with them; only for a controller that estimates (`controller.friction_
compensation` adaptive or observer, with the adaptive gravity correction its dth4_hat and
dth5_hat after fc_hat, then the levels by position applied, fc_pos1 and fc_pos2; or
`controller.kind` passive). Floats are written with `repr`, as in
samples.csv.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..config import Config
from ..control.controllers import PassiveVFC
from ..control.friction import AdaptiveCoulomb, AdaptiveGravity, MomentumObserver, PositionLevels
from .layout import ESTIMATES_FILENAME

FILENAME = ESTIMATES_FILENAME
# The columns by `controller.friction_compensation`: the estimators' own names.
NAMES = {"adaptive": AdaptiveCoulomb.names, "observer": MomentumObserver.names}


def estimate_names(cfg: Config) -> tuple[str, ...]:
    """The estimate columns of a run of `cfg`; () when its controller estimates nothing. The
    adaptive gravity correction's come after the Coulomb levels', the levels by position's
    after those (as `Controller.estimate_names`); the passive law adds its
    flywheel's state after the friction compensation's (PassiveVFC)."""
    c = cfg.controller
    names: tuple[str, ...] = NAMES.get(c.friction_compensation, ())
    law = c.adaptive.inverse_dynamics if c.kind == "inverse_dynamics" else c.adaptive.two_loop
    if c.friction_compensation == "adaptive" and any(x > 0.0 for x in law.gravity_gain):
        names = names + AdaptiveGravity.names
    if c.friction_compensation == "adaptive" and any(x > 0.0 for x in law.position_gain):
        names = names + PositionLevels.names
    return (*names, *PassiveVFC.names) if c.kind == "passive" else names


def read_estimates(path: Path) -> dict[str, npt.NDArray[np.float64]] | None:
    """Columns by name, or None when there is no readable estimates file with a row."""
    try:
        with path.open(encoding="ascii") as f, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's warning of an empty table
            header = f.readline().strip().split(",")
            table = np.loadtxt(f, delimiter=",", dtype=np.float64, ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if table.shape[0] == 0 or table.shape[1] != len(header) or header[:2] != ["t", "cycle"]:
        return None
    return {name: np.ascontiguousarray(table[:, i]) for i, name in enumerate(header)}
