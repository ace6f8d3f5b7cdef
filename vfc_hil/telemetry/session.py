"""The Zenoh session of the service and its subscribers, and the keys they publish under.

Zenoh's defaults are unsafe on this machine (they listen on every interface and scout by
multicast), so every session is opened here: peer mode, multicast scouting and gossip off, the
given loopback TCP endpoints and nothing else, shared memory only when asked for. The service
may instead be a client of a Zenoh router (zenoh.mode): with gossip off, a router carries
nothing between its peers that are not linked to each other, but everything to and from its
clients, so that is how the service joins one (a ROS 2 machine's rmw_zenohd, docs/ros2.md).
"""

from __future__ import annotations

import contextlib
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import zenoh

from ..errors import UsageError
from ..loopback import check_endpoint

__all__ = [
    "Keys",
    "TelemetryError",
    "ZenohSettings",
    "check_endpoint",
    "close_quietly",
    "open_session",
    "undeclare_quietly",
]


PEER, CLIENT = "peer", "client"
MODES = (PEER, CLIENT)


class TelemetryError(UsageError):
    """Zenoh could not be set up as asked; the message is one line for the user."""


@dataclass(frozen=True)
class ZenohSettings:
    """The `zenoh` config section."""

    enabled: bool
    listen: tuple[str, ...]
    connect: tuple[str, ...]
    key_prefix: str
    batch_cycles: int  # samples per telemetry message
    queue_batches: int  # messages waiting to be sent; beyond, the oldest is dropped
    status_interval_s: float
    shared_memory: bool
    mode: str = PEER  # or CLIENT, of the router at `connect`


_RUST_LOCATION = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")


def _one_line(exc: BaseException) -> str:
    """Zenoh's message without the Rust source locations, on one line."""
    text = _RUST_LOCATION.sub("", str(exc))
    text = " ".join(text.split()).rstrip(".")
    return text or type(exc).__name__


def session_config(
    listen: Sequence[str], connect: Sequence[str], shared_memory: bool = False, mode: str = PEER
) -> zenoh.Config:
    """The configuration `open_session` uses; TelemetryError for a refused endpoint. A client
    listens nowhere: a session linked to it directly would hear nothing of it."""
    listen, connect = list(listen), list(connect)
    for ep in (*listen, *connect):
        problem = check_endpoint(ep)
        if problem is not None:
            raise TelemetryError(problem)
    if mode not in MODES:
        raise TelemetryError(f"zenoh mode {mode!r} is not one of {', '.join(MODES)}")
    if mode == CLIENT:
        if not connect:
            raise TelemetryError(
                "zenoh.mode client joins a Zenoh router: give its endpoint in zenoh.connect "
                "(rmw_zenohd's: tcp/127.0.0.1:7447)"
            )
        listen = []
    if not listen and not connect:
        raise TelemetryError("zenoh: no endpoint to listen on or connect to")
    settings: dict[str, Any] = {
        "mode": mode,
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": False,
        "listen/endpoints": listen,  # explicit, even empty: the default listens on every address
        "connect/endpoints": connect,
        "transport/shared_memory/enabled": shared_memory,
        # With nothing to scout, open() need not wait for scouting (0.5 s by default); every
        # user waits, bounded, for what it needs (a match, a token) instead.
        "scouting/delay": 0,
        # A subscriber started before its service connects within 0.5 s of it (default: up
        # to 4 s, so that `record` missed the first seconds of a run).
        "connect/retry": {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2},
    }
    config = zenoh.Config()
    try:
        for key, value in settings.items():
            config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as exc:
        raise TelemetryError(f"zenoh config: {_one_line(exc)}") from None
    return config


def open_session(
    listen: Sequence[str], connect: Sequence[str], shared_memory: bool = False, mode: str = PEER
) -> zenoh.Session:
    """A session on exactly these endpoints, a peer unless `mode` says client; TelemetryError if
    refused (an address in use; a client's router not there)."""
    config = session_config(listen, connect, shared_memory, mode)
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        listening = listen if mode == PEER else []
        where = ", ".join([*(f"listen {e}" for e in listening),
                           *(f"connect {e}" for e in connect)])  # fmt: skip
        raise TelemetryError(f"cannot open zenoh session ({where}): {_one_line(exc)}") from None


_FORBIDDEN = re.compile(r"[*$#?\s]")


def _check_key_part(what: str, value: str, allow_slash: bool) -> None:
    if not value:
        raise TelemetryError(f"zenoh {what} must not be empty")
    if _FORBIDDEN.search(value) or (not allow_slash and "/" in value):
        allowed = "chunks separated by /" if allow_slash else "a single chunk"
        raise TelemetryError(
            f"zenoh {what} {value!r} must be {allowed}, without *, $, #, ? or white space"
        )
    if allow_slash and "" in value.split("/"):
        raise TelemetryError(f"zenoh {what} {value!r} has an empty chunk (leading, trailing or //)")


@dataclass(frozen=True)
class Keys:
    """The key expressions of one arm: `{prefix}/{arm}/...`."""

    prefix: str
    arm: str

    def __post_init__(self) -> None:
        _check_key_part("key prefix", self.prefix, allow_slash=True)
        _check_key_part("arm name", self.arm, allow_slash=False)

    @property
    def base(self) -> str:
        return f"{self.prefix}/{self.arm}"

    @property
    def telemetry(self) -> str:
        return f"{self.base}/telemetry"

    @property
    def status(self) -> str:
        return f"{self.base}/status"

    @property
    def events(self) -> str:
        return f"{self.base}/events"

    @property
    def cmd_stop(self) -> str:
        return f"{self.base}/cmd/stop"

    @property
    def alive(self) -> str:
        return f"{self.base}/alive"


# zenoh's stubs leave undeclare() and close() unannotated, which strict mypy will not call
# from typed code; through these protocols the calls are typed.
class _Undeclarable(Protocol):
    def undeclare(self) -> Any: ...


class _Closable(Protocol):
    def close(self) -> Any: ...


def undeclare_quietly(entity: _Undeclarable | None) -> None:
    """Undeclare a publisher, subscriber, token or listener; its session may be closed."""
    if entity is None:
        return
    with contextlib.suppress(zenoh.ZError):
        entity.undeclare()


def close_quietly(session: _Closable) -> None:
    with contextlib.suppress(zenoh.ZError):
        session.close()


def is_matching(publisher: zenoh.Publisher) -> bool:
    """Whether a subscriber matches `publisher`.

    zenoh-python 1.10's stub types `Publisher.matching_status` as bool, but it returns a
    MatchingStatus, which is always truthy: its `matching` attribute is the answer.
    """
    status: object = publisher.matching_status
    return bool(getattr(status, "matching", status))
