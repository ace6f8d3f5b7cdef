"""CAN frames for the cyclic path, cheap to copy.

python-can's `virtual` interface deep-copies every frame once per receiver, and
`Message.__deepcopy__` goes through the generic copy machinery (about 10 us a frame here). At
five frames a cycle that was a fifth of a lockstep cycle, so the frames we send copy themselves
slot by slot instead (1.4 us). On a real bus nothing is copied and this changes nothing."""

from __future__ import annotations

from typing import Any

import can


class Frame(can.Message):
    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, Any] | None = None) -> can.Message:
        # Past Message.__init__ and its argument checks, which cost twice the copy itself.
        copy: can.Message = _new(can.Message)
        copy.timestamp = self.timestamp
        copy.arbitration_id = self.arbitration_id
        copy.is_extended_id = self.is_extended_id
        copy.is_remote_frame = self.is_remote_frame
        copy.is_error_frame = self.is_error_frame
        copy.channel = self.channel
        copy.dlc = self.dlc
        copy.data = bytearray(self.data)
        copy.is_fd = self.is_fd
        copy.is_rx = self.is_rx
        copy.bitrate_switch = self.bitrate_switch
        copy.error_state_indicator = self.error_state_indicator
        return copy


_new = object.__new__


def frame(cob_id: int, data: bytes | bytearray = b"") -> Frame:
    """A classic CAN frame with an 11-bit identifier."""
    return Frame(arbitration_id=cob_id, data=data, is_extended_id=False)
