"""What the page draws that does not change during a run: the contour, the field's arrows, the
limits and the run's identity, as the JSON of `GET /api/info` (docs/view.md). Pure.

The arrows and the contour are those of the velocity-field figure (vfc_hil.control.field_grid), over
the workspace box grown to hold the contour.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import Config
from ..config.build import build_field
from ..control.field_grid import Box, contour_points, field_arrows, field_box, field_speed
from ..control.fields import VelocityField
from .feed import display_stride

INFO_SCHEMA = "vfc-hil/view-info/1"
MODE_LIVE = "live"
MODE_REPLAY = "replay"


@dataclass(frozen=True)
class Scene:
    """The facts of one run the page needs; None where nothing says them (a recording)."""

    mode: str
    source: str
    arm: str | None
    key: str | None
    controller: str | None
    protocol: str | None
    nodes: tuple[int, ...] | None
    period_s: float | None
    field: VelocityField | None
    settle_band_m: float | None
    torque_limits_nm: tuple[float, float] | None
    workspace_m: Box | None
    history_s: float
    max_points: int  # the most points the page's time plots hold at once
    # The controller's model's, from which samples' x1, x2 come: the page draws the arm with them.
    link_lengths_m: tuple[float, float] | None
    stride: int  # cycles a display point (feed.Decimator)
    display_rate_hz: float | None  # what sets a live view's stride; None in a replay


def _pairs(a: np.ndarray[Any, Any], b: np.ndarray[Any, Any]) -> list[list[float]]:
    return [[float(x), float(y)] for x, y in zip(a.tolist(), b.tolist(), strict=True)]


def arrows(fld: VelocityField, workspace: Box | None) -> list[list[float]]:
    """[x1, x2, v1, v2] at each grid point where the field is defined, m and m/s."""
    box = field_box(fld, workspace)
    if box is None:
        return []
    grid, v, _ = field_arrows(fld, box)
    out = []
    for idx in np.ndindex(grid.shape[1:]):
        v1, v2 = float(v[0][idx]), float(v[1][idx])
        if math.isfinite(v1) and math.isfinite(v2):
            out.append([float(grid[0][idx]), float(grid[1][idx]), v1, v2])
    return out


def info(scene: Scene) -> dict[str, Any]:
    """The `/api/info` object."""
    fld = scene.field
    points = contour_points(fld)
    ws = scene.workspace_m
    limits = scene.torque_limits_nm
    return {
        "schema": INFO_SCHEMA,
        "mode": scene.mode,
        "source": scene.source,
        "arm": scene.arm,
        "key": scene.key,
        "controller": scene.controller,
        "protocol": scene.protocol,
        "nodes": None if scene.nodes is None else list(scene.nodes),
        "period_s": scene.period_s,
        "contour": [] if points is None else _pairs(*points),
        "arrows": [] if fld is None else arrows(fld, ws),
        "field_speed_mps": field_speed(fld),
        "settle_band_m": scene.settle_band_m,
        "torque_limits_nm": None if limits is None else list(limits),
        "workspace_m": None if ws is None else {"x1": list(ws[0]), "x2": list(ws[1])},
        "history_s": scene.history_s,
        "max_points": scene.max_points,
        "link_lengths_m": None if scene.link_lengths_m is None else list(scene.link_lengths_m),
        "stride": scene.stride,
        "display_rate_hz": scene.display_rate_hz,
        "can_stop": scene.mode == MODE_LIVE,
    }


def live_scene(cfg: Config, key: str, endpoints: Sequence[str]) -> Scene:
    """A live view's scene: the configuration the view was given (as the service's, usually)."""
    return Scene(
        mode=MODE_LIVE,
        source=", ".join(endpoints),
        arm=cfg.arm.name,
        key=key,
        controller=cfg.controller.kind,
        protocol=cfg.drives.protocol,
        nodes=tuple(cfg.drives.node_ids),
        period_s=cfg.loop.period_s,
        field=build_field(cfg),
        settle_band_m=cfg.run.settle_band_m,
        torque_limits_nm=cfg.limits.torque_nm,
        workspace_m=cfg.limits.workspace_m,
        history_s=cfg.view.history_s,
        max_points=live_max_points(cfg),
        link_lengths_m=cfg.arm.params.link_length_m,
        stride=display_stride(cfg.loop.period_s, cfg.view.display_rate_hz),
        display_rate_hz=cfg.view.display_rate_hz,
    )


def live_max_points(cfg: Config) -> int:
    """The points of `view.history_s` at `view.display_rate_hz` (both ends included)."""
    v = cfg.view
    return math.ceil(v.history_s * v.display_rate_hz) + 1
