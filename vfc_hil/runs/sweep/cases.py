"""What a sweep runs: the cases a --grid and a --suite file make, each named as its run
directory under OUT, with its overrides in order."""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

import yaml

from ...config import shipped
from .shared import NAME_RE, Case, GridAxis, Suite, SuiteCase, SweepError

SUITE_SCHEMA: Final = "vfc-hil/suite/1"
# What a grid point's text may not keep in a case's name: each such character becomes `-`.
NAME_UNSAFE_RE: Final = re.compile(r"[^A-Za-z0-9._+-]")


def parse_grid(items: Sequence[str]) -> tuple[GridAxis, ...]:
    """`KEY=V1,V2,...` each; the values are YAML as `--set` reads them, `[1,2],[3,4]` two lists."""
    axes: list[GridAxis] = []
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key or not raw.strip():
            raise SweepError(f"--grid {item!r}: expected KEY=V1,V2,...")
        try:
            values = yaml.load(f"[{raw}]", Loader=_loader())
        except yaml.YAMLError:
            raise SweepError(f"--grid {key}: cannot parse the values {raw!r}") from None
        if any(axis.key == key for axis in axes):
            raise SweepError(f"--grid {key}: given twice")
        if len(set(map(_canonical, values))) != len(values):
            raise SweepError(f"--grid {key}: a value given twice in {raw!r}")
        axes.append(GridAxis(key, tuple(values)))
    return tuple(axes)


def _loader() -> type[yaml.SafeLoader]:
    """The configuration's own YAML loader (`1e-3` a float, like --set)."""
    from ...config.loading import YamlLoader

    return YamlLoader


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def find_suite(name: str) -> tuple[str, str, Path | None]:
    """(source label, text, its directory or None if shipped) of --suite `name`: a file, else a
    shipped suite by name (`robustness`), as --config finds configurations."""
    file = Path(name)
    if file.is_file():
        try:
            return name, file.read_text(encoding="utf-8"), file.resolve().parent
        except (OSError, UnicodeDecodeError) as exc:
            raise SweepError(f"--suite {name}: cannot read: {exc}") from None
    found = shipped.find_suite(name)
    if found is None:
        names = ", ".join(shipped.suite_names()) or "none"
        raise SweepError(f"--suite {name}: no such file, nor a shipped suite ({names})")
    return shipped.label(name), found.read_text(encoding="utf-8"), None


def load_suite(name: str) -> Suite:
    """A suite file: `{schema: vfc-hil/suite/1, base: CONFIG?, cases: [{name, set}, ...]}`."""
    source, text, directory = find_suite(name)
    try:
        data = yaml.load(text, Loader=_loader())
    except yaml.YAMLError as exc:
        raise SweepError(f"{source}: invalid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise SweepError(f"{source}: the top level must be a mapping (schema, base, cases)")
    unknown = sorted(set(data) - {"schema", "base", "cases"})
    if unknown:
        raise SweepError(f"{source}: {unknown[0]}: unknown key (schema, base, cases)")
    if data.get("schema") != SUITE_SCHEMA:
        raise SweepError(f"{source}: schema: must be {SUITE_SCHEMA}, got {data.get('schema')!r}")
    base = data.get("base")
    if base is not None and (not isinstance(base, str) or not base):
        raise SweepError(f"{source}: base: a configuration file or a shipped name")
    if base is not None and directory is not None and not shipped.is_bare_name(base):
        base = str(directory / base)  # a path is relative to the suite file, as it is written
    elif base is not None and directory is not None and (directory / base).is_file():
        base = str(directory / base)
    cases = data.get("cases")
    if not isinstance(cases, list) or not cases:
        raise SweepError(f"{source}: cases: a non-empty list of {{name, set}}")
    parsed: list[SuiteCase] = []
    for i, case in enumerate(cases):
        where = f"{source}: cases[{i}]"
        if not isinstance(case, dict) or set(case) - {"name", "set"} or "name" not in case:
            raise SweepError(f"{where}: a mapping with name and set (and nothing else)")
        case_name = case["name"]
        if not isinstance(case_name, str) or not NAME_RE.match(case_name):
            raise SweepError(
                f"{where}: name {case_name!r}: letters, digits and . _ + = , - (a directory name)"
            )
        sets = case.get("set") or {}
        if not isinstance(sets, dict) or not all(isinstance(k, str) and k for k in sets):
            raise SweepError(f"{where} ({case_name}): set: a mapping of KEY.PATH: VALUE")
        if any(c.name == case_name for c in parsed):
            raise SweepError(f"{where}: name {case_name!r} given twice")
        parsed.append(SuiteCase(case_name, tuple(sets.items())))
    return Suite(source, base, tuple(parsed))


def _value_text(value: Any) -> str:
    """A value as it goes into a case's name: `two_loop`, `0.5`, `[1, 2]` as `1x2`."""
    if isinstance(value, list):
        return "x".join(_value_text(v) for v in value)
    if isinstance(value, str):
        return value
    return json.dumps(value, default=str)


def short_keys(keys: Sequence[str]) -> dict[str, str]:
    """Each key by its last part (`kind`), or whole where two keys share that part."""
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last, strict=True)}


def grid_name(pairs: Sequence[tuple[str, Any]], short: Mapping[str, str]) -> str:
    """`kind=two_loop,coulomb_friction=false`: a grid point as a directory name."""
    return ",".join(
        f"{NAME_UNSAFE_RE.sub('-', short[key])}={NAME_UNSAFE_RE.sub('-', _value_text(value))}"
        for key, value in pairs
    )


def make_cases(suite: Suite | None, grid: Sequence[GridAxis]) -> tuple[Case, ...]:
    """The suite's cases (or one without overrides) crossed with the grid's product."""
    short = short_keys([axis.key for axis in grid])
    points = [
        tuple(zip((a.key for a in grid), values, strict=True))
        for values in itertools.product(*(a.values for a in grid))
    ]
    bases = (
        [(c.name, c.sets, f"{suite.source} case {c.name}") for c in suite.cases]
        if suite
        else [("", (), "--grid")]
    )
    cases: list[Case] = []
    for base_name, base_sets, label in bases:
        for point in points:
            parts = [p for p in (base_name, grid_name(point, short)) if p]
            name = ",".join(parts) or "base"
            where = f"{label}, --grid" if point and suite else label
            cases.append(Case(name, (*base_sets, *point), where, base_name, point))
    names = [c.name for c in cases]
    for name in names:
        if names.count(name) > 1:
            raise SweepError(
                f"two cases would share the name {name!r} (their values differ only in "
                "what a directory name cannot hold, or a suite case's name is a grid point's)"
            )
    return tuple(cases)


def varied_keys(cases: Sequence[Case]) -> list[str]:
    """The keys any case sets, in the order they first appear."""
    keys: dict[str, None] = {}
    for case in cases:
        for key, _ in case.sets:
            keys.setdefault(key, None)
    return list(keys)


def case_overrides(case: Case) -> list[str]:
    """A case's overrides as `--set` items; JSON is YAML, so each value comes back exact."""
    return [f"{key}={json.dumps(value, default=str)}" for key, value in case.sets]
