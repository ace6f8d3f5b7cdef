"""The configuration's schema: one frozen dataclass a section, their fields' constraints
attached as metadata (vfc_hil.config.constraints), and `Config`, which holds them all; each
drive protocol's section is its plugin's (vfc_hil.registry), held by name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Final, Literal, NewType, TypeVar, get_args

from ..control.arm import ArmParams
from ..control.model import Mat2
from ..rosnames import namespace_problem, node_name_problem, topic_problem
from .constraints import (
    Range,
    below_one,
    checks,
    different,
    known_protocol,
    non_negative,
    positive,
    positive_definite,
    u16,
    u16_positive,
    valid_node_id,
    valid_priority,
)
from .injection import FaultSpec
from .origins import Origins, Place

S = TypeVar("S")
Pair = tuple[float, float]
IntPair = tuple[int, int]
# A gain: written as a diagonal pair or a full 2x2 list, held row-major.
GainMatrix = NewType("GainMatrix", Mat2)


# --- the schema ---------------------------------------------------------------------------
FieldKind = Literal["circle", "ellipse", "superellipse", "spline"]
_exponent = Range(
    low=2, open_low=True, message="must be > 2 (a rounded rectangle with smooth corners)"
)


@dataclass(frozen=True)
class FieldConfig:
    """The contour and its field; the keys of the other kinds of contour are None (the field
    section's loading, vfc_hil.config.field_section, checks each key given by its metadata)."""

    kind: FieldKind
    center_m: Pair | None  # circle, ellipse, superellipse
    radius_m: float | None = field(metadata=checks(positive))  # circle
    semi_axes_m: Pair | None = field(metadata=checks(positive))  # ellipse, superellipse
    rotation_deg: float | None  # ellipse, superellipse
    exponent: float | None = field(metadata=checks(_exponent))  # superellipse
    waypoints_m: tuple[Pair, ...] | None  # spline: the points, also when read from a file
    waypoints_file: str | None  # spline: the file they were read from, as given
    speed_mps: float = field(metadata=checks(positive))
    blend_width_m: float = field(metadata=checks(positive))
    direction: Literal["ccw", "cw"]
    max_accel_mps2: float | None = field(metadata=checks(positive))


@dataclass(frozen=True)
class InverseDynamicsGainsConfig:
    kp: GainMatrix = field(metadata=checks(positive_definite))
    kv: GainMatrix = field(metadata=checks(positive_definite))


@dataclass(frozen=True)
class TwoLoopGainsConfig:
    kp: GainMatrix = field(metadata=checks(positive_definite))
    kv: GainMatrix = field(metadata=checks(positive_definite))
    k: GainMatrix = field(metadata=checks(positive_definite))


ControllerKind = Literal["inverse_dynamics", "two_loop", "passive"]
CONTROLLER_KINDS: tuple[str, ...] = get_args(ControllerKind)
FrictionCompensation = Literal["viscous", "none", "adaptive", "observer"]
VelocityEstimator = Literal["euler", "observer"]


@dataclass(frozen=True)
class AdaptiveLawConfig:
    """The adaptive update's gains for one controller (their units differ with its error)."""

    gain: Pair = field(metadata=checks(positive))
    integral_weight: float = field(metadata=checks(non_negative))
    gravity_gain: Pair = field(metadata=checks(non_negative))
    position_gain: Pair = field(metadata=checks(non_negative))


@dataclass(frozen=True)
class AdaptiveConfig:
    velocity_scale_rad_s: Pair = field(metadata=checks(positive))
    max_nm: Pair = field(metadata=checks(positive))
    initial_nm: Pair = field(metadata=checks(non_negative))
    gravity_max_fraction: float = field(metadata=checks(positive))
    gravity_band_m: float = field(metadata=checks(positive))
    position_bins: int = field(metadata=checks(positive))
    position_max_nm: Pair = field(metadata=checks(positive))
    position_band_m: float = field(metadata=checks(positive))
    inverse_dynamics: AdaptiveLawConfig
    two_loop: AdaptiveLawConfig


@dataclass(frozen=True)
class ObserverConfig:
    bandwidth_rad_s: Pair = field(metadata=checks(positive))
    delay_cycles: int = field(metadata=checks(non_negative))


@dataclass(frozen=True)
class VelocityConfig:
    """How the law gets the joint velocity from the counts (docs/model.md, The velocity)."""

    estimator: VelocityEstimator
    bandwidth_rad_s: Pair = field(metadata=checks(positive))
    delay_cycles: int = field(metadata=checks(non_negative))
    noise_rad_s: float = field(metadata=checks(non_negative))


_unit_interval = Range(low=0, high=1, open_low=True, message="must be in (0, 1]")


@dataclass(frozen=True)
class PassiveConfig:
    """Passive velocity field control (Li & Horowitz; docs/model.md)."""

    gamma: float = field(metadata=checks(positive))
    energy_j: float = field(metadata=checks(positive))
    flywheel_inertia_kgm2: float = field(metadata=checks(positive))
    speed_scale: float = field(metadata=checks(_unit_interval))


@dataclass(frozen=True)
class ControllerConfig:
    kind: ControllerKind
    friction_compensation: FrictionCompensation
    anti_windup: bool
    velocity: VelocityConfig
    inverse_dynamics: InverseDynamicsGainsConfig
    two_loop: TwoLoopGainsConfig
    adaptive: AdaptiveConfig
    observer: ObserverConfig
    passive: PassiveConfig


Clock = Literal["realtime", "lockstep"]
_spin_margin = Range(low=1, message="must be >= 1 (the spin covers the wake-ups it measured)")


@dataclass(frozen=True)
class LoopConfig:
    period_s: float = field(metadata=checks(positive))
    clock: Clock
    feedback_timeout_s: float = field(metadata=checks(positive))
    lockstep_timeout_s: float = field(metadata=checks(positive))
    stop_wait_s: float = field(metadata=checks(positive))
    max_missed_cycles: int = field(metadata=checks(non_negative))
    max_malformed_cycles: int = field(metadata=checks(non_negative))
    spin_s: float = field(metadata=checks(non_negative))
    spin_adaptive: bool
    spin_min_s: float = field(metadata=checks(non_negative))
    spin_quantile: float = field(metadata=checks(positive, below_one))
    spin_margin: float = field(metadata=checks(_spin_margin))
    spin_window_cycles: int = field(metadata=checks(positive))
    spin_narrow_s: float = field(metadata=checks(positive))
    sync_send_tolerance_s: float = field(metadata=checks(positive))
    min_sync_gap_periods: float = field(metadata=checks(below_one))
    send_timeout_s: float = field(metadata=checks(positive))
    max_gap_s: float = field(metadata=checks(positive))
    stall_timeout_s: float = field(metadata=checks(positive))
    max_error_frame_cycles: int = field(metadata=checks(non_negative))
    realtime_priority: int = field(metadata=checks(valid_priority))
    cpu_affinity: tuple[int, ...] = field(metadata=checks(non_negative))
    lock_memory: bool
    gc: Literal["default", "freeze", "disable"]
    status_interval_s: float = field(metadata=checks(positive))
    miss_window_s: float = field(metadata=checks(positive))
    max_miss_fraction: float = field(metadata=checks(positive, below_one))


@dataclass(frozen=True)
class DrivesConfig:
    """What every protocol's drives have; each protocol's own keys are in its section."""

    protocol: str = field(metadata=checks(known_protocol))
    node_ids: IntPair = field(metadata=checks(valid_node_id, different))
    heartbeat_timeout_ms: int = field(metadata=checks(u16_positive))
    boot_timeout_s: float = field(metadata=checks(positive))


_int32 = Range(low=-(2**31), high=2**31 - 1, message="must fit an INTEGER32 (encoder increments)")
INT16_MAX: Final = 2**15 - 1  # CiA 301's INTEGER16, a target torque's type
_permille_limits = Range(
    low=1,
    high=INT16_MAX,
    message=f"must be 1..{INT16_MAX} (per mille of the rated torque, INTEGER16)",
)


SimPdoMapping = Literal["ours", "third-party", "static"]
SIM_MAX_MAPPING_ENTRIES = 8  # sub-indices 1..8 of the simulated drive's 0x16xx/0x1Axx (its EDS)


_mapping_entries = Range(
    low=1,
    high=SIM_MAX_MAPPING_ENTRIES,
    message=f"must be 1..{SIM_MAX_MAPPING_ENTRIES} (the EDS's mapping entries)",
)


@dataclass(frozen=True)
class SimCia402Drive:
    """What kind of CiA 402 drive the simulated one is (defaults.yaml, simulator.cia402_drive):
    ours, or one as a third party ships it, to test the service's start-up against."""

    mapping: SimPdoMapping
    sync_echo: bool
    time_stamp: bool
    max_mapped_objects: int = field(metadata=checks(_mapping_entries))


@dataclass(frozen=True)
class SimulatorConfig:
    embedded: bool
    brakes: tuple[bool, bool]
    inject: tuple[FaultSpec, ...]  # written as FAULT[:NODE]@SECONDS strings
    tpdo_delay_s: float = field(metadata=checks(positive))
    encoder_glitch_counts: int = field(metadata=checks(_int32))
    sync_timeout_ms: int = field(metadata=checks(positive))
    fault_torque_permille: IntPair = field(metadata=checks(_permille_limits))
    sync_window_periods: float = field(metadata=checks(non_negative))
    cia402_drive: SimCia402Drive
    odrive_encoder_msg_rate_ms: int = field(metadata=checks(non_negative))
    odrive_encoder_msg_rate_endpoint: int = field(metadata=checks(u16))


def _loopback_endpoints(v: tuple[str, ...]) -> str | None:
    from ..loopback import check_endpoint

    for ep in v:
        problem = check_endpoint(ep)
        if problem:
            return problem
    return None


MAX_ROS_DOMAIN_ID = 232  # the largest ROS_DOMAIN_ID ROS 2 documents (its DDS port mapping's)


def _ros_domain(v: int) -> str | None:
    return None if 0 <= v <= MAX_ROS_DOMAIN_ID else f"must be 0..{MAX_ROS_DOMAIN_ID}"


@dataclass(frozen=True)
class Ros2Config:
    """`zenoh.ros2`: the live ROS 2 topics, as rmw_zenoh carries them (docs/ros2.md)."""

    enabled: bool
    domain_id: int = field(metadata=checks(_ros_domain))
    namespace: str = field(metadata=checks(namespace_problem))
    node_name: str = field(metadata=checks(node_name_problem))
    joint_states_topic: str = field(metadata=checks(topic_problem))
    diagnostics_topic: str = field(metadata=checks(topic_problem))
    type_hash: bool  # false: rmw_zenoh on Humble's key expressions, whose types have no hash


@dataclass(frozen=True)
class ZenohConfig:
    enabled: bool
    mode: Literal["peer", "client"]  # client: of the router at `connect`, listening nowhere
    listen: tuple[str, ...] = field(metadata=checks(_loopback_endpoints))
    connect: tuple[str, ...] = field(metadata=checks(_loopback_endpoints))
    key_prefix: str
    batch_cycles: int = field(metadata=checks(positive))
    queue_batches: int = field(metadata=checks(positive))
    status_interval_s: float = field(metadata=checks(positive))
    shared_memory: bool
    ros2: Ros2Config


def _loopback_host(v: str) -> str | None:
    from ..loopback import is_loopback_host

    if is_loopback_host(v):
        return None
    return (
        f"{v!r} is not a loopback address (127.0.0.1, ::1, localhost): the page has no login "
        "and its button stops the arm; `vfc-hil view --host` serves another address on purpose"
    )


_port = Range(low=0, high=65535, message="must be 0 (any free port) .. 65535")


@dataclass(frozen=True)
class ViewConfig:
    """`vfc-hil view` (docs/view.md); none of it touches the run or its recording."""

    host: str = field(metadata=checks(_loopback_host))
    port: int = field(metadata=checks(_port))
    display_rate_hz: float = field(metadata=checks(positive))
    push_interval_s: float = field(metadata=checks(positive))
    history_s: float = field(metadata=checks(positive))
    replay_max_points: int = field(metadata=checks(positive))
    client_queue: int = field(metadata=checks(positive))


@dataclass(frozen=True)
class FoxgloveConfig:
    """`vfc-hil view --foxglove` (docs/foxglove.md)."""

    port: int = field(metadata=checks(_port))


_static_levels = Range(low=0, message="must be >= 0, or null")
_at_least_one = Range(low=1, message="must be >= 1 (static friction is at least the Coulomb level)")
_fraction = Range(low=0, high=1, message="must be in [0, 1] (the dry friction stays >= 0)")


@dataclass(frozen=True)
class FrictionSection:
    """The shape of the simulated arm's dry friction (docs/model.md, The simulated arm)."""

    model: Literal["coulomb", "stribeck"]
    static_nm: tuple[float | None, float | None] = field(metadata=checks(_static_levels))
    static_ratio: float = field(metadata=checks(_at_least_one))
    stribeck_velocity_rad_s: Pair = field(metadata=checks(positive))
    ripple_fraction: float = field(metadata=checks(_fraction))
    ripple_cycles_per_rev: IntPair = field(metadata=checks(positive))
    ripple_phase_deg: Pair

    def static_levels(self, coulomb_nm: Pair) -> Pair:
        """Fs per joint: the one given, else `static_ratio` times the Coulomb level."""
        a, b = self.static_nm
        return (
            self.static_ratio * coulomb_nm[0] if a is None else a,
            self.static_ratio * coulomb_nm[1] if b is None else b,
        )


@dataclass(frozen=True)
class PlantSection:
    coulomb_friction: bool
    friction: FrictionSection
    encoder_counts_per_rev: IntPair = field(metadata=checks(positive))
    initial_q_deg: Pair
    substeps: int = field(metadata=checks(positive))
    actuation_delay_cycles: int = field(metadata=checks(non_negative))
    # Arm parameters of the simulated arm where it differs from the controller's `arm`: the
    # names of `arm`'s parameters, checked as those are (`build_plant_arm`).
    arm: dict[str, Any]


def _ranges(v: tuple[Pair, Pair]) -> str | None:
    for low, high in v:
        if not low < high:
            return f"each range is [min, max] with min < max, got [{low:g}, {high:g}]"
    return None


@dataclass(frozen=True)
class LimitsConfig:
    torque_nm: Pair = field(metadata=checks(positive))
    saturated_s: float = field(metadata=checks(non_negative))
    joint_deg: tuple[Pair, Pair] = field(metadata=checks(_ranges))
    joint_speed_rad_s: Pair = field(metadata=checks(positive))
    workspace_m: tuple[Pair, Pair] = field(metadata=checks(_ranges))
    min_abs_sin_q2: float = field(metadata=checks(below_one))
    torque_step_nm: Pair = field(metadata=checks(positive))
    joint_accel_rad_s2: Pair = field(metadata=checks(non_negative))


@dataclass(frozen=True)
class StopConfig:
    """How a run ends where the feedback is still trusted (vfc_hil.runtime.stopping)."""

    controlled: bool
    damping_nms: Pair = field(metadata=checks(positive))
    stiffness_nm_rad: Pair = field(metadata=checks(positive))
    rest_speed_rad_s: float = field(metadata=checks(positive))
    rest_hold_s: float = field(metadata=checks(positive))
    rest_within_s: float = field(metadata=checks(positive))
    rest_q_deg: Pair
    lower_tip_speed_mps: float = field(metadata=checks(positive))
    lower_joint_speed_rad_s: float = field(metadata=checks(positive))
    arrive_tolerance_deg: float = field(metadata=checks(positive))
    settle_within_s: float = field(metadata=checks(positive))
    max_s: float = field(metadata=checks(positive))


@dataclass(frozen=True)
class RunConfig:
    duration_s: float = field(metadata=checks(positive))
    steady_state_from_s: float = field(metadata=checks(non_negative))
    settle_band_m: float = field(metadata=checks(positive))
    timing_warning_fraction: float = field(metadata=checks(non_negative))
    timing_warning_p99_periods: float = field(metadata=checks(positive))
    log_chunk_rows: int = field(metadata=checks(positive))
    out_dir: str


@dataclass(frozen=True)
class ArmSection:
    name: str
    params: ArmParams


@dataclass(frozen=True)
class Config:
    arm: ArmSection
    field: FieldConfig
    controller: ControllerConfig
    loop: LoopConfig
    plant: PlantSection
    limits: LimitsConfig
    stop: StopConfig
    run: RunConfig
    bus: dict[str, Any]
    drives: DrivesConfig
    # Each installed protocol's own section by its name, as its plugin types it (the top-level
    # key named as the protocol): a third party's protocol brings its keys so (vfc_hil.registry).
    protocols: Mapping[str, Any]
    simulator: SimulatorConfig
    zenoh: ZenohConfig
    view: ViewConfig
    foxglove: FoxgloveConfig
    source: str = dataclasses.field(default="defaults", compare=False)
    # The keys given by --set (or an option that stands for one), in order, with their label.
    overrides: tuple[tuple[str, str], ...] = dataclasses.field(default=(), compare=False)
    # Where the file has each of its keys, for the errors about them.
    marks: Mapping[str, Place] = dataclasses.field(default_factory=dict, compare=False)

    def section(self, name: str, kind: type[S]) -> S:
        """Protocol `name`'s section, of the type its package gives it."""
        found = self.protocols.get(name)
        if not isinstance(found, kind):
            raise LookupError(f"the configuration has no {name!r} section of {kind.__name__}")
        return found

    @property
    def plant_arm(self) -> ArmParams:
        """The simulated arm: the controller's `arm` with `plant.arm` laid over it."""
        return dataclasses.replace(self.arm.params, **self.plant.arm)

    @property
    def cycles(self) -> int:
        """Number of control cycles in a run of `run.duration_s`."""
        return round(self.run.duration_s / self.loop.period_s)

    @property
    def origins(self) -> Origins:
        """Who gave each key, and where the file has it."""
        return Origins(self.source, self.overrides, self.marks)

    def blame(self, keys: Iterable[str]) -> tuple[str, str]:
        """(source, key) to name in an error about what `keys` hold together: the key the last
        override touched (`--set field.radius_m=...`), else the first the file gives (at its
        place), else keys[0]."""
        source, _, key = self.origins.blame(list(keys))
        return source, key

    def to_dict(self) -> dict[str, Any]:
        """Plain data, as written beside a run so that it can be repeated."""
        data = _plain(dataclasses.asdict(self))
        assert isinstance(data, dict)
        arm = data.pop("arm")
        for kept_apart in ("source", "overrides", "marks"):
            data.pop(kept_apart)
        data = with_protocol_sections(data, data.pop("protocols"))
        for gains in (data["controller"]["inverse_dynamics"], data["controller"]["two_loop"]):
            for key, (a, b, c, d) in gains.items():
                gains[key] = [[a, b], [c, d]]
        data["simulator"]["inject"] = [str(spec) for spec in self.simulator.inject]
        # A run directory stands alone: the spline's points, not the file they came from.
        data["field"]["waypoints_file"] = None
        return {"arm": {"name": arm["name"], "preset": None, **arm["params"]}, **data}


def with_protocol_sections(data: Mapping[str, Any], sections: Mapping[str, Any]) -> dict[str, Any]:
    """`data` with each protocol's section at the top level after `drives`, where a file gives
    them."""
    items = list(data.items())
    at = list(data).index("drives") + 1
    return dict([*items[:at], *sections.items(), *items[at:]])


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    return v
