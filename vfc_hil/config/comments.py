"""The comments of a defaults file, key by key: the documentation of each key, for the JSON
Schema's descriptions (vfc_hil.config.json_schema).

A YAML parser drops comments, so this pass reads the lines around each key's node, in the
layout the defaults files keep: a block of comment lines just above a key, at its indentation,
says what it is; so does the comment after its value, continued by the comment lines below
that start in the same column.
"""

from __future__ import annotations

import re

import yaml

COMMENT = "#"
_TRAILING = re.compile(r"\s#")  # a comment after a value starts after white space


def key_comments(text: str) -> dict[str, str]:
    """Each commented key's comment by its dotted path, on one line."""
    lines = text.splitlines()
    out: dict[str, str] = {}

    def comment_at(j: int) -> tuple[int, str] | None:
        """(column, text) of line `j` if it is a comment line alone."""
        stripped = lines[j].lstrip()
        if not stripped.startswith(COMMENT):
            return None
        return len(lines[j]) - len(stripped), stripped[len(COMMENT) :].strip()

    def above(line: int, column: int) -> list[str]:
        found: list[str] = []
        j = line - 1
        while j >= 0 and (c := comment_at(j)) is not None and c[0] == column:
            found.insert(0, c[1])
            j -= 1
        return found if j >= 0 else []  # a block from the first line on is the file's header

    def after(key: yaml.Node, value: yaml.Node) -> list[str]:
        line = key.start_mark.line
        on_line = value.start_mark.line == line and value.end_mark.line == line
        start = value.end_mark.column if on_line else key.end_mark.column
        found = _TRAILING.search(lines[line], start)
        if found is None:
            return []
        column = found.start() + 1
        texts = [lines[line][column + len(COMMENT) :].strip()]
        j = line + 1
        while j < len(lines) and (c := comment_at(j)) is not None and c[0] == column:
            texts.append(c[1])
            j += 1
        return texts

    def walk(node: yaml.Node, prefix: str) -> None:
        if not isinstance(node, yaml.MappingNode):
            return
        for key, value in node.value:
            path = f"{prefix}{key.value}"
            texts = [*above(key.start_mark.line, key.start_mark.column), *after(key, value)]
            if texts:
                out[path] = " ".join(" ".join(texts).split())
            walk(value, path + ".")

    root = yaml.compose(text, Loader=yaml.SafeLoader)
    if root is not None:
        walk(root, "")
    return out


def header(text: str) -> str:
    """The comment lines a file starts with, on one line."""
    texts: list[str] = []
    for line in text.splitlines():
        if not line.startswith(COMMENT):
            break
        texts.append(line[len(COMMENT) :].strip())
    return " ".join(" ".join(texts).split())
