"""Real-time process settings: applied, undone, and a refusal is a warning, not an error."""

from __future__ import annotations

import dataclasses
import gc
import os

import pytest

from vfc_hil.config import load_config
from vfc_hil.realtime import FULL_COLLECTION_HELD_OFF, realtime_settings

LOOP = load_config(None).loop


def test_refused_priority_and_affinity_are_warnings(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_: object) -> None:
        raise PermissionError("Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr(os, "sched_setaffinity", refuse)
    loop = dataclasses.replace(LOOP, realtime_priority=80, cpu_affinity=(1,))
    warnings: list[str] = []
    with realtime_settings(loop, warnings):
        pass
    assert len(warnings) == 2
    assert warnings[0].startswith("SCHED_FIFO priority 80 refused (Operation not permitted)")
    assert "CAP_SYS_NICE" in warnings[0]
    assert warnings[1].startswith("CPU affinity [1] refused")


def test_gc_freeze_holds_off_full_collections_and_is_undone() -> None:
    before = gc.get_threshold()
    with realtime_settings(dataclasses.replace(LOOP, gc="freeze"), []):
        assert gc.get_threshold()[2] == FULL_COLLECTION_HELD_OFF
        assert gc.get_freeze_count() > 0
        assert gc.isenabled()
    assert gc.get_threshold() == before
    assert gc.get_freeze_count() == 0


def test_gc_disable_is_undone() -> None:
    with realtime_settings(dataclasses.replace(LOOP, gc="disable"), []):
        assert not gc.isenabled()
    assert gc.isenabled()


def test_affinity_is_applied_and_restored() -> None:
    before = os.sched_getaffinity(0)
    cpu = min(before)
    with realtime_settings(dataclasses.replace(LOOP, cpu_affinity=(cpu,)), []):
        assert os.sched_getaffinity(0) == {cpu}
    assert os.sched_getaffinity(0) == before
