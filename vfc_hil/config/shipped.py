"""The configurations shipped with the package, found by name.

They are the source tree's configs/, which the package sees as vfc_hil/configs (a symlink there,
the files themselves in a wheel), so that `--config arm` works wherever vfc-hil is installed.
"""

from __future__ import annotations

import re
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

RESOURCES = "vfc_hil"  # the package whose configs/ links the repository's (pyproject package-data)
DIRECTORY = "configs"
SUFFIX = ".yaml"
# A suite of cases for `vfc-hil sweep` (vfc_hil.runs.sweep) lives beside the configurations and is
# told apart by its schema line; it is not a configuration.
SUITE_RE = re.compile(r"^schema:\s*vfc-hil/suite/", re.MULTILINE)


def directory() -> Traversable:
    """Where the shipped configurations are (and the files they name, beside them)."""
    return resources.files(RESOURCES).joinpath(DIRECTORY)


def _files() -> list[str]:
    """Every shipped file's name, configurations and suites, sorted (`arm` for arm.yaml)."""
    return sorted(
        entry.name.removesuffix(SUFFIX)
        for entry in directory().iterdir()
        if entry.name.endswith(SUFFIX) and entry.is_file()
    )


def is_suite(text: str) -> bool:
    """Whether a shipped file's text is a sweep's suite rather than a configuration."""
    return SUITE_RE.search(text) is not None


def _is_suite_file(name: str) -> bool:
    return is_suite(directory().joinpath(name + SUFFIX).read_text(encoding="utf-8"))


def names() -> list[str]:
    """The shipped configurations' names, sorted (`arm` for arm.yaml): not the suites."""
    return [name for name in _files() if not _is_suite_file(name)]


def suite_names() -> list[str]:
    """The shipped suites' names, sorted (`robustness` for robustness.yaml)."""
    return [name for name in _files() if _is_suite_file(name)]


def find_suite(name: str) -> Traversable | None:
    """The shipped suite `name` (`robustness` or `robustness.yaml`); None if there is none."""
    stem = name.removesuffix(SUFFIX)
    if not is_bare_name(name) or stem not in suite_names():
        return None
    return directory().joinpath(stem + SUFFIX)


def names_text() -> str:
    """The names for a one-line message: `arm, arm-socketcan, ...`."""
    return ", ".join(names())


def is_bare_name(text: str) -> bool:
    """No directory part: `arm` or `arm.yaml` may name a shipped config, `./arm.yaml` may not."""
    return bool(text) and Path(text).name == text


def find(name: str) -> Traversable | None:
    """The shipped configuration `name` (`arm` or `arm.yaml`); None if there is none."""
    stem = name.removesuffix(SUFFIX)
    if not is_bare_name(name) or stem not in names():
        return None
    return directory().joinpath(stem + SUFFIX)


def label(name: str) -> str:
    """How a run and an error name a shipped configuration: `arm.yaml (shipped)`."""
    return f"{name.removesuffix(SUFFIX)}{SUFFIX} (shipped)"


# The first line of a shipped configuration, which names the schema for the YAML language
# server (an editor's completion and checks, docs/configuration.md).
MODELINE = "# yaml-language-server: $schema="


def description(text: str) -> str:
    """The one-line description a configuration's first line gives as a comment ('' if none),
    after the schema's line if it has one."""
    lines = text.split("\n", 2)
    first = lines[1] if lines[0].startswith(MODELINE) and len(lines) > 1 else lines[0]
    return first.lstrip("#").strip() if first.startswith("#") else ""
