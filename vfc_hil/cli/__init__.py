"""The `vfc-hil` command line: its parser, its entry point (main), the commands' handlers by
family (run, rundir, subscriber, view, configs and sweep _commands; config_options for what
several share), the arguments it shares with `firmware-sim` (args), the live status line, and
the telemetry subscribers' commands (monitor, record, stop).
"""
