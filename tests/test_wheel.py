"""The package as a user has it: a wheel of this checkout in a fresh virtual environment, used
from a directory outside the checkout, where nothing of the checkout can be imported or read.

The shipped configs, the defaults and the drives' EDS must then come from the wheel. The fresh
environment borrows the third-party packages of the running one through a .pth line (a path
added that way has its own .pth files ignored, so the editable install of vfc-hil stays off),
and the test checks that vfc_hil is the wheel's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from importlib import metadata
from pathlib import Path

from tests.conftest import config_files
from vfc_hil import __version__

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "configs"
SETUPTOOLS_MIN = (77,)  # pyproject.toml's build-system.requires: a license expression
# What the build does not need, and must not drag along (a virtualenv, caches, old builds).
_NOT_COPIED_ANYWHERE = shutil.ignore_patterns("*.egg-info", "__pycache__", ".*_cache", "*.whl")
NOT_COPIED_AT_THE_TOP = {".venv", ".git", "runs", "build", "dist"}  # vfc_hil/runs/ is copied


def not_copied(directory: str, names: list[str]) -> set[str]:
    """What the copy leaves out: a build's and a run's leftovers, at the top for the names a
    package of the tree may also have."""
    ignored = set(_NOT_COPIED_ANYWHERE(directory, names))
    if Path(directory) == REPO:
        ignored |= NOT_COPIED_AT_THE_TOP.intersection(names)
    return ignored


STEP_TIMEOUT_S = 120.0
# `vfc-hil view` serves these from the package: a wheel without them serves a blank page.
VIEW_STATIC = [
    f"vfc_hil/view/static/{name}"
    for name in (
        "index.html", "view.js", "view.css", "vendor/uplot/uPlot.iife.min.js",
        "vendor/uplot/uPlot.min.css", "vendor/uplot/LICENSE", "vendor/uplot/VERSION",
    )
]  # fmt: skip


# The export reads its message definitions from the package (and a ROS 2 workspace builds it).
ROS_PACKAGE = [
    str(p.relative_to(REPO)) for p in sorted((REPO / "vfc_hil/rundir/vfc_hil_msgs").rglob("*"))
    if p.is_file()
]  # fmt: skip


def _check(argv: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    """Run one step; its stdout, or a failure that shows what it printed."""
    done = subprocess.run(
        argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=STEP_TIMEOUT_S
    )
    assert done.returncode == 0, (
        f"{' '.join(argv)} exited {done.returncode}\n{done.stdout}\n{done.stderr}"
    )
    return done.stdout


def test_the_wheel_works_outside_the_checkout(tmp_path: Path) -> None:
    setuptools = metadata.version("setuptools")
    assert tuple(int(p) for p in setuptools.split(".")[:1]) >= SETUPTOOLS_MIN, (
        f"setuptools {setuptools} cannot build the wheel (>= 77 is needed): "
        "pip install -e '.[test]' brings it"
    )
    user = tmp_path / "user"
    user.mkdir()
    assert REPO not in user.parents, f"the temporary directory {user} is inside the checkout"

    # 1. The wheel, built from a copy (a build leaves build/ and *.egg-info in its source).
    src = tmp_path / "src"
    shutil.copytree(REPO, src, symlinks=True, ignore=not_copied)
    wheels = tmp_path / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check"]
    _check([*pip, "wheel", "-q", "--no-deps", "--no-build-isolation", "--no-index",
            "-w", str(wheels), str(src)], tmp_path)  # fmt: skip
    (wheel,) = wheels.glob(f"vfc_hil-{__version__}-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        shipped = set(zf.namelist())
        for name in [*VIEW_STATIC, *ROS_PACKAGE]:
            assert name in shipped, f"{name} is not in the wheel"
            assert zf.read(name) == (REPO / name).read_bytes(), name
        # The schema the shipped configurations name, beside them.
        schema = "vfc_hil/configs/config.schema.json"
        assert zf.read(schema) == (CONFIGS / "config.schema.json").read_bytes()

    # 2. A fresh environment with the wheel alone, then the running one's third-party packages.
    venv = tmp_path / "venv"
    _check([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp_path)
    python = venv / "bin" / "python"
    _check([*pip, "--python", str(python), "install", "-q", "--no-deps", "--no-index",
            str(wheel)], tmp_path)  # fmt: skip
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.pop("VIRTUAL_ENV", None)
    purelib = _check(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        user,
        env,
    ).strip()
    borrowed = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (Path(purelib) / "borrowed-site-packages.pth").write_text("".join(f"{p}\n" for p in borrowed))

    probe = (
        "import json, sys, vfc_hil, firmware_sim, numpy, canopen; print(json.dumps({"
        "'vfc_hil': vfc_hil.__file__, 'firmware_sim': firmware_sim.__file__, 'path': sys.path, "
        "'finders': [repr(f) + f.__module__ for f in sys.meta_path]}))"
    )
    where = json.loads(_check([str(python), "-c", probe], user, env))
    for module in ("vfc_hil", "firmware_sim"):
        assert Path(where[module]).is_relative_to(purelib), (module, where[module])
    assert not any("editable" in f.lower() for f in where["finders"]), where["finders"]
    assert not any(Path(p).resolve() == REPO for p in where["path"] if p), where["path"]

    # 3. As a user starts: list, copy, run by name, from a directory of their own.
    bin_ = venv / "bin"
    listed = _check([str(bin_ / "vfc-hil"), "configs", "list"], user, env).split("\n\n")
    configs, suites = (part.splitlines() for part in listed)
    assert [line.split()[0] for line in configs] == sorted(f.stem for f in config_files())
    assert [line.split()[0] for line in suites[1:]] == ["robustness", "robustness-box"]  # shipped
    copied = _check([str(bin_ / "vfc-hil"), "configs", "copy", "arm", "my-arm.yaml"], user, env)
    assert copied.splitlines()[-1] == "edit it, then: vfc-hil run --config my-arm.yaml"
    assert (user / "my-arm.yaml").read_bytes() == (CONFIGS / "arm.yaml").read_bytes()

    _check([str(bin_ / "vfc-hil"), "simulate", "--config", "arm", "--duration", "1",
            "--no-figures", "--out", "sim"], user, env)  # fmt: skip
    _check([str(bin_ / "vfc-hil"), "run", "--config", "arm.yaml", "--lockstep", "--duration",
            "0.5", "--no-figures", "--no-telemetry", "--out", "run"], user, env)  # fmt: skip
    for run_dir, command, cycles in (("sim", "simulate", 400), ("run", "run", 200)):
        summary = json.loads((user / run_dir / "summary.json").read_text())
        assert (summary["command"], summary["outcome"]) == (command, "completed")
        assert summary["cycles"] == cycles
        assert summary["config_source"] == "arm.yaml (shipped)"
        assert (user / run_dir / "samples.csv").stat().st_size > 0
        assert (user / run_dir / "config.yaml").is_file()

    bag = _check([str(bin_ / "vfc-hil"), "export", "sim", "--rosbag2", "bag"], user, env)
    assert bag == "bag\n"
    assert sorted(p.name for p in (user / "bag").iterdir()) == ["bag_0.mcap", "metadata.yaml"]

    version = _check([str(bin_ / "firmware-sim"), "--version"], user, env)
    assert version.strip() == f"firmware-sim {__version__}"
    assert sorted(p.name for p in user.iterdir()) == ["bag", "my-arm.yaml", "run", "sim"]
