"""The `vfc-hil` command line.

Exit codes (vfc_hil.exitcodes): 0 the run completed; 1 (record, stop) no service answered, or
record's MCAP file not written; 2 a usage or configuration error (one line on stderr, never a
traceback); 3 a safe stop on a fault; 70 a bug, its traceback printed after the drives were
stopped; 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import signal
import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..config import Config, Override, load_config
from ..errors import UsageError, VfcHilError
from ..exitcodes import EXIT_FAULT, EXIT_INTERRUPTED, EXIT_OK
from ..rundir.atomic import DiskFault
from .parser import MCAP_DEFAULT, parser

if TYPE_CHECKING:  # zenoh is imported only by the commands that use it
    import zenoh

    from ..telemetry.session import Keys


def _zenoh_overrides(args: argparse.Namespace) -> list[Override]:
    extra: list[Override] = []
    if args.zenoh_listen is not None:
        extra.append(("--zenoh-listen", f"zenoh.listen={json.dumps(args.zenoh_listen)}"))
    if args.zenoh_connect is not None:
        extra.append(("--zenoh-connect", f"zenoh.connect={json.dumps(args.zenoh_connect)}"))
    return extra


def _load(args: argparse.Namespace, extra: Sequence[Override] = ()) -> Config:
    return load_config(args.config, [*args.overrides, *extra])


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


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..runs.simulate import simulate_into

    return simulate_into(_load(args, _run_overrides(args)), args.out, figures=not args.no_figures)


def _cmd_run(args: argparse.Namespace) -> int:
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

    extra = _run_overrides(args) + _zenoh_overrides(args)
    if args.lockstep:
        extra.append(("--lockstep", "loop.clock=lockstep"))
    if args.no_telemetry:
        extra.append(("--no-telemetry", "zenoh.enabled=false"))
    cfg = _inject(args, _load(args, extra))
    check_before_motion(cfg)  # before the bus is opened or anything is created
    check_can_config(cfg, cfg.source)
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
                for node, sw in r.statuswords.items()
            },
            "warnings": outcome.warnings,
            "telemetry": outcome.telemetry,
            "remote_stop_reaction_s": outcome.stop_reaction_s,
            # `vfc-hil export --mcap` reads it for /can/frames.
            "can_log": None if args.can_log is None else _relative_to(args.can_log, run_dir),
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


def _cmd_report(args: argparse.Namespace) -> int:
    from ..rundir.layout import is_run_dir
    from ..runs.figures import FigureError, write_figures, write_overlay

    for run in args.runs:
        if not run.is_dir():
            raise UsageError(f"{run}: not a run directory")
    single = len(args.runs) == 1
    out = args.out
    if out is None:
        out = args.runs[0] if single else args.runs[0].parent / "comparison"
    elif out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    elif not single and is_run_dir(out):
        raise UsageError(f"--out {out}: a run directory; the overlay would replace its figures")
    try:
        paths = write_figures(args.runs[0], out) if single else write_overlay(args.runs, out)
    except (FigureError, DiskFault) as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"cannot write the figures into {out}: {exc.strerror or exc}") from None
    for path in paths:
        print(path)
    return EXIT_OK


def _cmd_subscriber(args: argparse.Namespace) -> int:
    """monitor, record and stop: a Zenoh session that connects to the service."""
    import threading

    from ..telemetry.session import Keys, close_quietly, open_session
    from . import telemetry as commands

    # The command line's values first: a mistake opens no session and creates nothing.
    if args.command == "record":
        problem = commands.check_duration(args.duration) or commands.check_out(
            args.out, args.format
        )
    elif args.command == "stop":
        problem = commands.check_wait(args.wait)
    else:
        problem = None
    if problem is not None:
        raise UsageError(problem)
    cfg = _load(args, _zenoh_overrides(args))
    z = cfg.zenoh
    listen, connect = _subscriber_endpoints(args, cfg)
    session = open_session(listen, connect, z.shared_memory)
    keys = Keys(z.key_prefix, cfg.arm.name)
    stop = threading.Event()
    # monitor and stop end on SIGTERM as on Ctrl-C, session closed (record has its own).
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        if args.command == "monitor":
            return commands.monitor(session, keys, stop, z.status_interval_s)
        if args.command == "record":
            return _record(session, keys, args)
        return commands.stop(session, keys, args.reason, args.wait)
    except KeyboardInterrupt:
        stop.set()
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
        close_quietly(session)


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _record(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    """`record` with SIGINT and SIGTERM ending the recording, not the process: the files are
    closed and recording.json written (outcome "interrupted"), exit 130. A second signal
    raises KeyboardInterrupt where the recorder is, should it be stuck."""
    from . import telemetry as commands

    stop = commands.Stop()

    def on_signal(signum: int, frame: object) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set("interrupted", signal.Signals(signum).name)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return commands.record(session, keys, args.out, args.duration, stop, fmt=args.format)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _subscriber_endpoints(args: argparse.Namespace, cfg: Config) -> tuple[list[str], list[str]]:
    """(listen, connect) of a subscriber: it connects to where the service listens, unless
    told otherwise."""
    z = cfg.zenoh
    connect = list(z.connect) if args.zenoh_connect is not None or not z.listen else list(z.listen)
    listen = list(z.listen) if args.zenoh_listen is not None else []
    return listen, connect


def _cmd_view_foxglove(args: argparse.Namespace) -> int:
    """`vfc-hil view --foxglove`: the Foxglove bridge (vfc_hil.view.foxglove), a subscriber."""
    import threading

    from ..telemetry.session import Keys, close_quietly, open_session
    from ..view import foxglove as foxglove_live

    if not args.foxglove:
        raise UsageError("--foxglove-port: only with --foxglove")
    if args.run_dir is not None:
        raise UsageError(
            "--foxglove serves a running service; open a finished run in Foxglove as the file "
            f"`vfc-hil export {args.run_dir} --mcap` writes"
        )
    for flag, given in (("--port", args.port), ("--host", args.host), ("--open", args.open)):
        if given not in (None, False):
            raise UsageError(f"{flag}: for the page, not with --foxglove")
    problem = foxglove_live.missing()  # before any session: one line
    if problem is not None:
        raise UsageError(problem)
    extra = _zenoh_overrides(args)
    if args.foxglove_port is not None:
        extra.append(("--foxglove-port", f"foxglove.port={args.foxglove_port}"))
    cfg = _load(args, extra)
    listen, connect = _subscriber_endpoints(args, cfg)
    session = open_session(listen, connect, cfg.zenoh.shared_memory)
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    where = ", ".join(connect or listen)

    def ready(url: str) -> None:
        print(f"vfc-hil view: {url} (Foxglove, live {keys.base} via {where})", flush=True)

    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        return foxglove_live.serve(session, keys, cfg, stop=threading.Event(), ready=ready)
    except KeyboardInterrupt:  # serve has stopped its server and released the port
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
        close_quietly(session)


def _cmd_view(args: argparse.Namespace) -> int:
    """`vfc-hil view`: bind first (a port in use opens no session), then subscribe or replay."""
    from ..loopback import is_loopback_host, is_unspecified_host
    from ..telemetry.session import Keys, close_quietly, open_session
    from ..view import scene as view_scene
    from ..view import server as view_server
    from ..view.feed import Hub, LiveFeed, display_stride
    from ..view.replay import load_replay

    if args.foxglove or args.foxglove_port is not None:
        return _cmd_view_foxglove(args)
    extra = _zenoh_overrides(args)
    if args.port is not None:
        extra.append(("--port", f"view.port={args.port}"))
    cfg = _load(args, extra)
    v = cfg.view
    host = v.host if args.host is None else args.host
    if args.host is not None and (not args.host or is_unspecified_host(args.host)):
        raise UsageError(
            f"--host {args.host!r}: give the address others reach this machine by (the page "
            "answers only requests naming it: 0.0.0.0 or :: would answer them 403)"
        )
    replay = None
    if args.run_dir is not None:
        replay = load_replay(args.run_dir, cfg)
        app = view_server.ViewApp(view_scene.info(replay.scene), replay=replay.messages)
    else:
        hub = Hub(display_stride(cfg.loop.period_s, v.display_rate_hz), v.history_s,
                  v.client_queue)  # fmt: skip
        listen, connect = _subscriber_endpoints(args, cfg)
        keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
        where = connect or listen
        app = view_server.ViewApp(view_scene.info(view_scene.live_scene(cfg, keys.base, where)),
                                  hub=hub)  # fmt: skip
    try:
        server = view_server.make_server(host, v.port, app)
    except OSError as exc:
        what = f"--port {args.port}" if args.port is not None else f"view.port {v.port}"
        why = exc.strerror or str(exc)
        raise UsageError(f"cannot serve on {host} ({what}): {why}") from None
    session = None
    feed = None
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        if replay is None:
            session = open_session(listen, connect, cfg.zenoh.shared_memory)
            app.stop = view_server.zenoh_stop(session, keys)
            feed = LiveFeed(session, keys, hub, v.push_interval_s, on_reject=_warn)
            feed.start()
            what = f"live {keys.base} via {', '.join(where)}"
        else:
            what = f"replay {args.run_dir}"
        if not is_loopback_host(host):
            print(f"vfc-hil: warning: serving on {host}: anyone who reaches it can stop the arm",
                  file=sys.stderr)  # fmt: skip
        print(f"vfc-hil view: {server.url} ({what})", flush=True)
        if args.open:
            import webbrowser

            webbrowser.open(server.url)
        server.serve_forever(poll_interval=view_server.SERVE_POLL_S)
        return EXIT_OK  # not reached: serve_forever returns only after shutdown()
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
        server.close()
        if feed is not None:
            feed.close()
        if session is not None:
            close_quietly(session)


def _warn(message: str) -> None:
    print(f"vfc-hil: warning: {message}", file=sys.stderr)


def _cmd_export(args: argparse.Namespace) -> int:
    from ..rundir.mcap import export_mcap

    out = None if args.mcap is MCAP_DEFAULT else args.mcap
    path = export_mcap(args.run_dir, out, force=args.force)
    print(path)
    return EXIT_OK


def _cmd_configs(args: argparse.Namespace) -> int:
    import shlex

    from ..config import shipped

    action = args.action or "list"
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


def _duration_set(args: argparse.Namespace) -> list[str]:
    """`sweep --duration S` as the --set every case takes (simulate's --duration, for all)."""
    if args.duration is None:
        return []
    if not (math.isfinite(args.duration) and args.duration > 0):  # named as the user gave it
        raise UsageError(f"--duration: run.duration_s: must be > 0, got {args.duration:g}")
    return [f"run.duration_s={args.duration!r}"]


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..runs.sweep.dask import check_scheduler
    from ..runs.sweep.planning import plan as plan_sweep
    from ..runs.sweep.run import run_sweep

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: at least 1")
    if args.scheduler is not None and args.workers is not None:
        raise UsageError("--workers: for the local worker processes, not with --scheduler")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    plan = plan_sweep(
        config=args.config,
        grid_items=args.grid,
        suite_name=args.suite,
        sets=[*args.overrides, *_duration_set(args)],
        out=args.out,
        figures=not args.no_figures,
    )
    whole = run_sweep(
        plan, workers=args.workers, scheduler=args.scheduler, stdout=sys.stdout,
        stderr=sys.stderr,
    )  # fmt: skip
    if not whole:
        print(f"vfc-hil: interrupted; the cases that finished are kept in {plan.out}",
              file=sys.stderr)  # fmt: skip
    return EXIT_OK if whole else EXIT_INTERRUPTED


COMMANDS = {
    "simulate": _cmd_simulate,
    "run": _cmd_run,
    "report": _cmd_report,
    "monitor": _cmd_subscriber,
    "record": _cmd_subscriber,
    "stop": _cmd_subscriber,
    "configs": _cmd_configs,
    "export": _cmd_export,
    "view": _cmd_view,
    "sweep": _cmd_sweep,
}


def main(argv: Sequence[str] | None = None) -> int:
    args, unknown = parser().parse_known_args(argv)
    if unknown:  # said by the command's parser, with the command's usage, not the top level's
        args.command_parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        return COMMANDS[args.command](args)
    except VfcHilError as exc:  # a usage or configuration error, exit 2; a disk's fault, 3
        print(f"vfc-hil: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("vfc-hil: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # stdout closed early (`| head`): the run's files are complete
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
