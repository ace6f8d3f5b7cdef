"""`vfc-hil view`: the page, live or a replay of a run directory, or with --foxglove the
Foxglove bridge."""

from __future__ import annotations

import argparse
import signal
import sys

from ..errors import UsageError
from ..exitcodes import EXIT_INTERRUPTED, EXIT_OK
from .config_options import config_of, subscriber_endpoints, zenoh_overrides
from .subscriber_commands import raise_interrupt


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
    extra = zenoh_overrides(args)
    if args.foxglove_port is not None:
        extra.append(("--foxglove-port", f"foxglove.port={args.foxglove_port}"))
    cfg = config_of(args, extra)
    listen, connect = subscriber_endpoints(args, cfg)
    session = open_session(listen, connect, cfg.zenoh.shared_memory)
    keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
    where = ", ".join(connect or listen)

    def ready(url: str) -> None:
        print(f"vfc-hil view: {url} (Foxglove, live {keys.base} via {where})", flush=True)

    previous = signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        return foxglove_live.serve(session, keys, cfg, stop=threading.Event(), ready=ready)
    except KeyboardInterrupt:  # serve has stopped its server and released the port
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
        close_quietly(session)


def cmd_view(args: argparse.Namespace) -> int:
    """`vfc-hil view`: bind first (a port in use opens no session), then subscribe or replay."""
    from ..loopback import is_loopback_host, is_unspecified_host
    from ..telemetry.session import Keys, close_quietly, open_session
    from ..view import scene as view_scene
    from ..view import server as view_server
    from ..view.feed import Hub, LiveFeed
    from ..view.replay import load_replay

    if args.foxglove or args.foxglove_port is not None:
        return _cmd_view_foxglove(args)
    extra = zenoh_overrides(args)
    if args.port is not None:
        extra.append(("--port", f"view.port={args.port}"))
    cfg = config_of(args, extra)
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
        listen, connect = subscriber_endpoints(args, cfg)
        keys = Keys(cfg.zenoh.key_prefix, cfg.arm.name)
        where = connect or listen
        scene = view_scene.live_scene(cfg, keys.base, where)
        hub = Hub(scene.stride, v.history_s, v.client_queue)
        app = view_server.ViewApp(view_scene.info(scene), hub=hub)
    try:
        server = view_server.make_server(host, v.port, app)
    except OSError as exc:
        what = f"--port {args.port}" if args.port is not None else f"view.port {v.port}"
        why = exc.strerror or str(exc)
        raise UsageError(f"cannot serve on {host} ({what}): {why}") from None
    session = None
    feed = None
    previous = signal.signal(signal.SIGTERM, raise_interrupt)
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
