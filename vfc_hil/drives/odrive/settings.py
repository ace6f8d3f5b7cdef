"""The ODrive CANSimple section of the configuration (`odrive`): its keys, their types and each
key's own constraints, as its plugin gives it to the configuration (Config.protocols);
checks.py has the checks across keys.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...config.constraints import Range, checks, directions, positive, u16_positive
from ...config.schema import Config

Pair = tuple[float, float]
IntPair = tuple[int, int]


# RxSdo's Endpoint_ID is a uint16; 0 (fibre's own endpoint, never a property) is "not given"
endpoint_id = Range(low=0, high=0xFFFF, message="an endpoint id is 0 (not given) .. 65535")


@dataclass(frozen=True)
class OdriveConfig:
    """The ODrive CANSimple axes (`drives.protocol: odrive`); defaults.yaml beside this module."""

    gear_ratio: Pair = field(metadata=checks(positive))
    direction: IntPair = field(metadata=checks(directions))
    watchdog_timeout_s: float = field(metadata=checks(positive))
    heartbeat_period_ms: int = field(metadata=checks(u16_positive))
    state_timeout_s: float = field(metadata=checks(positive))
    encoder_msg_rate_endpoint: int = field(metadata=checks(endpoint_id))
    sdo_write_settle_s: float = field(metadata=checks(positive))


def settings_of(cfg: Config) -> OdriveConfig:
    """The `odrive` section of a loaded configuration."""
    return cfg.section("odrive", OdriveConfig)
