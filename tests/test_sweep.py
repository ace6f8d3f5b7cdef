"""`vfc-hil sweep`: the cases a grid or a suite makes, and the sweep of them in worker processes
or on a Dask cluster, each case a run directory that `simulate -c` repeats."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import CONFIGS, REPO
from tests.pipes import lines_until
from vfc_hil.cli.main import main
from vfc_hil.config import shipped
from vfc_hil.control.arm import CICESE
from vfc_hil.rundir.samples import read_samples
from vfc_hil.runs.sweep.cases import load_suite, make_cases, parse_grid
from vfc_hil.runs.sweep.progress import Progress
from vfc_hil.runs.sweep.shared import (
    FIGURES,
    NOT_RUN,
    REFUSED,
    TRUTH_FIGURES,
    CaseResult,
    Suite,
    SuiteCase,
    SweepError,
)
from vfc_hil.runs.sweep.table import TABLE_WIDTH, printed_table
from vfc_hil.runs.sweep.worker import figures_of_merit
from vfc_hil.runs.sweep.worst import described_worst, is_crossed, printed_worst, rank

ARM = str(CONFIGS / "arm.yaml")
SHORT = ("--set", "run.duration_s=2", "--no-figures")
# Whole laps from 5 s on: one lap of the paper's circle takes about 12.6 s.
ONE_LAP = ("--set", "run.duration_s=18", "--no-figures")
# What names how and when a run was made rather than what it computed.
INVOCATION_KEYS = ("wall_s", "config_source")


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _summary(run_dir: Path) -> dict[str, Any]:
    summary: dict[str, Any] = json.loads((run_dir / "summary.json").read_text())
    return summary


def _without(summary: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    return {k: v for k, v in summary.items() if k not in keys}


# --- the cases --------------------------------------------------------------------------------
def test_a_grid_is_the_cartesian_product_in_order_with_yaml_values() -> None:
    grid = parse_grid(
        [
            "controller.kind=inverse_dynamics,two_loop",
            "plant.encoder_counts_per_rev=[64000,40960],[1024000,655360]",
            "run.duration_s=2,1e-1",
        ]
    )
    assert [a.values for a in grid] == [
        ("inverse_dynamics", "two_loop"),
        ([64000, 40960], [1024000, 655360]),
        (2, 0.1),
    ]
    cases = make_cases(None, grid)
    assert [c.name for c in cases] == [
        f"kind={k},encoder_counts_per_rev={e},duration_s={d}"
        for k in ("inverse_dynamics", "two_loop")
        for e in ("64000x40960", "1024000x655360")
        for d in ("2", "0.1")
    ]
    assert cases[5].sets == (
        ("controller.kind", "two_loop"),
        ("plant.encoder_counts_per_rev", [64000, 40960]),
        ("run.duration_s", 0.1),
    )


def test_keys_that_end_alike_are_named_whole() -> None:
    grid = parse_grid(
        ["arm.mass_kg=[1,2]", "plant.arm.mass_kg=[3,4.5]", "field.radius_m=0.1", "run.x=[a b]"]
    )
    names = [c.name for c in make_cases(None, grid)]
    assert names == ["arm.mass_kg=1x2,plant.arm.mass_kg=3x4.5,radius_m=0.1,x=a-b"]


@pytest.mark.parametrize(
    ("items", "message"),
    [
        (["controller.kind"], "expected KEY=V1,V2"),
        (["controller.kind="], "expected KEY=V1,V2"),
        (["=1,2"], "expected KEY=V1,V2"),
        (["run.duration_s=[1,2"], "cannot parse"),
        (["run.duration_s=1,2", "run.duration_s=3"], "given twice"),
        (["run.duration_s=1,2,1"], "a value given twice"),
    ],
)
def test_a_bad_grid_is_a_sweep_error(items: list[str], message: str) -> None:
    with pytest.raises(SweepError, match=message):
        parse_grid(items)


def test_a_suite_crossed_with_a_grid(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text("run:\n  duration_s: 3\n")
    suite_file = tmp_path / "suite.yaml"
    suite_file.write_text(
        "schema: vfc-hil/suite/1\nbase: base.yaml\ncases:\n"
        "  - name: nominal\n"
        "  - name: no-coulomb\n    set: {plant.coulomb_friction: false}\n"
    )
    suite = load_suite(str(suite_file))
    assert suite.base == str(tmp_path / "base.yaml")  # relative to the suite file
    cases = make_cases(suite, parse_grid(["controller.kind=inverse_dynamics,two_loop"]))
    assert [(c.name, c.sets) for c in cases] == [
        ("nominal,kind=inverse_dynamics", (("controller.kind", "inverse_dynamics"),)),
        ("nominal,kind=two_loop", (("controller.kind", "two_loop"),)),
        (
            "no-coulomb,kind=inverse_dynamics",
            (("plant.coulomb_friction", False), ("controller.kind", "inverse_dynamics")),
        ),
        (
            "no-coulomb,kind=two_loop",
            (("plant.coulomb_friction", False), ("controller.kind", "two_loop")),
        ),
    ]
    assert [c.name for c in make_cases(suite, ())] == ["nominal", "no-coulomb"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("cases: [{name: a}]\n", "schema: must be vfc-hil/suite/1"),
        ("schema: vfc-hil/suite/1\ncases: []\n", "cases: a non-empty list"),
        ("schema: vfc-hil/suite/1\nextra: 1\ncases: [{name: a}]\n", "extra: unknown key"),
        ("schema: vfc-hil/suite/1\ncases: [{name: a}, {name: a}]\n", "given twice"),
        ("schema: vfc-hil/suite/1\ncases: [{name: a/b}]\n", "a directory name"),
        ("schema: vfc-hil/suite/1\ncases: [{name: a, sets: {}}]\n", "and nothing else"),
        ("schema: vfc-hil/suite/1\ncases: [{name: a, set: [1]}]\n", "a mapping of KEY.PATH"),
        ("schema: vfc-hil/suite/1\ncases: [{name: a\n", "invalid YAML"),
    ],
)
def test_a_bad_suite_is_a_sweep_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "suite.yaml"
    path.write_text(text)
    with pytest.raises(SweepError, match=message):
        load_suite(str(path))


# --- the sweep --------------------------------------------------------------------------------
def test_a_2x2_grid_gives_run_directories_that_simulate_repeats(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    grid = ("--grid", "controller.kind=inverse_dynamics,two_loop",
            "--grid", "plant.coulomb_friction=true,false")  # fmt: skip
    assert main(["sweep", "--config", ARM, *grid, *SHORT, "--workers", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    names = [
        f"kind={k},coulomb_friction={c}"
        for k in ("inverse_dynamics", "two_loop")
        for c in ("true", "false")
    ]
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == sorted(names)
    rows = _csv(out / "sweep.csv")
    assert [r["name"] for r in rows] == names
    for row in rows:
        run_dir = out / row["name"]
        swept = _summary(run_dir)
        assert swept["outcome"] == row["outcome"] == "completed"
        # The case's config.yaml repeats it: the same summary, the same log, byte for byte.
        again = tmp_path / f"again-{row['name']}"
        config = str(run_dir / "config.yaml")
        assert main(["simulate", "-c", config, "--out", str(again), "--no-figures"]) == 0
        assert _without(_summary(again), INVOCATION_KEYS) == _without(swept, INVOCATION_KEYS)
        assert (again / "samples.csv").read_bytes() == (run_dir / "samples.csv").read_bytes()
        # And it is the base with the case's overrides.
        direct = tmp_path / f"direct-{row['name']}"
        sets = ["--set", f"controller.kind={row['controller.kind']}",
                "--set", f"plant.coulomb_friction={row['plant.coulomb_friction']}"]  # fmt: skip
        assert main(["simulate", "-c", ARM, *sets, *SHORT, "--out", str(direct)]) == 0
        assert _without(_summary(direct), INVOCATION_KEYS) == _without(swept, INVOCATION_KEYS)
        assert json.loads(row["tau1_peak_nm"]) == swept["torque_nm"]["peak_abs"][0]
        assert json.loads(row["tau2_peak_nm"]) == swept["torque_nm"]["peak_abs"][1]
        assert row["e_c_peak_ss_m"] == ""  # 2 s: no whole lap, so no steady-state figures
        assert row["name"] in printed
    description = json.loads((out / "sweep.json").read_text())
    assert description["schema"] == "vfc-hil/sweep/1"
    assert description["base"] == ARM
    assert description["grid"] == [
        {"key": "controller.kind", "values": ["inverse_dynamics", "two_loop"]},
        {"key": "plant.coulomb_friction", "values": [True, False]},
    ]
    assert [c["name"] for c in description["cases"]] == names
    assert description["cases"][3]["set"] == {
        "controller.kind": "two_loop",
        "plant.coulomb_friction": False,
    }
    assert description["set"] == ["run.duration_s=2"]
    assert description["interrupted"] is False
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sweep_csv_holds_each_runs_figures_of_merit(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    grid = ("--grid", "controller.kind=inverse_dynamics,two_loop")
    assert (
        main(["sweep", "--config", ARM, *grid, *ONE_LAP, "--workers", "2", "--out", str(out)]) == 0
    )
    rows = _csv(out / "sweep.csv")
    assert list(rows[0]) == ["name", "controller.kind", "outcome", *FIGURES, *TRUTH_FIGURES,
                             "detail"]  # fmt: skip
    for row in rows:
        summary = _summary(out / row["name"])
        e, speed = summary["contour_error_m"], summary["speed_mps"]
        assert summary["steady_state_laps"] == 1
        assert json.loads(row["e_c_peak_ss_m"]) == e["peak_abs_ss"]
        assert json.loads(row["e_c_rms_ss_m"]) == e["rms_ss"]
        assert json.loads(row["settling_time_s"]) == summary["settling_time_s"]
        assert json.loads(row["speed_mean_ss_mps"]) == speed["mean_ss"]
        # The spread of the tip speed over the same whole laps as the summary's figures.
        samples = read_samples(out / row["name"] / "samples.csv")
        start, end = summary["steady_state_window_s"]
        inside = (samples["t"] >= start) & (samples["t"] < end)
        assert np.mean(samples["speed"][inside]) == pytest.approx(speed["mean_ss"], rel=1e-12)
        assert json.loads(row["speed_std_ss_mps"]) == speed["std_ss"]
        assert speed["std_ss"] == pytest.approx(float(np.std(samples["speed"][inside])), rel=1e-9)
        # The plant's truth beside the measured figures, from the same summary.
        truth = summary["truth"]
        assert json.loads(row["true_e_c_peak_ss_m"]) == truth["contour_error_m"]["peak_abs_ss"]
        assert json.loads(row["true_speed_std_ss_mps"]) == truth["speed_mps"]["std_ss"]
        assert row["outcome"] == "completed"
        assert row["detail"] == ""


def test_a_case_that_stops_or_is_refused_is_a_row(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    grid = ("--grid", "limits.torque_nm=[150,15],[150,3]", "--grid", "field.radius_m=0.2,0.6")
    assert main(["sweep", "--config", ARM, *grid, *SHORT, "--workers", "2", "--out", str(out)]) == 0
    rows = {r["name"]: r for r in _csv(out / "sweep.csv")}
    assert rows["torque_nm=150x15,radius_m=0.2"]["outcome"] == "completed"
    stopped = rows["torque_nm=150x3,radius_m=0.2"]
    summary = _summary(out / "torque_nm=150x3,radius_m=0.2")
    assert stopped["outcome"] == summary["outcome"] == "stopped"
    assert stopped["detail"] == summary["stop_reason"]
    assert stopped["detail"].startswith("torque saturated for ")
    for name in ("torque_nm=150x15,radius_m=0.6", "torque_nm=150x3,radius_m=0.6"):
        assert rows[name]["outcome"] == REFUSED
        assert "field.radius_m: the circle" in rows[name]["detail"]
        assert "the arm reaches 0.9 m" in rows[name]["detail"]
        assert not (out / name).exists()  # refused before motion: never run


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--grid", "plant.coulomb_frictio=true,false"],
         "case coulomb_frictio=true: --grid: plant.coulomb_frictio: unknown key (did you mean "
         "'coulomb_friction'?)"),
        (["--grid", "run.duration_s=1,-1"],
         "case duration_s=-1: --grid: run.duration_s: must be > 0"),
        (["--grid", "run.duration_s=1", "--set", "nosuch.key=1"],
         "case duration_s=1: --set: nosuch: unknown section"),
        ([], "nothing to sweep: give --grid KEY=V1,V2 or --suite FILE"),
        (["--grid", "run.duration_s=1", "--workers", "0"], "--workers 0: at least 1"),
        (["--grid", "run.duration_s=1", "--scheduler", "127.0.0.1:8786"],
         "--scheduler '127.0.0.1:8786': a Dask scheduler's tcp://HOST:PORT"),
        (["--suite", "nosuch"], "--suite nosuch: no such file, nor a shipped suite"),
    ],
)  # fmt: skip
def test_a_mistake_in_any_case_is_one_line_exit_2_and_nothing_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    out = tmp_path / "sweep"
    assert main(["sweep", "--config", ARM, *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vfc-hil: error: {message}")
    assert err.count("\n") == 1
    assert not out.exists()


def test_a_bad_key_in_the_last_suite_case_runs_none(tmp_path: Path, capsys) -> None:
    suite = tmp_path / "suite.yaml"
    suite.write_text(
        "schema: vfc-hil/suite/1\ncases:\n  - name: fine\n    set: {run.duration_s: 1}\n"
        "  - name: typo\n    set: {plant.encoder_count_per_rev: [1, 1]}\n"
    )
    out = tmp_path / "sweep"
    assert main(["sweep", "--config", ARM, "--suite", str(suite), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"vfc-hil: error: {suite} case typo: plant.encoder_count_per_rev: unknown key "
        "(did you mean 'encoder_counts_per_rev'?)\n"
    )
    assert not out.exists()


def test_a_directory_in_the_way_is_refused_before_anything_runs(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sweep"
    (out / "duration_s=1").mkdir(parents=True)
    (out / "duration_s=1" / "notes.txt").write_text("mine")
    assert main(["sweep", "-c", ARM, "--grid", "run.duration_s=1", "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"vfc-hil: error: {_not_a_sweep(out)}\n"
    assert sorted(p.name for p in out.rglob("*")) == ["duration_s=1", "notes.txt"]


# --- OUT: new, empty, or an earlier sweep's, which the sweep replaces ---------------------------
FAST = ("--set", "run.duration_s=0.5", "--no-figures")
KINDS = ("--grid", "controller.kind=inverse_dynamics,two_loop")


def _not_a_sweep(out: Path) -> str:
    return (
        f"--out {out}: not empty and not a vfc-hil sweep directory (no sweep.json or sweep.csv "
        "of ours): give another --out, or empty it"
    )


def _tree(root: Path) -> dict[str, bytes | None]:
    """Every entry under `root`, a file with its bytes (a directory None)."""
    return {
        str(p.relative_to(root)): p.read_bytes() if p.is_file() else None for p in root.rglob("*")
    }


@pytest.fixture(scope="module")
def earlier(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A sweep of two cases, for the tests to copy (module-wide: it takes a few seconds)."""
    out = tmp_path_factory.mktemp("earlier") / "sweep"
    assert main(["sweep", "-c", ARM, *KINDS, *FAST, "--workers", "2", "--out", str(out)]) == 0
    return out


def test_an_out_holding_a_users_file_is_refused_and_left_as_it_was(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "keep").write_text("my notes\n")
    assert main(["sweep", "-c", ARM, *KINDS, *FAST, "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"vfc-hil: error: {_not_a_sweep(out)}\n"
    assert _tree(out) == {"keep": b"my notes\n"}


def test_a_single_runs_directory_is_refused_and_left_as_it_was(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["simulate", "-c", ARM, *FAST, "--out", str(out)]) == 0
    before = _tree(out)
    capsys.readouterr()
    assert main(["sweep", "-c", ARM, *KINDS, *FAST, "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"vfc-hil: error: --out {out}: a single run's directory, not a vfc-hil sweep directory: "
        "give another --out\n"
    )
    assert _tree(out) == before


def test_the_out_check_comes_before_the_scheduler(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from tests.test_telemetry import free_port
    from vfc_hil.runs.sweep import dask_cluster

    monkeypatch.setattr(dask_cluster, "SCHEDULER_CONNECT_S", 1.0)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "keep").write_text("my notes\n")
    argv = ["sweep", "-c", ARM, *KINDS, *FAST, "--out", str(out),
            "--scheduler", f"tcp://127.0.0.1:{free_port()}"]  # fmt: skip
    assert main(argv) == 2
    assert capsys.readouterr().err == f"vfc-hil: error: {_not_a_sweep(out)}\n"
    assert _tree(out) == {"keep": b"my notes\n"}


def test_an_earlier_sweep_is_replaced_by_the_new_one_whole(
    tmp_path: Path, earlier: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    shutil.copytree(earlier, out)
    (out / "sweep.json.tmp").write_text("{")  # a sweep.json it was writing when it ended
    assert (out / "kind=inverse_dynamics" / "summary.json").is_file()
    capsys.readouterr()
    grid = ("--grid", "controller.kind=two_loop")
    assert main(["sweep", "-c", ARM, *grid, *FAST, "--workers", "1", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "kind=two_loop", "sweep.csv", "sweep.json", "sweep.png"
    ]  # fmt: skip
    assert [r["name"] for r in _csv(out / "sweep.csv")] == ["kind=two_loop"]
    assert [c["name"] for c in json.loads((out / "sweep.json").read_text())["cases"]] == [
        "kind=two_loop"
    ]
    assert _summary(out / "kind=two_loop")["controller"] == "two_loop"
    assert capsys.readouterr().out.splitlines()[-1].startswith("sweep: 1 case in ")


@pytest.mark.parametrize(
    ("mine", "named"),
    [
        ("keep", "keep"),
        ("kind=two_loop/notes.txt", "kind=two_loop/notes.txt"),
        ("kind=two_loop/sub/x.png", "kind=two_loop/sub"),
        ("kind=older/summary.json", "kind=older"),  # a case directory sweep.json does not list
    ],
)
def test_an_earlier_sweep_holding_a_users_file_is_refused_and_nothing_goes(
    tmp_path: Path, earlier: Path, capsys: pytest.CaptureFixture[str], mine: str, named: str
) -> None:
    out = tmp_path / "sweep"
    shutil.copytree(earlier, out)
    (out / mine).parent.mkdir(parents=True, exist_ok=True)
    (out / mine).write_text("mine\n")
    before = _tree(out)
    grid = ("--grid", "controller.kind=two_loop")
    assert main(["sweep", "-c", ARM, *grid, *FAST, "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"vfc-hil: error: --out {out}: holds {named}, which the earlier sweep there did not "
        "make: move it, or give another --out\n"
    )
    assert _tree(out) == before


# --- ending it ----------------------------------------------------------------------------------
def _children(pid: int) -> dict[int, str]:
    """The processes whose parent is `pid`, each with its start time (against PID reuse)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[1]) == pid:
            found[int(entry.name)] = fields[19]
    return found


def _kill_if_running(proc: subprocess.Popen[str] | None) -> None:
    """A sweep the test started, killed if it still runs (the test failed before its end)."""
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait(10)


def _alive(pid: int, started: str) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    fields = stat[stat.rindex(")") + 2 :].split()
    return fields[19] == started and fields[0] != "Z"


def test_sigterm_mid_sweep_ends_every_worker_keeps_what_finished_and_exits_130(
    tmp_path: Path,
) -> None:
    out = tmp_path / "sweep"
    # Two short cases finish first; the two long ones (minutes) are running at the signal.
    argv = [sys.executable, "-m", "vfc_hil", "sweep", "-c", ARM, "--out", str(out),
            "--grid", "run.duration_s=0.5,900",
            "--grid", "controller.kind=inverse_dynamics,two_loop",
            "--workers", "2", "--no-figures"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    children: dict[int, str] = {}
    try:
        assert proc.stderr is not None
        lines_until(proc.stderr, lambda line: "sweep: 2/4 " in line, 120)
        children = _children(proc.pid)
        assert len(children) >= 2  # the two workers (and multiprocessing's resource tracker)
        time.sleep(0.5)  # the long cases under way
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=30)
        deadline = time.monotonic() + 10
        while any(_alive(p, s) for p, s in children.items()) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = [p for p, s in children.items() if _alive(p, s)]
    finally:
        _kill_if_running(proc)
        for pid, started in children.items():  # only if the test failed: none of ours left
            if _alive(pid, started):
                os.kill(pid, signal.SIGKILL)
    assert proc.returncode == 130, stderr
    assert not left
    rows = {r["name"]: r for r in _csv(out / "sweep.csv")}
    assert [
        rows[f"duration_s=0.5,kind={k}"]["outcome"] for k in ("inverse_dynamics", "two_loop")
    ] == [
        "completed",
        "completed",
    ]
    for kind in ("inverse_dynamics", "two_loop"):
        assert rows[f"duration_s=900,kind={kind}"]["outcome"] in ("interrupted", NOT_RUN)
        assert not (out / f"duration_s=900,kind={kind}" / "summary.json").exists()
    assert json.loads((out / "sweep.json").read_text())["interrupted"] is True
    assert "duration_s=0.5,kind=two_loop" in stdout
    assert stderr.endswith(f"vfc-hil: interrupted; the cases that finished are kept in {out}\n")


def test_a_case_simulate_refuses_is_a_failed_row_not_an_earlier_summary(tmp_path: Path) -> None:
    from vfc_hil.runs.sweep.shared import FAILED, Task
    from vfc_hil.runs.sweep.worker import run_case

    run_dir = tmp_path / "case"
    assert main(["simulate", "-c", ARM, *SHORT, "--out", str(run_dir)]) == 0  # an earlier run
    task = Task("case", str(run_dir), ARM, ("field.radius_m=0.6",))
    result = run_case(task)
    assert result.outcome == FAILED
    assert result.exit_code == 2
    assert result.detail.startswith("--set: field.radius_m: the circle (centre 0.318, 0.318 m")
    assert result.figures == {}


def test_progress_is_a_line_in_place_on_a_terminal_and_lines_otherwise() -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    done = CaseResult("a", "completed", "", {"e_c_peak_ss_m": 0.00123})
    stopped = CaseResult("b", "stopped", "why")
    plain = io.StringIO()
    progress = Progress(2, plain)
    progress.start()
    progress.case(done)
    progress.case(stopped)
    progress.end()
    assert plain.getvalue() == (
        "sweep: 1/2 a: completed, peak |e_C| 1.23 mm\nsweep: 2/2 b: stopped\n"
    )
    tty = Tty()
    progress = Progress(2, tty)
    progress.start()
    progress.case(done)
    progress.case(stopped)
    progress.end()
    frames = tty.getvalue().split("\r")[1:]
    assert [f.split("]")[1].split(",")[0] for f in frames] == [" 0/2", " 1/2", " 2/2"]
    assert frames[-1].startswith("sweep [" + "#" * Progress.BAR + "]")
    assert ", 1 not completed, " in frames[-1]
    assert tty.getvalue().endswith("\n")
    assert tty.getvalue().count("\n") == 1
    # A line said meanwhile (a worker lost) takes the bar's line, and the bar is drawn under it.
    tty = Tty()
    progress = Progress(2, tty)
    progress.say("sweep: before")
    progress.start()
    progress.say("sweep: worker lost")
    progress.end()
    progress.say("sweep: after")
    said = tty.getvalue().split("\r")
    assert said[0] == "sweep: before\n"
    assert said[1].startswith("sweep [" + "." * Progress.BAR + "] 0/2, ")
    assert said[2] == "sweep: worker lost\x1b[K\n"
    assert said[3].startswith("sweep [" + "." * Progress.BAR + "] 0/2, ")
    assert said[3].endswith(" s\nsweep: after\n")


def test_the_truth_columns_come_from_the_summarys_truth(tmp_path: Path) -> None:
    summary = {
        "contour_error_m": {"peak_abs_ss": 1e-3, "rms_ss": 2e-4},
        "settling_time_s": 3.0,
        "speed_mps": {"mean_ss": 0.1},
        "torque_nm": {"peak_abs": [40.0, 4.0]},
        "steady_state_window_s": [1.0, 3.0],
        "truth": {"contour_error_m": {"peak_abs_ss": 5e-4}, "speed_mps": {"mean_ss": 0.1}},
    }
    (tmp_path / "samples.csv").write_text("t,speed\n0.5,9\n1.0,0.1\n2.0,0.3\n3.0,9\n")
    (tmp_path / "truth.csv").write_text("t,cycle,speed\n0.5,0,9\n1.0,1,0.2\n2.0,2,0.2\n3.0,3,9\n")
    figures = figures_of_merit(summary, tmp_path)
    assert figures["speed_std_ss_mps"] == pytest.approx(0.1, abs=1e-15)
    assert figures["true_e_c_peak_ss_m"] == 5e-4
    assert figures["true_speed_std_ss_mps"] == 0.0
    cases = make_cases(None, parse_grid(["controller.kind=two_loop"]))
    results = {cases[0].name: CaseResult(cases[0].name, "completed", "", figures)}
    assert printed_table(cases, results, truth=True).splitlines() == [
        "case           outcome    peak mm  rms mm  true peak  std mm/s  tau1/2 Nm",
        "kind=two_loop  completed  1        0.2     0.5        100       40/4",
    ]


# Figures as the robustness suite gives them (README), and the widest a figure prints: 3
# significant digits with an exponent, a torque pair of them.
TYPICAL: dict[str, float | None] = {
    "e_c_peak_ss_m": 6.94e-3, "e_c_rms_ss_m": 1.16e-3, "speed_std_ss_mps": 18.08e-3,
    "tau1_peak_nm": 45.6, "tau2_peak_nm": 5.67, "true_e_c_peak_ss_m": 6.53e-3,
}  # fmt: skip
WIDEST: dict[str, float | None] = {name: 1.23456e3 for name in (*FIGURES, *TRUTH_FIGURES)}


def _table_of(cases: Any, figures: dict[str, float | None]) -> list[str]:
    """The printed table of these cases, every other one interrupted (the widest outcome)."""
    results = {
        c.name: CaseResult(c.name, "interrupted", "") if i % 2 else CaseResult(
            c.name, "completed", "", figures)
        for i, c in enumerate(cases)
    }  # fmt: skip
    return printed_table(cases, results, truth=True).splitlines()


@pytest.mark.parametrize("suite", shipped.suite_names())
def test_the_printed_table_of_a_shipped_suite_and_a_grid_fits_100_columns(suite: str) -> None:
    cases = make_cases(load_suite(suite), parse_grid(["controller.kind=inverse_dynamics,two_loop"]))
    lines = _table_of(cases, TYPICAL)
    assert max(map(len, lines)) <= TABLE_WIDTH
    assert len(lines) == 1 + len(cases)  # a line per case: no name needed a line of its own
    assert [line.split()[0] for line in lines[1:]] == [c.name for c in cases]
    assert lines[1].split()[1:] == ["completed", "6.94", "1.16", "6.53", "18.1", "45.6/5.67"]
    assert lines[2].split()[1:] == ["interrupted"]
    # The widest figures leave less room for the names: the longer ones get a line of their own.
    lines = _table_of(cases, WIDEST)
    assert max(map(len, lines)) <= TABLE_WIDTH
    assert [line.split()[0] for line in lines[1:] if not line.startswith(" ")] == [
        c.name for c in cases
    ]  # each whole, in order
    assert lines[1:4] == [
        "nominal,kind=inverse_dynamics",
        " " * 29 + "completed    1.23e+06  1.23e+06  1.23e+06   1.23e+06  1.23e+03/1.23e+03",
        "nominal,kind=two_loop        interrupted",
    ]


def test_the_printed_table_of_a_grid_with_long_names_fits_100_columns() -> None:
    grid = parse_grid(["controller.kind=inverse_dynamics,two_loop",
                       "plant.encoder_counts_per_rev=[64000,40960],[1024000,655360]"])  # fmt: skip
    figures = ("completed    6.94     1.16    6.53       18.1      45.6/5.67",
               "interrupted")  # fmt: skip
    assert _table_of(make_cases(None, grid), TYPICAL) == [
        "case" + " " * 36 + "outcome      peak mm  rms mm  true peak  std mm/s  tau1/2 Nm",
        "kind=inverse_dynamics,encoder_counts_per_rev=64000x40960",
        " " * 40 + figures[0],
        "kind=inverse_dynamics,encoder_counts_per_rev=1024000x655360",
        " " * 40 + figures[1],
        "kind=two_loop,encoder_counts_per_rev=64000x40960",
        " " * 40 + figures[0],
        "kind=two_loop,encoder_counts_per_rev=1024000x655360",
        " " * 40 + figures[1],
    ]


# --- the worst case and the median ----------------------------------------------------------
SMALL_SUITE = Suite("small.yaml", "arm", (
    SuiteCase("nominal", ()),
    SuiteCase("heavy", (("plant.arm.mass_kg", [23.902, 5.82]),)),
    SuiteCase("late", (("plant.actuation_delay_cycles", 3), ("plant.friction.model", "stribeck"))),
))  # fmt: skip


def _peak(name: str, peak_m: float) -> CaseResult:
    return CaseResult(name, "completed", "", {"e_c_peak_ss_m": peak_m})


def test_the_worst_and_the_median_of_a_suite_with_the_worst_cases_keys() -> None:
    cases = make_cases(SMALL_SUITE, ())
    results = {"nominal": _peak("nominal", 4.3e-3), "heavy": _peak("heavy", 4.5e-3),
               "late": _peak("late", 6.9e-3)}  # fmt: skip
    assert printed_worst(rank(cases, results), is_crossed(cases)) == [
        "sweep: the steady-state peak |e_C| of the 3 cases:",
        "cases  median mm  worst mm  not completed  worst case",
        "all    4.5        6.9       none           late",
        "sweep: late sets:",
        "  plant.actuation_delay_cycles=3",
        "  plant.friction.model=stribeck",
    ]
    # Of an even count, the mean of the middle two; the base itself sets no key.
    results = {"nominal": _peak("nominal", 7.0e-3), "heavy": _peak("heavy", 4.0e-3),
               "late": CaseResult("late", "completed", "", {"e_c_peak_ss_m": None})}  # fmt: skip
    assert printed_worst(rank(cases, results), is_crossed(cases)) == [
        "sweep: the steady-state peak |e_C| of the 3 cases:",
        "cases  median mm  worst mm  not completed  worst case",
        "all    5.5        7         none           nominal",
        "sweep: left out, without a steady-state peak: 1 completed",
        "sweep: nominal sets no key: the base",
    ]


def test_a_case_that_did_not_complete_is_the_worst_and_the_median_may_be_one() -> None:
    cases = make_cases(SMALL_SUITE, ())
    results = {"nominal": _peak("nominal", 4.3e-3),
               "heavy": CaseResult("heavy", "stopped", "torque saturated for 0.5 s"),
               "late": CaseResult("late", "error", "Traceback")}  # fmt: skip
    assert printed_worst(rank(cases, results), is_crossed(cases))[1:4] == [
        "cases  median mm      worst mm  not completed       worst case",
        "all    not completed  stopped   1 stopped, 1 error  heavy",  # the first not completed
        "sweep: heavy sets:",
    ]
    results["late"] = CaseResult("late", NOT_RUN, "the sweep was ended before it started")
    results["heavy"] = _peak("heavy", 9.0e-3)
    assert printed_worst(rank(cases, results), is_crossed(cases))[2:4] == [
        "all    6.65       9         none           heavy",
        "sweep: left out, without a steady-state peak: 1 not run",
    ]


def test_a_grid_across_a_suite_gives_each_grid_points_worst_and_median() -> None:
    """Each grid point is an option over the suite's plants: its row, the worst's keys once."""
    cases = make_cases(SMALL_SUITE, parse_grid(["controller.kind=inverse_dynamics,two_loop"]))
    peaks = {"nominal,kind=inverse_dynamics": 4.3e-3, "nominal,kind=two_loop": 4.4e-3,
             "heavy,kind=inverse_dynamics": 4.6e-3, "heavy,kind=two_loop": 0.11e-3,
             "late,kind=inverse_dynamics": 6.9e-3}  # fmt: skip
    results = {name: _peak(name, v) for name, v in peaks.items()}
    results["late,kind=two_loop"] = CaseResult("late,kind=two_loop", "stopped", "limits")
    groups = rank(cases, results)
    assert printed_worst(groups, is_crossed(cases)) == [
        "sweep: the steady-state peak |e_C| of each grid point's 3 suite cases:",
        "grid point             median mm  worst mm  not completed  worst case",
        "kind=inverse_dynamics  4.6        6.9       none           late",
        "kind=two_loop          4.4        stopped   1 stopped      late",
        "sweep: late sets:",  # the suite case's keys: the grid point's are its row
        "  plant.actuation_delay_cycles=3",
        "  plant.friction.model=stribeck",
    ]
    assert described_worst(groups) == [
        {"option": "kind=inverse_dynamics", "grid_point": {"controller.kind": "inverse_dynamics"},
         "cases": 3, "median_e_c_peak_ss_m": 4.6e-3,
         "worst": {"name": "late,kind=inverse_dynamics", "suite_case": "late",
                   "outcome": "completed", "detail": "", "e_c_peak_ss_m": 6.9e-3,
                   "set": {"plant.actuation_delay_cycles": 3, "plant.friction.model": "stribeck"}},
         "not_completed": {}, "left_out": []},
        {"option": "kind=two_loop", "grid_point": {"controller.kind": "two_loop"},
         "cases": 3, "median_e_c_peak_ss_m": 4.4e-3,
         "worst": {"name": "late,kind=two_loop", "suite_case": "late", "outcome": "stopped",
                   "detail": "limits", "e_c_peak_ss_m": None,
                   "set": {"plant.actuation_delay_cycles": 3, "plant.friction.model": "stribeck"}},
         "not_completed": {"stopped": 1}, "left_out": []},
    ]  # fmt: skip


def test_a_long_grid_points_row_in_the_worst_table_keeps_to_100_columns() -> None:
    grid = parse_grid(["controller.kind=inverse_dynamics",
                       "controller.friction_compensation=adaptive,observer"])  # fmt: skip
    cases = make_cases(SMALL_SUITE, grid)
    results = {c.name: CaseResult(c.name, "stopped", "limits") for c in cases}
    results["heavy,kind=inverse_dynamics,friction_compensation=observer"] = _peak("x", 1.25e-3)
    lines = printed_worst(rank(cases, results), is_crossed(cases))
    assert max(map(len, lines)) <= TABLE_WIDTH
    assert lines[1:6] == [
        "grid point" + " " * 40 + "median mm      worst mm  not completed  worst case",
        "kind=inverse_dynamics,friction_compensation=adaptive",
        " " * 50 + "not completed  stopped   3 stopped      nominal",
        "kind=inverse_dynamics,friction_compensation=observer",
        " " * 50 + "not completed  stopped   2 stopped      nominal",
    ]


def test_a_sweep_prints_its_worst_case_after_the_table_and_keeps_it_in_sweep_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    suite = tmp_path / "suite.yaml"
    suite.write_text(
        "schema: vfc-hil/suite/1\nbase: " + ARM + "\ncases:\n  - name: nominal\n"
        "  - name: coulomb-x2\n    set: {plant.arm.coulomb_friction_nm: [14.34, 3.468]}\n"
    )
    out = tmp_path / "sweep"
    argv = ["sweep", "--suite", str(suite), "--grid", "controller.kind=inverse_dynamics,two_loop",
            *ONE_LAP, "--workers", "2", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out.splitlines()
    rows = {r["name"]: r for r in _csv(out / "sweep.csv")}
    peak = {name: float(r["e_c_peak_ss_m"]) for name, r in rows.items()}
    expected = []
    for kind in ("inverse_dynamics", "two_loop"):
        mine = [peak[f"{c},kind={kind}"] for c in ("nominal", "coulomb-x2")]
        assert mine[1] > mine[0]  # twice the friction no compensation is told of
        expected.append([f"kind={kind}", f"{sum(mine) / 2 * 1e3:.3g}", f"{max(mine) * 1e3:.3g}",
                         "none", "coulomb-x2"])  # fmt: skip
    table = printed.index("sweep: the steady-state peak |e_C| of each grid point's 2 suite cases:")
    assert printed[table - 1].split()[:2] == ["coulomb-x2,kind=two_loop", "completed"]  # the table
    head = [cell.strip() for cell in printed[table + 1].split("  ") if cell]
    assert head == ["grid point", "median mm", "worst mm", "not completed", "worst case"]
    assert [line.split() for line in printed[table + 2 : table + 4]] == expected
    assert printed[table + 4 :] == [
        "sweep: coulomb-x2 sets:",
        "  plant.arm.coulomb_friction_nm=[14.34,3.468]",
        f"sweep: 4 cases in {printed[-1].split(' in ')[1]}",
    ]
    described = json.loads((out / "sweep.json").read_text())["worst_and_median"]
    assert [(g["option"], g["worst"]["name"], g["worst"]["e_c_peak_ss_m"]) for g in described] == [
        (f"kind={k}", f"coulomb-x2,kind={k}", peak[f"coulomb-x2,kind={k}"])
        for k in ("inverse_dynamics", "two_loop")
    ]


# --- Dask ----------------------------------------------------------------------------------
def _listening(pids: set[int]) -> list[tuple[str, int]]:
    """(address hex, port) of every listening TCP socket of these processes."""
    inodes: set[str] = set()
    for pid in pids:
        with_fd = Path(f"/proc/{pid}/fd")
        try:
            links = [os.readlink(fd) for fd in with_fd.iterdir()]
        except OSError:
            continue
        inodes |= {link[8:-1] for link in links if link.startswith("socket:[")}
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            parts = line.split()
            local, state, inode = parts[1], parts[3], parts[9]
            if state == "0A" and inode in inodes:  # LISTEN
                address, port = local.split(":")
                found.append((address, int(port, 16)))
    return found


LOOPBACK_HEX = {
    "0100007F",  # 127.0.0.1
    "00000000000000000000000001000000",  # ::1
    "0000000000000000FFFF00000100007F",  # ::ffff:127.0.0.1
}


def _descendants(pid: int) -> set[int]:
    found = {pid}
    frontier = [pid]
    for _ in range(10):  # a process tree of bounded depth: client, nanny, worker
        frontier = [c for p in frontier for c in _children(p)]
        found |= set(frontier)
        if not frontier:
            break
    return found


def test_the_dask_path_gives_the_same_table_as_the_process_pool(tmp_path: Path) -> None:
    from distributed import Client, LocalCluster

    grid = ("--grid", "controller.kind=inverse_dynamics,two_loop",
            "--grid", "plant.coulomb_friction=true,false")  # fmt: skip
    pool = tmp_path / "pool"
    assert main(["sweep", "-c", ARM, *grid, *SHORT, "--workers", "2", "--out", str(pool)]) == 0
    cluster = client = None
    try:
        cluster = LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1,
                               processes=True, dashboard_address=None)  # fmt: skip
        client = Client(cluster.scheduler_address)
        sockets = _listening(_descendants(os.getpid()))
        assert sockets  # the scheduler's and the workers'
        assert all(address in LOOPBACK_HEX for address, _ in sockets), sockets
        dask = tmp_path / "dask"
        argv = ["sweep", "-c", ARM, *grid, *SHORT, "--scheduler", cluster.scheduler_address,
                "--out", str(dask)]  # fmt: skip
        assert main(argv) == 0
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    assert (dask / "sweep.csv").read_bytes() == (pool / "sweep.csv").read_bytes()
    for row in _csv(dask / "sweep.csv"):
        assert (dask / row["name"] / "samples.csv").read_bytes() == (
            pool / row["name"] / "samples.csv"
        ).read_bytes()
    description = json.loads((dask / "sweep.json").read_text())
    assert description["scheduler"].startswith("tcp://127.0.0.1:")
    assert "distributed" in description["versions"]


def test_sigterm_ends_a_dask_sweep_with_130_and_the_finished_rows(tmp_path: Path) -> None:
    from distributed import LocalCluster

    out = tmp_path / "sweep"
    cluster = proc = None
    try:
        cluster = LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1,
                               processes=True, dashboard_address=None)  # fmt: skip
        argv = [sys.executable, "-m", "vfc_hil", "sweep", "-c", ARM, "--out", str(out),
                "--grid", "run.duration_s=0.5,900",
                "--grid", "controller.kind=inverse_dynamics,two_loop",
                "--scheduler", cluster.scheduler_address, "--no-figures"]  # fmt: skip
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        assert proc.stderr is not None
        lines_until(proc.stderr, lambda line: "sweep: 2/4 " in line, 120)
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=30)
    finally:
        _kill_if_running(proc)
        if cluster is not None:
            cluster.close()  # its workers, and the long cases still running on them, end here
    assert proc.returncode == 130, stderr
    rows = {r["name"]: r["outcome"] for r in _csv(out / "sweep.csv")}
    assert rows == {
        "duration_s=0.5,kind=inverse_dynamics": "completed",
        "duration_s=0.5,kind=two_loop": "completed",
        "duration_s=900,kind=inverse_dynamics": "interrupted",
        "duration_s=900,kind=two_loop": "interrupted",
    }


def test_an_unreachable_scheduler_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from tests.test_telemetry import free_port
    from vfc_hil.runs.sweep import dask_cluster

    monkeypatch.setattr(dask_cluster, "SCHEDULER_CONNECT_S", 1.0)

    out = tmp_path / "sweep"
    argv = ["sweep", "-c", ARM, "--grid", "run.duration_s=1", "--out", str(out),
            "--scheduler", f"tcp://127.0.0.1:{free_port()}"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("vfc-hil: error: --scheduler tcp://127.0.0.1:")
    assert "cannot connect" in err
    assert err.count("\n") == 1
    assert not out.exists()


def _dask_versions(monkeypatch: pytest.MonkeyPatch, change: Any) -> None:
    """Client.get_versions as Dask answers it, then changed by `change(versions)`."""
    from distributed import Client

    original = Client.get_versions

    def changed(self: Any, *args: Any, **kwargs: Any) -> Any:
        versions = original(self, *args, **kwargs)
        change(versions)
        return versions

    monkeypatch.setattr(Client, "get_versions", changed)


def test_the_cluster_is_said_before_the_cases_and_its_versions_checked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from distributed import Client, LocalCluster

    from vfc_hil import __version__

    cluster = client = None
    try:
        cluster = LocalCluster(host="127.0.0.1", n_workers=1, threads_per_worker=1,
                               processes=True, dashboard_address="127.0.0.1:0")  # fmt: skip
        client = Client(cluster.scheduler_address)
        address = cluster.scheduler_address
        info = client.scheduler_info()
        (worker,) = info["workers"]
        dashboard = f"http://127.0.0.1:{info['services']['dashboard']}/status"
        argv = ["sweep", "-c", ARM, "--grid", "run.duration_s=0.25", "--no-figures",
                "--scheduler", address]  # fmt: skip

        # A worker with another vfc-hil would run other code than this one's: refused.
        def other_vfc_hil(versions: Any) -> None:
            versions["workers"][worker]["packages"]["vfc-hil"] = "0.0.1"

        _dask_versions(monkeypatch, other_vfc_hil)
        out = tmp_path / "refused"
        assert main([*argv, "--out", str(out)]) == 2
        assert capsys.readouterr().err == (
            f"vfc-hil: error: --scheduler {address}: vfc-hil {__version__} here, but 0.0.1 on "
            f"{worker}: the workers run the cases with theirs and the scheduler unpickles them: "
            "install this one on the scheduler and every worker\n"
        )
        assert not out.exists()

        # Another numpy is a warning, and the sweep runs; a scheduler with bokeh has a dashboard.
        def other_numpy(versions: Any) -> None:
            versions["workers"][worker]["packages"]["numpy"] = "1.26.4"
            versions["scheduler"]["packages"]["bokeh"] = "3.8.0"

        monkeypatch.undo()
        _dask_versions(monkeypatch, other_numpy)
        out = tmp_path / "warned"
        assert main([*argv, "--out", str(out)]) == 0
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"sweep: on the Dask scheduler {address}",
        f"sweep: its dashboard: {dashboard}",
        f"sweep: 1 worker, 1 thread: {worker} (0)",
        f"vfc-hil: warning: --scheduler {address}: versions differ from this client's: numpy "
        f"{np.__version__} here, 1.26.4 on {worker}: the sweep runs, but a case may not give "
        "there what it gives here",
        "sweep: 1/1 duration_s=0.25: completed",
    ]
    assert [r["outcome"] for r in _csv(out / "sweep.csv")] == ["completed"]


def test_a_worker_killed_mid_sweep_is_said_and_its_case_run_again_gives_the_same_run(
    tmp_path: Path,
) -> None:
    from distributed import Client, LocalCluster

    out = tmp_path / "sweep"
    long_case = "duration_s=60"  # some seconds of wall time: running when its worker is killed
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cluster = client = proc = None
    workers: list[subprocess.Popen[bytes]] = []
    try:
        cluster = LocalCluster(host="127.0.0.1", n_workers=0, processes=True,
                               dashboard_address="127.0.0.1:0")  # fmt: skip
        address = cluster.scheduler_address
        for name in ("w0", "w1"):  # processes of our own, no nanny to start them again
            log = (tmp_path / f"{name}.log").open("wb")
            workers.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--name", name,
                 "--no-nanny", "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                 "--local-directory", str(tmp_path / name)],
                stdout=log, stderr=log, env=env))  # fmt: skip
            log.close()
        client = Client(address)
        client.wait_for_workers(2, timeout=60)
        pids = client.run(os.getpid)
        assert sorted(pids.values()) == sorted(w.pid for w in workers)
        names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
        argv = [sys.executable, "-m", "vfc_hil", "sweep", "-c", ARM, "--out", str(out),
                "--grid", "run.duration_s=0.5,60", "--scheduler", address,
                "--no-figures"]  # fmt: skip
        proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        assert proc.stderr is not None
        said = lines_until(proc.stderr, lambda line: "sweep: 1/2 " in line, 120)
        deadline = time.monotonic() + 60
        while not (out / long_case / "samples.csv").exists():  # under way: begun, not ended
            assert time.monotonic() < deadline
            assert proc.poll() is None
            time.sleep(0.05)
        (victim,) = [w for w, keys in client.processing().items() if keys]
        os.kill(pids[victim], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        _kill_if_running(proc)
        if client is not None:
            client.close()
        for worker in workers:
            worker.terminate()
        for worker in workers:
            try:
                worker.wait(10)
            except subprocess.TimeoutExpired:
                worker.kill()
                worker.wait(10)
        if cluster is not None:
            cluster.close()
    assert proc.returncode == 0, stderr
    labels = ", ".join(f"{a} ({n})" for a, n in sorted(names.items()))
    assert said == [
        f"sweep: on the Dask scheduler {address}\n",  # no bokeh here: no dashboard
        f"sweep: 2 workers, 2 threads: {labels}\n",
        "sweep: 1/2 duration_s=0.5: completed\n",
    ]
    assert stderr.splitlines()[0] == (
        f"sweep: worker {victim} ({names[victim]}) lost, holding {long_case}: Dask gives it to "
        "the other workers"
    )
    assert stderr.splitlines()[1].startswith(f"sweep: 2/2 {long_case}: completed, peak |e_C| ")
    assert stdout.splitlines()[-2] == (
        "sweep: run again from the start after a lost worker (simulate is deterministic: the "
        f"same files): {long_case}"
    )
    assert [r["outcome"] for r in _csv(out / "sweep.csv")] == ["completed", "completed"]
    # The case run again is the run one simulate gives: the killed attempt's files replaced.
    direct = tmp_path / "direct"
    assert main(["simulate", "-c", ARM, "--set", "run.duration_s=60", "--no-figures",
                 "--out", str(direct)]) == 0  # fmt: skip
    assert (out / long_case / "samples.csv").read_bytes() == (direct / "samples.csv").read_bytes()
    assert _without(_summary(out / long_case), INVOCATION_KEYS) == _without(
        _summary(direct), INVOCATION_KEYS
    )
    assert sorted(p.name for p in (out / long_case).iterdir()) == sorted(
        p.name for p in direct.iterdir()
    )


def test_the_cluster_lines_name_the_workers_in_one_line_and_say_when_there_are_none() -> None:
    from vfc_hil.runs.sweep.cluster_info import NAMES_LISTED, cluster_lines

    assert cluster_lines("tcp://10.0.0.1:8786", None, {}) == [
        "sweep: on the Dask scheduler tcp://10.0.0.1:8786",
        "vfc-hil: warning: the scheduler has no workers yet: the cases wait until one joins "
        "(Ctrl-C ends the sweep)",
    ]
    many = {f"tcp://10.0.0.{i + 10}:9000": {"name": f"tcp://10.0.0.{i + 10}:9000", "nthreads": 4}
            for i in range(NAMES_LISTED + 3)}  # fmt: skip
    lines = cluster_lines("tcp://10.0.0.1:8786", "http://10.0.0.1:8787/status", many)
    named = ", ".join(sorted(many)[:NAMES_LISTED])
    assert lines[1:] == [
        "sweep: its dashboard: http://10.0.0.1:8787/status",
        f"sweep: 11 workers, 44 threads: {named} and 3 more",
    ]


def _packages(**changed: str | None) -> dict[str, Any]:
    here = {"python": "3.11.7.final.0", "numpy": "2.4.6", "vfc-hil": "0.1.0", "dask": "2026.11.0",
            "distributed": "2026.11.0", "msgpack": "1.2.4", "cloudpickle": "3.1.3",
            "tornado": "6.6.2", "toolz": "1.2.0", "pandas": "3.1.2"}  # fmt: skip
    return {"host": {}, "packages": {**here, **changed}}


@pytest.mark.parametrize(
    ("scheduler", "workers", "error", "warning"),
    [
        ({}, {}, None, None),
        ({"pandas": None, "numpy": "1.26.4"}, {"pandas": "2.0.0"}, None, None),  # not used here
        ({"vfc-hil": None}, {}, "vfc-hil 0.1.0 here, but none on the scheduler: the workers "
         "run the cases with theirs and the scheduler unpickles them: install this one on the "
         "scheduler and every worker", None),
        ({"vfc-hil": "0.2.0"}, {}, None, "versions differ from this client's: vfc-hil 0.1.0 "
         "here, 0.2.0 on the scheduler: the sweep runs, but a case may not give there what it "
         "gives here"),
        ({"distributed": "2026.10.0"}, {"python": "3.12.1.final.0"}, None,
         "versions differ from this client's: python 3.11.7 here, 3.12.1 on tcp://a, tcp://b; "
         "distributed 2026.11.0 here, 2026.10.0 on the scheduler: the sweep runs, but a case "
         "may not give there what it gives here"),
    ],
)  # fmt: skip
def test_the_versions_that_matter_are_compared(
    scheduler: dict[str, str | None],
    workers: dict[str, str | None],
    error: str | None,
    warning: str | None,
) -> None:
    from vfc_hil.runs.sweep.cluster_versions import compare_versions

    versions = {
        "client": _packages(),
        "scheduler": _packages(**scheduler),
        "workers": {"tcp://b": _packages(**workers), "tcp://a": _packages(**workers)},
    }
    assert compare_versions(versions) == (error, warning)


def test_a_worker_missing_vfc_hil_is_named_with_its_version() -> None:
    from vfc_hil.runs.sweep.cluster_versions import compare_versions

    versions = {
        "client": _packages(),
        "scheduler": _packages(),
        "workers": {"tcp://a": _packages(**{"vfc-hil": None}), "tcp://b": _packages(),
                    "tcp://c": _packages(**{"vfc-hil": "0.0.9"})},
    }  # fmt: skip
    error, warning = compare_versions(versions)
    assert error is not None
    assert error.startswith("vfc-hil 0.1.0 here, but none on tcp://a; 0.0.9 on tcp://c: ")
    assert warning is None


def test_a_lost_worker_is_said_with_the_cases_it_held_and_those_run_again_at_the_end() -> None:
    from vfc_hil.runs.sweep.lost_workers import LostWorkers

    said: list[str] = []
    cases = ["a", "b", "c"]
    lost = LostWorkers({"tcp://w0": "w0", "tcp://w1": "tcp://w1"},
                       {f"key-{c}": c for c in cases}, cases, said.append)  # fmt: skip
    lost.event((1.0, {"action": "gather", "count": 1}))  # not a worker's: nothing said
    lost.event((2.0, {"action": "remove-worker", "worker": "tcp://w0", "expected": False,
                      "processing-tasks": {"key-c", "someone-else's"},
                      "lost-computed-tasks": ["key-a"]}))  # fmt: skip
    lost.event((3.0, {"action": "add-worker", "worker": "tcp://w2"}))
    lost.event((4.0, {"action": "remove-worker", "worker": "tcp://w2", "expected": True,
                      "processing-tasks": set(), "lost-computed-tasks": set()}))  # fmt: skip
    lost.event((5.0, {"action": "remove-worker", "worker": "tcp://w1", "expected": False,
                      "processing-tasks": ["key-b"], "lost-computed-tasks": []}))  # fmt: skip
    assert said == [
        "sweep: worker tcp://w0 (w0) lost, holding a, c: Dask gives them to the other workers",
        "sweep: worker tcp://w2 joined",
        "sweep: worker tcp://w2 left, holding no case",
        "sweep: worker tcp://w1 lost, holding b: Dask gives it to the other workers; no worker is "
        "left: the cases wait until one joins (Ctrl-C ends the sweep)",
    ]
    lost.result(CaseResult("c", "completed", "", again=True))
    lost.result(CaseResult("b", "error", "on the cluster: lost"), lost=True)
    lost.result(CaseResult("a", "completed", "", again=True))
    assert lost.summary() == [
        "sweep: run again from the start after a lost worker (simulate is deterministic: the "
        "same files): a, c",
        "sweep: lost with the workers that ran them: b",
    ]


# --- the shipped suite -----------------------------------------------------------------------
def test_suites_are_shipped_apart_from_configs() -> None:
    assert "robustness" in shipped.suite_names()
    assert "robustness" not in shipped.names()
    assert shipped.find("robustness") is None
    assert shipped.find_suite("robustness.yaml") == shipped.find_suite("robustness")
    assert shipped.find_suite("arm") is None


def test_configs_shows_and_copies_a_shipped_suite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (CONFIGS / "robustness.yaml").read_text()
    assert main(["configs", "show", "robustness"]) == 0
    assert capsys.readouterr().out == text
    assert main(["configs", "copy", "robustness", str(tmp_path)]) == 0
    assert (tmp_path / "robustness.yaml").read_text() == text


def test_the_robustness_suite_loads_and_every_case_validates(tmp_path: Path) -> None:
    from vfc_hil.runs.sweep.planning import plan

    p = plan(config=None, grid_items=["controller.kind=inverse_dynamics,two_loop"],
             suite_name="robustness", sets=[], out=tmp_path / "out", figures=False)  # fmt: skip
    assert p.base == "arm"  # the suite's, the shipped paper's experiment
    assert p.refused == {}
    assert len(p.tasks) == 18
    names = [c.name for c in p.suite.cases] if p.suite else []
    assert names == ["nominal", "coulomb-x0.5", "coulomb-x2", "delay-0", "delay-2",
                     "encoder-div16", "stribeck-ripple", "model-error", "combined"]  # fmt: skip
    assert not (tmp_path / "out").exists()  # planning writes nothing


@pytest.mark.parametrize(
    ("case", "key", "value"),
    [
        ("coulomb-x0.5", "coulomb_friction_nm", tuple(0.5 * f for f in CICESE.coulomb_friction_nm)),
        ("coulomb-x2", "coulomb_friction_nm", tuple(2 * f for f in CICESE.coulomb_friction_nm)),
        ("model-error", "mass_kg", (CICESE.mass_kg[0], 1.2 * CICESE.mass_kg[1])),
        (
            "model-error",
            "inertia_kgm2",
            (1.1 * CICESE.inertia_kgm2[0], 1.2 * CICESE.inertia_kgm2[1]),
        ),
        (
            "model-error",
            "viscous_friction_nms",
            tuple(1.3 * f for f in CICESE.viscous_friction_nms),
        ),
    ],
)
def test_the_robustness_numbers_are_the_cicese_presets_scaled(
    case: str, key: str, value: tuple[float, float]
) -> None:
    from vfc_hil.config import load_config

    suite = load_suite("robustness")
    sets = dict(next(c for c in suite.cases if c.name == case).sets)
    cfg = load_config(suite.base, [f"{k}={json.dumps(v)}" for k, v in sets.items()])
    assert cfg.plant.arm[key] == pytest.approx(value, rel=1e-12)
    assert cfg.arm.params == CICESE  # the controller is told the preset, not the plant
    combined = dict(next(c for c in suite.cases if c.name == "combined").sets)
    if case != "coulomb-x0.5":
        assert combined[f"plant.arm.{key}"] == pytest.approx(value, rel=1e-12)


def test_duration_sets_every_case_s_and_a_grid_value_of_it_wins(tmp_path: Path) -> None:
    """As simulate's --duration, for every case; a case that sweeps the duration keeps its own."""
    out = tmp_path / "sweep"
    argv = ["sweep", "-c", ARM, "--grid", "controller.kind=inverse_dynamics,two_loop",
            "--duration", "0.25", "--no-figures", "--workers", "2", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    for kind in ("inverse_dynamics", "two_loop"):
        assert read_samples(out / f"kind={kind}" / "samples.csv")["cycle"].size == 100  # 400 Hz
    out2 = tmp_path / "grid"
    argv = ["sweep", "-c", ARM, "--grid", "run.duration_s=0.5", "--duration", "0.25",
            "--no-figures", "--out", str(out2)]  # fmt: skip
    assert main(argv) == 0
    assert read_samples(out2 / "duration_s=0.5" / "samples.csv")["cycle"].size == 200
