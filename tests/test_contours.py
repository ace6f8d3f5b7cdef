"""Any smooth closed contour (field.kind ellipse, superellipse, spline): the field's Jacobian
against finite differences all over the workspace, |v|, the signed contouring error at known
points, the spline's waypoints and smoothness, the closest point's robustness, the speed that
slows in bends, the configuration's checks, and the closed loop onto each shipped contour.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import CONFIGS, SimulateFn
from vfc_hil.cli.main import main
from vfc_hil.config import ConfigError, load_config
from vfc_hil.config.build import build_field
from vfc_hil.control.contour_field import ContourField, make_contour_field
from vfc_hil.control.curves import ClosedSpline, CurveError
from vfc_hil.control.fields import CircleField, FieldDomainError
from vfc_hil.runs.figure_data import field_from_summary, load_run, share_context
from vfc_hil.runs.figures import (
    AROUND_AX,
    FIELD_AX,
    PATH_AX,
    PATH_PNG,
    SPEED_PNG,
    VELOCITY_FIELD_PNG,
    build_figures,
)
from vfc_hil.runtime.precheck import Refusal, check_task
from vfc_hil.view import scene

XC = (0.318, 0.318)
V0 = 0.1
DELTA = 0.02
EPS = 1e-7  # small: the Jacobian's own derivative jumps at the speed profile's nodes
# Three lobes with concave stretches between them (configs/spline.yaml's waypoints).
LOBES = [(0.513, 0.367), (0.403, 0.424), (0.307, 0.491), (0.189, 0.44), (0.195, 0.317),
         (0.184, 0.199), (0.287, 0.123), (0.392, 0.19), (0.499, 0.239)]  # fmt: skip
SHIPPED = ["ellipse", "superellipse", "spline"]


def ellipse(**kw: Any) -> ContourField:
    args: dict[str, Any] = {"speed": V0, "delta": DELTA, "center": XC, "semi_axes": (0.22, 0.12),
                            "rotation_deg": 30.0}  # fmt: skip
    return make_contour_field("ellipse", **{**args, **kw})


def superellipse(**kw: Any) -> ContourField:
    args: dict[str, Any] = {"speed": V0, "delta": DELTA, "center": XC, "semi_axes": (0.2, 0.14),
                            "exponent": 4.0}  # fmt: skip
    return make_contour_field("superellipse", **{**args, **kw})


def spline(**kw: Any) -> ContourField:
    return make_contour_field("spline", speed=V0, delta=DELTA, waypoints=LOBES, **kw)


FIELDS = {
    "ellipse": ellipse,
    "ellipse-cw": lambda: ellipse(clockwise=True),
    "superellipse": superellipse,
    "superellipse-p3-turned": lambda: superellipse(exponent=3.0, rotation_deg=-20.0),
    "spline": spline,
    "spline-cw-slowing": lambda: spline(clockwise=True, max_accel=0.05),
    "superellipse-slowing": lambda: superellipse(max_accel=0.05),
}


@pytest.fixture(params=sorted(FIELDS), scope="module")
def fld(request: pytest.FixtureRequest) -> ContourField:
    return FIELDS[request.param]()


def workspace_grid(n: int = 23) -> list[tuple[float, float]]:
    """Points all over the CICESE workspace box, inside, outside and on the contours."""
    g = np.linspace(-0.05, 0.7, n)
    return [(float(a), float(b)) for a in g for b in g]


def near_contour(f: ContourField, offsets: tuple[float, ...]) -> list[tuple[float, float]]:
    """Points at signed distances `offsets` (outwards) from contour points along the normal;
    not at a spline's knots, where the curvature's derivative jumps, hence the Jacobian's
    (a central difference across one is off by the step times the jump)."""
    out = []
    for u in (np.arange(29) + 0.5) * (f.curve.period / 29):
        x, y, dx, dy, _, _ = f.curve.jet(float(u))
        s = math.hypot(dx, dy)
        out += [(x + o * dy / s, y - o * dx / s) for o in offsets]
    return out


def numeric_jacobian(f: ContourField, x: tuple[float, float]) -> np.ndarray:
    numeric = np.zeros((2, 2))
    for col in range(2):
        step = np.zeros(2)
        step[col] = EPS
        vp, _ = f.evaluate(*(np.array(x) + step))
        vm, _ = f.evaluate(*(np.array(x) - step))
        numeric[:, col] = (np.array(vp) - np.array(vm)) / (2 * EPS)
    return numeric


def foot(f: ContourField, x: tuple[float, float]) -> float:
    return f._foot(*x)[0] % f.curve.period


def test_the_jacobian_is_the_finite_difference_one_all_over_the_workspace(
    fld: ContourField,
) -> None:
    points = workspace_grid() + near_contour(fld, (-0.03, -0.005, 0.0, 0.001, 0.02, 0.1))
    checked = skipped = 0
    for x in points:
        # Where the closest point jumps (the medial axis, inside or in a concave stretch) the
        # field is discontinuous: no derivative to compare. So is a centre of curvature.
        feet = [foot(fld, (x[0] + a, x[1] + b)) for a in (-EPS, EPS) for b in (-EPS, EPS)]
        spread = max(abs(math.remainder(u - feet[0], fld.curve.period)) for u in feet)
        if spread > 1e-3 * fld.curve.period:
            skipped += 1
            continue
        try:
            _, jac = fld.evaluate(*x)
            numeric = numeric_jacobian(fld, x)
        except FieldDomainError:
            skipped += 1
            continue
        scale = max(1.0, float(np.max(np.abs(numeric))))
        np.testing.assert_allclose(np.array(jac).reshape(2, 2), numeric, atol=2e-6 * scale)
        checked += 1
    assert skipped <= 0.02 * len(points), skipped  # the medial axis is a thin set
    assert checked > 600


def test_the_speed_is_the_field_speed_everywhere(fld: ContourField) -> None:
    for x in workspace_grid(15) + near_contour(fld, (-0.01, 0.0, 0.05)):
        v, _ = fld.evaluate(*x)
        speed = fld.speed_at(*x)
        assert math.hypot(*v) == pytest.approx(speed, rel=1e-12)
        if fld.max_accel is None:
            assert speed == V0
        else:
            assert fld.min_speed_mps - 1e-12 <= speed <= V0 + 1e-12


def test_on_the_contour_the_field_is_its_tangent_in_the_direction_of_travel(
    fld: ContourField,
) -> None:
    for x in near_contour(fld, (0.0,)):
        v, _ = fld.evaluate(*x)
        assert fld.contour_error(*x) == pytest.approx(0.0, abs=1e-12)
        _, jet = fld._foot(*x)
        tangent = np.array(jet[2:4]) / math.hypot(*jet[2:4])
        assert np.array(v) == pytest.approx(fld.sigma * fld.speed_at(*x) * tangent, abs=1e-12)


def test_the_ellipse_error_at_its_vertices_co_vertices_and_centre() -> None:
    f = make_contour_field(
        "ellipse", speed=V0, delta=DELTA, center=XC, semi_axes=(0.22, 0.12), rotation_deg=30.0
    )
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    major, minor = np.array([c, s]), np.array([-s, c])
    for sign in (1.0, -1.0):
        for axis, half in ((major, 0.22), (minor, 0.12)):
            for off in (-0.01, 0.0, 0.03):  # inside, on, outside along the axis
                x = np.array(XC) + sign * (half + off) * axis
                assert f.contour_error(*x) == pytest.approx(-off, abs=1e-12)
    # The centre's nearest points are the co-vertices, b away; inside is positive.
    assert f.contour_error(*XC) == pytest.approx(0.12, abs=1e-12)
    far = np.array(XC) + 5.0 * major  # far outside, beyond the workspace
    assert f.contour_error(*far) == pytest.approx(-(5.0 - 0.22), abs=1e-12)


def test_the_superellipse_error_at_its_side_midpoints_and_corners() -> None:
    a, b, p = 0.2, 0.14, 4.0
    f = make_contour_field(
        "superellipse", speed=V0, delta=DELTA, center=XC, semi_axes=(a, b), exponent=p
    )
    for off in (-0.02, 0.0, 0.01):
        for x in ((XC[0] + a + off, XC[1]), (XC[0] - a - off, XC[1]),
                  (XC[0], XC[1] + b + off), (XC[0], XC[1] - b - off)):  # fmt: skip
            assert f.contour_error(*x) == pytest.approx(-off, abs=1e-12)
    # The corner on the diagonal of the axes' box: |x/a|^p + |y/b|^p = 1 with y/b = x/a.
    k = 2.0 ** (-1.0 / p)
    corner = (XC[0] + k * a, XC[1] + k * b)
    assert f.contour_error(*corner) == pytest.approx(0.0, abs=1e-12)
    assert f.contour_error(corner[0] + 0.05, corner[1] + 0.05) < -0.05  # outside
    assert f.contour_error(*XC) == pytest.approx(b, abs=1e-12)  # the nearer sides


def test_the_error_is_the_shortest_distance_to_the_contour(fld: ContourField) -> None:
    """Against brute force (`brute_distance`), with the sign of the point's side (inside: the
    polygon winds round it)."""
    table = contour_table(fld)
    _, px, py = table
    rng = np.random.default_rng(3)
    points = [*rng.uniform(-0.1, 0.75, (60, 2)), (0.318, 0.318), (0.33, 0.31), (25.0, -40.0),
              (-3.0, 0.2), (1e-9, 0.0)]  # fmt: skip
    for x in points:
        d = brute_distance(fld, x, table)
        inside = _inside(px, py, x)
        assert fld.contour_error(*x) == pytest.approx(d if inside else -d, abs=1e-12)


def brute_distance(
    f: ContourField, x: Any, table: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
) -> float:
    """The least distance from x to points of the contour: 20000 of them (or `table`: u, x1,
    x2), then twice 2000 between the nearest one's neighbours, apart by under a nanometre at
    the end: near enough even micrometres from the contour (the distance there grows as the
    square of the offset along it)."""
    if table is None:
        table = contour_table(f)
    u, px, py = table
    dist = np.hypot(px - x[0], py - x[1])
    best, span = float(u[int(np.argmin(dist))]), 4.0 * (u[1] - u[0])
    for _ in range(2):
        u = best + np.linspace(-0.5 * span, 0.5 * span, 2000)
        px, py = np.array([f.curve.jet(float(v))[:2] for v in u]).T
        dist = np.hypot(px - x[0], py - x[1])
        best, span = float(u[int(np.argmin(dist))]), 4.0 * (u[1] - u[0])
    return float(dist.min())


def contour_table(f: ContourField, n: int = 20_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u = np.linspace(0.0, f.curve.period, n, endpoint=False)
    px, py = np.array([f.curve.jet(float(v))[:2] for v in u]).T
    return u, px, py


def _inside(px: np.ndarray, py: np.ndarray, x: Any) -> bool:
    qx, qy = np.roll(px, -1), np.roll(py, -1)
    y = x[1]
    straddles = (py > y) != (qy > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = px + (y - py) * (qx - px) / (qy - py)
    return bool(np.count_nonzero(straddles & (at > x[0])) % 2)


def test_the_spline_passes_through_its_waypoints_closed_and_c2() -> None:
    s = ClosedSpline(LOBES)
    for knot, point in zip(s.knots, [*LOBES, LOBES[0]], strict=True):
        assert s.jet(knot)[:2] == pytest.approx(point, abs=1e-15)
    assert s.jet(s.period) == pytest.approx(s.jet(0.0), abs=1e-12)  # closed, smoothly
    segments = s._segments
    for i, seg in enumerate(segments):  # position, velocity, acceleration continuous at knots
        h = s.knots[i + 1] - s.knots[i]
        (ax, ay), (bx, by), (cx, cy), (dx, dy) = seg
        end = (ax + h * (bx + h * (cx + h * dx)), ay + h * (by + h * (cy + h * dy)),
               bx + h * (2 * cx + 3 * h * dx), by + h * (2 * cy + 3 * h * dy),
               2 * cx + 6 * h * dx, 2 * cy + 6 * h * dy)  # fmt: skip
        start = s.jet(s.knots[i + 1] % s.period)
        np.testing.assert_allclose(end, start, rtol=0, atol=1e-12 * max(map(abs, start)))
    # The third derivative does jump (a cubic spline, not smoother): the test can tell.
    jumps = [abs(a[3][0] - b[3][0]) for a, b in zip(s._segments, s._segments[1:], strict=False)]
    assert max(jumps) > 1e-3


def test_a_clockwise_list_of_waypoints_makes_the_same_contour() -> None:
    ccw, cw = spline(), make_contour_field("spline", speed=V0, delta=DELTA, waypoints=LOBES[::-1])
    for x in workspace_grid(9):
        assert cw.contour_error(*x) == pytest.approx(ccw.contour_error(*x), abs=1e-12)
        assert cw.evaluate(*x)[0] == pytest.approx(ccw.evaluate(*x)[0], abs=1e-12)
    assert cw.describe()["waypoints"] == [list(p) for p in LOBES[::-1]]  # as given


def test_the_phase_grows_along_the_direction_of_travel_and_counts_laps(
    fld: ContourField,
) -> None:
    x = np.array([0.636, 0.0])
    travelled = [float(fld.phase(*x))]
    dt = 5e-3  # a fortieth of the blend's time constant delta / V0
    for _ in range(int(1.2 * (0.3 + fld.contour_length()) / (fld.min_speed_mps * dt))):
        v, _ = fld.evaluate(*x)
        x = x + dt * np.array(v)
        travelled.append(float(fld.phase(*x)))
    steps = np.diff(np.unwrap(travelled))
    near = abs(fld.contour_error(*x)) < 1e-4  # the flow converged onto the contour
    assert near
    assert np.all(steps[len(steps) // 2 :] > 0.0)  # on the contour: always forward
    assert np.unwrap(travelled)[-1] - travelled[0] > 2.0 * math.pi  # at least a lap
    assert np.all((np.asarray(travelled) >= 0.0) & (np.asarray(travelled) < 2.0 * math.pi))
    # On the contour the phase is the arc length from the start, as a share of a lap.
    got = fld.phase(np.array([[0.3, np.nan], [0.2, 0.4]]), np.array([[0.3, 0.3], [np.inf, 0.3]]))
    assert got.shape == (2, 2)
    assert np.isnan(got).tolist() == [[False, True], [True, False]]  # NaN in, NaN out
    jet0 = fld.curve.jet(0.0)
    start = float(fld.phase(jet0[0], jet0[1]))
    assert min(start, 2 * math.pi - start) == pytest.approx(0.0, abs=1e-12)


def test_the_speed_slows_in_bends_within_max_accel() -> None:
    a_max = 0.2  # configs/superellipse.yaml's: enough room on the sides to reach full speed
    f = superellipse(max_accel=a_max, speed=0.15)
    u = np.linspace(0.0, f.curve.period, 20_000, endpoint=False)
    jets = np.array([f.curve.jet(float(v)) for v in u])
    _, _, dx, dy, ddx, ddy = jets.T
    sp = np.hypot(dx, dy)
    kappa = np.abs(dx * ddy - dy * ddx) / sp**3
    speed = np.array([f._speed(float(v)) for v in u])
    v, dv_du = speed.T
    assert np.all(v**2 * kappa <= a_max * (1 + 1e-3))  # centripetal
    assert np.all(np.abs(v * dv_du / sp) <= a_max * (1 + 1e-2))  # tangential
    assert v.max() == pytest.approx(0.15, rel=1e-6)  # the sides, nearly straight: full speed
    assert v.min() == pytest.approx(math.sqrt(a_max * f.min_radius_m), rel=1e-3)  # corners
    slow = make_contour_field("ellipse", speed=0.15, delta=DELTA, center=XC,
                              semi_axes=(0.2, 0.2), max_accel=0.05)  # fmt: skip
    assert slow.min_speed_mps == pytest.approx(math.sqrt(0.05 * 0.2), rel=1e-9)
    # A lap takes the time of its path at its speeds: longer than at full speed throughout.
    ds = sp * (f.curve.period / u.size)  # |dc/du| du
    assert f.lap_time_s() == pytest.approx(float(np.sum(ds / v)), rel=1e-3)
    assert f.lap_time_s() > f.contour_length() / 0.15
    full = superellipse(speed=0.15)
    assert full.lap_time_s() == full.contour_length() / 0.15


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_the_summary_rebuilds_the_same_field(name: str) -> None:
    f = FIELDS[name]()
    summary = json.loads(json.dumps({"field": f.describe()}))  # as written and read
    again = field_from_summary(summary)
    assert isinstance(again, ContourField)
    assert again.describe() == f.describe()
    for x in workspace_grid(5):
        assert again.evaluate(*x) == f.evaluate(*x)
    broken = {**summary["field"], "speed": "fast"}
    assert field_from_summary({"field": broken}) is None


def test_the_circle_is_todays_circle_field_bit_for_bit() -> None:
    fld = build_field(load_config(None))
    assert type(fld) is CircleField
    assert fld.describe() == CircleField(XC, 0.2, V0, DELTA).describe()
    slow = build_field(load_config(None, ["field.max_accel_mps2=0.02"]))
    assert isinstance(slow, CircleField)
    assert slow.v0 == math.sqrt(0.02 * 0.2)  # constant curvature: a constant, slower speed


def test_the_extent_is_the_contour_s(fld: ContourField) -> None:
    ext = fld.extent()
    px, py = fld.polyline()
    assert ext.box_m == ((px.min(), px.max()), (py.min(), py.max()))
    assert ext.nearest_m == pytest.approx(float(np.min(np.hypot(px, py))), abs=1e-15)
    assert not ext.encloses_origin
    rotated = ellipse().extent()  # a turned ellipse spans sqrt(a^2 cos^2 + b^2 sin^2) in x1
    half = math.hypot(0.22 * math.cos(math.radians(30)), 0.12 * math.sin(math.radians(30)))
    assert rotated.box_m[0] == pytest.approx((XC[0] - half, XC[0] + half), abs=1e-6)
    round_origin = make_contour_field("ellipse", speed=V0, delta=DELTA, center=(0.05, 0.0),
                                      semi_axes=(0.3, 0.2))  # fmt: skip
    assert round_origin.extent().encloses_origin


# --- configuration --------------------------------------------------------------------------


def _config_error(*sets: str, path: str | Path | None = None) -> str:
    with pytest.raises(ConfigError) as info:
        load_config(path, list(sets))
    message = str(info.value)
    assert "\n" not in message
    return message


def test_each_kind_takes_its_own_keys() -> None:
    cfg = load_config(None, ["field.kind=superellipse", "field.semi_axes_m=[0.2, 0.1]"])
    f = cfg.field
    assert (f.semi_axes_m, f.exponent, f.rotation_deg, f.radius_m) == ((0.2, 0.1), 4.0, 0.0, None)
    assert f.waypoints_m is None
    assert isinstance(build_field(cfg), ContourField)
    assert _config_error("field.kind=ellipse") == (
        "--set: field.semi_axes_m: missing (field.kind is ellipse)"
    )
    assert _config_error("field.kind=spline") == (
        "--set: field.waypoints_m: a spline needs field.waypoints_m or field.waypoints_file; "
        "neither is given"
    )
    assert _config_error("field.exponent=6") == (
        "--set: field.exponent: is a key of the superellipse only, and field.kind is circle "
        "(leave it out, or set it to null)"
    )
    # arm.yaml names radius_m: another kind needs it unset; the kind set is the change named.
    args = ["field.kind=ellipse", "field.semi_axes_m=[0.2, 0.1]"]
    assert _config_error(*args, path=CONFIGS / "arm.yaml") == (
        "--set: field.kind: ellipse takes no field.radius_m, a key of the circle only (leave it "
        "out, or set it to null)"
    )
    ellipse = CONFIGS / "ellipse.yaml"  # the file's kind, and the key another kind's
    assert _config_error("field.radius_m=0.2", path=ellipse) == (
        "--set: field.radius_m: is a key of the circle only, and field.kind is ellipse (leave it "
        "out, or set it to null)"
    )
    load_config(CONFIGS / "arm.yaml", [*args, "field.radius_m=null"])
    assert _config_error("field.kind=superellipse", "field.semi_axes_m=[0.2, 0.1]",
                         "field.exponent=2") == (
        "--set: field.exponent: must be > 2 (a rounded rectangle with smooth corners)"
    )  # fmt: skip
    assert _config_error("field.max_accel_mps2=0").endswith("field.max_accel_mps2: must be > 0")


def test_a_contour_the_field_cannot_follow_is_refused() -> None:
    spline_ = ["field.kind=spline", "field.radius_m=null", "field.center_m=null"]
    assert _config_error(*spline_, "field.waypoints_m=[[0.3, 0.3], [0.5, 0.3], [0.4, 0.5]]") == (
        "--set: field.waypoints_m: a closed spline needs at least 4 waypoints, got 3"
    )
    bowtie = "field.waypoints_m=[[0.2, 0.2], [0.5, 0.5], [0.5, 0.2], [0.2, 0.5]]"
    assert "crosses itself" in _config_error(*spline_, bowtie)
    t = np.arange(8) * math.pi / 4  # a figure of eight, smooth, crossing at (0.3, 0.3)
    eight = [[round(0.3 + 0.15 * math.sin(a), 4), round(0.3 + 0.08 * math.sin(2 * a), 4)]
             for a in t]  # fmt: skip
    assert _config_error(*spline_, f"field.waypoints_m={eight}") == (
        "--set: field.waypoints_m: the spline through the waypoints crosses itself (near (0.3, "
        "0.3) m): a contour must be a simple closed curve"
    )
    tight = _config_error("field.kind=superellipse", "field.semi_axes_m=[0.2, 0.1]",
                          "field.exponent=12")  # fmt: skip
    assert tight.startswith("--set: field.exponent: the contour bends with a radius of curvature")
    assert "(field.blend_width_m 0.02 m) needs at least 0.04 m (2 blend widths)" in tight
    flat = _config_error("field.kind=ellipse", "field.semi_axes_m=[0.2, 0.02]")
    assert flat.startswith("--set: field.semi_axes_m: the contour bends with a radius of")
    same = "field.waypoints_m=[[0.2, 0.2], [0.2, 0.2], [0.5, 0.2], [0.4, 0.5]]"
    assert _config_error(*spline_, same).endswith(
        "waypoints 1 and 2 are the same point (first is 1)"
    )


def test_waypoints_from_a_csv_file_beside_the_config(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "shapes").mkdir()
    rows = "\n".join(f"{x}, {y}  # waypoint {i}" for i, (x, y) in enumerate(LOBES, 1))
    (tmp_path / "shapes" / "lobes.csv").write_text(f"x1_m, x2_m\n\n{rows}\n")
    config = tmp_path / "shapes" / "lobes.yaml"
    config.write_text("field:\n  kind: spline\n  waypoints_file: lobes.csv\n")
    cfg = load_config(config)
    assert cfg.field.waypoints_m == tuple(LOBES)
    assert cfg.field.waypoints_file == "lobes.csv"
    # The run directory's config.yaml holds the points themselves.
    assert cfg.to_dict()["field"]["waypoints_file"] is None
    assert cfg.to_dict()["field"]["waypoints_m"] == [list(p) for p in LOBES]
    (tmp_path / "shapes" / "bad.csv").write_text("x1, x2\n0.3, 0.3\n0.4, oops\n")
    # An override names a file relative to the working directory, not to the config file ...
    monkeypatch.chdir(tmp_path)
    assert _config_error("field.waypoints_file=bad.csv", path=config) == (
        "--set: field.waypoints_file: no such file: bad.csv"
    )
    monkeypatch.chdir(tmp_path / "shapes")
    assert _config_error("field.waypoints_file=bad.csv", path=config) == (
        "--set: field.waypoints_file: bad.csv line 3: expected two numbers x1, x2 (m), got "
        "'0.4, oops'"
    )
    monkeypatch.chdir(tmp_path)
    config.write_text("field:\n  kind: spline\n  waypoints_file: bad.csv\n")
    assert _config_error(path=config) == (  # ... a file's, relative to the file
        f"{config}:3:19: field.waypoints_file: {tmp_path / 'shapes' / 'bad.csv'} line 3: expected "
        "two numbers x1, x2 (m), got '0.4, oops'"
    )
    both = "field.waypoints_m=[[0.2, 0.2], [0.5, 0.2], [0.5, 0.5], [0.2, 0.5]]"
    assert _config_error(both, path=tmp_path / "shapes" / "lobes.yaml").endswith("both are given")


def test_a_config_mistake_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["simulate", "--config", "ellipse", "--out", str(tmp_path / "run"), "--no-figures"]
    assert main([*argv, "--set", "field.radius_m=0.2"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "vfc-hil: error: --set: field.radius_m: is a key of the circle only, and field.kind is "
        "ellipse (leave it out, or set it to null)\n"
    )


def test_the_checks_before_motion_see_the_whole_contour() -> None:
    base = ["field.kind=ellipse", "field.radius_m=null", "field.semi_axes_m=[0.2, 0.1]"]
    assert check_task(load_config(None, base), (45.0, 90.0)) is None
    # Long enough to leave the arm's reach (0.9 m) along its major axis, turned away from it.
    far = load_config(None, [*base, "field.semi_axes_m=[0.62, 0.25]", "field.rotation_deg=45",
                             "limits.workspace_m=[[-2, 2], [-2, 2]]"])  # fmt: skip
    assert check_task(far, (45.0, 90.0)) == Refusal(
        ("field", "arm"),
        "the ellipse (centre 0.318, 0.318 m, semi-axes 0.62, 0.25 m, turned 45 deg) reaches "
        "1.07 m from the shoulder; the arm reaches 0.9 m (arm.link_length_m 0.45 + 0.45)",
    )
    tall = ["field.kind=superellipse", "field.radius_m=null", "field.semi_axes_m=[0.2, 0.36]"]
    assert check_task(load_config(None, tall), (45.0, 90.0)) == Refusal(
        ("field", "limits.workspace_m"),
        "the superellipse (centre 0.318, 0.318 m, semi-axes 0.2, 0.36 m, exponent 4) spans x2 "
        "-0.042 to 0.678 m; limits.workspace_m allows x2 -0.1 to 0.65 m",
    )


def test_the_view_draws_any_contour() -> None:
    cfg = load_config("superellipse")
    got = json.loads(json.dumps(scene.info(scene.live_scene(cfg, "vfc/x", ["tcp/127.0.0.1:1"]))))
    fld = build_field(cfg)
    contour = np.array(got["contour"])
    assert contour.shape[0] > 1000
    assert contour[0].tolist() == contour[-1].tolist()
    assert max(abs(fld.contour_error(*p)) for p in contour) < 1e-12
    assert got["field_speed_mps"] == 0.15
    arrows = np.array(got["arrows"])
    assert np.all(np.hypot(arrows[:, 2], arrows[:, 3]) <= 0.15 + 1e-12)


# --- the closed loop ------------------------------------------------------------------------


@pytest.mark.parametrize("name", SHIPPED)
def test_the_loop_converges_onto_each_shipped_contour(simulate_cli: SimulateFn, name: str) -> None:
    """With the plant equal to the model, the steady-state peak |e_C| is a few hundredths of a
    millimetre (measured 0.044 to 0.057 mm); with the Coulomb friction of arm.yaml, as on the
    circle, about 4.5 mm (measured 4.42 to 4.59 mm), within the torque limits."""
    ideal = simulate_cli(f"{name}.yaml", "--set", "plant.coulomb_friction=false", out="ideal")
    assert ideal["outcome"] == "completed"
    assert ideal["steady_state_laps"] == 1
    assert ideal["contour_error_m"]["peak_abs_ss"] < 0.1e-3
    assert ideal["field"]["kind"] == name
    shipped = simulate_cli(f"{name}.yaml", "--figures", out="shipped")
    assert shipped["steady_state_laps"] == 1
    assert 3e-3 < shipped["contour_error_m"]["peak_abs_ss"] < 5e-3
    tau1, tau2 = shipped["torque_nm"]["peak_abs"]
    assert tau1 < 150.0
    assert tau2 < 15.0
    run = load_run(Path(shipped["_run_dir"]))
    assert isinstance(run.field, ContourField)
    assert run.field.describe() == build_field(load_config(CONFIGS / f"{name}.yaml")).describe()
    for figure in ("velocity_field.png", "path.png"):
        assert (Path(shipped["_run_dir"]) / figure).stat().st_size > 10_000
    figs = build_figures(share_context([run]))
    for png, label in ((PATH_PNG, PATH_AX), (VELOCITY_FIELD_PNG, FIELD_AX)):
        (ax,) = [a for a in figs[png].axes if a.get_label() == label]
        (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "desired contour"]
        drawn = np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)
        np.testing.assert_array_equal(drawn, run.field.polyline())  # the field's own contour
        labels = [str(ln.get_label()) for ln in ax.get_lines()]
        assert ("centre (0.318, 0.318) m" in labels) == (name != "spline")
    (speed_ax,) = figs[SPEED_PNG].axes
    slowing = [ln for ln in speed_ax.get_lines() if "slowing in bends" in str(ln.get_label())]
    if name == "superellipse":  # the one that slows: its desired speed, sample by sample
        (line,) = slowing
        s = run.samples
        desired = np.asarray(line.get_ydata(), dtype=float)
        np.testing.assert_array_equal(desired, np.hypot(s["v1"], s["v2"]))
        assert float(np.min(desired[s["t"] > 5.0])) == pytest.approx(0.112, abs=5e-4)
    else:
        assert slowing == []
    (around,) = [a for a in figs[PATH_PNG].axes if a.get_label() == AROUND_AX]
    assert around.get_xlabel() == (
        "arc length along the contour from its start, counter-clockwise [deg of a lap]"
    )


def test_a_run_directory_repeats_a_spline_run(tmp_path: Path) -> None:
    """config.yaml beside a run holds the waypoints: `simulate -c` of it is the same run."""
    first, again = tmp_path / "first", tmp_path / "again"
    quick = ["--duration", "0.5", "--no-figures"]
    assert main(["simulate", "--config", "spline", "--out", str(first), *quick]) == 0
    assert main(["simulate", "--config", str(first / "config.yaml"), "--out", str(again),
                 *quick]) == 0  # fmt: skip
    a = json.loads((first / "summary.json").read_text())
    b = json.loads((again / "summary.json").read_text())
    assert a["field"] == b["field"]
    assert a["contour_error_m"] == b["contour_error_m"]


def test_the_closest_point_is_found_where_the_table_is_coarse() -> None:
    """A long thin spline: its table vertices are far apart compared with its ends' bends."""
    pts = [(0.1, 0.3), (0.3, 0.26), (0.55, 0.3), (0.3, 0.38)]
    f = make_contour_field("spline", speed=V0, delta=0.005, waypoints=pts)
    for x in [(0.1 - 0.001, 0.3), (0.56, 0.3), (0.3, 0.3), (0.3, 0.0), (0.54, 0.31)]:
        assert abs(f.contour_error(*x)) == pytest.approx(brute_distance(f, x), abs=1e-12)


def test_a_curve_error_is_a_value_error() -> None:
    assert issubclass(CurveError, ValueError)  # field_from_summary's guard catches it
