"""CiA 402 as the service knows it by name (`drives.protocol: cia402`, the entry point
`vfc_hil.protocols` names it): what each step of a run asks of the protocol, in one place."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from importlib import resources
from typing import Any, Final

import can

from ... import registry
from ...config import Config
from ..framedesc import FrameContext, starts_after_arming
from ..session import DriveInfo
from ..wire import Wire
from . import codec as p
from .checks import check_cia402
from .cyclic import ECHO, Cia402Cyclic, quantise
from .dbc import cia402_dbc
from .describe import Cia402Frames
from .describe import describe as describe_frame
from .master import DriveMaster
from .settings import Cia402Config, settings_of

MS_PER_S: Final = 1e3
# Start-up looks for signals between its SDO exchanges; one, retried once, takes up to two SDO
# timeouts: three is a blocked call.
SDO_TRANSFER_ATTEMPTS: Final = 3


def _enables(d: dict[str, Any]) -> bool:
    """An SDO write of "enable operation" to the controlword (0x6040 = 0x000F)."""
    v = d["values"]
    return bool(
        d["kind"] == "SDO request"
        and v.get("command") == "write"
        and v.get("index") == p.OD_CONTROLWORD
        and v.get("value") == p.CONTROLWORD[p.Command.ENABLE_OPERATION]
    )


class Cia402:
    name: Final = "cia402"
    heartbeat: Final = True
    hold_at_enable: Final = True
    section: Final = Cia402Config
    defaults: Final = resources.files(__package__ or "").joinpath("defaults.yaml")

    def check(self, cfg: Config, where: Callable[[str], str], source: str) -> None:
        check_cia402(cfg, where, source)

    def session(
        self, cfg: Config, bus: can.BusABC, interrupted: Callable[[], None],
        waiting: Callable[[str], None], lockstep: bool,
    ) -> DriveMaster:  # fmt: skip
        return DriveMaster(cfg, bus, interrupted=interrupted, waiting=waiting, lockstep=lockstep)

    def cyclic(
        self, cfg: Config, infos: Sequence[DriveInfo], settings: Any, hold_nm: tuple[float, float]
    ) -> Cia402Cyclic:
        c = settings_of(cfg)
        # The drives produce start-up's hold torque until the loop's first RPDO.
        rated = [d.rated_torque_nm for d in infos]
        hold = [p.torque_to_permille(t, r) for t, r in zip(hold_nm, rated, strict=True)]
        beat_s = c.master.heartbeat_period_ms / MS_PER_S
        return Cia402Cyclic(
            [d.node_id for d in infos], rated, c.master.node_id, beat_s,
            c.torque_actual_tolerance_permille, c.pdo.layout, c.feedback, hold_permille=hold,
        )  # fmt: skip

    def loop_settings(self, cfg: Config, infos: Sequence[DriveInfo]) -> dict[str, Any]:
        """The loop's settings of the feedback check in use (`cia402.feedback`)."""
        c = settings_of(cfg)
        if c.feedback == ECHO:
            return {}
        period = cfg.loop.period_s
        window = c.answer_window_periods * period if c.reception_timestamps else None
        return {
            "answer_window_s": window,
            "sample_time_tolerance_s": (
                c.time_stamp_tolerance_periods * period if c.feedback == "time-stamp" else None
            ),
        }

    def longest_call_s(self, cfg: Config) -> float:
        """An SDO transfer of canopen's, with its retries."""
        return SDO_TRANSFER_ATTEMPTS * settings_of(cfg).sdo_timeout_s

    def stop_seen_after_s(self, cfg: Config) -> float:
        return 0.0  # the next TPDO shows the statusword

    def wire(self, cfg: Config) -> Wire:
        rated = settings_of(cfg).rated_torque_nm
        return Wire(
            cfg.plant.encoder_counts_per_rev,
            lambda plant: plant.encoder_counts(),
            lambda tau: quantise(tau, rated),
            position_step=(1.0, 1.0),  # whole increments
        )

    def frame_context(self, cfg: Config) -> Cia402Frames:
        c = settings_of(cfg)
        rated = dict(zip(cfg.drives.node_ids, c.rated_torque_nm, strict=True))
        return Cia402Frames(rated_torque_nm=rated, pdo_layout=c.pdo.layout)

    def describe(self, ctx: FrameContext, msg: can.Message) -> dict[str, Any]:
        return describe_frame(ctx, msg)

    def cycle_starts(self, ctx: FrameContext, described: Sequence[dict[str, Any]]) -> list[int]:
        """The first SYNC once every drive was sent "enable operation" (start-up's own SYNCs,
        its proof of the PDO path, come before the enable), and every SYNC after it."""
        return starts_after_arming(
            described, ctx.node_ids, starts_cycle=lambda d: d["kind"] == "SYNC", arms=_enables,
            need_armed=False,
        )  # fmt: skip

    def dbc(self, cfg: Config) -> str:
        """The PDOs as start-up maps them, the torques in N m of the configured rated torques."""
        c = settings_of(cfg)
        return cia402_dbc(
            cfg.drives.node_ids, c.pdo.layout,
            dict(zip(cfg.drives.node_ids, c.rated_torque_nm, strict=True)),
            sync_counter=c.feedback == ECHO, drive_heartbeat_ms=c.heartbeat_period_ms,
            master_node_id=c.master.node_id, master_heartbeat_ms=c.master.heartbeat_period_ms,
        )  # fmt: skip


PLUGIN: Final[registry.Plugin] = Cia402()  # typed: mypy holds it to the registry's interface
