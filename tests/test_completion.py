"""`vfc-hil completion bash`: the completions bash offers for partial command lines, run in bash
itself as readline would call the function (COMP_LINE, COMP_POINT, COMP_WORDBREAKS as bash has
them), and the keys it offers for --set, each one that --set takes."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from tests.conftest import REPO
from vfc_hil.cli.completion import bash_script, key_values, set_keys
from vfc_hil.cli.main import main
from vfc_hil.cli.parser import parser
from vfc_hil.config import ConfigError, load_config, shipped

BASH = "/usr/bin/bash"
# Calls the function as readline does, for the line given up to its end; prints the offered
# words, then the completion's options (compopt, here a function that notes them), one a line.
HARNESS = r"""
compopt() { OPTIONS+=("$*"); }
source "$1"
COMP_LINE=$2
COMP_POINT=${#COMP_LINE}
OPTIONS=()
_vfc_hil
for w in "${COMPREPLY[@]}"; do printf 'reply %s\n' "$w"; done
for w in "${OPTIONS[@]}"; do printf 'option %s\n' "$w"; done
"""


@pytest.fixture(scope="module")
def script(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("completion") / "vfc-hil.bash"
    path.write_text(bash_script(parser()), encoding="utf-8")
    return path


@pytest.fixture
def cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A directory with a configuration of one's own, a directory and a file that is neither."""
    (tmp_path / "arm-bench.yaml").write_text("loop:\n  period_s: 0.001\n")
    (tmp_path / "armature").mkdir()
    (tmp_path / "arm-notes.txt").write_text("x")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def complete(script: Path, line: str) -> tuple[set[str], set[str]]:
    """(the words bash would offer, the completion options set) for `line`, cursor at its end."""
    out = subprocess.run(
        [BASH, "--norc", "--noprofile", "-c", HARNESS, "harness", str(script), line],
        capture_output=True, text=True, check=True, timeout=30,
    ).stdout  # fmt: skip
    replies = {w.removeprefix("reply ") for w in out.splitlines() if w.startswith("reply ")}
    options = {w.removeprefix("option ") for w in out.splitlines() if w.startswith("option ")}
    return replies, options


ARM_NAMES = {n for n in shipped.names() if n.startswith("ar")}


@pytest.mark.parametrize(
    ("line", "words", "options"),
    [
        ("vfc-hil ru", {"run"}, set()),
        ("vfc-hil re", {"record", "report"}, set()),
        ("vfc-hil run --co", {"--config", "--controller"}, set()),
        ("vfc-hil run --controller t", {"two_loop"}, set()),
        ("vfc-hil run --controller=t", {"two_loop"}, set()),
        # Shipped names, then a YAML file or a directory here, not any file.
        ("vfc-hil run --config ar", {*ARM_NAMES, "arm-bench.yaml", "armature"}, {"-o filenames"}),
        ("vfc-hil run -c arm-s", {"arm-socketcan"}, {"-o filenames"}),
        # A section at a time, the key with its `=`, no space after either.
        ("vfc-hil run --set loop.per", {"loop.period_s="}, {"-o nospace"}),
        ("vfc-hil run --set contr", {"controller."}, {"-o nospace"}),
        ("vfc-hil run --set controller.", {"controller.kind=", "controller.friction_compensation=",
         "controller.anti_windup=", "controller.velocity.",
         "controller.inverse_dynamics.", "controller.two_loop.", "controller.adaptive.",
         "controller.observer.", "controller.passive."}, {"-o nospace"}),
        ("vfc-hil run --set=loop.per", {"loop.period_s="}, {"-o nospace"}),
        # Readline replaces what follows the `=` (a word break): the value alone is offered.
        ("vfc-hil run --set loop.clock=l", {"lockstep"}, set()),
        ("vfc-hil simulate --set controller.kind=", {"inverse_dynamics", "two_loop", "passive"},
         set()),
        ("vfc-hil run --set simulator.embedded=", {"true", "false"}, set()),
        ("vfc-hil run --set drives.protocol=", {"cia402", "odrive", "mit"}, set()),
        # Options that take a value are passed over with it; the protocols' sections are keys.
        ("vfc-hil run -c arm --duration 5 --set cia402.fe", {"cia402.feedback="}, {"-o nospace"}),
        ("vfc-hil sweep --grid plant.arm.ma", {"plant.arm.mass_kg="}, {"-o nospace"}),
        ("vfc-hil sweep --suite r", {"robustness", "robustness-box"}, {"-o filenames"}),
        ("vfc-hil run --inject dr", {"dropped-tpdo", "drive-fault"}, {"-o nospace"}),
        ("vfc-hil configs ", {"list", "show", "copy", "schema"}, set()),
        ("vfc-hil configs show rob", {"robustness", "robustness-box"}, set()),
        ("vfc-hil configs copy arm arm-", {"arm-bench.yaml", "arm-notes.txt"}, {"-o filenames"}),
        ("vfc-hil report arm", {"armature"}, {"-o filenames"}),
        ("vfc-hil report armature arm", {"armature"}, {"-o filenames"}),
        ("vfc-hil completion ", {"bash"}, set()),
        ("vfc-hil --v", {"--version"}, set()),
        ("vfc-hil run --duration ", set(), set()),  # seconds: nothing to offer
    ],
)  # fmt: skip
def test_the_words_offered_for_a_partial_command_line(
    script: Path, cwd: Path, line: str, words: set[str], options: set[str]
) -> None:
    assert complete(script, line) == (words, options)


def test_the_examples_of_the_docs_are_what_bash_offers(script: Path, cwd: Path) -> None:
    """docs/cli.md's lines `COMMAND LINE<Tab>   WORDS OFFERED`."""
    doc = (REPO / "docs" / "cli.md").read_text(encoding="utf-8")
    examples = re.findall(r"^(vfc-hil .*?)<Tab> +(.+)$", doc, re.MULTILINE)
    assert len(examples) >= 5
    for line, offered in examples:
        assert complete(script, line)[0] == set(offered.split()), line


def test_every_command_is_offered(script: Path, cwd: Path) -> None:
    assert complete(script, "vfc-hil ")[0] == set(parser().commands)


def test_the_command_prints_the_script_that_registers_the_function(
    script: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["completion", "bash"]) == 0
    out, err = capsys.readouterr()
    assert (out, err) == (script.read_text(encoding="utf-8"), "")
    shown = subprocess.run(
        [BASH, "--norc", "--noprofile", "-c", 'source "$1" && complete -p vfc-hil', "x",
         str(script)], capture_output=True, text=True, check=True, timeout=30,
    ).stdout  # fmt: skip
    assert shown == "complete -F _vfc_hil vfc-hil\n"


def test_every_key_offered_is_one_that_set_takes() -> None:
    """Each key, set to null: refused for its value perhaps, never as unknown."""
    keys = set_keys()
    assert {"loop.period_s", "cia402.feedback", "odrive.gear_ratio", "mit.ranges.t_max",
            "arm.mass_kg", "plant.arm.mass_kg", "bus.interface"} <= set(keys)  # fmt: skip
    assert "plant.arm" not in keys  # a section of the arm's parameters, not a key
    refused = []
    for key in keys:
        try:
            load_config(None, [f"{key}=null"])
        except ConfigError as exc:
            refused.append(str(exc))
    assert [line for line in refused if "unknown" in line] == []
    assert len(refused) > len(keys) / 2  # null is not a value of most: each key was reached


def test_every_key_with_values_is_a_key(script: Path) -> None:
    values = key_values()
    assert set(values) <= set(set_keys())
    assert values["loop.clock"] == ("realtime", "lockstep")
    assert values["cia402.feedback"] == ("window", "time-stamp", "sync-echo")
