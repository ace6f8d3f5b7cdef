"""The ODrive CANSimple checks of a loaded configuration that span keys or sections, beyond each
key's own (vfc_hil.config.schema); its plugin runs them as the configuration is loaded.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

from ...config import Config, ConfigError
from ...config.relations import order_error
from .codec import BROADCAST_NODE_ID
from .settings import settings_of

MAX_NODE_ID: Final = BROADCAST_NODE_ID - 1  # 0x3F addresses the drives without one


def check_odrive(cfg: Config, where: Callable[[str], str], source: str) -> None:
    """What ODrive axes need of the rest: CANSimple node ids, a heartbeat timeout beyond their
    heartbeat period, and a watchdog that the loop's own tolerated gaps never trip."""
    ids = cfg.drives.node_ids
    if max(ids) > MAX_NODE_ID:
        source, _ = cfg.blame(["drives.node_ids", "drives.protocol"])
        raise ConfigError(
            source,
            "drives.node_ids",
            f"an ODrive CANSimple node id is 0..{MAX_NODE_ID} (0x3F is the unaddressed "
            f"drives'), got {ids[0]}, {ids[1]}",
        )
    timeout_ms = cfg.drives.heartbeat_timeout_ms
    period_ms = settings_of(cfg).heartbeat_period_ms
    if timeout_ms <= period_ms:
        raise order_error(
            cfg, ("drives.heartbeat_timeout_ms", f"{timeout_ms} ms"), "must be longer than",
            "must be shorter than", ("odrive.heartbeat_period_ms", f"{period_ms} ms"),
            because=("drives.protocol",),
        )  # fmt: skip
    watchdog = settings_of(cfg).watchdog_timeout_s
    if watchdog <= cfg.loop.max_gap_s:
        raise order_error(
            cfg, ("odrive.watchdog_timeout_s", f"{watchdog:g} s"), "must be longer than",
            "must be shorter than", ("loop.max_gap_s", f"{cfg.loop.max_gap_s:g} s"),
            ": the loop may send no torque that long before it stops the run itself",
            because=("drives.protocol",),
        )  # fmt: skip
