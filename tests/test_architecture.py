"""The tree's seams, held by the imports (docs/architecture.md): every arrow runs down the layers,
none runs in a circle, and vfc_hil never imports the simulator that stands in for its drives.

Read from the source (every import statement, inside functions and TYPE_CHECKING blocks too: a
lazy import is an arrow all the same), so a new module is checked without being listed.
"""

from __future__ import annotations

import ast
import fnmatch
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "vfc_hil"

# Low to high; a module may import its own layer and those below. The first pattern that
# matches a module names its layer.
LAYERS: tuple[tuple[str, ...], ...] = (
    # the registry of protocols loads its plugins when asked, with no import of one
    (
        "vfc_hil",
        "vfc_hil.exitcodes",
        "vfc_hil.errors",
        "vfc_hil.loopback",
        "vfc_hil.registry",
        "vfc_hil.rosnames",
    ),
    # pure: maths, and the protocols' values to bytes (no bus, no clock)
    (
        "vfc_hil.control.*",
        "vfc_hil.drives.base",
        "vfc_hil.drives.frames",
        "vfc_hil.drives.gearing",
        "vfc_hil.drives.*.codec",
        "vfc_hil.drives.cia402.pdo",
    ),
    ("vfc_hil.drives.*.settings", "vfc_hil.config.*"),
    ("vfc_hil.plant.*", "vfc_hil.drives.*", "vfc_hil.telemetry.*"),
    ("vfc_hil.rundir.*",),
    ("vfc_hil.runtime.*",),
    ("vfc_hil.runs.*",),
    ("vfc_hil.view.*",),
    ("vfc_hil.cli.*", "vfc_hil.__main__"),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_in(name: str, is_package: bool, text: str, known: set[str]) -> Iterator[str]:
    """The modules `name` imports (a name imported from a package that is a module counts as
    that module), each once."""
    seen: set[str] = set()
    for node in ast.walk(ast.parse(text)):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                source = ".".join([*base, *([node.module] if node.module else [])])
            else:
                source = node.module or ""
            modules = [f"{source}.{a.name}" for a in node.names if f"{source}.{a.name}" in known]
            # `from package import module` runs the package's face on the way: no arrow of its own
            targets = modules if len(modules) == len(node.names) else [source, *modules]
        for t in targets:
            if t not in seen:
                seen.add(t)
                yield t


def layer_of(name: str) -> int:
    """The layer of a module; a package's face (its __init__) is in its package's."""
    for rank, patterns in enumerate(LAYERS):
        if any(fnmatch.fnmatchcase(n, p) for p in patterns for n in (name, f"{name}.__init__")):
            return rank
    raise AssertionError(f"{name} is in no layer of {__name__}.LAYERS: give it one")


def arrows_up(graph: dict[str, set[str]]) -> list[str]:
    return sorted(
        f"{m} (layer {layer_of(m)}) imports {t} (layer {layer_of(t)})"
        for m, ts in graph.items()
        for t in ts
        if t in graph and layer_of(t) > layer_of(m)
    )


def circles(graph: dict[str, set[str]]) -> list[str]:
    """Each circle of imports found by a depth-first walk, as `a -> b -> a`. A package's face
    imported on the way to one of its own modules is no arrow."""
    inner = {
        m: {t for t in ts if t in graph and t != m and not m.startswith(t + ".")}
        for m, ts in graph.items()
    }
    state: dict[str, int] = {}  # 1 on the path, 2 done
    found: list[str] = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(inner[m]):
            if state.get(t) == 1:
                found.append(" -> ".join([*path[path.index(t) :], t]))
            elif t not in state:
                visit(t, [*path, t])
        state[m] = 2

    for m in sorted(inner):
        if m not in state:
            visit(m, [m])
    return found


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    found = modules()
    known = set(found)
    return {
        n: set(imports_in(n, p.name == "__init__.py", p.read_text(encoding="utf-8"), known))
        for n, p in found.items()
    }


def test_vfc_hil_never_imports_the_simulator(graph: dict[str, set[str]]) -> None:
    wrong = sorted(
        f"{m} imports {t}"
        for m, ts in graph.items()
        for t in ts
        if t.split(".")[0] == "firmware_sim"
    )
    assert not wrong, wrong


def test_every_import_runs_down_the_layers(graph: dict[str, set[str]]) -> None:
    up = arrows_up(graph)
    assert not up, "\n".join(up)


def test_no_module_imports_itself_round_a_circle(graph: dict[str, set[str]]) -> None:
    assert not circles(graph)


def test_every_module_is_in_a_layer(graph: dict[str, set[str]]) -> None:
    for name in graph:
        layer_of(name)


def test_the_checks_see_a_lazy_import_up_and_a_circle() -> None:
    """The checks above can fail: the control maths importing the command line inside a
    function is an arrow up, and two modules that import each other are a circle."""
    code = "def f():\n    from ..cli import main, X\n    from . import fields\n"
    known = {"vfc_hil.cli.main", "vfc_hil.control.fields"}
    got = set(imports_in("vfc_hil.control.model", False, code, known))
    assert got == {"vfc_hil.cli", "vfc_hil.cli.main", "vfc_hil.control.fields"}
    up = {"vfc_hil.control.model": {"vfc_hil.cli.main"}, "vfc_hil.cli.main": set()}
    assert arrows_up(up) == ["vfc_hil.control.model (layer 1) imports vfc_hil.cli.main (layer 8)"]
    loop = {"vfc_hil.runtime.a": {"vfc_hil.runtime.b"}, "vfc_hil.runtime.b": {"vfc_hil.runtime.a"}}
    assert circles(loop) == ["vfc_hil.runtime.a -> vfc_hil.runtime.b -> vfc_hil.runtime.a"]


# Outside a protocol's package nothing imports one: the registry loads each by name.
PROTOCOL_PACKAGES = ("vfc_hil.drives.cia402", "vfc_hil.drives.odrive", "vfc_hil.drives.mit")


def test_no_module_outside_a_protocols_package_imports_one(graph: dict[str, set[str]]) -> None:
    def inside(name: str) -> bool:
        return any(name == p or name.startswith(p + ".") for p in PROTOCOL_PACKAGES)

    outside = {m for m, ts in graph.items() if not inside(m) and any(inside(t) for t in ts)}
    print(f"modules outside a protocol's package that import one: {sorted(outside)}")
    assert not outside, sorted(outside)


def package_of(name: str) -> str:
    """A module's package below vfc_hil (vfc_hil.drives.cia402.codec -> vfc_hil.drives); the
    top level's modules are each their own."""
    parts = name.split(".")
    return ".".join(parts[:2])


def two_way_packages(graph: dict[str, set[str]]) -> list[str]:
    arrows = {
        (package_of(m), package_of(t))
        for m, ts in graph.items()
        for t in ts
        if t in graph and package_of(m) != package_of(t)
    }
    return sorted(f"{a} <-> {b}" for a, b in arrows if (b, a) in arrows and a < b)


def test_no_two_packages_import_each_other(graph: dict[str, set[str]]) -> None:
    """Read as rooms, the packages' arrows run one way too (config never into the drives, the
    drives' settings into config)."""
    both = two_way_packages(graph)
    assert not both, both


def test_two_packages_that_import_each_other_are_seen() -> None:
    graph = {
        "vfc_hil.config.loading": {"vfc_hil.drives.registry"},
        "vfc_hil.drives.registry": set(),
        "vfc_hil.drives.cia402.settings": {"vfc_hil.config.constraints"},
        "vfc_hil.config.constraints": set(),
    }
    assert two_way_packages(graph) == ["vfc_hil.config <-> vfc_hil.drives"]
