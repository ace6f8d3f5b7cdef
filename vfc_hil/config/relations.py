"""The error of a check across keys: about the key the user gave (`Config.blame`: the last
override, else the file), and worded from it, so that `--set loop.period_s=2.5` is told what is
wrong with the period, not that loop.max_gap_s, which it did not touch, is too short.
"""

from __future__ import annotations

from collections.abc import Sequence

from .constraints import ConfigError
from .schema import Config

# A key, and its value as the message shows it: ("loop.max_gap_s", "0.03 s").
Side = tuple[str, str]


def order_error(
    cfg: Config,
    first: Side,
    relation: str,
    converse: str,
    second: Side,
    then: str = "",
    because: Sequence[str] = (),
) -> ConfigError:
    """`first` must be `relation` `second` and is not: ``first: (value) relation second
    (value)then``, or worded from `second` with `converse` where the user gave that one. A key
    of `because` (one that made the check apply, drives.protocol say) that the user gave names
    the source alone, the message being about `first`."""
    source, i, key = cfg.origins.blame([first[0], second[0], *because])
    subject, words, other = (second, converse, first) if i == 1 else (first, relation, second)
    return ConfigError(
        source,
        key if i < 2 else first[0],
        f"({subject[1]}) {words} {other[0]} ({other[1]}){then}",
    )
