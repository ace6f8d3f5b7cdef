"""The CiA 402 checks of a loaded configuration that span keys or sections, beyond each
key's own (vfc_hil.config.schema); its plugin runs them as the configuration is loaded.
"""

from __future__ import annotations

from collections.abc import Callable

from ...config import Config, ConfigError
from .pdo import OD_HIGH_RESOLUTION_TIME_STAMP
from .settings import settings_of


def check_cia402(cfg: Config, where: Callable[[str], str], source: str) -> None:
    """Heartbeats that a timeout waits for longer than their period, a PDO layout the cyclic
    path can use with what the chosen feedback check needs, and windows that close in order:
    the drive's, the service's, before the next SYNC."""

    def blame(key: str, other: str) -> str:
        return where(key) if where(key) != source else where(other)

    c = settings_of(cfg)
    for timeout, t_ms, period, p_ms in (
        ("drives.heartbeat_timeout_ms", cfg.drives.heartbeat_timeout_ms,
         "cia402.heartbeat_period_ms", c.heartbeat_period_ms),
        ("cia402.master.drive_consumer_timeout_ms", c.master.drive_consumer_timeout_ms,
         "cia402.master.heartbeat_period_ms", c.master.heartbeat_period_ms),
    ):  # fmt: skip
        if t_ms <= p_ms:
            raise ConfigError(
                blame(timeout, period),
                timeout,
                f"({t_ms} ms) must be longer than {period} ({p_ms} ms)",
            )
    try:
        layout = c.pdo.layout
    except ValueError as exc:
        path = "cia402.pdo"
        raise ConfigError(where(path), path, str(exc)) from None
    if c.feedback == "time-stamp" and OD_HIGH_RESOLUTION_TIME_STAMP not in layout.tpdo_objects:
        raise ConfigError(
            blame("cia402.feedback", "cia402.pdo"),
            "cia402.feedback",
            f"time-stamp needs the high-resolution time stamp "
            f"0x{OD_HIGH_RESOLUTION_TIME_STAMP:04X} mapped in a TPDO (cia402.pdo.tpdo)",
        )
    drive, answer = c.sync_window_periods, c.answer_window_periods
    gap = cfg.loop.min_sync_gap_periods
    if answer > gap:
        raise ConfigError(
            blame("cia402.answer_window_periods", "loop.min_sync_gap_periods"),
            "cia402.answer_window_periods",
            f"({answer:g}) must be at most loop.min_sync_gap_periods ({gap:g}): a SYNC's window "
            "must close before the next SYNC can go out",
        )
    if drive >= answer:
        raise ConfigError(
            blame("cia402.sync_window_periods", "cia402.answer_window_periods"),
            "cia402.sync_window_periods",
            f"({drive:g}) must be shorter than cia402.answer_window_periods ({answer:g}): a TPDO "
            "a drive sends at the end of its window reaches the service a frame's time later",
        )
