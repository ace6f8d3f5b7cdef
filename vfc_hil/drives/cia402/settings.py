"""The CiA 402 section of the configuration (`cia402`): its keys, their types and each
key's own constraints, as its plugin gives it to the configuration (Config.protocols);
checks.py has the checks across keys.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Literal

from ...config.constraints import (
    Range,
    below_one,
    checks,
    non_negative,
    positive,
    u16_positive,
    valid_abort_option,
    valid_node_id,
    valid_quick_stop_option,
)
from ...config.schema import Config
from .pdo import PdoLayout

Pair = tuple[float, float]
# The start-up proof of the PDO path: two SYNCs at least, so that a time stamp or an echo has a
# step to show.
MIN_PROOF_SYNCS: Final = 2


@dataclass(frozen=True)
class MasterConfig:
    """The service as a CANopen node (`cia402.master`)."""

    node_id: int = field(metadata=checks(valid_node_id))
    heartbeat_period_ms: int = field(metadata=checks(u16_positive))
    drive_consumer_timeout_ms: int = field(metadata=checks(u16_positive))
    abort_connection_option: int = field(metadata=checks(valid_abort_option))
    quick_stop_option: int = field(metadata=checks(valid_quick_stop_option))


@dataclass(frozen=True)
class PdoConfig:
    """`cia402.pdo`: which objects the service maps into which PDO at start-up."""

    rpdo: tuple[tuple[int, ...], ...]
    tpdo: tuple[tuple[int, ...], ...]

    @property
    def layout(self) -> PdoLayout:
        return PdoLayout.from_lists(self.rpdo, self.tpdo)


Cia402Feedback = Literal["window", "time-stamp", "sync-echo"]


_proof_syncs = Range(low=MIN_PROOF_SYNCS, message=f"must be at least {MIN_PROOF_SYNCS}")


@dataclass(frozen=True)
class Cia402Config:
    """CiA 402 drives in cyclic synchronous torque mode (`drives.protocol: cia402`)."""

    rated_torque_nm: Pair = field(metadata=checks(positive))
    heartbeat_period_ms: int = field(metadata=checks(u16_positive))
    sdo_timeout_s: float = field(metadata=checks(positive))
    torque_actual_tolerance_permille: int = field(metadata=checks(non_negative))
    feedback: Cia402Feedback
    pdo: PdoConfig
    sync_window_periods: float = field(metadata=checks(positive, below_one))
    answer_window_periods: float = field(metadata=checks(positive, below_one))
    reception_timestamps: bool
    time_stamp_tolerance_periods: float = field(metadata=checks(positive, below_one))
    proof_syncs: int = field(metadata=checks(_proof_syncs))
    proof_timeout_s: float = field(metadata=checks(positive))
    eds: str
    master: MasterConfig


def settings_of(cfg: Config) -> Cia402Config:
    """The `cia402` section of a loaded configuration."""
    return cfg.section("cia402", Cia402Config)
