"""The cluster's versions compared with this client's, from Dask's `Client.get_versions`
(whose own check, `check=True`, only warns, in a table, of whatever differs): a vfc-hil the
cases cannot run with is the sweep's error, before anything is written; another difference
that may change what a case gives is one warning line."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

from .cluster_info import listed

# The cases' code: each worker runs its own, and the scheduler unpickles the tasks with it.
CASES_PACKAGE: Final = "vfc-hil"
# Dask's own, between the client, the scheduler and the workers (Dask warns of these itself).
DASK_PACKAGES: Final = ("dask", "distributed", "msgpack", "cloudpickle", "tornado", "toolz")
# On a worker, the cases' arithmetic too: its figures may differ from a run here.
WORKER_PACKAGES: Final = ("python", "numpy", *DASK_PACKAGES)
SCHEDULER_PACKAGES: Final = ("python", *DASK_PACKAGES)  # the scheduler runs no case
SCHEDULER: Final = "the scheduler"


def _packages(node: Any) -> dict[str, Any]:
    """A node's `packages` in get_versions's result (none for a node that did not answer)."""
    packages = node.get("packages") if isinstance(node, Mapping) else None
    return dict(packages) if isinstance(packages, Mapping) else {}


def _shown(package: str, version: Any) -> str:
    if version is None:
        return "none"
    text = str(version)
    return ".".join(text.split(".")[:3]) if package == "python" else text  # 3.11.7.final.0


def _elsewhere(package: str, here: Any, nodes: Mapping[str, Mapping[str, Any]]) -> str | None:
    """`1.26.4 on tcp://a, tcp://b; none on the scheduler`: where `package` is not as here."""
    by_version: dict[str, list[str]] = {}
    for where, packages in nodes.items():
        if packages and packages.get(package) != here:
            by_version.setdefault(_shown(package, packages.get(package)), []).append(where)
    if not by_version:
        return None
    return "; ".join(f"{version} on {listed(where)}" for version, where in by_version.items())


def compare_versions(versions: Mapping[str, Any]) -> tuple[str | None, str | None]:
    """(error, warning) from Client.get_versions's result, each one line or None: vfc-hil
    missing on the scheduler, or missing or another on a worker, is the error; another
    vfc-hil on the scheduler, or any other difference in the packages above, the warning."""
    client = _packages(versions.get("client"))
    scheduler = _packages(versions.get("scheduler"))
    workers = {a: _packages(node) for a, node in sorted((versions.get("workers") or {}).items())}
    here = client.get(CASES_PACKAGE)
    scheduler_lacks = bool(scheduler) and scheduler.get(CASES_PACKAGE) is None
    wrong = _elsewhere(CASES_PACKAGE, here, {**({SCHEDULER: scheduler} if scheduler_lacks
                                                else {}), **workers})  # fmt: skip
    error = None
    if wrong is not None:
        error = (
            f"{CASES_PACKAGE} {_shown(CASES_PACKAGE, here)} here, but {wrong}: the workers run "
            "the cases with theirs and the scheduler unpickles them: install this one on the "
            "scheduler and every worker"
        )
    differences = []
    for package in (CASES_PACKAGE, *WORKER_PACKAGES):
        on_scheduler = package in SCHEDULER_PACKAGES or (
            package == CASES_PACKAGE and not scheduler_lacks
        )
        nodes = {
            **({SCHEDULER: scheduler} if on_scheduler else {}),
            **(workers if package != CASES_PACKAGE else {}),  # a worker's: the error above
        }
        other = _elsewhere(package, client.get(package), nodes)
        if other is not None:
            differences.append(f"{package} {_shown(package, client.get(package))} here, {other}")
    warning = None
    if differences:
        warning = (
            f"versions differ from this client's: {'; '.join(differences)}: the sweep runs, but "
            "a case may not give there what it gives here"
        )
    return error, warning
