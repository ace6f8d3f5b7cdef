"""The CiA 402 checks of a loaded configuration that span keys or sections, beyond each
key's own (vfc_hil.config.schema); its plugin runs them as the configuration is loaded.
"""

from __future__ import annotations

from collections.abc import Callable

from ...config import Config, ConfigError
from ...config.relations import order_error
from .pdo import OD_HIGH_RESOLUTION_TIME_STAMP
from .settings import settings_of


def check_cia402(cfg: Config, where: Callable[[str], str], source: str) -> None:
    """Heartbeats that a timeout waits for longer than their period, a PDO layout the cyclic
    path can use with what the chosen feedback check needs, and windows that close in order:
    the drive's, the service's, before the next SYNC."""
    c = settings_of(cfg)
    for timeout, t_ms, period, p_ms in (
        ("drives.heartbeat_timeout_ms", cfg.drives.heartbeat_timeout_ms,
         "cia402.heartbeat_period_ms", c.heartbeat_period_ms),
        ("cia402.master.drive_consumer_timeout_ms", c.master.drive_consumer_timeout_ms,
         "cia402.master.heartbeat_period_ms", c.master.heartbeat_period_ms),
    ):  # fmt: skip
        if t_ms <= p_ms:
            raise order_error(
                cfg, (timeout, f"{t_ms} ms"), "must be longer than", "must be shorter than",
                (period, f"{p_ms} ms"),
            )  # fmt: skip
    try:
        layout = c.pdo.layout
    except ValueError as exc:
        path = "cia402.pdo"
        raise ConfigError(where(path), path, str(exc)) from None
    if c.feedback == "time-stamp" and OD_HIGH_RESOLUTION_TIME_STAMP not in layout.tpdo_objects:
        stamp = f"the high-resolution time stamp 0x{OD_HIGH_RESOLUTION_TIME_STAMP:04X}"
        blamed, i, key = cfg.origins.blame(["cia402.feedback", "cia402.pdo"])
        if i == 1:
            message = f"maps no {stamp} in a TPDO, which cia402.feedback time-stamp needs"
        else:
            message = f"time-stamp needs {stamp} mapped in a TPDO (cia402.pdo.tpdo)"
        raise ConfigError(blamed, key, message)
    drive, answer = c.sync_window_periods, c.answer_window_periods
    gap = cfg.loop.min_sync_gap_periods
    if answer > gap:
        raise order_error(
            cfg, ("cia402.answer_window_periods", f"{answer:g}"), "must be at most",
            "must be at least", ("loop.min_sync_gap_periods", f"{gap:g}"),
            ": a SYNC's window must close before the next SYNC can go out",
        )  # fmt: skip
    if drive >= answer:
        raise order_error(
            cfg, ("cia402.sync_window_periods", f"{drive:g}"), "must be shorter than",
            "must be longer than", ("cia402.answer_window_periods", f"{answer:g}"),
            ": a TPDO a drive sends at the end of its window reaches the service a frame's "
            "time later",
        )  # fmt: skip
