"""The configuration a command runs with: --config and --set, with the options that stand for
a key; and where a subscriber's Zenoh session listens and connects."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from ..config import Config, Override, load_config


def zenoh_overrides(args: argparse.Namespace) -> list[Override]:
    """--zenoh-listen and --zenoh-connect as the zenoh keys they stand for, named by option."""
    extra: list[Override] = []
    if args.zenoh_listen is not None:
        extra.append(("--zenoh-listen", f"zenoh.listen={json.dumps(args.zenoh_listen)}"))
    if args.zenoh_connect is not None:
        extra.append(("--zenoh-connect", f"zenoh.connect={json.dumps(args.zenoh_connect)}"))
    return extra


def config_of(args: argparse.Namespace, extra: Sequence[Override] = ()) -> Config:
    """The command's configuration: --config, its --set, then the options' own overrides."""
    return load_config(args.config, [*args.overrides, *extra])


def subscriber_endpoints(args: argparse.Namespace, cfg: Config) -> tuple[list[str], list[str]]:
    """(listen, connect) of a subscriber: it connects to where the service listens, unless
    told otherwise; to the router, when the service is a client of one (zenoh.mode)."""
    z = cfg.zenoh
    told = args.zenoh_connect is not None or not z.listen or z.mode == "client"
    connect = list(z.connect) if told else list(z.listen)
    listen = list(z.listen) if args.zenoh_listen is not None else []
    return listen, connect
