"""What a safe stop looks like on the wire, for the tests of every fault.

An RPDO is tagged with the index of the last SYNC sent before it (-1 before the first): the
RPDOs of cycle k follow SYNC k. A stop decided in cycle k lets no torque out for cycle k or
after: the RPDOs answering SYNCs before k enable operation, everything after carries zero
torque, quick stop first, disable voltage last.
"""

from __future__ import annotations

from collections.abc import Iterable

import can

from vfc_hil.protocols import cia402 as p

Rpdo = tuple[int, int, int, int]  # (SYNC index, node, controlword, torque per mille)

ENABLE = p.CONTROLWORD[p.Command.ENABLE_OPERATION]
QUICK_STOP = p.CONTROLWORD[p.Command.QUICK_STOP]
DISABLE_VOLTAGE = p.CONTROLWORD[p.Command.DISABLE_VOLTAGE]


def rpdos_in(frames: Iterable[can.Message], nodes: Iterable[int]) -> list[Rpdo]:
    """The RPDOs among `frames` (in bus order), tagged with their SYNC index."""
    rpdo_ids = {p.RPDO1_BASE + n for n in nodes}
    sync = -1
    out: list[Rpdo] = []
    for msg in frames:
        if msg.arbitration_id == p.SYNC_ID:
            sync += 1
        elif msg.arbitration_id in rpdo_ids:
            out.append((sync, msg.arbitration_id - p.RPDO1_BASE, *p.decode_rpdo(msg.data)))
    return out


def assert_stop_rpdos(rpdos: list[Rpdo], cycle: int, drives: int) -> None:
    """No torque went out for `cycle` or after it: zero torque, quick stop, then disable."""
    first_stop = next(i for i, r in enumerate(rpdos) if r[2] != ENABLE)
    running, stopping = rpdos[:first_stop], rpdos[first_stop:]
    assert all(sync < cycle for sync, _, _, _ in running), "torque sent in the stop's cycle"
    assert {torque for _, _, _, torque in stopping} == {0}
    assert [cw for _, _, cw, _ in stopping[:drives]] == [QUICK_STOP] * drives
    assert stopping[-1][2] == DISABLE_VOLTAGE
