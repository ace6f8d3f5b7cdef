"""The class of `vfc-hil`'s parsers: an ArgumentParser that keeps the arguments and the commands
it is given, which argparse has no public way to list, so that the shell completion
(vfc_hil.cli.completion) is read from the parser itself and never disagrees with it."""

from __future__ import annotations

import argparse
from typing import Any


class Parser(argparse.ArgumentParser):
    """A parser and its commands' parsers (add_subparsers makes them of this class too)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        # Set before the base class adds -h/--help through add_argument.
        self.arguments: list[argparse.Action] = []
        self._commands: argparse.Action | None = None
        super().__init__(*args, **kwargs)

    def add_argument(self, *args: Any, **kwargs: Any) -> argparse.Action:
        action = super().add_argument(*args, **kwargs)
        self.arguments.append(action)
        return action

    def add_subparsers(self, **kwargs: Any) -> Any:
        self._commands = super().add_subparsers(**kwargs)
        return self._commands

    @property
    def commands(self) -> dict[str, Parser]:
        """Each command's parser by name, in the order they were added (the action's choices)."""
        choices = {} if self._commands is None else self._commands.choices
        assert isinstance(choices, dict)
        return dict(choices)
