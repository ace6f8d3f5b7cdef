"""Passive velocity field control: the coupling's skew-symmetry, the energy it conserves and the
scaled field it converges to (the law alone, in continuous time), the flywheel's discrete state,
the configuration's mistakes, the shipped configurations' figures, lockstep equal to simulate."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import CONFIGS
from tests.test_friction import assert_figures_of_merit
from tests.test_run import SHORT, assert_lockstep_equals_simulate
from vfc_hil.cli.main import main
from vfc_hil.control.arm import CICESE
from vfc_hil.control.controllers import ControllerSetup, PassiveVFC
from vfc_hil.control.fields import CircleField
from vfc_hil.control.friction import AdaptiveSettings
from vfc_hil.control.model import ArmModel, inv2
from vfc_hil.control.passive import PassiveSettings, augmented_energy, coupling, kinetic_energy
from vfc_hil.exitcodes import EXIT_USAGE
from vfc_hil.rundir.estimates import FILENAME, read_estimates
from vfc_hil.rundir.samples import read_samples
from vfc_hil.runs.figures import FLYWHEEL_PNG, FRICTION_ESTIMATES_PNG

T = 0.0025
CPR = (1_024_000, 655_360)
FIELD = CircleField((0.318, 0.318), 0.2, 0.1, 0.02)
MODEL = ArmModel(CICESE)
Q0 = (math.radians(45.0), math.radians(90.0))  # plant.initial_q_deg
# Small enough that the arm holds a good part of the energy (its field energy reaches 0.19 J
# on this task), so that the exchange with the flywheel is not lost in rounding.
SMALL = PassiveSettings(gamma=10.0, energy_j=1.0, flywheel_inertia_kgm2=0.5, speed_scale=0.8)


def controller(
    settings: PassiveSettings = SMALL, limits: tuple[float, float] = (150.0, 15.0)
) -> PassiveVFC:
    return PassiveVFC(ControllerSetup(MODEL, FIELD, T, CPR, limits, passive=settings))


def counts(q1: float, q2: float) -> tuple[int, int]:
    return (round(q1 * CPR[0] / (2 * math.pi)), round(q2 * CPR[1] / (2 * math.pi)))


# --- the law ---------------------------------------------------------------------------------


def test_the_coupling_is_skew_symmetric_matrices_times_the_velocity() -> None:
    """taubar = (G + gamma R) qbar' with G and R built as matrices here, both skew, so that
    taubar does no work: qbar'^T taubar = 0."""
    rng = random.Random(14)
    s = SMALL
    mf = s.flywheel_inertia_kgm2
    for _ in range(50):
        q2 = rng.uniform(0.3, 2.8)
        qd = (rng.uniform(-1, 1), rng.uniform(-1, 1))
        v = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5))
        vdot = (rng.uniform(-2, 2), rng.uniform(-2, 2))
        qd_f = rng.uniform(-3, 3)
        mass = MODEL.mass_matrix(q2)
        cor = MODEL.coriolis(q2, *qd)
        out = coupling(s, mass, cor, v, vdot, qd, qd_f)
        m = np.array(mass).reshape(2, 2)
        c = np.array(cor).reshape(2, 2)
        mbar = np.diag([0.0, 0.0, mf])
        mbar[:2, :2] = m
        cbar = np.zeros((3, 3))
        cbar[:2, :2] = c
        vbar = np.array([*v, out.v_f])
        vbar_dot = np.array([*vdot, 0.0])
        # V_F' from Ebar constant: d/dt (1/2 Vbar^T Mbar Vbar) = Vbar^T (Mbar Vbar' + Cbar Vbar).
        w_arm = m @ np.array(vdot) + c @ np.array(v)
        vbar_dot[2] = -(np.array(v) @ w_arm) / (mf * out.v_f)
        p = mbar @ vbar
        w = mbar @ vbar_dot + cbar @ vbar
        qbar_d = np.array([*qd, qd_f])
        big_p = mbar @ qbar_d
        g = (np.outer(w, p) - np.outer(p, w)) / (2.0 * s.energy_j)
        r = np.outer(p, big_p) - np.outer(big_p, p)
        np.testing.assert_array_equal(g, -g.T)
        np.testing.assert_array_equal(r, -r.T)
        want = (g + s.gamma * r) @ qbar_d
        got = np.array([*out.tau, out.tau_f])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        assert abs(qbar_d @ got) < 1e-12 * (1.0 + np.abs(got).max())
        assert 0.5 * vbar @ mbar @ vbar == pytest.approx(s.energy_j, rel=1e-14)


def _closed_loop(ctrl: PassiveVFC, seconds: float, dt: float) -> list[tuple[float, ...]]:
    """The law on the controller's own model, no friction, in continuous time (RK4 at dt): the
    state (q1, q2, qd1, qd2, qd_F) at each step. The torque is taubar + g, the plant
    M qdd + C qd + g = tau, the flywheel M_F qdd_F = tau_F."""
    mf = ctrl.settings.flywheel_inertia_kgm2

    def deriv(x: tuple[float, ...]) -> tuple[float, ...]:
        q1, q2, qd1, qd2, qd_f = x
        terms, _, _, cp = ctrl.law(q1, q2, qd1, qd2, qd_f)
        mi = inv2(terms.mass)
        f1 = cp.tau[0] - terms.coriolis_qd[0]
        f2 = cp.tau[1] - terms.coriolis_qd[1]
        return (qd1, qd2, mi[0] * f1 + mi[1] * f2, mi[2] * f1 + mi[3] * f2, cp.tau_f / mf)

    x: tuple[float, ...] = (*Q0, 0.0, 0.0, ctrl.qd_f)
    states = [x]
    for _ in range(round(seconds / dt)):
        k1 = deriv(x)
        k2 = deriv(tuple(a + 0.5 * dt * b for a, b in zip(x, k1, strict=True)))
        k3 = deriv(tuple(a + 0.5 * dt * b for a, b in zip(x, k2, strict=True)))
        k4 = deriv(tuple(a + dt * b for a, b in zip(x, k3, strict=True)))
        x = tuple(
            a + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)
        )
        states.append(x)
    return states


def test_the_ideal_closed_loop_conserves_the_energy_and_converges_to_beta_times_the_field() -> None:
    """From rest, the flywheel holding beta^2 Ebar: the augmented energy stays beta^2 Ebar, and
    the velocity turns onto beta Vbar at the rate 2 gamma Ebar (20 1/s here), the tip at beta
    times the field's speed (with R of the other sign it would turn onto -beta Vbar)."""
    ctrl = controller()
    s = ctrl.settings
    beta = s.speed_scale
    dt = 0.001
    states = _closed_loop(ctrl, 3.0, dt)
    e0 = beta**2 * s.energy_j
    moved = 0.0
    for i, (q1, q2, qd1, qd2, qd_f) in enumerate(states):
        mass = MODEL.mass_matrix(q2)
        energy = augmented_energy(mass, (qd1, qd2), s.flywheel_inertia_kgm2, qd_f)
        assert energy == pytest.approx(e0, rel=1e-9), i
        _, xd, v, cp = ctrl.law(q1, q2, qd1, qd2, qd_f)
        arm = 0.5 * (qd1 * (mass[0] * qd1 + mass[1] * qd2) + qd2 * (mass[2] * qd1 + mass[3] * qd2))
        moved = max(moved, arm / energy)
        if i * dt >= 1.5:
            # The error in the augmented inertia metric, against the energy it could have.
            e = np.array([qd1 - beta * cp.v_joint[0], qd2 - beta * cp.v_joint[1]])
            ef = qd_f - beta * cp.v_f
            err = 0.5 * (e @ np.array(mass).reshape(2, 2) @ e + s.flywheel_inertia_kgm2 * ef**2)
            assert err < 1e-12 * e0, i
            assert math.hypot(*xd) == pytest.approx(beta * 0.1, rel=1e-5)
            assert xd[0] * v[0] + xd[1] * v[1] > 0.0  # along the field, not against it
    assert moved > 0.02  # the arm took a real share of the energy from the flywheel


# --- the discrete controller -------------------------------------------------------------------


def test_the_flywheel_advances_by_its_share_of_the_coupling() -> None:
    ctrl = controller()
    assert ctrl.qd_f == SMALL.speed_scale * math.sqrt(2.0 * 1.0 / 0.5)
    q = Q0
    ctrl.step(counts(*q))
    q_next = (q[0] + 0.0004, q[1] - 0.0003)
    c = counts(*q_next)
    before = ctrl.qd_f
    step = ctrl.step(c)
    assert not step.saturated
    _, _, _, cp = ctrl.law(*step.q, *step.qd, before)
    assert ctrl.qd_f == before + T * cp.tau_f / SMALL.flywheel_inertia_kgm2
    assert cp.tau_f != 0.0
    # The torque is the coupling plus gravity and the viscous compensation, and the estimates
    # are the flywheel speed the step used and the augmented energy at the sample.
    g = MODEL.gravity(*step.q)
    fv = MODEL.viscous_friction(*step.qd)
    assert step.tau == (cp.tau[0] + g[0] + fv[0], cp.tau[1] + g[1] + fv[1])
    mass = MODEL.mass_matrix(step.q[1])
    arm = kinetic_energy(mass, step.qd)
    assert step.estimates == (before, augmented_energy(mass, step.qd, 0.5, before), arm)
    assert arm > 0.0
    ctrl.reset()
    assert ctrl.qd_f == SMALL.speed_scale * math.sqrt(4.0)


def test_under_saturation_the_flywheel_gives_up_what_the_arm_received() -> None:
    ctrl = controller(limits=(1.0, 0.1))
    ctrl.step(counts(*Q0))
    before = ctrl.qd_f
    step = ctrl.step(counts(Q0[0] + 0.0004, Q0[1] - 0.0003))
    assert step.saturated
    g = MODEL.gravity(*step.q)
    fv = MODEL.viscous_friction(*step.qd)
    applied = (step.tau[0] - g[0] - fv[0], step.tau[1] - g[1] - fv[1])
    power = step.qd[0] * applied[0] + step.qd[1] * applied[1]
    assert ctrl.qd_f == pytest.approx(before - T * power / before / 0.5, rel=1e-12)


def test_the_flywheel_stays_within_the_speed_that_holds_all_of_the_energy() -> None:
    """Wild encoder readings (Euler velocities of tens of rad/s, an arm energy far above Ebar)
    make the coupling push energy into the flywheel: its speed is held at sqrt(2 Ebar / M_F),
    where it holds all of Ebar, and stays finite."""
    ctrl = controller(PassiveSettings(gamma=50.0, energy_j=1.0, flywheel_inertia_kgm2=0.5,
                                      speed_scale=0.5))  # fmt: skip
    rng = random.Random(5)
    hit = 0
    for _ in range(300):
        q = (Q0[0] + rng.uniform(-0.05, 0.05), Q0[1] + rng.uniform(-0.05, 0.05))
        ctrl.step(counts(*q))
        assert math.isfinite(ctrl.qd_f)
        assert abs(ctrl.qd_f) <= ctrl.qd_f_max
        hit += abs(ctrl.qd_f) == ctrl.qd_f_max
    assert ctrl.qd_f_max == 2.0
    assert hit > 0  # the bound acted


def test_the_passive_law_refuses_what_it_cannot_use() -> None:
    with pytest.raises(ValueError, match="settings"):
        PassiveVFC(ControllerSetup(MODEL, FIELD, T, CPR, (150.0, 15.0)))
    adaptive = AdaptiveSettings((1.0, 1.0), 1.0, (0.01, 0.01), (10.0, 5.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="adaptive"):
        PassiveVFC(
            ControllerSetup(MODEL, FIELD, T, CPR, (150.0, 15.0), adaptive=adaptive, passive=SMALL)
        )


# --- configuration ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("sets", "line"),
    [
        (("controller.friction_compensation=adaptive",),
         "--set: controller.friction_compensation: adaptive needs the tracking error of an "
         "inverse_dynamics or two_loop law for its update; the passive law has none: use "
         "observer, viscous or none"),
        (("controller.friction_compensation=adaptive", "controller.kind=passive"),
         "--set: controller.kind: the passive law has no tracking error, which the adaptive "
         "update of controller.friction_compensation needs: use inverse_dynamics or two_loop, or "
         "another compensation"),
        (("controller.passive.gamma=0",), "--set: controller.passive.gamma: must be > 0"),
        (("controller.passive.energy_j=-1",), "--set: controller.passive.energy_j: must be > 0"),
        (("controller.passive.speed_scale=1.5",),
         "--set: controller.passive.speed_scale: must be in (0, 1]"),
        (("controller.passive.flywheel_inertia_kgm2=0",),
         "--set: controller.passive.flywheel_inertia_kgm2: must be > 0"),
    ],
)  # fmt: skip
def test_a_mistake_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], sets: tuple[str, ...], line: str
) -> None:
    argv = ["simulate", "--out", str(tmp_path / "run"), "--no-figures",
            "--set", "controller.kind=passive"]  # fmt: skip
    for item in sets:
        argv += ["--set", item]
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"vfc-hil: error: {line}\n"
    assert not (tmp_path / "run").exists()


def test_an_energy_below_the_fields_is_refused_before_motion_and_stops_a_run_that_gets_there(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Ebar must exceed the arm's 1/2 V^T M V wherever it goes (0.19 J on the paper's task):
    `simulate` refuses it before motion (exit 2, one line, no run directory); the loop itself,
    without that check (a posture the precheck did not foresee), stops at the sample."""
    from vfc_hil.config import load_config
    from vfc_hil.rundir.samples import SampleLog
    from vfc_hil.runs.offline import simulate

    out = tmp_path / "run"
    argv = ["simulate", "-c", str(CONFIGS / "arm-passive.yaml"), "--out", str(out),
            "--no-figures", "--duration", "0.5",
            "--set", "controller.passive.energy_j=0.001"]  # fmt: skip
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "the field's kinetic energy on the arm (1/2 V^T M V) is 0.002849 J" in err
    assert not out.exists()
    cfg = load_config(CONFIGS / "arm-passive.yaml",
                      ["controller.passive.energy_j=0.001", "run.duration_s=0.5"])  # fmt: skip
    with SampleLog(tmp_path / "samples.csv", cfg.run.log_chunk_rows) as log:
        got = simulate(cfg, log)
    assert (got.outcome, got.stop_cycle) == ("stopped", 0)
    assert got.stop_reason is not None
    assert "reached controller.passive.energy_j (0.001 J)" in got.stop_reason


# --- the shipped configurations ----------------------------------------------------------------

# Measured (simulate, start-up enabling the drives with the gravity hold torque; steady state
# over the one whole lap from 5 s; arm-passive runs 30 s, as friction slows its lap to about
# 20 s): peak and rms e_C [m], mean tip speed [m/s], the largest and the 99th percentile torque
# step [N m], what the augmented energy lost by the end and the arm's largest share of it [J].
MEASURED: dict[str, dict[str, Any]] = {
    "arm-passive": {"peak": 11.28e-3, "rms": 5.855e-3, "speed": 0.0626,
                    "max": (1.90, 0.225), "p99": (1.05, 0.105), "lost": 26.77,
                    "arm_peak": 0.158},
    "arm-passive-observer": {"peak": 1.312e-3, "rms": 0.1888e-3, "speed": 0.0998,
                             "max": (2.35, 0.31), "p99": (1.55, 0.145), "lost": 0.0121,
                             "arm_peak": 0.1876},
}  # fmt: skip


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("passive")
    done = {}
    for config in MEASURED:
        out = base / config
        argv = ["simulate", "-c", str(CONFIGS / f"{config}.yaml"), "--out", str(out),
                "--no-figures"]  # fmt: skip
        assert main(argv) == 0
        done[config] = out
    return done


@pytest.mark.parametrize("config", list(MEASURED))
def test_the_figures_of_merit_of_each_shipped_config(runs: dict[str, Path], config: str) -> None:
    run_dir = runs[config]
    s = json.loads((run_dir / "summary.json").read_text())
    want = MEASURED[config]
    assert s["controller"] == "passive"
    assert_figures_of_merit(s, want)
    assert s["speed_mps"]["mean_ss"] == pytest.approx(want["speed"], rel=0.01)
    est = read_estimates(run_dir / FILENAME)
    assert est is not None
    energy = est["energy_j"]
    assert energy[0] == 2000.0  # the arm at rest, the flywheel holding all of Ebar
    assert energy[0] - energy[-1] == pytest.approx(want["lost"], rel=0.1)
    # The flywheel holds nearly all of it: the arm's share stays below 1e-4, and peaks at the
    # 0.19 J the field asks of it once a lap (0.16 J at the friction-slowed speed).
    flywheel = 0.5 * 1.0 * est["qd_f"] ** 2
    np.testing.assert_allclose(est["arm_energy_j"], energy - flywheel, atol=1e-9)
    assert np.max(est["arm_energy_j"] / energy) < 1e-4
    assert np.max(est["arm_energy_j"]) == pytest.approx(want["arm_peak"], rel=0.05)


def test_estimates_csv_holds_the_flywheel_after_the_observer(runs: dict[str, Path]) -> None:
    for config, names in (("arm-passive", "qd_f,energy_j,arm_energy_j"),
                          ("arm-passive-observer",
                           "d_hat1,d_hat2,qd_f,energy_j,arm_energy_j")):  # fmt: skip
        run_dir = runs[config]
        assert (run_dir / FILENAME).read_text().splitlines()[0] == f"t,cycle,{names}"
        est = read_estimates(run_dir / FILENAME)
        samples = read_samples(run_dir / "samples.csv")
        assert est is not None
        np.testing.assert_array_equal(est["cycle"], samples["cycle"])


def test_report_draws_the_flywheel_and_the_friction_estimates_apart(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(runs["arm-passive"]), "--out", str(tmp_path / "v")]) == 0
    assert main(["report", str(runs["arm-passive-observer"]), "--out", str(tmp_path / "o")]) == 0
    capsys.readouterr()
    assert (tmp_path / "v" / FLYWHEEL_PNG).stat().st_size > 0
    assert not (tmp_path / "v" / FRICTION_ESTIMATES_PNG).exists()
    assert (tmp_path / "o" / FLYWHEEL_PNG).stat().st_size > 0
    assert (tmp_path / "o" / FRICTION_ESTIMATES_PNG).stat().st_size > 0


# --- lockstep over the bus -------------------------------------------------------------------


def test_lockstep_run_with_the_passive_law_and_observer_equals_simulate(tmp_path: Path) -> None:
    """The law and its flywheel run in the service's loop: samples and estimates bit for bit."""
    args = ("--set", "controller.kind=passive", "--set",
            "controller.friction_compensation=observer", *SHORT)  # fmt: skip
    can_dir, _ = assert_lockstep_equals_simulate(tmp_path, *args)
    assert (
        (can_dir / FILENAME)
        .read_text()
        .startswith("t,cycle,d_hat1,d_hat2,qd_f,energy_j,arm_energy_j\n")
    )
