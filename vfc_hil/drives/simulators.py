"""The simulated arms, found by the protocol they speak, as python-can finds its interfaces: an
entry point of the group `vfc_hil.simulated_arms` names each (pyproject.toml), and `register`
adds one from code (a test's toy protocol, beside its plugin: vfc_hil.registry).

The service starts one in its own process (`simulator.embedded`) without importing the
simulator's package: the simulator depends on the service's codecs and models, never the other
way, and another package may register the simulated counterpart of a protocol it adds.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from typing import Any, Final, Protocol

import can

from ..config import Clock, Config, ConfigError

GROUP: Final = "vfc_hil.simulated_arms"


class SimulatedArm(Protocol):
    """What the service asks of the arm it runs in its own process."""

    def start(self) -> None: ...
    def stop(self) -> None: ...

    @property
    def truth(self) -> Any:
        """The plant's states it kept in lockstep (vfc_hil.plant.rigid_body.TruthRecorder), or
        None."""
        ...

    @property
    def busy_s(self) -> float | None:
        """Its time inside the service's sends (None: it has a thread of its own)."""
        ...


class SimulatedArmClass(Protocol):
    def __call__(
        self, cfg: Config, bus: can.BusABC, clock: Clock, *, inline: bool = ...
    ) -> SimulatedArm: ...


_registered: dict[str, SimulatedArmClass] = {}


def register(protocol: str, arm: SimulatedArmClass) -> None:
    """The simulated arm of `protocol`, from code; ValueError if it has one registered."""
    if protocol in _registered:
        raise ValueError(f"a simulated arm for {protocol!r} is registered already")
    _registered[protocol] = arm


def unregister(protocol: str) -> None:
    """Take a simulated arm `register` added away again."""
    _registered.pop(protocol, None)


def simulated_arm(protocol: str, source: str = "") -> SimulatedArmClass:
    """The class of the simulated arm that speaks `protocol`, built as
    `(cfg, bus, clock, inline=...)`; a ConfigError (of the config `source`) when none is
    installed."""
    if protocol in _registered:
        return _registered[protocol]
    found = entry_points(group=GROUP, name=protocol)
    if not found:
        raise ConfigError(
            source,
            "simulator.embedded",
            f"no simulated arm speaks {protocol!r} here (none is registered in the entry point "
            f"group {GROUP}); run against the drives with simulator.embedded: false",
        )
    cls: Any = next(iter(found)).load()
    return cls  # type: ignore[no-any-return]
