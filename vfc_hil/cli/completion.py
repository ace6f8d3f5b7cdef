"""`vfc-hil completion bash`: the shell completion, a script generated from the parser.

Generated once rather than computed at each Tab, as argcomplete does: a Tab starts no Python
(about a third of a second to import the package), and nothing is installed beside vfc-hil.
What the script knows is this installation's when it is printed: the commands and their options
(read from the parser, vfc_hil.cli.parser_base), the shipped configurations and suites, and the
keys `--set` takes; it is printed again after an upgrade.

The keys are those of the defaults, each protocol's section among them (vfc_hil.registry), which
are what `--set` accepts, with the arm's parameters (the typed ArmParams) where a section takes
them; a key's values, where its type has few (a Literal, a bool, a preset, a protocol), from the
typed configuration (vfc_hil.config.schema and each protocol's section).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from .. import registry
from ..control.arm import PRESETS, ArmParams
from ..exitcodes import EXIT_OK
from .parser_base import Parser

# What an option or a positional argument takes, as the script completes it: one word each.
NOTHING: Final = ""  # an option that takes no value
VALUE: Final = "value"  # a value to type, nothing offered (seconds, a port, an endpoint)
WORDS: Final = "words:"  # one of its choices, which follow, comma-separated
CONFIG: Final = "config"  # a YAML file, or a shipped configuration by name
SUITE: Final = "suite"  # a YAML file, or a shipped suite by name
SHIPPED: Final = "shipped"  # a shipped configuration or suite by name
KEY: Final = "key"  # KEY.PATH=VALUE
FAULT: Final = "fault"  # FAULT[:NODE]@SECONDS: the fault's name
DIR: Final = "dir"
FILE: Final = "file"
# The arguments whose values are named, not typed: by their `dest`.
BY_DEST: Final = {
    "config": CONFIG,
    "overrides": KEY,
    "grid": KEY,
    "suite": SUITE,
    "inject": FAULT,
    "name": SHIPPED,
}
BOOLEAN: Final = ("true", "false")  # as YAML reads them
# The sections that take the arm's parameters (ArmParams) besides the keys the defaults list.
ARM_SECTIONS: Final = ("arm", "plant.arm")
# Every word written into the script, so that no quoting is needed there.
PLAIN = re.compile(r"[\w.:,@/+-]+")


@dataclass(frozen=True)
class Command:
    """One command's words: `run`, `configs show`; '' for vfc-hil itself."""

    name: str
    options: dict[str, str]  # option string -> what it takes
    positionals: tuple[str, ...]  # what each positional argument takes, in order
    repeats: bool  # whether the last positional takes more than one value
    commands: tuple[str, ...]  # its own commands (configs: list, show, copy)


def takes(action: argparse.Action) -> str:
    """What the argument's value is, for the script: a kind, or "words:W1,W2,..."."""
    if action.nargs == 0:
        return NOTHING
    if action.dest in BY_DEST:
        return BY_DEST[action.dest]
    if action.choices is not None:
        return WORDS + ",".join(map(str, action.choices))
    if action.type is Path:
        return DIR if str(action.metavar).endswith("DIR") else FILE
    return VALUE


def commands_of(parser: Parser, name: str = "") -> Iterator[Command]:
    """The parser's command, then each of its commands' (depth first)."""
    options = {s: takes(a) for a in parser.arguments for s in a.option_strings}
    positional = [a for a in parser.arguments if not a.option_strings]
    yield Command(
        name=name,
        options=options,
        positionals=tuple(takes(a) for a in positional),
        repeats=bool(positional) and positional[-1].nargs in ("+", "*"),
        commands=tuple(parser.commands),
    )
    for sub, sub_parser in parser.commands.items():
        yield from commands_of(sub_parser, f"{name} {sub}".strip())


def set_keys() -> list[str]:
    """Every KEY.PATH that `--set` takes, sorted."""
    from ..config import load_defaults

    keys = set(_leaves(load_defaults()))
    for section in ARM_SECTIONS:
        keys.discard(section)  # plant.arm: {} in the defaults
        keys.update(f"{section}.{f.name}" for f in dataclasses.fields(ArmParams))
    return sorted(keys)


def _leaves(node: dict[str, Any], prefix: str = "") -> Iterator[str]:
    for key, value in node.items():
        if isinstance(value, dict) and value:
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield prefix + key


def key_values() -> dict[str, tuple[str, ...]]:
    """The values of the keys whose type allows few, by key."""
    from ..config.schema import Config

    values = dict(_typed_values(Config, ""))
    for name in registry.names():
        section = registry.plugin(name).section
        if section is not None:
            values.update(_typed_values(section, f"{name}."))
    values["arm.preset"] = tuple(PRESETS)
    values["drives.protocol"] = registry.names()
    return values


def _typed_values(kind: type[Any], prefix: str) -> Iterator[tuple[str, tuple[str, ...]]]:
    hints = typing.get_type_hints(kind)
    for f in dataclasses.fields(kind):
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            yield from _typed_values(typing.cast(type[Any], hint), f"{prefix}{f.name}.")
        elif hint is bool:
            yield prefix + f.name, BOOLEAN
        elif typing.get_origin(hint) is typing.Literal:
            yield prefix + f.name, tuple(map(str, typing.get_args(hint)))


def bash_script(parser: Parser) -> str:
    """The script: one function, `_vfc_hil`, registered for vfc-hil."""
    from ..config import shipped
    from ..config.injection import FaultKind
    from .completion_bash import TEMPLATE

    commands = list(commands_of(parser))
    values = key_values()
    fills = {
        "PROG": parser.prog,
        "COMMANDS": _arms((c.name, c.commands) for c in commands if c.commands),
        "OPTIONS": _arms((c.name, c.options) for c in commands),
        "TAKES": _arms(
            (f"{c.name} {option}".strip(), (kind,))
            for c in commands
            for option, kind in c.options.items()
            if kind
        ),
        "POSITIONALS": _arms(
            (c.name, (*c.positionals, "+") if c.repeats else c.positionals)
            for c in commands
            if c.positionals
        ),
        "KEYS": _words(set_keys()),
        "VALUES": _arms(values.items()),
        "CONFIGS": _words(shipped.names()),
        "SUITES": _words(shipped.suite_names()),
        "FAULTS": _words(kind.value for kind in FaultKind),
    }
    script = TEMPLATE
    for name, text in fills.items():
        script = script.replace(f"@{name}@", text)
    return script


def _words(words: typing.Iterable[Any]) -> str:
    out = [str(w) for w in words]
    bad = [w for w in out if not PLAIN.fullmatch(w)]
    assert not bad, f"words the script would have to quote: {bad}"
    return " ".join(out)


def _arms(cases: typing.Iterable[tuple[str, typing.Iterable[Any]]]) -> str:
    """`case` arms that set REPLY to the words of each case, one a line."""
    arm = "        '{}') REPLY='{}' ;;"
    return "\n".join(arm.format(_words(name.split()), _words(words)) for name, words in cases)


def cmd_completion(args: argparse.Namespace) -> int:
    """`vfc-hil completion SHELL`: the script on stdout (bash, the one SHELL the parser takes)."""
    from .parser import parser

    sys.stdout.write(bash_script(parser()))
    return EXIT_OK
