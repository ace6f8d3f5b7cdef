"""The sweep's progress on stderr while its cases run: a bar in place on a terminal, a line per
case otherwise (a log); and the lines said meanwhile (a Dask worker lost), above the bar."""

from __future__ import annotations

import threading
import time
from typing import TextIO

from .shared import CaseResult

# On a terminal: the bar's line cleared (ANSI erase to the end of the line) for a line said.
ERASE_LINE = "\x1b[K"


class Progress:
    """On a terminal, one line updated in place; otherwise a line per case as it ends. Thread
    safe: Dask's events are said from its client's thread."""

    BAR = 30  # characters of the bar

    def __init__(self, total: int, stream: TextIO) -> None:
        self.total = total
        self.stream = stream
        self.done = 0
        self.failed = 0
        self.started = time.monotonic()
        self.tty = stream.isatty()
        self.drawing = False  # the bar is on the terminal's last line
        self.lock = threading.Lock()

    def start(self) -> None:
        with self.lock:
            self.drawing = self.tty
            if self.tty:
                self._draw()

    def case(self, result: CaseResult) -> None:
        with self.lock:
            self.done += 1
            self.failed += result.outcome != "completed"
            if self.tty:
                self._draw()
                return
            peak = result.figures.get("e_c_peak_ss_m")
            what = result.outcome + ("" if peak is None else f", peak |e_C| {peak * 1e3:.3g} mm")
            print(f"sweep: {self.done}/{self.total} {result.name}: {what}", file=self.stream,
                  flush=True)  # fmt: skip

    def say(self, line: str) -> None:
        """A line of its own, above the bar on a terminal (the bar drawn again under it)."""
        with self.lock:
            if self.drawing:
                print(f"\r{line}{ERASE_LINE}", file=self.stream)
                self._draw()
            else:
                print(line, file=self.stream, flush=True)

    def _draw(self) -> None:
        filled = self.BAR * self.done // max(1, self.total)
        elapsed = time.monotonic() - self.started
        failed = f", {self.failed} not completed" if self.failed else ""
        print(f"\rsweep [{'#' * filled}{'.' * (self.BAR - filled)}] {self.done}/{self.total}"
              f"{failed}, {elapsed:.0f} s", end="", file=self.stream, flush=True)  # fmt: skip

    def end(self) -> None:
        with self.lock:
            if self.tty:
                print(file=self.stream, flush=True)
            self.drawing = False
