"""The MIT mini-cheetah checks of a loaded configuration that span keys or sections, beyond each
key's own (vfc_hil.config.schema); its plugin runs them as the configuration is loaded.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ...config import Config, ConfigError
from ...config.relations import order_error
from .settings import settings_of


def check_mit(cfg: Config, where: Callable[[str], str], source: str) -> None:
    """What MIT actuators need of the rest: ranges that make sense, a position range that holds
    the joints' whole range of motion (beyond it the position wraps, and start-up could not tell
    where the arm is), a torque range that holds the torque limits (beyond it the actuator would
    saturate silently), and a CAN timeout that the loop's own tolerated gaps never trip."""

    def blame(*keys: str) -> tuple[str, str]:
        """The key the user gave of `keys`, else the first one, by whoever chose mit."""
        source, i, key = cfg.origins.blame([*keys, "drives.protocol"])
        return source, key if i < len(keys) else keys[0]

    m = settings_of(cfg)
    try:
        ranges = m.joint_ranges()
    except ValueError as exc:
        raise ConfigError(*blame("mit.ranges", "mit.preset"), str(exc)) from None
    actuators = ("mit.ranges", "mit.preset", "mit.gear_ratio")
    for j, r in enumerate(ranges):
        g, name = m.gear_ratio[j], f"joint {j + 1}"
        lo, hi = (math.radians(a) * g for a in cfg.limits.joint_deg[j])
        lo, hi = sorted((m.direction[j] * lo, m.direction[j] * hi))
        if lo < r.p_min or hi > r.p_max:
            raise ConfigError(
                *blame(*actuators, "limits.joint_deg", "mit.direction"),
                f"{name}'s range of motion (limits.joint_deg) is [{lo:.4g}, {hi:.4g}] rad at the "
                f"actuator, beyond its position range [{r.p_min:g}, {r.p_max:g}]: the position "
                "would wrap, and start-up could not tell where the arm is",
            )
        reach = g * min(-r.t_min, r.t_max)
        if cfg.limits.torque_nm[j] > reach:
            raise ConfigError(
                *blame("limits.torque_nm", *actuators),
                f"{name}'s limit ({cfg.limits.torque_nm[j]:g} N m) is beyond what its actuator "
                f"can be sent ({reach:g} N m at the joint: torque range [{r.t_min:g}, "
                f"{r.t_max:g}] N m, gear ratio {g:g})",
            )
    if m.can_timeout_s <= cfg.loop.max_gap_s:
        raise order_error(
            cfg, ("mit.can_timeout_s", f"{m.can_timeout_s:g} s"), "must be longer than",
            "must be shorter than", ("loop.max_gap_s", f"{cfg.loop.max_gap_s:g} s"),
            ": the loop may send no command that long before it stops the run itself",
            because=("drives.protocol",),
        )  # fmt: skip
