"""ODrive CANSimple as the service knows it by name (`drives.protocol: odrive`, the entry point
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
from .axis import controller_counts
from .checks import check_odrive
from .cyclic import OdriveCyclic, quantise
from .dbc import odrive_dbc
from .describe import describe as describe_frame
from .session import OdriveSession
from .settings import OdriveConfig, settings_of

MS_PER_S: Final = 1e3
REQUEST: Final = "Get_Encoder_Estimates request"
CLOSED_LOOP: Final = "CLOSED_LOOP_CONTROL"


class Odrive:
    name: Final = "odrive"
    heartbeat: Final = True
    hold_at_enable: Final = True
    section: Final = OdriveConfig
    defaults: Final = resources.files(__package__ or "").joinpath("defaults.yaml")

    def check(self, cfg: Config, where: Callable[[str], str], source: str) -> None:
        check_odrive(cfg, where, source)

    def session(
        self, cfg: Config, bus: can.BusABC, interrupted: Callable[[], None],
        waiting: Callable[[str], None], lockstep: bool,
    ) -> OdriveSession:  # fmt: skip
        return OdriveSession(cfg, bus, interrupted=interrupted, waiting=waiting)

    def cyclic(
        self, cfg: Config, infos: Sequence[DriveInfo], settings: Any, hold_nm: tuple[float, float]
    ) -> OdriveCyclic:
        o = settings_of(cfg)
        return OdriveCyclic([d.node_id for d in infos], o.gear_ratio, o.direction)

    def loop_settings(self, cfg: Config, infos: Sequence[DriveInfo]) -> dict[str, Any]:
        return {}

    def longest_call_s(self, cfg: Config) -> float:
        """Its longest wait, state_timeout_s: each wait looks for a signal at every poll, so
        this much is room for a host short of CPU that leaves start-up unscheduled a while,
        which is no blocked call."""
        return settings_of(cfg).state_timeout_s

    def stop_seen_after_s(self, cfg: Config) -> float:
        """An axis shows its new state only in its next heartbeat (firmware 0.6)."""
        return settings_of(cfg).heartbeat_period_ms / MS_PER_S

    def wire(self, cfg: Config) -> Wire:
        gear, direction = settings_of(cfg).gear_ratio, settings_of(cfg).direction
        return Wire(
            gear,
            lambda plant: controller_counts((plant.state[0], plant.state[1]), gear, direction),
            lambda tau: quantise(tau, gear, direction),
        )

    def frame_context(self, cfg: Config) -> None:
        return None  # its frames carry their meaning

    def describe(self, ctx: FrameContext, msg: can.Message) -> dict[str, Any]:
        return describe_frame(ctx, msg)

    def cycle_starts(self, ctx: FrameContext, described: Sequence[dict[str, Any]]) -> list[int]:
        """The first Get_Encoder_Estimates request to the first drive once every drive was sent
        CLOSED_LOOP_CONTROL, and every such request after it."""
        first = ctx.node_ids[0] if ctx.node_ids else None

        def starts(d: dict[str, Any]) -> bool:
            return bool(d["kind"] == REQUEST and (first is None or d["node"] == first))

        def arms(d: dict[str, Any]) -> bool:
            return bool(
                d["kind"] == "Set_Axis_State" and d["values"].get("axis_state") == CLOSED_LOOP
            )

        return starts_after_arming(described, ctx.node_ids, starts_cycle=starts, arms=arms,
                                   need_armed=True)  # fmt: skip

    def dbc(self, cfg: Config) -> str:
        o = settings_of(cfg)
        return odrive_dbc(cfg.drives.node_ids, o.heartbeat_period_ms, o.gear_ratio, o.direction)


PLUGIN: Final[registry.Plugin] = Odrive()  # typed: mypy holds it to the registry's interface
