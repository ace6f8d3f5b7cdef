"""`vfc-hil simulate` and `vfc-hil run`: the arm driven offline, or over CAN in real time or
lockstep, into a run directory."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import signal
import sys
import time
import traceback
from pathlib import Path

from ..config import Config, Override
from ..errors import UsageError
from ..exitcodes import EXIT_FAULT, EXIT_OK
from .config_options import config_of, zenoh_overrides


def _run_overrides(args: argparse.Namespace) -> list[Override]:
    """The options that stand for a config key, each labelled with the option (for errors)."""
    extra: list[Override] = []
    if args.controller:
        extra.append(("--controller", f"controller.kind={args.controller}"))
    if args.duration is not None:
        extra.append(("--duration", f"run.duration_s={args.duration!r}"))
    return extra


def _inject(args: argparse.Namespace, cfg: Config) -> Config:
    """`run --inject`: faults for the embedded simulated arm, after those of the config."""
    if not args.inject:
        return cfg
    if not cfg.simulator.embedded:
        raise UsageError(
            "--inject needs the embedded simulated arm (simulator.embedded: true); "
            "for a firmware-sim process, give it --inject instead"
        )
    from ..config import with_injection

    return with_injection(cfg, args.inject)


def cmd_simulate(args: argparse.Namespace) -> int:
    """`vfc-hil simulate`: the offline loop into a run directory, as every sweep case runs."""
    from ..runs.simulate import simulate_into

    return simulate_into(
        config_of(args, _run_overrides(args)), args.out, figures=not args.no_figures
    )


def cmd_run(args: argparse.Namespace) -> int:
    """`vfc-hil run`: checked before the bus opens; a run that cannot start leaves nothing."""
    from ..rundir.layout import dbc_beside
    from ..rundir.samples import FILENAME as SAMPLES_FILE
    from ..rundir.samples import SampleLog
    from ..runs.ending import estimates_target, finish, log_kept, new_run_dir, run_truth
    from ..runtime.precheck import check_before_motion
    from ..runtime.service import (
        BusError,
        TelemetryUnavailable,
        check_can_config,
        run_over_can,
        stop_summary,
        timing_summary,
    )
    from .statusline import StatusLine

    extra = _run_overrides(args) + zenoh_overrides(args)
    if args.lockstep:
        extra.append(("--lockstep", "loop.clock=lockstep"))
    if args.no_telemetry:
        extra.append(("--no-telemetry", "zenoh.enabled=false"))
    cfg = _inject(args, config_of(args, extra))
    check_before_motion(cfg)  # before the bus is opened or anything is created
    check_can_config(cfg)
    lockstep = cfg.loop.clock == "lockstep"
    # A run that cannot start leaves nothing behind, not even the base directory it made.
    made_base = Path(cfg.run.out_dir) if args.out is None else args.out.parent
    made_base = None if made_base.exists() else made_base
    run_dir = new_run_dir(cfg, args.out)
    live = sys.stderr.isatty() and not lockstep
    started = time.perf_counter()
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        estimates = estimates_target(cfg, run_dir)
        with (
            SampleLog(run_dir / SAMPLES_FILE, cfg.run.log_chunk_rows, estimates) as log,
            contextlib.closing(StatusLine()) if live else contextlib.nullcontext() as status,
        ):
            outcome = run_over_can(cfg, log, lockstep, args.can_log, status)
    except (BusError, TelemetryUnavailable):
        _discard_run_dir(run_dir, made_base)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    wall = time.perf_counter() - started
    r = outcome.result
    result_outcome, stop_reason = log_kept(log, r.outcome, r.stop_reason, outcome.warnings)
    for warning in outcome.warnings:
        print(f"vfc-hil: warning: {warning}", file=sys.stderr)
    code = finish(
        cfg,
        run_dir,
        command="run",
        mode="lockstep" if lockstep else "realtime",
        outcome=result_outcome,
        stop_reason=stop_reason,
        extra={
            "stop_cycle": r.stop_cycle,
            "stop_t_s": r.stop_t,
            "stop": stop_summary(r.stop, outcome.true_peak_tip_speed_mps),
            "frames": dataclasses.asdict(r.frames),
            "wall_s": wall,
            "timing": timing_summary(r.timing),
            "realtime": outcome.realtime,  # the scheduler, affinity and gc the cycles ran with
            "simulator_busy_s": outcome.simulator_busy_s,  # the embedded arm's share of wall_s
            # The last state each drive reported, in its protocol's terms (word: CiA 402's
            # statusword); `answered_stop` false: it fell silent before the stop, and its state
            # now is unknown to the service.
            "drives": {
                str(node): {
                    "protocol": r.protocol,
                    "state": r.states.get(node),
                    "word": sw,
                    "answered_stop": node in r.heard_after_stop,
                }
                for node, sw in r.drive_words.items()
            },
            "warnings": outcome.warnings,
            "telemetry": outcome.telemetry,
            "remote_stop_reaction_s": outcome.stop_reaction_s,
            # `vfc-hil export --mcap` reads it for /can/frames.
            "can_log": None if args.can_log is None else _relative_to(args.can_log, run_dir),
            # The DBC written beside it (vfc_hil.rundir.dbc), which decodes it.
            "can_dbc": (
                None if args.can_log is None else _relative_to(dbc_beside(args.can_log), run_dir)
            ),
        },
        events=outcome.events,
        truth=run_truth(cfg, outcome.truth),
        figures=not args.no_figures,
    )
    for fault in outcome.disk_faults:  # the CAN log, cut short where the disk refused it
        print(f"vfc-hil: error: {fault}", file=sys.stderr)
        code = EXIT_FAULT if code == EXIT_OK else code
    if r.error is not None:  # a bug: the drives are stopped and the run recorded; now show it
        print("vfc-hil: internal error; the drives were stopped first. Traceback:", file=sys.stderr)
        traceback.print_exception(r.error, file=sys.stderr)
    return code


def _relative_to(path: Path, run_dir: Path) -> str:
    """`path` relative to the run directory when inside it (the two move together), else
    absolute."""
    path = path.resolve()
    try:
        return str(path.relative_to(run_dir.resolve()))
    except ValueError:
        return str(path)


def _raise_terminated(signum: int, frame: object) -> None:
    from ..runtime.signals import Terminated

    raise Terminated()


def _discard_run_dir(run_dir: Path, made_base: Path | None) -> None:
    """Undo a run directory that never ran: it holds only what create_run_dir and the log wrote;
    `made_base` is the directory above it that create_run_dir made, if it made one."""
    from ..rundir.layout import CONFIG_FILENAME, ESTIMATES_FILENAME
    from ..rundir.samples import FILENAME as SAMPLES_FILE

    for name in (CONFIG_FILENAME, SAMPLES_FILE, ESTIMATES_FILENAME):
        (run_dir / name).unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        run_dir.rmdir()
        if made_base is not None:
            made_base.rmdir()
