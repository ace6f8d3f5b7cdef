"""SocketCAN tests: they need a live vcan0, which `tools/uml-vcan -- pytest ...` provides."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

VCAN = "vcan0"


def vcan_problem() -> str | None:
    """Why vcan0 cannot be used, or None when it can."""
    flags = Path(f"/sys/class/net/{VCAN}/flags")
    if not flags.exists():
        return f"there is no {VCAN} interface"
    if not int(flags.read_text(), 16) & 0x1:  # IFF_UP
        return f"{VCAN} is down"
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            s.bind((VCAN,))
    except OSError as e:
        return f"cannot bind a CAN_RAW socket to {VCAN}: {e}"
    return None


@pytest.fixture(autouse=True)
def _require_vcan(request: pytest.FixtureRequest) -> None:
    # A missing bus is a broken test set-up, never a reason to skip the transport tests.
    if request.node.get_closest_marker("socketcan") is None:
        return
    problem = vcan_problem()
    if problem:
        pytest.fail(
            f"{problem}: run the SocketCAN tests under tools/uml-vcan, e.g. "
            "`tools/uml-vcan -- pytest -m socketcan tests/socketcan`",
            pytrace=False,
        )
