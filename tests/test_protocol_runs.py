"""What every protocol's run must do alike, over ODrive's axes and MIT's actuators (CiA 402's
drives have theirs in test_run.py and test_safe_stop.py): against drives on a receive thread of
their own, as `firmware-sim` runs them, and on each way out that no drive reports, the
protocol's stop frames on the wire in order, no torque after, the drives left at rest."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

import tests.test_mit_run as mit
import tests.test_odrive_run as odrive
from firmware_sim.mit_node import SimulatedMitArm
from firmware_sim.odrive_node import SimulatedOdriveArm
from tests.stops import WAYS_OUT, break_the_cycles_at, ended_by

AT = 100  # the cycle a way out is placed at, in lockstep
SHORT = ("--duration", "1", "--set", "run.steady_state_from_s=0")


@dataclass(frozen=True)
class Protocol:
    """One protocol's run, as its own test module drives and judges it."""

    config: str
    arm: type[Any]
    run: Callable[[Path], Any]  # the module's Run
    assert_safe_stop: Callable[[Any, int], None]
    at_rest: Callable[[Any], set[tuple[Any, ...]]]  # the drives' states after a stop
    rest: tuple[Any, ...]  # what `at_rest` gives for every drive at rest


PROTOCOLS = {
    "odrive": Protocol(
        odrive.CONFIG, SimulatedOdriveArm, odrive.Run, odrive.assert_safe_stop,
        lambda arm: {(a.state, a.input_torque, a.torque) for a in arm.axes.values()},
        (odrive.IDLE, 0.0, 0.0),
    ),
    "mit": Protocol(
        mit.CONFIG, SimulatedMitArm, mit.Run, mit.assert_safe_stop,
        lambda arm: {(a.motor_mode, a.torque, a.command) for a in arm.actuators.values()},
        (False, 0.0, None),
    ),
}  # fmt: skip


@pytest.fixture(params=sorted(PROTOCOLS))
def protocol(request: pytest.FixtureRequest) -> Protocol:
    return PROTOCOLS[request.param]


@pytest.fixture
def arms(monkeypatch: pytest.MonkeyPatch, protocol: Protocol) -> list[Any]:
    """The simulated arms the runs of a test create, to look at their drives after."""
    made: list[Any] = []
    original = protocol.arm.__init__

    def keep(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(protocol.arm, "__init__", keep)
    return made


def test_a_run_against_drives_on_their_own_receive_thread_completes(
    tmp_path: Path, protocol: Protocol, arms: list[Any]
) -> None:
    """As `firmware-sim` runs them beside the service: a Notifier's thread, not inline (the
    embedded arm on python-can's virtual bus has one)."""
    run = protocol.run(tmp_path)
    assert run(*SHORT, "--set", "bus.interface=virtual") == 0
    assert run.summary()["outcome"] == "completed"
    (arm,) = arms  # on virtual, never inline: that needs vfc-inproc (firmware_sim/endpoint.py)
    assert protocol.at_rest(arm) == {protocol.rest}


@pytest.mark.parametrize("how", WAYS_OUT)
def test_a_bug_or_a_signal_in_the_cycles_stops_the_drives_first(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, protocol: Protocol, arms: list[Any], how: str
) -> None:
    """Ways out that no drive reports: the protocol's stop frames reach the wire all the same,
    in order, and no torque of the stop's cycle or after goes out."""
    break_the_cycles_at(monkeypatch, AT, how)
    run = protocol.run(tmp_path)
    code, outcome, reason = ended_by(how)
    assert run(*SHORT) == code
    s = run.summary()
    assert (s["outcome"], s["stop_reason"]) == (outcome, reason)
    assert s["stop_cycle"] in (AT, AT + 1)  # a bug at once, a signal at the next check
    protocol.assert_safe_stop(run, s["stop_cycle"])
    (arm,) = arms
    assert protocol.at_rest(arm) == {protocol.rest}
