"""The JSON Schema of a configuration file, generated from the typed configuration: each
section's dataclass (each protocol's its plugin's), the type hints `convert` converts by, the
constraints JSON Schema can state (`constraints.Stated`), and each key's default and comment
from the defaults files; so that an editor completes and checks a file as it is typed
(`vfc-hil configs schema`, docs/configuration.md).

A file is laid over the defaults, so no key is required, and a section refuses the keys the
loader refuses. What only the loader can tell stays its own: the checks across keys, the gains'
positive definiteness, the loopback endpoints, an integer written as 2.0 (JSON Schema's
"integer" takes it). It says draft 2020-12 and uses only keywords that draft 7 has too (no
prefixItems, no $defs), which the YAML language server implements.
"""

from __future__ import annotations

import dataclasses
import json
import types
from importlib import resources
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

import yaml

from .. import registry
from ..control.arm import PRESETS, ArmParams
from .checks import arm_checks
from .comments import header, key_comments
from .constraints import Check, Stated
from .injection import PATTERN as FAULT_PATTERN
from .injection import FaultSpec
from .loading import (
    ARM_PARAMETER_SECTIONS,
    BUS_SECTION,
    DEFAULTS_RESOURCE,
    RESOURCES,
    YamlLoader,
)
from .schema import Config, GainMatrix, with_protocol_sections

DRAFT = "https://json-schema.org/draft/2020-12/schema"
TITLE = "vfc-hil configuration"
# The shipped copy, beside the shipped configurations (configs/), which name it in their
# first line for the YAML language server.
FILE_NAME = "config.schema.json"
KEPT_APART = ("source", "overrides", "marks")  # Config's fields that no file gives
# The arm's parameters have one comment for all in defaults.yaml, on no key of its own.
ARM_PARAMETER = "a parameter of the preset's, overridden: SI units, a pair is [joint1, joint2]"


def _defaults_texts() -> list[str]:
    """The defaults files: the service's, then each protocol's (its plugin's)."""
    texts = [resources.files(RESOURCES).joinpath(DEFAULTS_RESOURCE).read_text(encoding="utf-8")]
    for name in registry.names():
        defaults = registry.plugin(name).defaults
        if registry.plugin(name).section is not None and defaults is not None:
            texts.append(defaults.read_text(encoding="utf-8"))
    return texts


@dataclasses.dataclass(frozen=True)
class _Notes:
    """What the defaults files say of each key: its default value and its comment."""

    defaults: dict[str, Any]
    comments: dict[str, str]
    header: str

    def of(self, path: str) -> Any:
        node: Any = self.defaults
        for part in path.split("."):
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
        return node

    def annotate(self, schema: dict[str, Any], path: str) -> dict[str, Any]:
        """`schema` with the key's comment and, for a value that is no section, its default."""
        out = dict(schema)
        if path in self.comments:
            out = {"description": self.comments[path], **out}
        default = self.of(path)
        if default is not None and not isinstance(default, dict):
            out["default"] = default
        return out


def _notes() -> _Notes:
    texts = _defaults_texts()
    defaults: dict[str, Any] = {}
    comments: dict[str, str] = {}
    for text in texts:
        defaults.update(yaml.load(text, Loader=YamlLoader))
        comments.update(key_comments(text))
    return _Notes(defaults, comments, header(texts[0]))


def config_schema() -> dict[str, Any]:
    """The schema of a configuration file, as a JSON document's data."""
    notes = _notes()
    hints = get_type_hints(Config)
    sections: dict[str, Any] = {}
    for f in dataclasses.fields(Config):
        if f.name in (*KEPT_APART, "protocols"):
            continue
        if f.name == "arm":
            sections["arm"] = _arm(notes)
        else:
            sections[f.name] = _value(hints[f.name], f.name, (), None, notes)
    protocols = {}
    for name in registry.names():
        kind = registry.plugin(name).section
        if kind is not None:
            protocols[name] = _value(kind, name, (), None, notes)
    properties = with_protocol_sections(sections, protocols)
    return {
        "$schema": DRAFT,
        "title": TITLE,
        "description": notes.header,
        "type": "object",
        "properties": {k: notes.annotate(v, k) for k, v in properties.items()},
        "additionalProperties": False,
    }


def schema_text() -> str:
    """The schema as the shipped file has it."""
    return json.dumps(config_schema(), indent=2, ensure_ascii=False) + "\n"


def _arm_params(prefix: str, notes: _Notes) -> dict[str, Any]:
    """The arm's parameters as keys of `prefix` (arm, plant.arm), checked as build_arm does."""
    hints = get_type_hints(ArmParams)
    return {
        f.name: {
            "description": ARM_PARAMETER,
            **notes.annotate(
                _value(hints[f.name], f"{prefix}.{f.name}", arm_checks(f.name), None, notes),
                f"{prefix}.{f.name}",
            ),
        }
        for f in dataclasses.fields(ArmParams)
    }


def _arm(notes: _Notes) -> dict[str, Any]:
    """`arm`: its name, a preset, and any of the preset's parameters."""
    nullable = {"type": "null"}
    own = {
        "name": {"anyOf": [{"type": "string", "minLength": 1}, nullable]},
        "preset": {"anyOf": [{"enum": sorted(PRESETS)}, nullable]},
    }
    properties = {k: notes.annotate(v, f"arm.{k}") for k, v in own.items()}
    return _closed({**properties, **_arm_params("arm", notes)})


def _stated(checks: tuple[Check, ...], each: bool) -> dict[str, Any]:
    """What the constraints JSON Schema can state say of each scalar (or of the whole)."""
    out: dict[str, Any] = {}
    for check in checks:
        if isinstance(check, Stated) and check.each == each:
            out.update(check.json_schema())
    return out


def _value(
    tp: Any, path: str, checks: tuple[Check, ...], values: Any, notes: _Notes
) -> dict[str, Any]:
    """The schema of a value of annotation `tp` at `path` (`values`: the annotation of each
    value of a mapping of Any, from its field's metadata)."""
    origin = get_origin(tp)
    if tp is FaultSpec:  # a dataclass, written as its string
        return {"type": "string", "pattern": FAULT_PATTERN}
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        hints = get_type_hints(tp)
        properties = {}
        for f in dataclasses.fields(tp):
            sub = f"{path}.{f.name}"
            schema = _value(
                hints[f.name], sub, f.metadata.get("checks", ()), f.metadata.get("values"), notes
            )
            properties[f.name] = notes.annotate(schema, sub)
        return _closed(properties)
    if tp is GainMatrix:
        number = {"type": "number"}
        diagonal = {"type": "array", "items": number, "minItems": 2, "maxItems": 2}
        row = {"type": "array", "items": number, "minItems": 2, "maxItems": 2}
        full = {"type": "array", "items": row, "minItems": 2, "maxItems": 2}
        return {"anyOf": [{"description": "diag(a, b): [a, b]", **diagonal},
                          {"description": "[[a, b], [b, d]], symmetric", **full}]}  # fmt: skip
    if origin is Literal:
        return {"enum": list(get_args(tp))}
    if origin is dict:
        return _mapping(path, checks, values, notes)
    if origin is tuple:
        args = get_args(tp)
        whole = _stated(checks, each=False)
        if args[1:] == (Ellipsis,):
            return {"type": "array", "items": _value(args[0], path, checks, None, notes), **whole}
        items = [_value(a, path, checks, None, notes) for a in args]
        if any(item != items[0] for item in items):
            raise TypeError(f"a tuple of unlike items at {path}: {tp}")  # none so far
        n = len(items)
        return {"type": "array", "items": items[0], "minItems": n, "maxItems": n, **whole}
    if origin in (Union, types.UnionType):
        inner = [a for a in get_args(tp) if a is not type(None)]
        return {"anyOf": [_value(inner[0], path, checks, None, notes), {"type": "null"}]}
    scalar = {bool: "boolean", int: "integer", float: "number", str: "string"}
    if tp in scalar:
        return {"type": scalar[tp], **_stated(checks, each=True)}
    if tp is Any:
        return _stated(checks, each=True)
    raise TypeError(f"unsupported annotation {tp} at {path}")


def _mapping(path: str, checks: tuple[Check, ...], values: Any, notes: _Notes) -> dict[str, Any]:
    """A section of names to values: the arm's parameters in `plant.arm`; the bus's keys, which
    are python-can's arguments (its defaults' described, any other taken); else the keys its
    defaults have (the loader refuses others), each of `values`."""
    if f"{path}." in ARM_PARAMETER_SECTIONS:
        return _closed(_arm_params(path, notes))
    default = notes.of(path)
    keys = list(default) if isinstance(default, dict) else []
    each = {} if values is None else _value(values, path, checks, None, notes)
    properties = {k: notes.annotate(each, f"{path}.{k}") for k in keys}
    if f"{path}." == BUS_SECTION:
        return {"type": "object", "properties": properties}
    return _closed(properties)


def _closed(properties: dict[str, Any]) -> dict[str, Any]:
    """A mapping of these keys and no others."""
    return {"type": "object", "properties": properties, "additionalProperties": False}
