"""Workers that leave a Dask cluster during a sweep: said when it happens (which worker, which
of the sweep's cases it held), and at the end the cases run again because of it, or lost.

Dask gives a lost worker's tasks to the other workers: those it was running or had queued, and
those it had finished whose results the client still wanted. A case run again starts from the
beginning in its own run directory, replacing what the lost attempt had written; simulate is
deterministic, so its files and its row are those of a single run. Dask gives up on a task
whose workers died `distributed.scheduler.allowed-failures` + 1 times (KilledWorker): that case
is lost, a row `error`."""

from __future__ import annotations

import threading
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any

from .cluster_info import listed, worker_label
from .shared import CaseResult


def _keys(value: Any) -> list[str]:
    """An event's set of task keys, as Dask sends it (a set, or a list once serialised)."""
    if isinstance(value, str) or not isinstance(value, Collection):
        return []
    return [str(k) for k in value]


class LostWorkers:
    """Follows the scheduler's events (`Client.subscribe_topic("all", ...)`) for the sweep's
    cases; `event` runs on Dask's client thread, the rest on the sweep's."""

    def __init__(
        self,
        workers: Mapping[str, Any],
        case_of_key: Mapping[str, str],
        order: Sequence[str],
        say: Callable[[str], None],
    ) -> None:
        self.names = dict(workers)  # address -> the worker's name, as scheduler_info gave it
        self.present = set(workers)
        self.case_of_key = dict(case_of_key)
        self.order = {name: i for i, name in enumerate(order)}
        self.say = say
        self.run_again: list[str] = []
        self.lost: list[str] = []
        self.lock = threading.Lock()

    def event(self, event: tuple[float, Any]) -> None:
        """A scheduler event: a worker added or removed is said; every other one ignored."""
        msg = event[1] if len(event) > 1 else None
        if not isinstance(msg, Mapping) or not isinstance(msg.get("worker"), str):
            return
        address = msg["worker"]
        with self.lock:
            if msg.get("action") == "add-worker":
                self.present.add(address)
                self.say(f"sweep: worker {address} joined")
            elif msg.get("action") == "remove-worker":
                self.present.discard(address)
                self.say(self._removed(address, msg))

    def _removed(self, address: str, msg: Mapping[str, Any]) -> str:
        keys = _keys(msg.get("processing-tasks")) + _keys(msg.get("lost-computed-tasks"))
        held = self._in_order({self.case_of_key[k] for k in keys if k in self.case_of_key})
        how = "left" if msg.get("expected") else "lost"
        line = f"sweep: worker {worker_label(address, self.names.get(address))} {how}"
        if held:
            line += f", holding {listed(held)}: Dask gives {'it' if len(held) == 1 else 'them'}"
            line += " to the other workers"
        else:
            line += ", holding no case"
        if not self.present:
            line += "; no worker is left: the cases wait until one joins (Ctrl-C ends the sweep)"
        return line

    def result(self, result: CaseResult, lost: bool = False) -> None:
        """A case's result: run again (its run directory begun by an earlier attempt), or lost."""
        if lost:
            self.lost.append(result.name)
        elif result.again:
            self.run_again.append(result.name)

    def _in_order(self, names: Collection[str]) -> list[str]:
        """Case names in the sweep's order of its cases."""
        return sorted(names, key=lambda name: self.order.get(name, len(self.order)))

    def summary(self) -> list[str]:
        """The lines at the end: the cases run again because a worker was lost, and those lost."""
        lines = []
        if self.run_again:
            lines.append(
                "sweep: run again from the start after a lost worker (simulate is deterministic: "
                f"the same files): {', '.join(self._in_order(self.run_again))}"
            )
        if self.lost:
            lost = ", ".join(self._in_order(self.lost))
            lines.append(f"sweep: lost with the workers that ran them: {lost}")
        return lines
