"""Turn a validated `Config` into the objects a run needs: model, field, controller."""

from __future__ import annotations

import math

from ..control.controllers import (
    Controller,
    ControllerSetup,
    InverseDynamicsGains,
    InverseDynamicsVFC,
    PassiveVFC,
    TwoLoopGains,
    TwoLoopVFC,
)
from ..control.fields import CircleField, VelocityField
from ..control.friction import (
    AdaptiveSettings,
    GravitySettings,
    ObserverSettings,
    PositionLevelSettings,
)
from ..control.model import ArmModel
from ..control.passive import PassiveSettings
from ..control.velocity import VelocitySettings
from .field_section import contour_field_of
from .schema import Config


def build_field(cfg: Config) -> VelocityField:
    """The circle's field is a CircleField, closed-form and the paper's; every other contour's
    is a ContourField."""
    f = cfg.field
    if f.kind != "circle":
        return contour_field_of(f)
    assert f.center_m is not None
    assert f.radius_m is not None
    speed = f.speed_mps
    if f.max_accel_mps2 is not None:  # the curvature is 1/r all round: a constant speed
        speed = min(speed, math.sqrt(f.max_accel_mps2 * f.radius_m))
    return CircleField(
        center=f.center_m,
        radius=f.radius_m,
        speed=speed,
        delta=f.blend_width_m,
        clockwise=f.direction == "cw",
    )


def build_controller(
    cfg: Config,
    field: VelocityField | None = None,
    counts_per_rev: tuple[float, float] | None = None,
    position_step: tuple[float, float] = (0.0, 0.0),
) -> Controller:
    """The controller named by `controller.kind`, with its gains, limits and encoder scale.

    `counts_per_rev` is what the drives reported (0x608F; an ODrive's: its gear ratio, the
    position counting motor turns); by default the plant's config. `position_step`: the smallest
    position change they report, in those counts (CiA 402: 1; 0: finer than it matters), which
    the velocity observer's noise bound takes as the encoder's resolution.
    """
    c = cfg.controller
    comp = c.friction_compensation
    a = c.adaptive
    law = a.inverse_dynamics if c.kind == "inverse_dynamics" else a.two_loop
    adaptive = AdaptiveSettings(
        gain=law.gain,
        integral_weight=law.integral_weight,
        velocity_scale_rad_s=a.velocity_scale_rad_s,
        max_nm=a.max_nm,
        initial_nm=a.initial_nm,
    )
    model = ArmModel(cfg.arm.params)
    gravity = None
    if comp == "adaptive" and any(x > 0.0 for x in law.gravity_gain):
        bound = a.gravity_max_fraction
        gravity = GravitySettings(
            gain=law.gravity_gain,
            max_nm=(bound * abs(model.th4), bound * abs(model.th5)),
            band_m=a.gravity_band_m,
        )
    position = None
    if comp == "adaptive" and any(x > 0.0 for x in law.position_gain):
        position = PositionLevelSettings(
            bins=a.position_bins,
            gain=law.position_gain,
            max_nm=a.position_max_nm,
            band_m=a.position_band_m,
        )
    o = c.observer
    observer = ObserverSettings(bandwidth_rad_s=o.bandwidth_rad_s, delay_cycles=o.delay_cycles)
    p = c.passive
    passive = PassiveSettings(
        gamma=p.gamma,
        energy_j=p.energy_j,
        flywheel_inertia_kgm2=p.flywheel_inertia_kgm2,
        speed_scale=p.speed_scale,
    )
    cpr = counts_per_rev or cfg.plant.encoder_counts_per_rev
    setup = ControllerSetup(
        model=model,
        field=field if field is not None else build_field(cfg),
        period_s=cfg.loop.period_s,
        counts_per_rev=cpr,
        torque_limit_nm=cfg.limits.torque_nm,
        compensate_viscous=comp != "none",
        adaptive=adaptive if comp == "adaptive" else None,
        observer=observer if comp == "observer" else None,
        passive=passive if c.kind == "passive" else None,
        gravity=gravity,
        torque_step_nm=cfg.limits.torque_step_nm if c.anti_windup else None,
        position=position,
        position_step_rad=(
            position_step[0] * 2.0 * math.pi / cpr[0],
            position_step[1] * 2.0 * math.pi / cpr[1],
        ),
        velocity=(
            VelocitySettings(
                c.velocity.bandwidth_rad_s, c.velocity.delay_cycles, c.velocity.noise_rad_s
            )
            if c.velocity.estimator == "observer"
            else None
        ),
    )
    if c.kind == "passive":
        return PassiveVFC(setup)
    if c.kind == "inverse_dynamics":
        g = c.inverse_dynamics
        return InverseDynamicsVFC(setup, InverseDynamicsGains(kp=g.kp, kv=g.kv))
    t = c.two_loop
    return TwoLoopVFC(setup, TwoLoopGains(kp=t.kp, kv=t.kv, k=t.k))
