"""The checks before motion: the geometry (exact values), the refusals and their boundaries, the
command line (exit 2, the line, nothing created, no bus opened), and the posture the drives
report, checked before any of them is enabled."""

from __future__ import annotations

import dataclasses
import json
import math
import uuid
from pathlib import Path
from typing import Any

import can
import pytest

import firmware_sim.node
from tests.conftest import CONFIGS
from vfc_hil.cli.main import main
from vfc_hil.config import ConfigError, load_config
from vfc_hil.control.fields import CircleField, ContourExtent
from vfc_hil.control.reach import elbow_cos, elbow_range, margin_annulus, radius_at, reach, sin_deg
from vfc_hil.drives.cia402 import codec as p
from vfc_hil.drives.cia402.settings import settings_of as cia402_settings
from vfc_hil.runtime.precheck import Refusal, check_before_motion, check_task

L = 0.45  # the CICESE arm's links
ARM = str(CONFIGS / "arm.yaml")
D = math.hypot(0.318, 0.318)  # the paper's circle centre from the shoulder
NEAR, FAR = D - 0.2, D + 0.2  # its nearest and farthest points
WIDE_BOX = "limits.workspace_m=[[-1, 1], [-1, 1]]"


# --- the geometry ---------------------------------------------------------------------------
def test_sin_deg_is_exactly_zero_at_the_singularity() -> None:
    assert [sin_deg(a) for a in (0.0, 180.0, -180.0, 540.0, -0.0)] == [0.0] * 5
    assert math.sin(math.radians(180.0)) != 0.0  # why sin_deg exists
    assert sin_deg(90.0) == 1.0
    assert sin_deg(-90.0) == -1.0
    assert sin_deg(6.0) == math.sin(math.radians(6.0))


def test_reach_and_the_singularity_margin_are_annuli() -> None:
    assert reach(L, L) == (0.0, 0.9)
    assert reach(0.5, 0.25) == (0.25, 0.75)
    # |sin q2| >= 0.6 is |cos q2| <= 0.8: r^2 = 0.405 (1 -/+ 0.8)
    inner, outer = margin_annulus(L, L, 0.6)
    assert inner == pytest.approx(math.sqrt(0.081), rel=1e-14)
    assert outer == pytest.approx(math.sqrt(0.729), rel=1e-14)
    assert margin_annulus(L, L, 0.0) == (0.0, 0.9)  # no margin: the reach itself
    assert radius_at(L, L, 0.0) == pytest.approx(0.6363961030678927, rel=1e-15)  # q2 = 90 deg
    assert elbow_cos(L, L, 0.9) == 1.0
    assert elbow_cos(L, L, 0.0) == -1.0
    assert elbow_cos(L, L, 1.5) == 1.0  # clamped: beyond the reach


def test_the_elbow_range_of_the_paper_circle_on_each_side_and_turn() -> None:
    stretched, folded = 87.57503293346515, 147.7818805940688  # at FAR and at NEAR
    assert elbow_range(L, L, NEAR, FAR, 90.0) == pytest.approx((stretched, folded), abs=1e-12)
    assert elbow_range(L, L, NEAR, FAR, -90.0) == pytest.approx((-folded, -stretched), abs=1e-12)
    turned = elbow_range(L, L, NEAR, FAR, 270.0)  # -90 one turn on: the negative side
    assert turned == pytest.approx((360 - folded, 360 - stretched), abs=1e-12)
    assert elbow_range(L, L, NEAR, FAR, 450.0) == pytest.approx(
        (360 + stretched, 360 + folded), abs=1e-12
    )


@pytest.mark.parametrize(
    ("center", "radius", "near_far", "box", "round_it"),
    [
        ((0.318, 0.318), 0.2, (NEAR, FAR), (0.118, 0.518, 0.118, 0.518), False),
        ((0.1, 0.0), 0.3, (0.2, 0.4), (-0.2, 0.4, -0.3, 0.3), True),  # round the shoulder
        ((0.3, 0.4), 0.5, (0.0, 1.0), (-0.2, 0.8, -0.1, 0.9), False),  # through it
    ],
)
def test_circle_extent_is_exact(
    center: tuple[float, float],
    radius: float,
    near_far: tuple[float, float],
    box: tuple[float, float, float, float],
    round_it: bool,
) -> None:
    got: ContourExtent = CircleField(center, radius, 0.1, 0.02).extent()
    assert got.encloses_origin is round_it
    assert (got.nearest_m, got.farthest_m) == pytest.approx(near_far, abs=1e-15)
    assert (*got.box_m[0], *got.box_m[1]) == pytest.approx(box, abs=1e-15)


# --- what is refused, and where the boundary is ---------------------------------------------
def refusal(*overrides: str, q: tuple[float, float] | None = None) -> Refusal | None:
    cfg = load_config(ARM, list(overrides))
    return check_task(cfg, cfg.plant.initial_q_deg if q is None else q)


@pytest.mark.parametrize("name", ["arm.yaml", "arm-socketcan.yaml", "ideal.yaml", "pelican.yaml"])
def test_the_shipped_tasks_pass(name: str) -> None:
    check_before_motion(load_config(CONFIGS / name))
    check_before_motion(load_config(CONFIGS / name, ["controller.kind=two_loop"]))


def test_the_defaults_pass() -> None:
    check_before_motion(load_config(None))


def test_a_circle_just_inside_the_margin_passes_and_just_outside_fails() -> None:
    outer = margin_annulus(L, L, 0.1)[1]
    centre = "field.center_m=[0.5, 0.3]"  # off the shoulder's side: not round it
    d = math.hypot(0.5, 0.3)
    assert refusal(centre, WIDE_BOX, f"field.radius_m={outer - d - 1e-9!r}") is None
    got = refusal(centre, WIDE_BOX, f"field.radius_m={outer - d + 1e-9!r}")
    assert got is not None
    assert got.keys == ("field", "limits.min_abs_sin_q2", "arm")
    # r^2 = 0.405 (1 + sqrt(0.99)): 0.8988714658 m, shown to the digit that tells them apart
    assert got.message == (
        "the circle (centre 0.5, 0.3 m, radius 0.315776 m) lies 0.2673 to 0.898871467 m from the "
        "shoulder; off the singularity (|sin q2| >= 0.1, limits.min_abs_sin_q2) the arm reaches "
        "0.04506 to 0.898871466 m"
    )


def test_without_a_margin_the_edge_of_the_reach_is_still_refused() -> None:
    """limits.min_abs_sin_q2 = 0: the loop checks nothing, and the reach's edge is singular."""
    centre, d = "field.center_m=[0.5, 0.3]", math.hypot(0.5, 0.3)
    no_margin = "limits.min_abs_sin_q2=0"
    assert refusal(centre, WIDE_BOX, no_margin, f"field.radius_m={0.9 - d - 1e-9!r}") is None
    edge = refusal(centre, WIDE_BOX, no_margin, f"field.radius_m={0.9 - d!r}")
    assert edge is not None
    assert "off the singularity (|sin q2| >= 0," in edge.message
    beyond = refusal(centre, WIDE_BOX, no_margin, f"field.radius_m={0.9 - d + 1e-9!r}")
    assert beyond == Refusal(
        ("field", "arm"),
        f"the circle (centre 0.5, 0.3 m, radius {0.9 - d + 1e-9:g} m) reaches 0.900000001 m "
        "from the shoulder; the arm reaches 0.9 m (arm.link_length_m 0.45 + 0.45)",
    )


def test_a_circle_nearer_the_shoulder_than_the_arm_reaches() -> None:
    got = refusal(
        "arm.link_length_m=[0.5, 0.3]", "field.center_m=[0.1, 0.1]", "field.radius_m=0.05",
        "plant.initial_q_deg=[45, 120]", WIDE_BOX,
    )  # fmt: skip
    assert got == Refusal(
        ("field", "arm"),
        "the circle (centre 0.1, 0.1 m, radius 0.05 m) comes within 0.09142 m of the shoulder; "
        "the arm reaches no nearer than 0.2 m (arm.link_length_m 0.5 - 0.3)",
    )


def test_a_circle_round_the_shoulder_would_wind_joint_1() -> None:
    got = refusal("field.center_m=[0, 0.1]", "field.radius_m=0.3", WIDE_BOX)
    assert got == Refusal(
        ("field", "limits.joint_deg"),
        "the circle (centre 0, 0.1 m, radius 0.3 m) goes round the shoulder: joint 1 would turn "
        "a full revolution every lap; limits.joint_deg allows it -170 to 170 deg",
    )


def test_the_elbow_limit_along_the_circle_is_sharp() -> None:
    folded = elbow_range(L, L, NEAR, FAR, 90.0)[1]
    assert refusal(f"limits.joint_deg=[[-170, 170], [-170, {folded + 1e-9!r}]]") is None
    got = refusal(f"limits.joint_deg=[[-170, 170], [-170, {folded - 1e-9!r}]]")
    assert got is not None
    assert got.keys == ("field", "limits.joint_deg", "plant.initial_q_deg", "arm")
    assert got.message.startswith(
        "on the circle (centre 0.318, 0.318 m, radius 0.2 m) the elbow goes through q2 = 87.58 "
        "to 147.781880594 deg; limits.joint_deg allows joint 2 -170 to 147.78188059"
    )
    # The same start tip, elbow the other way: the circle takes q2 through -147.8..-87.6 deg.
    limit = "limits.joint_deg=[[-170, 170], [-120, 170]]"
    assert refusal(limit) is None
    other = refusal(limit, "plant.initial_q_deg=[135, -90]")
    assert other is not None
    assert other.message.endswith(" q2 = -147.8 to -87.58 deg; limits.joint_deg allows joint 2 "
                                  "-120 to 170 deg")  # fmt: skip


def test_the_workspace_box_is_sharp() -> None:
    assert refusal("limits.workspace_m=[[0.0, 0.75], [-0.1, 0.518]]") is None  # touches the top
    got = refusal("limits.workspace_m=[[0.0, 0.75], [-0.1, 0.5179999]]")
    assert got == Refusal(
        ("field", "limits.workspace_m"),
        "the circle (centre 0.318, 0.318 m, radius 0.2 m) spans x2 0.118 to 0.518 m; "
        "limits.workspace_m allows x2 -0.1 to 0.5179999 m",
    )


def test_the_start_posture_boundaries() -> None:
    # The paper's start, x(0) = (0.6363961, 0): the box edge just beyond it and just short.
    assert refusal("limits.workspace_m=[[0.0, 0.63640], [-0.1, 0.65]]") is None
    short = refusal("limits.workspace_m=[[0.0, 0.63639], [-0.1, 0.65]]")
    assert short == Refusal(
        ("plant.initial_q_deg", "limits.workspace_m", "arm"),
        "the start posture, q = (45, 90) deg, puts the tip at (0.6364, 0) m, outside "
        "limits.workspace_m: x1 0 to 0.63639 m",
    )
    assert refusal(WIDE_BOX, q=(45.0, 6.0)) is None  # |sin 6 deg| = 0.1045
    assert refusal(WIDE_BOX, q=(45.0, 5.7)) == Refusal(
        ("plant.initial_q_deg", "limits.min_abs_sin_q2"),
        "the start posture, q = (45, 5.7) deg, is near the singularity, the arm nearly "
        "stretched out (|sin q2| = 0.09932; limits.min_abs_sin_q2 0.1)",
    )
    folded = refusal("limits.min_abs_sin_q2=0", "limits.joint_deg=[[-180, 180], [-180, 180]]",
                     q=(45.0, 180.0))  # fmt: skip
    assert folded is not None
    assert "at the singularity, the arm folded back" in folded.message
    assert refusal(q=(170.0, 90.0)) is not None  # the tip below the box, not the joint limit
    assert refusal(q=(170.1, 90.0)) == Refusal(
        ("plant.initial_q_deg", "limits.joint_deg"),
        "the start posture, q = (170.1, 90) deg, is outside limits.joint_deg: joint 1 -170 to "
        "170 deg",
    )


def test_the_key_named_is_the_one_overridden_else_the_file(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_text("field:\n  radius_m: 0.45\n")
    with pytest.raises(ConfigError) as err:
        check_before_motion(load_config(path))
    # The key the file gives, at its value's place.
    assert str(err.value).startswith(
        f"{path}:2:13: field.radius_m: the circle (centre 0.318, 0.318 m, radius"
    )
    with pytest.raises(ConfigError) as err:
        check_before_motion(load_config(path, ["limits.min_abs_sin_q2=0.2"]))
    assert str(err.value).startswith("--set: limits.min_abs_sin_q2: the circle (centre")
    with pytest.raises(ConfigError) as err:  # a section set as a whole is named as such
        check_before_motion(load_config(None, ["field={radius_m: 0.45}"]))
    assert str(err.value).startswith("--set: field: the circle")


# --- the command line -----------------------------------------------------------------------
CASES = [
    pytest.param(
        "field.radius_m=0.45",
        "--set: field.radius_m: the circle (centre 0.318, 0.318 m, radius 0.45 m) lies 0.0002801 "
        "to 0.8997 m from the shoulder; off the singularity (|sin q2| >= 0.1, "
        "limits.min_abs_sin_q2) the arm reaches 0.04506 to 0.8989 m",
        id="radius",
    ),
    pytest.param(
        "field.center_m=[0.8,0.8]",
        "--set: field.center_m: the circle (centre 0.8, 0.8 m, radius 0.2 m) reaches 1.331 m from "
        "the shoulder; the arm reaches 0.9 m (arm.link_length_m 0.45 + 0.45)",
        id="centre",
    ),
    pytest.param(
        "plant.initial_q_deg=[45,0]",
        "--set: plant.initial_q_deg: the start posture, q = (45, 0) deg, is at the singularity, "
        "the arm stretched out (|sin q2| = 0; limits.min_abs_sin_q2 0.1)",
        id="singular-start",
    ),
    pytest.param(
        "limits.workspace_m=[[0.0, 0.75], [-0.1, 0.45]]",
        "--set: limits.workspace_m: the circle (centre 0.318, 0.318 m, radius 0.2 m) spans x2 "
        "0.118 to 0.518 m; limits.workspace_m allows x2 -0.1 to 0.45 m",
        id="box",
    ),
    pytest.param(
        "plant.initial_q_deg=[175,90]",
        "--set: plant.initial_q_deg: the start posture, q = (175, 90) deg, is outside "
        "limits.joint_deg: joint 1 -170 to 170 deg",
        id="start-joint-limit",
    ),
    pytest.param(
        "limits.workspace_m=[[0.0, 0.6], [-0.1, 0.65]]",
        "--set: limits.workspace_m: the start posture, q = (45, 90) deg, puts the tip at "
        "(0.6364, 0) m, outside limits.workspace_m: x1 0 to 0.6 m",
        id="start-box",
    ),
]


@pytest.fixture
def no_bus(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    """Every CAN bus opened (none should be): python-can's constructor, recorded and refused."""
    opened: list[dict[str, Any]] = []

    def refuse(**kwargs: Any) -> None:
        opened.append(kwargs)
        raise AssertionError("a CAN bus was opened")

    monkeypatch.setattr(can, "Bus", refuse)
    return opened


@pytest.mark.parametrize(("override", "message"), CASES)
@pytest.mark.parametrize(
    "command",
    [
        ["simulate"],
        ["run", "--lockstep", "--no-telemetry", "--can-log", "bus.log"],
        ["run", "--no-telemetry"],  # real time: refused the same, before its bus
    ],
    ids=["simulate", "run-lockstep", "run"],
)
def test_refused_before_anything_starts(
    command: list[str],
    override: str,
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    no_bus: list[dict[str, Any]],
) -> None:
    monkeypatch.chdir(tmp_path)  # a default run directory, a CAN log would appear here
    code = main([*command, "-c", ARM, "--out", "run", "--no-figures", "--set", override])
    assert code == 2
    assert capsys.readouterr().err.splitlines() == [f"vfc-hil: error: {message}"]
    assert list(tmp_path.iterdir()) == []  # no run directory, no runs/, no CAN log
    assert no_bus == []


# --- the posture the drives report ----------------------------------------------------------
def test_run_checks_the_posture_the_drives_report_before_enabling_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The configured posture passes, but the arm stands stretched out (a real arm is where it
    was left): start-up reads 0x6064, stops before any drive is enabled, exit 3."""
    arms: list[firmware_sim.node.SimulatedArm] = []
    original = firmware_sim.node.SimulatedArm.__init__

    def elsewhere(self: firmware_sim.node.SimulatedArm, cfg: Any, *args: Any, **kw: Any) -> None:
        plant = dataclasses.replace(cfg.plant, initial_q_deg=(45.0, 0.0))
        original(self, dataclasses.replace(cfg, plant=plant), *args, **kw)
        arms.append(self)

    monkeypatch.setattr(firmware_sim.node.SimulatedArm, "__init__", elsewhere)
    out, can_log = tmp_path / "run", tmp_path / "bus.log"
    channel = f"bus.channel=vfc-pre-{uuid.uuid4().hex[:8]}"
    argv = ["run", "-c", ARM, "--lockstep", "--no-telemetry", "--no-figures", "--out", str(out),
            "--can-log", str(can_log), "--set", channel]  # fmt: skip
    assert main(argv) == 3
    reason = (
        "drives not enabled: the posture the drives report (position actual), q = (45, 0) deg, "
        "is at the singularity, the arm stretched out (|sin q2| = 0; limits.min_abs_sin_q2 0.1)"
    )
    assert capsys.readouterr().err.splitlines()[-1] == f"vfc-hil: stopped: {reason}"
    s = json.loads((out / "summary.json").read_text())
    assert (s["outcome"], s["stop_reason"], s["cycles"]) == ("stopped", reason, 0)
    frames = list(can.LogReader(can_log))
    # No cyclic phase: start-up's own SYNCs alone, which prove the PDO path, and its RPDOs, each
    # zero torque with "disable voltage".
    proof = cia402_settings(load_config(ARM)).proof_syncs
    assert [f.arbitration_id for f in frames].count(p.SYNC_ID) == proof
    rpdos = [bytes(f.data) for f in frames if f.arbitration_id in (p.RPDO1_BASE + 1,
                                                                    p.RPDO1_BASE + 2)]  # fmt: skip
    assert rpdos == [bytes(4)] * 2 * (proof - 1)
    controlwords = [
        int.from_bytes(f.data[4:6], "little")
        for f in frames
        if f.arbitration_id in (p.SDO_RX_BASE + 1, p.SDO_RX_BASE + 2)
        and f.data[0] & 0xE0 == 0x20  # SDO initiate download
        and int.from_bytes(f.data[1:3], "little") == p.OD_CONTROLWORD
    ]
    assert controlwords == [p.CONTROLWORD[p.Command.DISABLE_VOLTAGE]] * 2  # on_error's only
    (arm,) = arms
    for drive in arm.drives.values():
        assert drive.state is p.State.SWITCH_ON_DISABLED
        assert drive.torque_nm == 0.0


# --- passive velocity field control: the energy the flywheel holds ---------------------------
PASSIVE = CONFIGS / "arm-passive.yaml"


def passive_refusal(energy_j: float) -> Refusal | None:
    cfg = load_config(PASSIVE, [f"controller.passive.energy_j={energy_j!r}"])
    return check_task(cfg, cfg.plant.initial_q_deg)


@pytest.mark.parametrize("name", ["arm-passive.yaml", "arm-passive-observer.yaml"])
def test_the_shipped_passive_tasks_pass(name: str) -> None:
    check_before_motion(load_config(CONFIGS / name))


def test_an_energy_below_the_field_s_at_the_start_is_refused_there() -> None:
    got = passive_refusal(0.001)
    assert got is not None
    assert got.keys == ("controller.passive.energy_j", "field", "plant.initial_q_deg")
    assert got.message == (
        "at the start posture, q = (45, 90) deg, the field's kinetic energy on the arm "
        "(1/2 V^T M V) is 0.002849 J: controller.passive.energy_j (0.001 J) must exceed it"
    )


def test_an_energy_the_contour_outgrows_is_refused_and_the_bound_is_sharp() -> None:
    got = passive_refusal(0.01)
    assert got is not None
    assert got.keys == ("controller.passive.energy_j", "field", "arm")
    assert got.message == (
        "on the circle (centre 0.318, 0.318 m, radius 0.2 m) the field's kinetic energy on the "
        "arm (1/2 V^T M V) reaches 0.1871 J, at (0.1626, 0.1921) m: controller.passive.energy_j "
        "(0.01 J) must exceed it (at least: off the contour the field asks for more)"
    )
    lo, hi = 0.01, 1.0  # refused, passes
    assert passive_refusal(hi) is None
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if passive_refusal(mid) is not None else (lo, mid)
    assert 0.18705 <= hi <= 0.18715  # the peak the message gives, to its digits
    assert passive_refusal(hi * (1 - 1e-9)) is not None
