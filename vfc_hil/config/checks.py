"""The checks that span keys or sections, the arm's section, and fault injections laid over a
loaded configuration.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from typing import Any, get_type_hints

from ..control.arm import PRESETS, ArmParams
from ..control.model import Mat2
from .constraints import Check, ConfigError, non_negative, positive, unknown_key
from .convert import convert
from .injection import FaultSpec, parse_fault
from .origins import Origins
from .relations import order_error
from .schema import ArmSection, Config


def _min_eigenvalue(m: Mat2) -> float:
    a, b, _, d = m  # symmetric: checked with the gains
    return 0.5 * (a + d) - math.hypot(0.5 * (a - d), b)


def check_friction_compensation(cfg: Config) -> None:
    """What the friction compensation's settings need of the rest (docs/model.md): an initial
    estimate inside the projection's bounds, the adaptive error's weight below the controller's
    Kv (else the Lyapunov function is not one), an observer that stays stable at the period."""
    c = cfg.controller
    if c.kind == "passive" and c.friction_compensation == "adaptive":
        source, i, key = cfg.origins.blame(["controller.friction_compensation", "controller.kind"])
        if i == 1:
            message = (
                "the passive law has no tracking error, which the adaptive update of "
                "controller.friction_compensation needs: use inverse_dynamics or two_loop, or "
                "another compensation"
            )
        else:
            message = (
                "adaptive needs the tracking error of an inverse_dynamics or two_loop law for "
                "its update; the passive law has none: use observer, viscous or none"
            )
        raise ConfigError(source, key, message)
    if c.kind == "passive" and c.anti_windup:
        _passive_refuses(
            cfg, "controller.anti_windup",
            "the passive law has no integrators for controller.anti_windup to hold: use "
            "inverse_dynamics or two_loop, or anti_windup: false",
        )  # fmt: skip
    if c.velocity.estimator == "observer":
        _check_velocity_observer(cfg)
    # Only the option in use is checked: a setting of another cannot matter to this run.
    if c.friction_compensation == "adaptive":
        _check_adaptive(cfg)
    elif c.friction_compensation == "observer":
        _check_observer(cfg)


def _check_adaptive(cfg: Config) -> None:
    c = cfg.controller
    a = c.adaptive
    because = ("controller.friction_compensation",)
    for j in (0, 1):
        if a.initial_nm[j] > a.max_nm[j]:
            joint = f"N m, joint {j + 1}"
            raise order_error(
                cfg, ("controller.adaptive.initial_nm", f"{a.initial_nm[j]:g} {joint}"),
                "must be at most", "must be at least",
                ("controller.adaptive.max_nm", f"{a.max_nm[j]:g} {joint}"), because=because,
            )  # fmt: skip
    kind = c.kind  # a paper law: passive takes no adaptive compensation (above)
    weight = getattr(a, kind).integral_weight
    low = _min_eigenvalue(getattr(c, kind).kv)
    if weight >= low:
        raise order_error(
            cfg, (f"controller.adaptive.{kind}.integral_weight", f"{weight:g} 1/s"),
            "must be below", "must be above",
            (f"controller.{kind}.kv", f"smallest eigenvalue {low:g} 1/s"),
            because=(*because, "controller.kind"),
        )  # fmt: skip


def _passive_refuses(cfg: Config, key: str, message: str) -> None:
    """A setting the passive law cannot take: the error names whichever of it and
    controller.kind the user gave last."""
    source, _, named = cfg.origins.blame([key, "controller.kind"])
    raise ConfigError(source, named, message)


def _check_per_period(
    cfg: Config, key: str, values: Iterable[float], why: str, because: str
) -> None:
    """An observer's bandwidth (rad/s) times loop.period_s must be below 1."""
    period = cfg.loop.period_s
    for w in values:
        if w * period >= 1.0:
            raise order_error(
                cfg, (key, f"{w:g} rad/s"), "times", "times", ("loop.period_s", f"{period:g} s"),
                f" must be below 1: {why}", because=(because,),
            )  # fmt: skip


def _check_observer(cfg: Config) -> None:
    _check_per_period(
        cfg, "controller.observer.bandwidth_rad_s", cfg.controller.observer.bandwidth_rad_s,
        "the discrete observer oscillates or diverges beyond", "controller.friction_compensation",
    )  # fmt: skip


def _check_velocity_observer(cfg: Config) -> None:
    c = cfg.controller
    if c.kind == "passive":
        _passive_refuses(
            cfg, "controller.velocity.estimator",
            "the passive law commands no joint acceleration, which the velocity observer of "
            "controller.velocity.estimator is driven by: use inverse_dynamics or two_loop, or "
            "estimator: euler",
        )  # fmt: skip
    _check_per_period(
        cfg, "controller.velocity.bandwidth_rad_s", c.velocity.bandwidth_rad_s,
        "beyond, the observer passes the counts' quantization on as the Euler difference does, "
        "or more", "controller.velocity.estimator",
    )  # fmt: skip


def _foreign_fault(cfg: Config) -> FaultSpec | None:
    """An injected fault that names a node that is none of this arm's drives."""
    ids = cfg.drives.node_ids
    return next((s for s in cfg.simulator.inject if s.node is not None and s.node not in ids), None)


def _not_a_drive(spec: FaultSpec, ids: tuple[int, int]) -> str:
    return f"node {spec.node} of '{spec}' is not a drive (drives.node_ids: {ids[0]}, {ids[1]})"


def check_fault_nodes(cfg: Config) -> None:
    """An injected fault that names a node names one of this arm's drives."""
    spec = _foreign_fault(cfg)
    if spec is None:
        return
    ids = cfg.drives.node_ids
    source, i, key = cfg.origins.blame(["simulator.inject", "drives.node_ids"])
    if i == 1:
        message = f"({ids[0]}, {ids[1]}) leave '{spec}' of simulator.inject without its drive"
        raise ConfigError(source, key, message)
    raise ConfigError(source, key, _not_a_drive(spec, ids))


def with_injection(cfg: Config, specs: Iterable[str], source: str = "--inject") -> Config:
    """`cfg` with the fault specs `specs` (e.g. from --inject) after those of simulator.inject."""
    added: list[FaultSpec] = []
    for text in specs:
        try:
            added.append(parse_fault(text))
        except ValueError as exc:
            raise ConfigError(source, "", str(exc)) from None
    simulator = dataclasses.replace(cfg.simulator, inject=(*cfg.simulator.inject, *added))
    new = dataclasses.replace(cfg, simulator=simulator)
    spec = _foreign_fault(new)
    if spec is not None:
        raise ConfigError(source, "", _not_a_drive(spec, new.drives.node_ids))
    return new


# The keys of the plant's Stribeck friction levels, the static ones first.
_STATIC_KEYS = ("plant.friction.static_nm", "plant.friction.static_ratio")
_COULOMB_KEYS = ("plant.arm.coulomb_friction_nm", "arm.coulomb_friction_nm")


def check_plant_friction(cfg: Config) -> None:
    """Stribeck friction's static level is at least the Coulomb level it falls to."""
    fr = cfg.plant.friction
    if fr.model != "stribeck":
        return
    coulomb = cfg.plant_arm.coulomb_friction_nm
    for j, (fs, fc) in enumerate(zip(fr.static_levels(coulomb), coulomb, strict=True)):
        if fs < fc:
            keys = [*_STATIC_KEYS, *_COULOMB_KEYS, "plant.friction.model"]
            source, i, key = cfg.origins.blame(keys)
            falls = "Stribeck friction falls from the static level to the Coulomb level"
            if keys[i] in _COULOMB_KEYS:
                message = (
                    f"joint {j + 1}'s Coulomb level ({fc:g} N m, the plant's) is above its "
                    f"static level ({fs:g} N m, plant.friction.static_nm): {falls}"
                )
            else:
                key = key if keys[i] in _STATIC_KEYS else _STATIC_KEYS[0]
                message = (
                    f"joint {j + 1}'s static level ({fs:g} N m) is below its Coulomb level "
                    f"({fc:g} N m, the plant's coulomb_friction_nm): {falls}"
                )
            raise ConfigError(source, key, message)


def arm_checks(key: str) -> tuple[Check, ...]:
    """What an arm parameter must meet: friction >= 0, everything else > 0."""
    return (
        (non_negative,) if key in ("coulomb_friction_nm", "viscous_friction_nms") else (positive,)
    )


def build_plant_arm(section: dict[str, Any], where: Origins) -> dict[str, Any]:
    """`plant.arm`'s parameters, each checked and converted as in `arm`."""
    hints = get_type_hints(ArmParams)
    known = [f.name for f in dataclasses.fields(ArmParams)]
    values: dict[str, Any] = {}
    for key, value in section.items():
        path = f"plant.arm.{key}"
        if key not in known:
            message = unknown_key(key, known) + "; an arm parameter"
            raise ConfigError(where.key_at(path), path, message)
        if value is None:
            raise ConfigError(where(path), path, "missing (leave the key out: the arm's own)")
        values[key] = convert(hints[key], value, path, where, arm_checks(key))
    return values


def build_arm(section: Any, where: Origins) -> ArmSection:
    if not isinstance(section, dict):
        raise ConfigError(where("arm"), "arm", "must be a mapping")
    section = dict(section)
    name = section.pop("name", None)
    preset = section.pop("preset", None)
    if name is None:  # the arm is named after its preset unless named
        name = preset if isinstance(preset, str) else "arm"
    if not isinstance(name, str) or not name:
        raise ConfigError(where("arm.name"), "arm.name", "must be a non-empty string")
    hints = get_type_hints(ArmParams)
    known = [f.name for f in dataclasses.fields(ArmParams)]
    for key in section:
        if key not in known:
            path = f"arm.{key}"
            raise ConfigError(where.key_at(path), path, unknown_key(key, known))
    values: dict[str, Any] = {}
    if preset is not None:
        if not isinstance(preset, str) or preset not in PRESETS:
            choices = ", ".join(sorted(PRESETS))
            raise ConfigError(
                where("arm.preset"), "arm.preset", f"unknown preset {preset!r} (one of: {choices})"
            )
        values = dataclasses.asdict(PRESETS[preset])
    for key in known:
        path = f"arm.{key}"
        if key in section:
            values[key] = convert(hints[key], section[key], path, where, arm_checks(key))
        elif key not in values:
            # Missing because of the preset chosen, in the file or by --set.
            raise ConfigError(where("arm.preset"), path, "missing (no preset to take it from)")
    return ArmSection(name=name, params=ArmParams(**values))
