"""The documentation stands on its own: it cites nothing outside the repository, and the links,
paths, make targets and configuration keys it names exist.

The repository once cited the project's private notes (a shared directory beside it), which a
user never has; these tests keep it from happening again, and keep the docs from naming files
or keys that were renamed or removed.
"""

from __future__ import annotations

import dataclasses
import re
import shlex
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import REPO
from vfc_hil.config import load_config
from vfc_hil.control.arm import PRESETS

# Written so that this file does not match them itself.
OUTSIDE = re.compile(r"(\.\./|/work/)shared\b|\bseed/[\w.-]*paper")
NOTES = ("REFERENCE", "DESIGN", "STYLE")  # the private notes' names, each with .md
NOT_SCANNED = {
    ".git",
    ".venv",
    "runs",
    "__pycache__",
    ".mypy_cache",
    ".ruff_cache",
    ".pytest_cache",
}

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
CODE_BLOCK = re.compile(r"^```.*?^```", re.MULTILINE | re.DOTALL)
CODE_SPAN = re.compile(r"`[^`\n]+`")
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.MULTILINE)
TOP_DIRS = ("vfc_hil", "firmware_sim", "configs", "tools", "tests", "docs", ".ci")
PATH = re.compile(r"(?<![\w./-])((?:" + "|".join(re.escape(d) for d in TOP_DIRS) + r")/[\w./*-]*)")
MAKE = re.compile(r"(?:^|`)make (\w[\w-]*)", re.MULTILINE)  # typed: in code, not prose
KEY_SPAN = re.compile(r"(?:--set\s+)?([a-z_][a-z0-9_]*(?:\.[a-z0-9_]+)+)(?:\s*[:=].*)?")
FILE_SUFFIXES = {"yaml", "yml", "md", "py", "csv", "json", "png", "log", "asc", "blf", "trc", "eds",
                 "mcap", "dbc"}  # fmt: skip


def repo_files(root: Path) -> list[Path]:
    """The repository's files, tracked or not yet added, without what git ignores."""
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "ls-files", "--cached", "--others", "--exclude-standard"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: walk it
        return sorted(
            p
            for p in root.rglob("*")
            if p.is_file() and not NOT_SCANNED.intersection(p.relative_to(root).parts)
        )
    return sorted(
        root / line
        for line in out.splitlines()
        if line and not NOT_SCANNED.intersection(Path(line).parts) and (root / line).is_file()
    )


def outside_citations(root: Path) -> list[str]:
    """`path:line: text` for every line of a text file that cites what a user does not have."""
    files = repo_files(root)
    present = {p.name for p in files}
    names = [n for n in NOTES if f"{n}.md" not in present]  # the repo's own such file is fine
    pattern = OUTSIDE
    if names:
        pattern = re.compile(OUTSIDE.pattern + r"|\b(?:" + "|".join(names) + r")\.md\b")
    found = []
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary
        for number, line in enumerate(text.splitlines(), 1):
            if pattern.search(line):
                found.append(f"{path.relative_to(root)}:{number}: {line.strip()}")
    return found


def doc_files(root: Path) -> list[Path]:
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def prose(text: str) -> str:
    """The text without fenced code blocks, where a bracket is not a link."""
    return CODE_BLOCK.sub("", text)


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    return {slug(h) for h in HEADING.findall(prose(path.read_text(encoding="utf-8")))}


def broken_links(root: Path) -> list[str]:
    """`doc: target (why)` for every relative link that does not lead where it says."""
    found = []
    for doc in doc_files(root):
        if not doc.exists():
            continue
        text = CODE_SPAN.sub("", prose(doc.read_text(encoding="utf-8")))
        for target in LINK.findall(text):
            if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
                continue
            name, _, anchor = target.partition("#")
            dest = (doc.parent / name).resolve() if name else doc
            where = f"{doc.relative_to(root)}: {target}"
            if not dest.exists():
                found.append(f"{where} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                found.append(f"{where} (no such heading)")
    return found


def named_paths(root: Path) -> Iterator[tuple[Path, str]]:
    for doc in doc_files(root):
        for token in PATH.findall(doc.read_text(encoding="utf-8")):
            yield doc, token.rstrip(".,:;")


def config_keys() -> set[str]:
    """Every key path of a resolved configuration, sections included."""
    keys: set[str] = set()

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                path = f"{prefix}.{k}" if prefix else k
                keys.add(path)
                walk(v, path)

    walk(load_config(None).to_dict(), "")
    # plant.arm takes any of the arm's parameters (empty by default).
    keys |= {f"plant.{k}" for k in keys if k.startswith("arm.") and k not in NOT_PARAMETERS}
    return keys


NOT_PARAMETERS = {"arm.name", "arm.preset"}  # of the arm, not of its dynamics


SECTIONS = {key for key in config_keys() if "." not in key}


def doc_key(span: str) -> str | None:
    """The configuration key a code span names (`loop.period_s`, `--set a.b=1`, `a.b: 1`)."""
    m = KEY_SPAN.fullmatch(span.strip("`").strip())
    if m is None:
        return None
    key = m.group(1)
    head, *_, last = key.split(".")
    # bus is handed to python-can as it is: any key of it is python-can's.
    if head not in SECTIONS or head == "bus" or last in FILE_SUFFIXES:
        return None
    return key


def test_nothing_cites_what_a_user_does_not_have() -> None:
    assert outside_citations(REPO) == []


def test_the_citation_scan_finds_a_citation_and_allows_the_repos_own_notes(tmp_path) -> None:
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("one\ntwo\nsee ../" + "shared/X, section 2\n")
    (tmp_path / "b.py").write_text('"""As STYLE' + '.md says."""\n')
    (tmp_path / "c.txt").write_text("the paper, seed/" + "the-paper.txt\n")
    (tmp_path / ".venv").mkdir()
    (tmp_path / ".venv" / "d.md").write_text("../" + "shared\n")  # not the project's
    (tmp_path / "e.bin").write_bytes(b"\xff\xfe../" + b"shared")  # not text
    assert outside_citations(tmp_path) == [
        "b.py:1: " + '"""As STYLE' + '.md says."""',
        "c.txt:1: the paper, seed/" + "the-paper.txt",
        "docs/a.md:3: see ../" + "shared/X, section 2",
    ]
    (tmp_path / "docs" / ("STYLE" + ".md")).write_text("our own\n")
    assert outside_citations(tmp_path) == [
        "c.txt:1: the paper, seed/" + "the-paper.txt",
        "docs/a.md:3: see ../" + "shared/X, section 2",
    ]


def test_the_readme_links_the_model_page() -> None:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert "](docs/model.md)" in text
    assert "](docs/model.md#what-a-faithful-simulation-shows)" in text


def test_relative_links_in_the_docs_point_to_existing_files_and_headings() -> None:
    assert broken_links(REPO) == []


def test_the_link_check_finds_a_missing_file_and_a_missing_heading(tmp_path) -> None:
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "m.md").write_text("# The `m` page\n\n## What a run shows\n")
    (tmp_path / "README.md").write_text(
        "[ok](docs/m.md) [ok](docs/m.md#what-a-run-shows) [ok](docs/m.md#the-m-page)\n"
        "[web](https://example.org/x) [ok](#top) `[not a link](nowhere.md)`\n"
        "# Top\n"
        "[gone](docs/gone.md) [bad](docs/m.md#what-it-shows)\n"
        "```\n[in a code block](nowhere.md)\n```\n"
    )
    assert broken_links(tmp_path) == [
        "README.md: docs/gone.md (no such file)",
        "README.md: docs/m.md#what-it-shows (no such heading)",
    ]


def test_every_path_the_docs_name_exists() -> None:
    missing = [
        f"{doc.relative_to(REPO)}: {token}"
        for doc, token in named_paths(REPO)
        if not (list(REPO.glob(token)) if "*" in token else (REPO / token).exists())
    ]
    assert missing == []


def test_every_make_target_the_readme_names_exists() -> None:
    makefile = (REPO / "Makefile").read_text(encoding="utf-8")
    targets = set(re.findall(r"^([\w-]+):", makefile, re.MULTILINE))
    named = set(MAKE.findall((REPO / "README.md").read_text(encoding="utf-8")))
    assert named  # the README does tell a user what to type
    assert named - targets == set()


def test_every_configuration_key_the_docs_name_exists() -> None:
    keys = config_keys()
    unknown = [
        f"{doc.relative_to(REPO)}: {key}"
        for doc in doc_files(REPO)
        for span in CODE_SPAN.findall(doc.read_text(encoding="utf-8"))
        if (key := doc_key(span)) is not None and key not in keys
    ]
    assert unknown == []


def table_rows(text: str) -> Iterator[list[str]]:
    for line in text.splitlines():
        if line.startswith("|") and not line.startswith("|---"):
            yield [cell.strip() for cell in line.strip().strip("|").split("|")]


def cell_value(cell: str) -> Any:
    """A table cell as the configuration holds it: `ccw`, 0.2, [0.45, 0.45], diag(a, b)."""
    if cell.startswith("`") and cell.endswith("`"):
        return cell.strip("`")
    diag = cell.startswith("diag(")
    text = cell[len("diag(") : cell.index(")")] if diag else re.sub(r"\s*\(.*\)$", "", cell)
    text = re.sub(r"(?<=\d) (?=\d{3}\b)", "", text)  # 1 024 000
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        return None
    if diag:
        return [[values[0], 0.0], [0.0, values[1]]]
    return values[0] if len(values) == 1 else values


def test_the_values_in_docs_model_are_the_codes() -> None:
    """Every table row of docs/model.md that names a key gives its value in the code: the
    default, or for arm.* the CICESE and Pelican presets; and the base parameters derived."""
    defaults = load_config(None).to_dict()
    presets = [dataclasses.asdict(PRESETS[name]) for name in ("cicese", "pelican")]
    checked = []
    for row in table_rows((REPO / "docs" / "model.md").read_text(encoding="utf-8")):
        keys = [k for c in row if c.startswith("`") and (k := doc_key(c)) is not None]
        if row[0].startswith("base parameters"):
            for cell, arm in zip(row[2:], ("cicese", "pelican"), strict=True):
                derived = [float(f"{th:.5g}") for th in PRESETS[arm].base_parameters()]
                assert cell_value(cell) == derived, (arm, cell)
            checked.append("base parameters")
        if not keys:
            continue
        key = keys[0]
        after = row[row.index(f"`{key}`") + 1 :]
        if key.startswith("arm."):
            name = key.removeprefix("arm.")
            for cell, preset in zip(after, presets, strict=True):
                expected = preset[name]
                assert cell_value(cell) == (
                    list(expected) if isinstance(expected, tuple) else expected
                ), (key, cell)
        else:
            node: Any = defaults
            for part in key.split("."):
                node = node[part]
            assert cell_value(after[0]) == node, (key, after[0])
        checked.append(key)
    assert len(checked) >= 21  # the tables were found and read: 21 rows today


SHELL_BLOCK = re.compile(r"^```sh\n(.*?)^```", re.MULTILINE | re.DOTALL)


def readme_commands(text: str) -> list[str]:
    """The command lines of the README's shell blocks, comments cut, continuations joined."""
    lines: list[str] = []
    for block in SHELL_BLOCK.findall(text):
        pending = ""
        for raw in block.splitlines():
            line = pending + re.sub(r"\s+#.*$", "", raw).strip()
            if line.endswith("\\"):
                pending = line[:-1].rstrip() + " "
                continue
            pending = ""
            if line and not line.startswith("#"):
                lines.append(line)
    return lines


def test_readme_commands_are_read_as_a_shell_reads_them() -> None:
    text = "x\n```sh\nmake run   # all\nvfc-hil a \\\n  --b c  # d\n# only a comment\n```\n"
    assert readme_commands(text) == ["make run", "vfc-hil a --b c"]


def test_every_command_the_readme_shows_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """In a fresh directory, after what `make run` leaves (its two run directories, here from
    `simulate`: the same files, offline), each `vfc-hil` line of the README exits 0 as it is
    written, and every other line is a make target or the virtualenv `make` creates."""
    from vfc_hil.cli.main import main

    monkeypatch.chdir(tmp_path)
    for kind in ("inverse_dynamics", "two_loop"):
        argv = ["simulate", "--config", "arm", "--controller", kind, "--duration", "6",
                "--no-figures", "--out", f"runs/paper/{kind}"]  # fmt: skip
        assert main(argv) == 0
    makefile = (REPO / "Makefile").read_text(encoding="utf-8")
    targets = set(re.findall(r"^([\w-]+):", makefile, re.MULTILINE))
    venv = re.search(r"^VENV \?= (\S+)$", makefile, re.MULTILINE)
    assert venv is not None
    commands = readme_commands((REPO / "README.md").read_text(encoding="utf-8"))
    ran = []
    for line in commands:
        words = shlex.split(line)
        if words[0] == "make":
            assert set(words[1:]) <= targets, line
        elif words[0] == ".":
            assert words[1] == f"{venv.group(1)}/bin/activate", line  # python -m venv makes it
        else:
            assert words[0] == "vfc-hil", f"the README shows {line!r}: teach this test to run it"
            code: int | str | None
            try:
                code = main(words[1:])
            except SystemExit as exc:  # --help
                code = exc.code
            assert code == 0, (line, capsys.readouterr().err)
            ran.append(line)
    assert len(ran) >= 4, ran  # the README does show a user the commands after `make run`
