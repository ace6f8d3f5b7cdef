"""The MIT mini-cheetah protocol as the service knows it by name (`drives.protocol: mit`, the
entry point `vfc_hil.protocols` names it): what each step of a run asks of it, in one place."""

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
from .actuator import ControllerCounts
from .checks import check_mit
from .cyclic import MitCyclic, counts_per_rev, quantise
from .dbc import mit_dbc
from .describe import MitFrames
from .describe import describe as describe_frame
from .session import MitSession
from .settings import MitConfig, settings_of

ENTER: Final = "enter motor mode"
STARTS: Final = frozenset({ENTER, "exit motor mode", "command"})


class Mit:
    name: Final = "mit"
    # The actuators send nothing unasked: a silent one is its missing replies, which
    # loop.max_missed_cycles bounds.
    heartbeat: Final = False
    hold_at_enable: Final = True
    section: Final = MitConfig
    defaults: Final = resources.files(__package__ or "").joinpath("defaults.yaml")

    def check(self, cfg: Config, where: Callable[[str], str], source: str) -> None:
        check_mit(cfg, where, source)

    def session(
        self, cfg: Config, bus: can.BusABC, interrupted: Callable[[], None],
        waiting: Callable[[str], None], lockstep: bool,
    ) -> MitSession:  # fmt: skip
        return MitSession(cfg, bus, interrupted=interrupted, waiting=waiting)

    def cyclic(
        self, cfg: Config, infos: Sequence[DriveInfo], settings: Any, hold_nm: tuple[float, float]
    ) -> MitCyclic:
        m = settings_of(cfg)
        cyclic = MitCyclic([d.node_id for d in infos], m.joint_ranges(), m.gear_ratio,
                           m.direction, m.torque_tolerance_nm)  # fmt: skip
        cyclic.hold(hold_nm)  # the replies report it from the first cycle
        return cyclic

    def loop_settings(self, cfg: Config, infos: Sequence[DriveInfo]) -> dict[str, Any]:
        return {}

    def longest_call_s(self, cfg: Config) -> float:
        """Its longest wait, state_timeout_s: each wait looks for a signal at every poll, so
        this much is room for a host short of CPU that leaves start-up unscheduled a while,
        which is no blocked call."""
        return settings_of(cfg).state_timeout_s

    def stop_seen_after_s(self, cfg: Config) -> float:
        return 0.0  # the reply to the stop's command

    def wire(self, cfg: Config) -> Wire:
        m = settings_of(cfg)
        ranges = m.joint_ranges()
        counts = ControllerCounts(ranges, m.gear_ratio, m.direction)
        return Wire(
            counts_per_rev(m.gear_ratio),
            lambda plant: counts(plant.state),
            lambda tau: quantise(tau, ranges, m.gear_ratio, m.direction),
        )

    def frame_context(self, cfg: Config) -> MitFrames:
        ranges = settings_of(cfg).joint_ranges()
        return MitFrames(dict(zip(cfg.drives.node_ids, ranges, strict=True)))

    def describe(self, ctx: FrameContext, msg: can.Message) -> dict[str, Any]:
        return describe_frame(ctx, msg)

    def cycle_starts(self, ctx: FrameContext, described: Sequence[dict[str, Any]]) -> list[int]:
        """The first frame to the first actuator once every actuator was sent enter motor mode
        (start-up's enable), and every such frame after it: its commands."""
        first = ctx.node_ids[0] if ctx.node_ids else None

        def starts(d: dict[str, Any]) -> bool:
            return bool(d["kind"] in STARTS and (first is None or d["node"] == first))

        def arms(d: dict[str, Any]) -> bool:
            return bool(d["kind"] == ENTER)

        return starts_after_arming(described, ctx.node_ids, starts_cycle=starts, arms=arms,
                                   need_armed=True)  # fmt: skip

    def dbc(self, cfg: Config) -> str:
        m = settings_of(cfg)
        ranges = dict(zip(cfg.drives.node_ids, m.joint_ranges(), strict=True))
        return mit_dbc(ranges, m.gear_ratio, m.direction)


PLUGIN: Final[registry.Plugin] = Mit()  # typed: mypy holds it to the registry's interface
