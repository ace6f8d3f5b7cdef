"""`vfc-hil`'s parser: every command's options, help and exit codes, worded in one place; the
commands themselves are the *_commands modules', dispatched by vfc_hil.cli.main."""

from __future__ import annotations

import argparse
import functools
from pathlib import Path
from typing import Any

from .. import __version__
from ..config import CONTROLLER_KINDS
from ..rundir.layout import FORMAT_CSV, RECORD_FORMATS
from .args import add_config_arguments, add_inject_argument
from .parser_base import Parser

EXIT_CODES_HELP = (
    "Exit codes: 0 completed, 2 usage or configuration error, 3 safe stop on a fault (drives, "
    "bus, disk, remote stop), 70 a bug (traceback printed after the safe stop), 130 interrupted."
)
CONFIGS_EXIT_CODES_HELP = (
    "Exit codes: 0 done, 2 usage error (no shipped config of that name, a file in the way "
    "without --force, a destination that cannot be written)."
)
SUBSCRIBER_EXIT_CODES_HELP = {
    "monitor": "Exit codes: 0 ended by Ctrl-C, whether or not a service was heard, 2 usage or "
    "configuration error.",
    "record": "Exit codes: 0 recorded, 1 no telemetry arrived or, with --format mcap, run.mcap "
    "not written (the run directory kept), 2 usage or configuration error, 130 interrupted (what "
    "arrived is kept).",
    "stop": "Exit codes: 0 delivered to a service, 1 no service listened within --wait, 2 usage "
    "or configuration error.",
}
VIEW_EXIT_CODES_HELP = (
    "Exit codes: 2 usage or configuration error (a port in use, a host that is not loopback "
    "without --host, a RUN_DIR that is not a run directory), 130 ended by Ctrl-C or SIGTERM "
    "(the page serves until then)."
)


MCAP_DEFAULT = Path()  # `export --mcap` without OUT: RUN_DIR/run.mcap
DBC_DEFAULT = Path()  # `export --dbc` without OUT: beside the run's CAN log (told by identity)


def _add_config_args(p: argparse.ArgumentParser) -> None:
    add_config_arguments(
        p,
        default="the defaults alone, which are the paper's experiment",
        set_example="--set controller.kind=two_loop --set plant.initial_q_deg=[40,95]",
    )


def _add_zenoh_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--zenoh-listen",
        metavar="ENDPOINT",
        action="append",
        help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7448 (repeatable; replaces "
        "zenoh.listen)",
    )
    p.add_argument(
        "--zenoh-connect",
        metavar="ENDPOINT",
        action="append",
        help="Zenoh endpoint to connect to (repeatable; replaces zenoh.connect)",
    )


def parser() -> Parser:
    p = Parser(
        prog="vfc-hil",
        description="Velocity field control of robot arms (Moreno & Kelly 2002): simulation, "
        "hardware-in-the-loop runs over CAN, figures.",
        epilog=EXIT_CODES_HELP,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_parser = functools.partial(sub.add_parser, epilog=EXIT_CODES_HELP)

    sim = add_parser(
        "simulate",
        help="controller and simulated arm in one deterministic loop, no bus",
        description="Run the controller against the simulated arm in one deterministic closed "
        "loop (no CAN, no clock) and write a run directory: samples.csv, summary.json, "
        "config.yaml and the figures.",
    )
    _add_config_args(sim)
    sim.add_argument(
        "--controller", choices=CONTROLLER_KINDS, help="override controller.kind from the config"
    )
    sim.add_argument(
        "--duration", type=float, metavar="S", help="override run.duration_s (seconds)"
    )
    sim.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="run directory to write (default: a new one under run.out_dir)",
    )
    sim.add_argument("--no-figures", action="store_true", help="skip the PNG figures")

    run = add_parser(
        "run",
        help="the service: drive the arm's drives over CAN (CiA 402, ODrive, MIT)",
        description="Drive the arm's two drives over python-can in the protocol of "
        "drives.protocol: CANopen CiA 402 in cyclic synchronous torque mode (start-up over "
        "SDO/NMT, the SYNC/TPDO/RPDO loop), ODrive CANSimple or MIT mini-cheetah; the safe stop "
        "on every way out. With simulator.embedded the simulated arm runs in this process on an "
        "in-process bus. Writes the same run directory as simulate, with timing figures in "
        "summary.json.",
    )
    _add_config_args(run)
    run.add_argument(
        "--controller", choices=CONTROLLER_KINDS, help="override controller.kind from the config"
    )
    run.add_argument(
        "--duration", type=float, metavar="S", help="override run.duration_s (seconds)"
    )
    run.add_argument(
        "--lockstep",
        action="store_true",
        help="lockstep clock: the next SYNC as soon as a cycle is done, the simulated arm "
        "advancing exactly one period per SYNC (deterministic, faster than real time)",
    )
    run.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="run directory to write (default: a new one under run.out_dir)",
    )
    run.add_argument(
        "--can-log",
        type=Path,
        metavar="FILE",
        help="record every CAN frame; the suffix picks the format: .log (candump -L), .asc, "
        ".blf, .trc, .csv",
    )
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument(
        "--no-telemetry", action="store_true", help="publish nothing over Zenoh (zenoh.enabled)"
    )
    firmware_sim_note = " (a firmware-sim process takes --inject itself)"
    add_inject_argument(run, into="the embedded simulated arm", note=firmware_sim_note)
    _add_zenoh_args(run)

    for name, help_, desc in (
        ("monitor", "watch a running arm live", "A live view of a running service over Zenoh: "
         "state, e_C, speed, torques, SYNC lateness, and drops A+B: A samples the service's "
         "publisher dropped, B missing here. Ctrl-C ends it."),
        ("record", "record a running arm's telemetry into a run directory",
         "Write the telemetry of a running service as a run directory (samples.csv, "
         "recording.json) that `vfc-hil report` plots."),
        ("stop", "ask a running service for its safe stop",
         "Put on vfc/<arm>/cmd/stop: the service quick-stops and disables its drives within two "
         "periods and reports the reason 'remote stop'."),
    ):  # fmt: skip
        sp = sub.add_parser(
            name, help=help_, description=desc, epilog=SUBSCRIBER_EXIT_CODES_HELP[name]
        )
        # A subscriber reads only the arm's name and the zenoh section of the configuration.
        add_config_arguments(
            sp,
            default="the defaults alone: the arm cicese, tcp/127.0.0.1:7448",
            set_example="--set arm.name=bench --set zenoh.key_prefix=lab",
        )
        _add_zenoh_args(sp)
        if name == "record":
            sp.add_argument(
                "--out", type=Path, metavar="DIR", required=True,
                help="run directory: a new one, or one whose recording received nothing",
            )  # fmt: skip
            sp.add_argument(
                "--duration", type=float, metavar="S",
                help="stop after S seconds (> 0; default: until the service ends, or Ctrl-C or "
                "SIGTERM, which end the recording cleanly)",
            )  # fmt: skip
            sp.add_argument(
                "--format", choices=RECORD_FORMATS, default=FORMAT_CSV,
                help="csv: the run directory (default); mcap: also, at the end, DIR/run.mcap "
                "from it, as `vfc-hil export DIR --mcap` writes it",
            )  # fmt: skip
        if name == "stop":
            sp.add_argument("--reason", default="vfc-hil stop", help="recorded with the stop")
            sp.add_argument(
                "--wait", type=float, default=5.0, metavar="S",
                help="how long to wait for a running service, > 0 (default 5 s)",
            )  # fmt: skip

    _add_view_parser(sub)
    rep = sub.add_parser(
        "report",
        epilog="Exit codes: 0 figures written, 2 usage error (not a run directory, an --out that "
        "cannot be written), 130 interrupted.",
        help="plot one run, or overlay several on shared axes",
        description="Write the figures of a run directory into it (contour error, tip path, "
        "velocity field, tip speed, joint torques; the friction compensation's estimates when "
        "the run has estimates.csv). With several run directories, overlay them "
        "on shared axes in --out (all but the velocity field). A record directory without "
        "config.yaml gets them without what needs the configuration (contour, workspace, "
        "limits).",
    )
    rep.add_argument(
        "runs",
        nargs="+",
        type=Path,
        metavar="RUN_DIR",
        help="a run directory of `run`, `simulate` or `record` (samples.csv, summary.json)",
    )
    rep.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="where the figures go (default: into the run directory for one run; for several, "
        "'comparison' beside the first run)",
    )
    exp = sub.add_parser(
        "export",
        epilog="Exit codes: 0 written, 2 usage error (not a run directory, an OUT that exists "
        "without --force or cannot be written, a DIR that is not empty (without --force: a bag "
        "written before) or cannot be written: nothing written), 130 interrupted.",
        help="write a run directory as one MCAP file or a rosbag2 directory (Foxglove, "
        "Lichtblick, PlotJuggler, ROS 2, rosbags), or its CAN log's DBC",
        description="Write a run directory of `run`, `simulate` or `record` as one MCAP file, "
        "or as a rosbag2 directory (metadata.yaml and that file) for `ros2 bag info|play DIR`, "
        "both by ROS 2's convention (profile ros2; every channel a ROS 2 message, ros2msg "
        "definitions, CDR; docs/ros2.md). Channels: /joint_states (sensor_msgs/msg/JointState), "
        "/vfc/sample (vfc_hil_msgs/msg/Sample: every samples.csv column), /vfc/events "
        "(vfc_hil_msgs/msg/Event: events.jsonl, or a recording's events), /can/frames "
        "(vfc_hil_msgs/msg/CanFrame: every frame of the run's --can-log, decoded in its drive "
        "protocol; only with a CAN log), /vfc/summary (vfc_hil_msgs/msg/Summary: the outcome) "
        "and /diagnostics (the drives' final states, diagnostic_msgs/msg/DiagnosticArray). "
        "Attached: config.yaml, summary.json or recording.json, events.jsonl, the CAN log. Times "
        "are the samples' SYNC times from the run's start (t = 0 at the Unix epoch); a CAN "
        "frame's, its time on that clock, the first cycle's start at cycle 0's. With --dbc "
        "instead: the CAN database (DBC) of the run's drive protocol on its configuration's bus "
        "(node ids, PDO mapping, ranges), which decodes its CAN log in SavvyCAN, PlotJuggler or "
        "cantools (docs/can-logs.md).",
    )
    exp.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="the run directory")
    what = exp.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--mcap",
        type=Path,
        nargs="?",
        const=MCAP_DEFAULT,
        metavar="OUT",
        help="the MCAP file to write (default RUN_DIR/run.mcap)",
    )
    what.add_argument(
        "--rosbag2",
        type=Path,
        metavar="DIR",
        help="the rosbag2 directory to write, new or empty: DIR/metadata.yaml and "
        "DIR/<DIR's name>_0.mcap",
    )
    what.add_argument(
        "--dbc",
        type=Path,
        nargs="?",
        const=DBC_DEFAULT,
        metavar="OUT",
        help="the DBC file to write, from the run's config.yaml (default: beside the run's CAN "
        "log, its name with .dbc, as `run --can-log` writes it; without one RUN_DIR/can.dbc)",
    )
    exp.add_argument(
        "--force", action="store_true",
        help="overwrite OUT, or replace the bag DIR, if it exists",
    )  # fmt: skip
    _add_configs_parser(sub)
    _add_sweep_parser(sub)
    _add_completion_parser(sub)
    _know_their_parsers(sub)
    return p


SHELLS = ("bash",)  # those vfc_hil.cli.completion writes a script for


def _add_completion_parser(sub: Any) -> None:
    """`vfc-hil completion bash`: the shell completion script (vfc_hil.cli.completion)."""
    comp = sub.add_parser(
        "completion",
        help="print the shell completion script (bash)",
        description="Print the completion script for SHELL: the commands, their options, the "
        "shipped configurations and the keys of --set of this installation. Load it with "
        '`eval "$(vfc-hil completion bash)"` in ~/.bashrc, or save it as '
        "~/.local/share/bash-completion/completions/vfc-hil (print it again after an "
        "upgrade). See docs/cli.md.",
        epilog="Exit codes: 0 printed, 2 usage error.",
    )
    comp.add_argument("shell", choices=SHELLS, metavar="SHELL", help="bash")


def _know_their_parsers(sub: Any) -> None:
    """Each command's namespace names its parser (`command_parser`), the innermost one's for a
    command of actions (`configs show`), so that its errors come with its own usage."""
    for parser in sub.choices.values():
        parser.set_defaults(command_parser=parser)


SWEEP_EXIT_CODES_HELP = (
    "Exit codes: 0 every case has its row in sweep.csv, whatever its outcome; 2 usage or "
    "configuration error (a bad key in any case: nothing run); 130 interrupted (the cases "
    "finished kept, sweep.csv written with the rest as interrupted or not run)."
)


def _add_sweep_parser(sub: Any) -> None:
    """`vfc-hil sweep`: simulate over a grid or a suite of cases (vfc_hil.runs.sweep)."""
    sw = sub.add_parser(
        "sweep",
        help="simulate over a grid of overrides or a suite of cases, in parallel",
        description="Run `simulate` for every combination of the --grid values (the cartesian "
        "product), or for every case of a --suite file crossed with any --grid, in parallel "
        "worker processes (or on a Dask cluster with --scheduler). Each case is the run "
        "directory OUT/<case>, which `vfc-hil simulate -c OUT/<case>/config.yaml` repeats; OUT "
        "gets sweep.csv (a row per case: its outcome and figures of merit, also printed, then "
        "the worst case with its keys and the median, per grid point across a suite), "
        "sweep.json (the sweep's description) and sweep.png (peak and rms |e_C| per case). "
        "Every case's configuration is checked before any runs. See docs/sweep.md.",
        epilog=SWEEP_EXIT_CODES_HELP,
    )
    _add_config_args(sw)
    sw.add_argument(
        "--grid",
        metavar="KEY=V1,V2",
        action="append",
        default=[],
        help="a key and its values, YAML as --set reads them (lists: "
        "plant.encoder_counts_per_rev=[64000,40960],[1024000,655360]); repeatable, crossed",
    )
    sw.add_argument(
        "--suite",
        metavar="FILE|NAME",
        help="a suite of cases (vfc-hil/suite/1: base, cases of name and set), a file or a "
        "shipped one by name (robustness); --config, if given, replaces the suite's base",
    )
    sw.add_argument(
        "--duration", type=float, metavar="S",
        help="override run.duration_s of every case (seconds; a grid or suite value of it wins)",
    )  # fmt: skip
    sw.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="where the case directories and the sweep's files go: a new or empty directory, or "
        "an earlier sweep's, which it replaces (default: a new one under run.out_dir)",
    )
    sw.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="worker processes, at most one per case (default: the number of CPUs)",
    )
    sw.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run the cases on this Dask distributed scheduler instead (pip install "
        "'vfc-hil[sweep-dask]'); OUT must be a directory its workers write too",
    )
    sw.add_argument("--no-figures", action="store_true", help="no figures in the case directories")


def _add_view_parser(sub: Any) -> None:
    """`vfc-hil view [RUN_DIR]`: the web page of a running arm, or of a finished run."""
    view = sub.add_parser(
        "view",
        help="a live web page of a running arm, or a replay of a run directory",
        description="Serve a web page on 127.0.0.1 (view.port): the tip's path over the "
        "contour and the field, e_C, speed, torques, SYNC lateness, the drives' states, events "
        "and drops, updating live from the service's Zenoh telemetry (one more subscriber, as "
        "`monitor`: the run and its run directory are the same with the page open or not), with a "
        "button that sends the remote stop as `vfc-hil stop` does. With RUN_DIR: the same page "
        "replays that run directory (of run, simulate or record). Prints the URL, then serves "
        "until Ctrl-C or SIGTERM. See docs/view.md.",
        epilog=VIEW_EXIT_CODES_HELP,
    )
    view.add_argument(
        "run_dir",
        nargs="?",
        type=Path,
        metavar="RUN_DIR",
        help="replay this run directory instead of watching a running service; its own "
        "config.yaml says the contour and the limits (--config gives only the view section)",
    )
    add_config_arguments(
        view,
        default="the defaults alone: the arm cicese, tcp/127.0.0.1:7448, port 8047",
        set_example="--set arm.name=bench --set view.display_rate_hz=100",
    )
    _add_zenoh_args(view)
    view.add_argument(
        "--port",
        type=int,
        metavar="N",
        help="the port to serve on (replaces view.port; 0: any free port, printed)",
    )
    view.add_argument(
        "--host",
        metavar="ADDRESS",
        help="the address to serve on (default view.host, 127.0.0.1). Another than loopback "
        "lets other machines see the page and press its stop button: the page has no login",
    )
    view.add_argument("--open", action="store_true", help="open the page in the web browser")
    view.add_argument(
        "--foxglove",
        action="store_true",
        help="instead of the page, serve the live telemetry to Foxglove or Lichtblick over the "
        "Foxglove WebSocket protocol on 127.0.0.1 (pip install 'vfc-hil[foxglove]'; "
        "docs/foxglove.md). A finished run opens there as `vfc-hil export RUN_DIR --mcap`",
    )
    view.add_argument(
        "--foxglove-port",
        type=int,
        metavar="N",
        help="its port (replaces foxglove.port, default 8765; 0: any free one, printed)",
    )


def _add_configs_parser(sub: Any) -> None:
    """`vfc-hil configs list|show|copy|schema`: the shipped configurations, a user's starting
    point, and the schema that an editor checks a file by."""
    from ..config import shipped

    names = shipped.names_text()
    add_parser = functools.partial(sub.add_parser, epilog=CONFIGS_EXIT_CODES_HELP)
    cfgs = add_parser(
        "configs",
        help="list, show or copy the configurations shipped with vfc-hil; their JSON Schema",
        description=f"The configurations shipped with vfc-hil ({names}). --config of every "
        "command (and of firmware-sim) takes a file, or, where no file of that name exists, "
        "a shipped one by name: `vfc-hil run --config arm`. To change one, copy it, edit the "
        "copy and run with it: `vfc-hil configs copy arm my-arm.yaml`, then `vfc-hil run "
        "--config my-arm.yaml`. Without an action: list.",
    )
    actions = cfgs.add_subparsers(dest="action", metavar="ACTION")
    add_action = functools.partial(actions.add_parser, epilog=CONFIGS_EXIT_CODES_HELP)
    add_action(
        "list",
        help="the shipped names, each with its one-line description",
        description="The shipped configurations: each name with the first line of its comment.",
    )
    show = add_action(
        "show",
        help="print a shipped configuration",
        description="Print a shipped configuration as it is (comments included).",
    )
    show.add_argument("name", metavar="NAME", help=f"a shipped name ({names}; .yaml optional)")
    copy = add_action(
        "copy",
        help="copy a shipped configuration to a file, to edit",
        description="Copy a shipped configuration to DEST, byte for byte, to start from. An "
        "existing file is left alone unless --force.",
    )
    copy.add_argument("name", metavar="NAME", help=f"a shipped name ({names}; .yaml optional)")
    copy.add_argument(
        "dest",
        metavar="DEST",
        nargs="?",
        type=Path,
        help="the file to write, or a directory to write NAME.yaml into (default: ./NAME.yaml)",
    )
    copy.add_argument("--force", action="store_true", help="overwrite DEST if it exists")
    schema = add_action(
        "schema",
        help="print the JSON Schema of a configuration file, for an editor's completion",
        description="The JSON Schema (draft 2020-12) of a configuration file: its sections and "
        "keys, their types, choices and bounds, defaults and descriptions, generated from the "
        "configuration's own types (each installed protocol's section too). An editor with the "
        "YAML language server (VS Code's YAML extension) completes and checks a file whose "
        "first line names it: `# yaml-language-server: $schema=config.schema.json`, as the "
        "shipped configurations' do (docs/configuration.md).",
    )
    schema.add_argument(
        "--out",
        metavar="FILE",
        type=Path,
        help="write it to FILE (replaced whole, or left as it was) instead of printing it",
    )
    _know_their_parsers(actions)
