"""`vfc-hil configs`: the shipped configurations and sweep suites, listed, shown or copied, and
the JSON Schema of a configuration file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import UsageError
from ..exitcodes import EXIT_OK


def cmd_configs(args: argparse.Namespace) -> int:
    """`configs` list (the default), show NAME or copy NAME [DEST], which --force alone lets
    overwrite a file."""
    import shlex

    from ..config import shipped

    action = args.action or "list"
    if action == "schema":
        return _schema(args.out)
    if action == "list":
        entries = [(name, shipped.find(name)) for name in shipped.names()]
        suites = [(name, shipped.find_suite(name)) for name in shipped.suite_names()]
        width = max(len(name) for name, _ in [*entries, *suites])
        for name, found in entries:
            text = found.read_text(encoding="utf-8") if found is not None else ""
            print(f"{name:<{width}}  {shipped.description(text)}".rstrip())
        if suites:
            print("\nsweep suites, not configs (vfc-hil sweep --suite NAME):")
            for name, found in suites:
                text = found.read_text(encoding="utf-8") if found is not None else ""
                print(f"{name:<{width}}  {shipped.description(text)}".rstrip())
        return EXIT_OK
    found = shipped.find(args.name) or shipped.find_suite(args.name)  # a sweep's suite too
    if found is None:
        raise UsageError(f"no shipped config {args.name!r} (shipped: {shipped.names_text()})")
    if action == "show":
        sys.stdout.write(found.read_text(encoding="utf-8"))
        return EXIT_OK
    filename = args.name.removesuffix(shipped.SUFFIX) + shipped.SUFFIX
    dest: Path = args.dest if args.dest is not None else Path(filename)
    if dest.is_dir():
        dest = dest / filename
    try:
        with dest.open("wb" if args.force else "xb") as out:
            out.write(found.read_bytes())
    except FileExistsError:
        raise UsageError(f"{dest} exists: --force overwrites it") from None
    except OSError as exc:
        raise UsageError(f"cannot write {dest}: {exc.strerror or exc}") from None
    print(f"wrote {dest}, a copy of the shipped {filename}")
    print(f"edit it, then: vfc-hil run --config {shlex.quote(str(dest))}")
    return EXIT_OK


def _schema(out: Path | None) -> int:
    """The configuration file's JSON Schema, printed or written to `out` whole or not at all."""
    from ..config.json_schema import schema_text
    from ..rundir.atomic import DiskFault, write_text

    text = schema_text()
    if out is None:
        sys.stdout.write(text)
        return EXIT_OK
    try:
        write_text(out, text)
    except DiskFault as exc:
        raise UsageError(f"cannot write {out}: {exc.reason}") from None
    print(f"wrote {out}, the JSON Schema of a configuration file")
    return EXIT_OK
