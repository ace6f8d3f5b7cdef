"""A run directory as a rosbag2 directory (`vfc-hil export RUN_DIR --rosbag2 DIR`): the MCAP
file of `export --mcap`, named as rosbag2 names a bag's first file, beside the metadata.yaml
that rosbag2 writes for it (vfc_hil.rundir.rosbag2), for `ros2 bag info DIR`, `ros2 bag play
DIR` and rosbags.

The directory is written whole or not at all: both files go into a hidden temporary directory
beside DIR, which is then renamed to DIR (over an empty one, or, with --force, in place of a
bag written before, which is removed after). A failure or an interruption removes what was
written and leaves DIR as it was.
"""

from __future__ import annotations

import os
import secrets
import shutil
from pathlib import Path

from . import mcap
from .mcap import ExportError, check_run_dir, parent_problem, read_run_samples
from .rosbag2 import METADATA_FILENAME, metadata_yaml

BAG_FILE = "{name}_0.mcap"  # rosbag2's name for the first file of the bag `name`
BAG_SUFFIX = ".mcap"
TMP_SUFFIX = ".tmp"  # the directory being written
OLD_SUFFIX = ".old"  # a bag being replaced, between the two renames
NAME_ATTEMPTS = 16  # random names tried for a temporary directory before giving up
NAME_BYTES = 4  # of randomness in such a name: 8 hex digits


def is_bag(entries: list[Path]) -> bool:
    """Whether a directory's `entries` are a rosbag2 bag of MCAP files and nothing else, as we
    write them."""
    return any(e.name == METADATA_FILENAME for e in entries) and all(
        e.is_file() and (e.name == METADATA_FILENAME or e.suffix == BAG_SUFFIX) for e in entries
    )


def check_bag_out(out: Path, force: bool) -> str | None:
    """Why the bag directory `out` cannot be written, or None; creates nothing."""
    if out.exists() and not out.is_dir():
        return f"{out} exists and is not a directory: give a new directory for the bag"
    if out.is_dir():
        try:
            entries = list(out.iterdir())
        except OSError as exc:
            return f"cannot write {out}: {exc.strerror or exc}"
        if entries and not is_bag(entries):  # before --force's advice: it would not help
            return f"{out} is not empty and not a rosbag2 directory: give a new or empty one"
        if entries and not force:
            return f"{out} exists: --force replaces it"
    return parent_problem(out)


def _beside(out: Path, suffix: str) -> Path:
    """A hidden name in the directory of `out` (absolute): its name, random digits, `suffix`."""
    return out.parent / f".{out.name}.{secrets.token_hex(NAME_BYTES)}{suffix}"


def _make_tmp_dir(out: Path) -> Path:
    """The temporary directory the bag is written into (its mode as the umask has it)."""
    for _ in range(NAME_ATTEMPTS):
        path = _beside(out, TMP_SUFFIX)
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise FileExistsError(f"no free temporary name beside {out}")


def _put_in_place(tmp: Path, out: Path) -> None:
    """`tmp` renamed to `out`: over a missing or empty `out` in one rename, else (a bag
    replaced) the old one renamed aside, put back if the second rename fails, then removed."""
    if not out.is_dir() or not any(out.iterdir()):
        os.replace(tmp, out)
        return
    old = _beside(out, OLD_SUFFIX)
    os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        os.replace(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)


def export_rosbag2(run_dir: Path, out: Path, *, force: bool = False) -> Path:
    """Write the run directory `run_dir` as the rosbag2 directory `out` (new or empty; with
    `force`, a bag of ours is replaced). Raises ExportError for a directory that is not a run,
    an `out` refused, or a write that failed (nothing left of it)."""
    run_dir, out = Path(run_dir), Path(out)
    check_run_dir(run_dir)
    problem = check_bag_out(out, force)
    if problem is not None:
        raise ExportError(problem)
    samples = read_run_samples(run_dir)
    where = Path(os.path.abspath(out))  # "." and "bag/.." have a name and a parent
    name = BAG_FILE.format(name=where.name)
    tmp: Path | None = None
    try:
        tmp = _make_tmp_dir(where)
        with (tmp / name).open("wb") as f:
            info = mcap.write_mcap(f, run_dir, samples, name)
        (tmp / METADATA_FILENAME).write_text(metadata_yaml(info), encoding="utf-8")
        _put_in_place(tmp, where)
    except BaseException as exc:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError):
            raise ExportError(f"cannot write {out}: {exc.strerror or exc}") from None
        raise
    return out
