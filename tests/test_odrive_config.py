"""`drives.protocol` and the `odrive` section: validated like the rest, one line per mistake."""

from __future__ import annotations

import pytest

from vfc_hil.config import ConfigError, load_config
from vfc_hil.drives.odrive.settings import settings_of as odrive_settings

ODRIVE = "drives.protocol=odrive"


def test_cia402_is_the_default_and_odrive_is_chosen_by_name() -> None:
    assert load_config(None).drives.protocol == "cia402"
    cfg = load_config(None, [ODRIVE, "odrive.gear_ratio=[20, 8]", "odrive.direction=[1, -1]"])
    assert cfg.drives.protocol == "odrive"
    assert (odrive_settings(cfg).gear_ratio, odrive_settings(cfg).direction) == (
        (20.0, 8.0),
        (1, -1),
    )


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["drives.protocol=canopen"], "drives.protocol: must be one of 'cia402', 'mit', "
         "'odrive', got 'canopen'"),
        ([ODRIVE, "drives.node_ids=[1, 63]"], "drives.node_ids: an ODrive CANSimple node id is "
         "0..62 (0x3F is the unaddressed drives'), got 1, 63"),
        ([ODRIVE, "odrive.watchdog_timeout_s=0.03"], "odrive.watchdog_timeout_s: (0.03 s) must "
         "be longer than loop.max_gap_s (0.03 s): the loop may send no torque that long before "
         "it stops the run itself"),
        ([ODRIVE, "odrive.heartbeat_period_ms=300"], "odrive.heartbeat_period_ms: (300 ms) "
         "must be shorter than drives.heartbeat_timeout_ms (300 ms)"),
        (["drives.heartbeat_timeout_ms=100", ODRIVE], "drives.heartbeat_timeout_ms: (100 ms) "
         "must be longer than odrive.heartbeat_period_ms (100 ms)"),
        (["odrive.direction=[1, 0]"], "odrive.direction: each is 1 or -1"),
        (["odrive.gear_ratio=[1, 0]"], "odrive.gear_ratio: must be > 0"),
        (["odrive.state_timeout_s=0"], "odrive.state_timeout_s: must be > 0"),
        (["odrive.gear_ratios=[1, 1]"], "odrive.gear_ratios: unknown key (did you mean "
         "'gear_ratio'?)"),
    ],
)  # fmt: skip
def test_odrive_mistakes_are_one_line(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(None, overrides)
    assert str(err.value) == f"--set: {message}"


def test_the_odrive_checks_apply_to_odrive_axes_only() -> None:
    """A CiA 402 arm may keep node ids above 62 and any odrive section it does not use."""
    cfg = load_config(None, ["drives.node_ids=[1, 100]", "odrive.heartbeat_period_ms=1000"])
    assert cfg.drives.node_ids == (1, 100)
