"""CAN frames for the cyclic path, cheap to copy.

python-can's `virtual` interface deep-copies every frame once per receiver, and
`Message.__deepcopy__` goes through the generic copy machinery (about 10 us a frame here). At
five frames a cycle that is a fifth of a lockstep cycle, so the frames we send copy themselves
field by field instead. On a real bus nothing is copied and this changes nothing.
"""

from __future__ import annotations

from typing import Any

import can


class Frame(can.Message):
    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, Any] | None = None) -> can.Message:
        return can.Message(
            timestamp=self.timestamp,
            arbitration_id=self.arbitration_id,
            is_extended_id=self.is_extended_id,
            is_remote_frame=self.is_remote_frame,
            is_error_frame=self.is_error_frame,
            channel=self.channel,
            dlc=self.dlc,
            data=bytes(self.data),
            is_fd=self.is_fd,
            is_rx=self.is_rx,
            bitrate_switch=self.bitrate_switch,
            error_state_indicator=self.error_state_indicator,
            check=False,
        )


def frame(cob_id: int, data: bytes | bytearray = b"") -> Frame:
    """A classic CAN frame with an 11-bit identifier."""
    return Frame(arbitration_id=cob_id, data=data, is_extended_id=False)
