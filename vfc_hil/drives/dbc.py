"""What the protocols' CAN databases (DBC) share: signals and messages in cantools' object model,
written out by cantools' own DBC writer, so that each protocol's `dbc.py` says only its layouts
and the DBC syntax (value tables, float signals, multiplexing, comments) is the library's.

A DBC says how a data frame's bytes become named, scaled values. It cannot say what a remote
frame asks for, nor tell two layouts of one identifier apart but by a multiplexer signal: each
protocol's module says what its DBC leaves out.
"""

from __future__ import annotations

import itertools
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from typing import Final

from cantools.database.can import Database, Message, Node, Signal
from cantools.database.conversion import BaseConversion
from cantools.database.namedsignalvalue import NamedSignalValue

from .. import __version__

MASTER: Final = "Master"  # the service's node in every protocol's DBC


def signal(
    name: str,
    start: int,
    length: int,
    *,
    big_endian: bool = False,
    signed: bool = False,
    is_float: bool = False,
    scale: float = 1.0,
    offset: float = 0.0,
    choices: Mapping[int, str] | None = None,
    unit: str | None = None,
    comment: str | None = None,
    receivers: Sequence[str] = (),
    minimum: float | None = None,
    maximum: float | None = None,
    multiplexer: bool = False,
    multiplexed_by: tuple[str, int] | None = None,
) -> Signal:
    """One signal; `start` in DBC's numbering (little endian: its least significant bit;
    big endian: its most significant, counted 7..0 within each byte), `multiplexed_by` the
    multiplexer's name and the value it has when this signal is there."""
    table: OrderedDict[int, str | NamedSignalValue] | None = (
        None if choices is None else OrderedDict(choices)
    )
    return Signal(
        name,
        start,
        length,
        byte_order="big_endian" if big_endian else "little_endian",
        is_signed=signed,
        conversion=BaseConversion.factory(scale, offset, table, is_float),
        minimum=minimum,
        maximum=maximum,
        unit=unit,
        comment=comment,
        receivers=list(receivers),
        is_multiplexer=multiplexer,
        multiplexer_signal=None if multiplexed_by is None else multiplexed_by[0],
        multiplexer_ids=None if multiplexed_by is None else [multiplexed_by[1]],
    )


def message(
    frame_id: int,
    name: str,
    length: int,
    signals: Sequence[Signal],
    *,
    senders: Sequence[str],
    comment: str | None = None,
    cycle_time_ms: int | None = None,
) -> Message:
    """One message (standard 11-bit id); cantools refuses a signal outside it or two that
    overlap (strict), which catches a layout written wrong here."""
    return Message(frame_id, name, length, list(signals), senders=list(senders),
                   comment=comment, cycle_time=cycle_time_ms)  # fmt: skip


def little_endian_starts(widths: Sequence[int]) -> list[int]:
    """The DBC start bits of little-endian fields packed back to back from bit 0."""
    return list(itertools.accumulate(widths, initial=0))[:-1]


def big_endian_starts(widths: Sequence[int]) -> list[int]:
    """The DBC start bits of big-endian fields packed back to back from the frame's first bit
    (byte 0's most significant): each field's own most significant bit, 7..0 within a byte."""
    starts, offset = [], 0
    for width in widths:
        starts.append(offset // 8 * 8 + 7 - offset % 8)
        offset += width
    return starts


def dbc_text(protocol: str, messages: Sequence[Message], nodes: Sequence[str]) -> str:
    """The DBC file of `messages`, its VERSION naming vfc-hil and the protocol."""
    names = list(dict.fromkeys(nodes))  # in order, each once
    db = Database(messages=list(messages), nodes=[Node(n) for n in names],
                  version=f"vfc-hil {__version__} {protocol}")  # fmt: skip
    text: str = db.as_dbc_string()
    return text
