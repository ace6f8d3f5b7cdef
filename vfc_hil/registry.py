"""The drive protocols by name (`drives.protocol`), as python-can finds its interfaces: the entry
point group `vfc_hil.protocols` names each protocol's plugin (pyproject.toml), and `register`
adds one from code (a bench's own drive, a test's toy protocol). The lifecycle, the checks of
the configuration, the offline loop, the CAN log's reader and the frame descriptions ask here,
and no module outside a protocol's package imports anything of one.

At the bottom of the tree, outside the drives' package: it imports no plugin until one is asked
for, so the configuration asks it (a protocol's section, its checks) without an arrow up or into
the drives; the types a plugin takes and gives (Config, DriveInfo, the loop's settings) are
above it, named here as Any.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from importlib.metadata import entry_points
from importlib.resources.abc import Traversable
from typing import Any, Final, Protocol

from .errors import UsageError

GROUP: Final = "vfc_hil.protocols"


class Plugin(Protocol):
    """What a protocol's package gives the service (vfc_hil.drives.cia402.plugin, say)."""

    @property
    def name(self) -> str:
        """Its `drives.protocol`."""
        ...

    @property
    def heartbeat(self) -> bool:
        """Whether its drives send heartbeats; without, a silent drive is a missing answer
        only, which loop.max_missed_cycles bounds."""
        ...

    @property
    def hold_at_enable(self) -> bool:
        """Whether its start-up enables the drives with the model's gravity torque."""
        ...

    @property
    def section(self) -> type[Any] | None:
        """The frozen dataclass of its configuration section, the top-level key named as the
        protocol (its keys' constraints in their fields' metadata, vfc_hil.config.constraints);
        None: it has no keys of its own."""
        ...

    @property
    def defaults(self) -> Traversable | None:
        """The YAML file of its section's defaults, every key of `section` (its package's
        defaults.yaml, say)."""
        ...

    def check(self, cfg: Any, where: Callable[[str], str], source: str) -> None:
        """Its checks of a loaded configuration (ConfigError), beyond each key's own: `where`
        names who gave a key (the file at its place, or the option), `source` the file or
        "defaults"; an error about keys together names the key the user gave
        (vfc_hil.config.relations.order_error, Config.blame)."""
        ...

    def session(
        self, cfg: Any, bus: Any, interrupted: Callable[[], None],
        waiting: Callable[[str], None], lockstep: bool,
    ) -> Any:  # fmt: skip
        """Its start-up and shut-down services (vfc_hil.drives.session.StartupSession)."""
        ...

    def cyclic(
        self, cfg: Any, infos: Sequence[Any], settings: Any, hold_nm: tuple[float, float]
    ) -> Any:
        """The loop's side (vfc_hil.drives.base.DriveProtocol), from what start-up found."""
        ...

    def loop_settings(self, cfg: Any, infos: Sequence[Any]) -> dict[str, Any]:
        """Its fields of the loop's settings (LoopSettings), if any."""
        ...

    def longest_call_s(self, cfg: Any) -> float:
        """The longest one call of its start-up may block between two looks for a signal (an
        SDO transfer with its retries, say): start-up's stall bound is longer by this."""
        ...

    def stop_seen_after_s(self, cfg: Any) -> float:
        """How long after a stop step its drives may show the new state in their answers."""
        ...

    def wire(self, cfg: Any) -> Any:
        """What its drives make of the plant and of a torque, for the offline loop
        (vfc_hil.drives.wire.Wire)."""
        ...

    def frame_context(self, cfg: Any) -> Any:
        """What its frame descriptions need of a run's configuration beyond the drives' node
        ids (vfc_hil.drives.framedesc.FrameContext.own); None: nothing."""
        ...

    def describe(self, ctx: Any, msg: Any) -> dict[str, Any]:
        """A CAN frame in its terms (vfc_hil.drives.framedesc.describe_frame)."""
        ...

    def cycle_starts(self, ctx: Any, described: Sequence[dict[str, Any]]) -> list[int]:
        """Which of a CAN log's described frames start the run's cycles."""
        ...

    def dbc(self, cfg: Any) -> str:
        """The CAN database (DBC file's text) of its frames on this configuration's bus, with
        which the field's tools (SavvyCAN, PlotJuggler, cantools) decode a run's CAN log."""
        ...


class UnknownProtocol(LookupError):
    """No plugin of that name is installed or registered."""


class BrokenPlugin(UsageError):
    """An installed protocol's entry point does not load: its package's fault, named."""


_lock = threading.RLock()  # a plugin loaded under it may ask the registry again
_plugins: dict[str, Plugin] = {}
_found: dict[str, Any] | None = None  # the group's entry points, by name, once looked for


def _entry_points() -> dict[str, Any]:
    global _found
    if _found is None:
        _found = {ep.name: ep for ep in entry_points(group=GROUP)}
    return _found


def register(plugin: Plugin) -> None:
    """Add a protocol from code; ValueError if one of that name is registered already."""
    with _lock:
        if plugin.name in _plugins:
            raise ValueError(f"a protocol {plugin.name!r} is registered already")
        _plugins[plugin.name] = plugin


def unregister(name: str) -> None:
    """Take a protocol `register` added away again (a test's, when it ends)."""
    with _lock:
        _plugins.pop(name, None)


def names() -> tuple[str, ...]:
    """Every protocol there is: those installed and those registered, sorted."""
    with _lock:
        return tuple(sorted({*_entry_points(), *_plugins}))


def plugin(name: str) -> Plugin:
    """The protocol `name`, its entry point loaded on first use; UnknownProtocol otherwise."""
    with _lock:
        found = _plugins.get(name)
        if found is not None:
            return found
        ep = _entry_points().get(name)
        if ep is None:
            known = ", ".join(sorted({*_entry_points(), *_plugins}))
            raise UnknownProtocol(f"no drive protocol {name!r} (there are: {known})")
        try:
            loaded: Plugin = ep.load()
        except Exception as exc:  # whatever a third party's import raises
            raise BrokenPlugin(
                f"the drive protocol {name!r} ({ep.value}, entry point group {GROUP}) does not "
                f"load: {type(exc).__name__}: {exc}"
            ) from exc
        _plugins[name] = loaded
        return loaded
