"""A run's CAN database (DBC): the one its protocol's plugin makes of the run's configuration
(`registry.Plugin.dbc`: node ids, PDO mapping, ranges), with which SavvyCAN, PlotJuggler or
cantools decode its CAN log.

`run --can-log FILE` writes it beside the log, FILE with the suffix .dbc (run/can.log gives
run/can.dbc), before the bus carries a frame; `vfc-hil export RUN_DIR --dbc [OUT]` writes it
for a run directory from its config.yaml, by default where the run would have put it.
"""

from __future__ import annotations

from pathlib import Path

from .. import registry
from ..config import Config, ConfigError, load_config
from .atomic import DiskFault, write_text
from .layout import CONFIG_FILENAME, SUMMARY_FILENAME, dbc_beside, is_run_dir, read_json_object

DEFAULT_NAME = "can.dbc"  # `export --dbc` of a run without a CAN log: RUN_DIR/can.dbc


def dbc_of(cfg: Config) -> str:
    """The DBC text of the configuration's bus, in its drives' protocol."""
    return registry.plugin(cfg.drives.protocol).dbc(cfg)


def write_dbc(cfg: Config, path: Path) -> None:
    """The DBC of `cfg`, written whole or not at all (DiskFault)."""
    write_text(path, dbc_of(cfg))


def default_out(run_dir: Path) -> Path:
    """Where `export --dbc` writes without OUT: beside the CAN log the run's summary names (its
    `can_log`, relative to the run directory or absolute), else RUN_DIR/can.dbc."""
    named = read_json_object(run_dir / SUMMARY_FILENAME).get("can_log")
    if isinstance(named, str) and named:
        return dbc_beside(Path(named) if Path(named).is_absolute() else run_dir / named)
    return run_dir / DEFAULT_NAME


def export_dbc(run_dir: Path, out: Path | None = None, *, force: bool = False) -> Path:
    """Write the DBC of the run directory `run_dir`'s configuration to `out` (default:
    `default_out`); ExportError for a directory that is not a run, one without a configuration
    (a recording), or an `out` refused."""
    # mcap's refusals of an OUT and its error, without loading the MCAP writer for a run's DBC
    from .mcap import ExportError, check_out

    run_dir = Path(run_dir)
    if not run_dir.is_dir() or not is_run_dir(run_dir):
        raise ExportError(
            f"{run_dir}: not a vfc-hil run directory (no summary.json, recording.json or "
            "samples.csv of ours)"
        )
    config = run_dir / CONFIG_FILENAME
    if not config.is_file():
        raise ExportError(
            f"{run_dir}: no {CONFIG_FILENAME} (a recording has none): its drives' node ids and "
            "ranges, which the DBC is made of, are unknown"
        )
    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise ExportError(f"{run_dir}: its {CONFIG_FILENAME} does not load: {exc}") from None
    out = default_out(run_dir) if out is None else Path(out)
    problem = check_out(out, force, example=DEFAULT_NAME)
    if problem is not None:
        raise ExportError(problem)
    try:
        write_dbc(cfg, out)
    except DiskFault as fault:
        raise ExportError(f"cannot write {out}: {fault.reason}") from None
    return out
