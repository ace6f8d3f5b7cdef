"""The field section: the keys each kind of contour takes, a spline's waypoints (inline or a CSV
beside the configuration), and the contour field a validated section makes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, get_type_hints

from ..control.contour_field import ContourField, CurveError, make_contour_field
from . import shipped
from .constraints import ConfigError, finite, unknown_key
from .convert import convert
from .origins import Origins
from .schema import FieldConfig, Pair

# --- the field section: the keys of each kind of contour ----------------------------------
FIELD_COMMON_KEYS = ("kind", "speed_mps", "blend_width_m", "direction", "max_accel_mps2")
FIELD_KIND_KEYS: dict[str, tuple[str, ...]] = {
    "circle": ("center_m", "radius_m"),
    "ellipse": ("center_m", "semi_axes_m", "rotation_deg"),
    "superellipse": ("center_m", "semi_axes_m", "exponent", "rotation_deg"),
    "spline": ("waypoints_m", "waypoints_file"),
}
FIELD_OPTIONAL_KEYS = ("max_accel_mps2", "waypoints_m", "waypoints_file")  # null is a value


@dataclass(frozen=True)
class FieldSources:
    """What the field section needs beyond its values: the keys that the file or an override
    named (a key of another kind that is only a default is no mistake), and the directory a
    waypoints file is relative to."""

    given: frozenset[str] = frozenset()
    directory: Path | Traversable | None = None


def field_keys(section: Any) -> set[str]:
    """The keys of a field section as given (a null one counts as not given, later)."""
    return {str(k) for k in section} if isinstance(section, dict) else set()


def config_directory(path: str) -> Path | Traversable | None:
    """Where files a configuration names are: beside it (a shipped one: beside the package's)."""
    file = Path(path)
    if file.is_file():
        return file.resolve().parent
    found = shipped.find(path)
    return None if found is None else shipped.directory()


def build_field_config(section: Any, where: Origins, sources: FieldSources) -> FieldConfig:
    if not isinstance(section, dict):
        raise ConfigError(where("field"), "field", "must be a mapping")
    known = {*FIELD_COMMON_KEYS, *(k for keys in FIELD_KIND_KEYS.values() for k in keys)}
    for key in section:
        if key not in known:
            path = f"field.{key}"
            raise ConfigError(where.key_at(path), path, unknown_key(key, known))
    hints = get_type_hints(FieldConfig)
    kind = convert(hints["kind"], section.get("kind"), "field.kind", where, ())
    own = FIELD_KIND_KEYS[kind]
    for key in sorted(sources.given - set(own) - set(FIELD_COMMON_KEYS)):
        if section.get(key) is not None:
            kinds = [k for k, keys in FIELD_KIND_KEYS.items() if key in keys]
            owners = " and ".join([", ".join(kinds[:-1]), kinds[-1]] if len(kinds) > 1 else kinds)
            source, i, path = where.blame([f"field.{key}", "field.kind"])
            if i == 1:  # the kind chosen last: it is the mistake, or the key left over
                message = f"{kind} takes no field.{key}, a key of the {owners} only (leave it "
            else:
                message = f"is a key of the {owners} only, and field.kind is {kind} (leave it "
            raise ConfigError(source, path, message + "out, or set it to null)")

    def missing(path: str) -> tuple[str, str]:
        """Blame the key, unless only the kind was given: then whoever chose the kind."""
        by = where(path)
        return (where("field.kind") if path[6:] not in sources.given else by), path

    checks = {f.name: f.metadata.get("checks", ()) for f in dataclasses.fields(FieldConfig)}

    def value(key: str) -> Any:
        path = f"field.{key}"
        raw = section.get(key)
        if raw is None:
            if key in FIELD_OPTIONAL_KEYS:
                return None
            raise ConfigError(*missing(path), f"missing (field.kind is {kind})")
        return convert(hints[key], raw, path, where, checks[key])

    values: dict[str, Any] = {key: None for key in hints}
    values["kind"] = kind
    for key in FIELD_COMMON_KEYS:
        if key != "kind":
            values[key] = value(key)
    if kind != "spline":
        values["center_m"] = value("center_m")
    if kind == "circle":
        values["radius_m"] = value("radius_m")
        return FieldConfig(**values)
    if kind in ("ellipse", "superellipse"):
        values["semi_axes_m"] = value("semi_axes_m")
        values["rotation_deg"] = value("rotation_deg")
    shape_key = "field.semi_axes_m"
    if kind == "superellipse":
        values["exponent"] = value("exponent")
        shape_key = "field.exponent"  # the corners' bend: the exponent's, with the semi-axes
    if kind == "spline":
        points = value("waypoints_m")
        file = value("waypoints_file")
        if (points is None) == (file is None):
            both = "both are given" if file is not None else "neither is given"
            raise ConfigError(
                *missing("field.waypoints_m"),
                f"a spline needs field.waypoints_m or field.waypoints_file; {both}",
            )
        shape_key = "field.waypoints_m"
        if file is not None:
            shape_key = "field.waypoints_file"
            # A file names it relative to itself; an override, to the working directory.
            directory = None if where(shape_key).startswith("--") else sources.directory
            points = _read_waypoints(file, directory, where(shape_key))
        values["waypoints_m"] = points
        values["waypoints_file"] = file
    cfg = FieldConfig(**values)
    try:
        contour_field_of(cfg)
    except CurveError as exc:
        raise ConfigError(where(shape_key), shape_key, str(exc)) from None
    return cfg


def contour_field_of(f: FieldConfig) -> ContourField:
    """The field of a contour other than the circle (CurveError if it is not one a field can
    follow); checked here, built by vfc_hil.config.build."""
    return make_contour_field(
        f.kind,
        speed=f.speed_mps,
        delta=f.blend_width_m,
        clockwise=f.direction == "cw",
        max_accel=f.max_accel_mps2,
        center=f.center_m,
        semi_axes=f.semi_axes_m,
        rotation_deg=f.rotation_deg or 0.0,
        exponent=f.exponent,
        waypoints=f.waypoints_m,
    )


def _read_waypoints(
    name: str, directory: Path | Traversable | None, source: str
) -> tuple[Pair, ...]:
    """The points of a waypoints CSV file: x1, x2 in m a line; a header line, blank lines and
    # comments allowed. Relative to `directory` (the configuration's), else the working one."""
    path = "field.waypoints_file"
    file: Path | Traversable = Path(name)
    if not Path(name).is_absolute() and directory is not None:
        file = directory.joinpath(name)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(source, path, f"no such file: {file}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(source, path, f"cannot read {file}: {exc}") from None
    points: list[Pair] = []
    for number, line in enumerate(text.splitlines(), 1):
        cells = [c.strip() for c in line.split("#", 1)[0].split(",")]
        if cells == [""]:
            continue
        try:
            if len(cells) != 2:
                raise ValueError
            x1, x2 = float(cells[0]), float(cells[1])
        except ValueError:
            if not points and not any(_is_number(c) for c in cells):  # the header
                continue
            raise ConfigError(
                source, path, f"{file} line {number}: expected two numbers x1, x2 (m), got {line!r}"
            ) from None
        if not (finite(x1) and finite(x2)):
            raise ConfigError(source, path, f"{file} line {number}: not finite: {line!r}")
        points.append((x1, x2))
    return tuple(points)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
