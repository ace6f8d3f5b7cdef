"""Loading: the packaged defaults, a YAML file laid over them, `--set` overrides, then the
sections converted (convert), built (field_section, checks) and checked across sections.
"""

from __future__ import annotations

import copy
import dataclasses
import re
from collections.abc import Callable, Iterable, Mapping
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, get_type_hints

import yaml

from .. import registry
from . import shipped
from .checks import (
    build_arm,
    build_plant_arm,
    check_fault_nodes,
    check_friction_compensation,
    check_plant_friction,
)
from .constraints import ConfigError, unknown_key
from .convert import convert
from .field_section import FieldSources, build_field_config, config_directory, field_keys
from .origins import Origins, Place, at, places
from .relations import order_error
from .schema import Config, with_protocol_sections

RESOURCES = "vfc_hil"  # the package that holds defaults.yaml and configs/
DEFAULTS_RESOURCE = "defaults.yaml"


# --- loading ------------------------------------------------------------------------------
def load_defaults() -> dict[str, Any]:
    """The service's defaults, with each installed protocol's section after `drives` (its
    plugin's defaults file)."""
    text = resources.files(RESOURCES).joinpath(DEFAULTS_RESOURCE).read_text(encoding="utf-8")
    data, _ = _parse_yaml(text, DEFAULTS_RESOURCE)
    sections: dict[str, Any] = {}
    for name in registry.names():
        if name in data:
            raise ConfigError(
                f"drive protocol {name!r}", name, "is a section of the service's own: rename it"
            )
        section = _protocol_defaults(name)
        if section is not None:
            sections[name] = section
    return with_protocol_sections(data, sections)


def _protocol_defaults(name: str) -> dict[str, Any] | None:
    """Protocol `name`'s section as its defaults file has it; None: it has no section."""
    plugin = registry.plugin(name)
    if plugin.section is None:
        return None
    source = f"the defaults of drive protocol {name!r}"
    if plugin.defaults is None:
        raise ConfigError(source, name, "its plugin has a section and no defaults file")
    data, _ = _parse_yaml(plugin.defaults.read_text(encoding="utf-8"), source)
    section = data.get(name)
    if not isinstance(section, dict) or len(data) != 1:
        raise ConfigError(source, name, f"its defaults file must hold the {name} section alone")
    return section


Override = str | tuple[str, str]  # "key.path=value", or (the option it came from, that)


def load_config(path: str | Path | None, overrides: Iterable[Override] = ()) -> Config:
    """Read `path` (None: the defaults alone), apply ``key.path=value`` overrides, validate.

    An existing file wins; otherwise a bare name (`arm`, `arm.yaml`) names a shipped config.
    An override given as (label, item) came from another option (`--duration`, say): an error in
    its key names that option rather than `--set`."""
    data = load_defaults()
    source = "defaults"
    given: set[str] = set()  # the field keys the file or an override names (FIELD_KIND_KEYS)
    directory: Path | Traversable | None = None
    marks: dict[str, Place] = {}
    if path is not None:
        source, text = _read_config(str(path))
        directory = config_directory(str(path))
        file_data, marks = _parse_yaml(text, source)
        given.update(field_keys(file_data.get("field")))
        _merge(data, file_data, Origins(source, marks=marks), "")
    set_paths: list[tuple[str, str]] = []
    for override in overrides:
        label, item = ("--set", override) if isinstance(override, str) else override
        key, value = _parse_override(item, label)
        _set_path(data, key, value, label)
        set_paths.append((key, label))
        if key == "field" or key.startswith("field."):
            given.update(field_keys(value) if key == "field" else {key.split(".")[1]})
    origins = Origins(source, tuple(set_paths), marks)
    return _build(data, origins, FieldSources(frozenset(given), directory))


def _read_config(path: str) -> tuple[str, str]:
    """The source label and the text of --config `path`: a file, else a shipped config."""
    if not path:
        raise ConfigError(
            "--config", "", f"empty: a file or a shipped name ({shipped.names_text()})"
        )
    file = Path(path)
    if not file.is_file():
        found = shipped.find(path)
        if found is not None:
            return shipped.label(path), found.read_text(encoding="utf-8")
        if not file.exists():
            names = shipped.names_text()
            if shipped.find_suite(path) is not None:
                name = path.removesuffix(shipped.SUFFIX)
                why = f"a sweep's suite, not a config: vfc-hil sweep --suite {name}"
            elif shipped.is_bare_name(path):
                why = f"no such file, nor a shipped config ({names}: vfc-hil configs list)"
            else:
                why = f"no such file (a shipped config is named without a directory: {names})"
            raise ConfigError(path, "", why)
    try:
        return path, file.read_text(encoding="utf-8")
    except FileNotFoundError:  # removed since
        raise ConfigError(path, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(path, "", f"cannot read: {exc}") from None


def _parse_yaml(text: str, source: str) -> tuple[dict[str, Any], dict[str, Place]]:
    """The document's sections, and the place of each key in it."""
    try:
        data, node = _load_yaml_nodes(text)
    except Exception as exc:  # not only YAMLError: `2020-13-45` raises ValueError
        mark = getattr(exc, "problem_mark", None)
        where = source if mark is None else at(source, (mark.line + 1, mark.column + 1))
        problem = getattr(exc, "problem", None) or (str(exc).splitlines() or [repr(exc)])[0]
        raise ConfigError(where, "", f"invalid YAML: {problem}") from None
    if data is None:
        return {}, {}
    if not isinstance(data, dict):
        raise ConfigError(source, "", "the top level must be a mapping of sections")
    return data, places(node)  # after construction, which resolved any `<<` merge keys


# Keys that moved to a section of their own (drive protocols as plug-ins): said, not guessed.
MOVED_KEYS = {
    "drives.rated_torque_nm": "cia402.rated_torque_nm",
    "drives.heartbeat_period_ms": "cia402.heartbeat_period_ms",
    "drives.sdo_timeout_s": "cia402.sdo_timeout_s",
    "drives.torque_actual_tolerance_permille": "cia402.torque_actual_tolerance_permille",
    "master": "cia402.master",
}


# Sections that take keys the defaults do not list: the arm's parameters (a known set, checked
# when built) and the bus, whose keys are python-can's arguments (its interface checks them).
ARM_PARAMETER_SECTIONS = ("arm.", "plant.arm.")
BUS_SECTION = "bus."
OPEN_SECTIONS = (*ARM_PARAMETER_SECTIONS, BUS_SECTION)


def _moved(path: str) -> str | None:
    """'moved to ...' for a key that moved, or None."""
    for old, new in MOVED_KEYS.items():
        if path == old or path.startswith(old + "."):
            return f"unknown key: it moved to {new}{path[len(old) :]}"
    return None


class YamlLoader(yaml.SafeLoader):
    """YAML as people write numbers and keys: `1e-3` is a float (YAML 1.1 wants `1.0e-3`), and a
    key given twice in one mapping is an error, not the last one silently winning."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# Floats with an exponent and no dot (1e-3, 2E5), besides YAML 1.1's own forms.
YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _load_yaml(text: str) -> Any:
    return yaml.load(text, Loader=YamlLoader)  # a SafeLoader underneath


def _load_yaml_nodes(text: str) -> tuple[Any, yaml.Node | None]:
    """The document and its node tree: yaml.load's steps, keeping the nodes' marks."""
    loader = YamlLoader(text)
    try:
        node = loader.get_single_node()
        return (None if node is None else loader.construct_document(node)), node
    finally:
        loader.dispose()


def _merge(base: dict[str, Any], over: Mapping[str, Any], origins: Origins, prefix: str) -> None:
    """Lay `over` onto `base` in place; mappings merge key by key, anything else replaces."""
    for key, value in over.items():
        path = f"{prefix}{key}"
        if key not in base and not (prefix in OPEN_SECTIONS or path == "arm"):
            raise ConfigError(origins.key_at(path), path, _moved(path) or unknown_key(key, base))
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merge(base[key], value, origins, path + ".")
        else:
            base[key] = copy.deepcopy(value)


def _parse_override(item: str, label: str = "--set") -> tuple[str, Any]:
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(label, item, "expected key.path=value")
    try:
        value = _load_yaml(raw) if raw.strip() else None
    except Exception:
        raise ConfigError(label, key, f"cannot parse value {raw!r}") from None
    return key, value


def _set_path(data: dict[str, Any], key: str, value: Any, label: str = "--set") -> None:
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        child = node.get(part) if isinstance(node, dict) else None
        if not isinstance(child, dict):
            moved = _moved(key)
            if moved is not None:
                raise ConfigError(label, key, moved)
            section = ".".join(parts[: i + 1])
            if isinstance(node, dict) and part in node:
                raise ConfigError(label, section, "unknown section: a key, not a section")
            known = node if isinstance(node, dict) else ()
            raise ConfigError(label, section, unknown_key(part, known, "section"))
        node = child
    if parts[-1] not in node and not any(key.startswith(p) for p in OPEN_SECTIONS):
        raise ConfigError(label, key, _moved(key) or unknown_key(parts[-1], node))
    if isinstance(value, dict) and isinstance(node.get(parts[-1]), dict):
        _merge(node[parts[-1]], value, Origins(label), key + ".")
    else:
        node[parts[-1]] = value


def _protocol_sections(data: Mapping[str, Any], where: Callable[[str], str]) -> dict[str, Any]:
    """Each installed protocol's section, converted to its plugin's type."""
    out: dict[str, Any] = {}
    for name in registry.names():
        kind = registry.plugin(name).section
        if kind is not None:
            out[name] = convert(kind, data.get(name), name, where, ())
    return out


def _build(data: dict[str, Any], where: Origins, field_sources: FieldSources) -> Config:
    source = where.source
    parsed: dict[str, Any] = {"source": source, "overrides": where.overrides, "marks": where.marks}
    hints = get_type_hints(Config)
    for f in dataclasses.fields(Config):
        if f.name in ("source", "overrides", "marks"):
            continue
        section = data.get(f.name)
        if f.name == "protocols":
            parsed["protocols"] = _protocol_sections(data, where)
        elif f.name == "arm":
            parsed["arm"] = build_arm(section, where)
        elif f.name == "field":
            parsed["field"] = build_field_config(section, where, field_sources)
        else:
            parsed[f.name] = convert(hints[f.name], section, f.name, where, ())
    plant = parsed["plant"]
    parsed["plant"] = dataclasses.replace(plant, arm=build_plant_arm(plant.arm, where))
    cfg = Config(**parsed)
    check_plant_friction(cfg)
    check_fault_nodes(cfg)
    registry.plugin(cfg.drives.protocol).check(cfg, where, source)
    check_friction_compensation(cfg)
    _check_period(cfg)
    return cfg


# A control period this long is far likelier milliseconds written where seconds are meant.
PERIOD_LIKELY_MS_S = 1.0
MS_PER_S = 1000


def _check_period(cfg: Config) -> None:
    """The loop's period against the longest gap it tolerates and the run's duration; the
    adaptive spin's bounds."""
    lp = cfg.loop
    period = ("loop.period_s", f"{lp.period_s:g} s")
    unit = ""
    if lp.period_s >= PERIOD_LIKELY_MS_S:
        ms = lp.period_s / MS_PER_S
        unit = f"; it is in seconds: did you mean {ms:g} ({lp.period_s:g} ms)?"
    if lp.max_gap_s <= lp.period_s:
        error = order_error(
            cfg, ("loop.max_gap_s", f"{lp.max_gap_s:g} s"), "must be longer than",
            "must be shorter than", period,
        )  # fmt: skip
        raise error if error.path != "loop.period_s" else _with(error, unit)
    if lp.spin_adaptive and lp.spin_min_s > lp.spin_s:
        raise order_error(
            cfg, ("loop.spin_min_s", f"{lp.spin_min_s:g} s"), "must be at most",
            "must be at least", ("loop.spin_s", f"{lp.spin_s:g} s"),
            ": the adaptive spin's bounds", because=("loop.spin_adaptive",),
        )  # fmt: skip
    if cfg.cycles < 1:
        error = order_error(
            cfg, ("run.duration_s", f"{cfg.run.duration_s:g} s"), "is not one cycle of",
            "is longer than", period, ": the run would have none",
        )  # fmt: skip
        raise error if error.path != "loop.period_s" else _with(error, unit)


def _with(error: ConfigError, more: str) -> ConfigError:
    """`error` with `more` said."""
    return ConfigError(error.source, error.path, error.message + more)
