"""Who gave each key of a configuration, and where: the last `--set` (or an option standing
for one) of it, else the file, at the line and column of the key in it, else the defaults.

An error about a key names its origin (``arm.yaml:12:14: loop.period_s: must be > 0``, or
``--set: loop.period_s: ...``), so that an editor or a terminal can jump to the place; an error
about keys together names the one the user gave (`Origins.blame`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import yaml

Mark = tuple[int, int]  # (line, column), counted from 1 as editors count them


@dataclass(frozen=True)
class Place:
    """Where a key and its value are in a file."""

    key: Mark
    value: Mark


def _mark(mark: yaml.Mark) -> Mark:
    return mark.line + 1, mark.column + 1


def places(node: yaml.Node | None) -> dict[str, Place]:
    """The place of every key of the mappings in a YAML document, by its dotted path (a list's
    items have none of their own: a value error names the list)."""
    out: dict[str, Place] = {}

    def walk(node: yaml.Node, prefix: str) -> None:
        if not isinstance(node, yaml.MappingNode):
            return
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                continue
            path = f"{prefix}{key_node.value}"
            out[path] = Place(_mark(key_node.start_mark), _mark(value_node.start_mark))
            walk(value_node, path + ".")

    if node is not None:
        walk(node, "")
    return out


def at(source: str, mark: Mark) -> str:
    """`source:line:column`, as compilers and editors write a place."""
    return f"{source}:{mark[0]}:{mark[1]}"


def _touches(override: str, path: str) -> bool:
    """Whether the override of key `override` gave `path` (or a part of it)."""
    return path == override or path.startswith(override + ".") or override.startswith(path + ".")


@dataclass(frozen=True)
class Origins:
    """Who gave each key: called with a key's path, the source to name in an error about it
    (the override's label, the file with the place of the value, the file or the defaults)."""

    source: str  # the file's label, or "defaults"
    overrides: tuple[tuple[str, str], ...] = ()  # (key, label), in the order given
    marks: Mapping[str, Place] = field(default_factory=dict)  # the file's keys

    def __call__(self, path: str) -> str:
        for key, label in reversed(self.overrides):  # the last override of a key is in force
            if _touches(key, path):
                return label
        place = self.marks.get(path)
        return self.source if place is None else at(self.source, place.value)

    def key_at(self, path: str) -> str:
        """The source of an error about the key itself (an unknown one): its own place."""
        place = self.marks.get(path)
        return self(path) if place is None else at(self.source, place.key)

    def in_file(self, path: str) -> str | None:
        """The first key at or under `path` that the file gives a value of (not a mapping of
        further keys): `field.radius_m` for `field`; None if it gives none."""
        under = [key for key in self.marks if key == path or key.startswith(path + ".")]
        return next((k for k in under if not any(u.startswith(k + ".") for u in under)), None)

    def blame(self, keys: Sequence[str]) -> tuple[str, int, str]:
        """(source, index in `keys`, key to name) for an error about what `keys` hold together:
        the key the last override touched, else the first the file gives, else keys[0] by
        whoever gave the configuration."""
        for key, label in reversed(self.overrides):
            for i, k in enumerate(keys):
                if key == k or key.startswith(k + "."):
                    return label, i, key
                if k.startswith(key + "."):
                    return label, i, k
        for i, k in enumerate(keys):
            given = self.in_file(k)
            if given is not None:
                return self(given), i, given
        return self.source, 0, keys[0]
