#!/usr/bin/env python3
"""Benchmark: the real-time loop against the embedded simulated arm, and the lockstep speed.

For each rate it runs `vfc-hil run` in real time (a child process), first with the fixed spin
before each deadline (`loop.spin_adaptive=false`: `loop.spin_s` every cycle), then with the
adaptive one (the default) with telemetry over Zenoh off and on (the difference in compute time
is the publisher's cost per cycle in the loop), and prints the SYNC lateness p50/p99/max, the
deadline misses, the CPU of the cyclic phase a cycle (the process's, every thread; of it the
spin, the embedded arm's, which answers inside the loop's sends, the loop's own work, and the
other threads: telemetry, watchdogs), the spin the adaptive one settled on, the samples the
publisher dropped, then a lockstep run's speed in simulated seconds per wall-clock second. A
rate beyond what 1 Mbit/s classic CAN carries for the protocol's frames (counted from the CAN
logs of two short lockstep runs) is not run, and one at its limit is said: two drives saturate
the bus at about 2 kHz (docs/performance.md).

Beside each rate, the machine's floor: a bare loop of the same period that only waits for its
deadlines (the loop's own `wait_until`, same spin, same priority, its own process) for as long,
and counts the wake-ups later than the feedback deadline (a cycle the service could not have
made). Misses of the service above the floor's are the service's; the floor's are the
machine's (other processes, the hypervisor's steal time).

Targets on a 2-core machine: at 400 Hz no deadline miss and p99 lateness under 100 us; at 1 kHz
under 0.1 % misses; lockstep at least 10 times faster than real time.

The loop runs at SCHED_FIFO priority 50 by default, as a real-time loop is deployed (root or
CAP_SYS_NICE; a refusal is printed, and the runs go on without it); `--priority 0` leaves the
scheduler alone.

    python tools/bench_loop.py [--config configs/arm.yaml ...] [--duration 20] [--priority 50]
    python tools/bench_loop.py --profile [--config configs/arm.yaml] [--duration 10]

`--profile` runs one lockstep run of the first configuration under cProfile instead (no waits:
the cycles' work alone, telemetry off, no controlled stop) and prints where the service's own
time goes a cycle, function by function (its own time, the embedded arm's and the plant's left
out), profiler overhead included: where to look, not the figure itself.

Each configuration is one drive protocol (default: CiA 402, ODrive CANSimple, MIT mini-cheetah).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

RATES_HZ = (400, 1000, 2000)
P99_TARGET_US_400 = 100.0
MISS_TARGET_1K = 0.001
LOCKSTEP_TARGET = 10.0
MAX_SUBSTEP_S = 0.0025 / 4  # RK4 sub-step of configs/arm.yaml
MISSES_TOLERATED = 10_000  # the benchmark counts missed cycles; it does not stop on them
GAP_TOLERATED_S = 1.0  # nor on a stall of the VM longer than loop.max_gap_s
# The drives' own watchdogs (ODrive's, an MIT actuator's CAN timeout) must outlast that gap.
PATIENT_DRIVES = ("odrive.watchdog_timeout_s=2", "mit.can_timeout_s=2")
STEAL_FIELD = 7  # /proc/stat cpu line: user nice system idle iowait irq softirq steal
WARNED: set[str] = set()  # warnings of the runs, each printed once
DEFAULT_PRIORITY = 50  # SCHED_FIFO: the kernel's threaded interrupt handlers' level, below 99
BITRATE = 1_000_000  # classic CAN's highest
# A classic frame with an 11-bit id: 44 bits and 8 a data byte, 3 of interframe space, and at
# most one stuff bit for every 4 of the 34 + 8 n that are stuffed (the worst case).
FRAME_BITS, BYTE_BITS, IFS_BITS, STUFFED_BITS, STUFF_RUN = 44, 8, 3, 34, 4
BUS_SHORT_S, BUS_LONG_S = 0.1, 0.3  # two lockstep runs: the difference is the cycles' frames
SPIN_S = 0.0003  # the loop's loop.spin_s default: the floor waits as the loop does
FEEDBACK_FRACTION = 0.85  # the feedback deadline, a fraction of the period at 1 kHz
# Where the default loop.sync_send_tolerance_s (0.5 ms) is not shorter than that deadline (2 kHz):
# this fraction of the period, as configs/arm-2khz.yaml has it.
SYNC_TOLERANCE_FRACTION = 0.4
SYNC_TOLERANCE_S = 0.0005  # the default
# One per drive protocol: CiA 402, ODrive CANSimple, MIT mini-cheetah.
CONFIGS = (Path("configs/arm.yaml"), Path("configs/arm-odrive.yaml"), Path("configs/arm-mit.yaml"))


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def cpu_ticks() -> list[int]:
    """The machine's CPU time by kind (/proc/stat), for the steal time over a run; [] elsewhere."""
    try:
        with open("/proc/stat") as f:
            return [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return []


def steal_percent(before: list[int], after: list[int]) -> str:
    """The share of time the hypervisor gave the VM's CPUs to others: the noise of a VM."""
    if len(before) <= STEAL_FIELD or len(after) <= STEAL_FIELD:
        return "n/a"
    delta = [b - a for a, b in zip(before, after, strict=True)]
    return f"{100 * delta[STEAL_FIELD] / max(1, sum(delta)):.1f} %"


def floor(period_s: float, duration_s: float, spin_s: float, bound_s: float, priority: int) -> None:
    """The bare loop (child process): prints its lateness and misses as one JSON line."""
    from vfc_hil.runtime.histogram import DurationHistogram
    from vfc_hil.runtime.loop import wait_until

    refused = None
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (PermissionError, OSError) as exc:
            refused = str(exc)
    clock = time.perf_counter
    lateness = DurationHistogram()
    misses = 0
    start = clock() + period_s
    for k in range(round(duration_s / period_s)):
        deadline = start + k * period_s
        wait_until(clock, deadline, spin_s)
        late = clock() - deadline
        lateness.add(late)
        misses += late > bound_s
    us = 1e6
    print(json.dumps({
        "p50": (lateness.quantile(0.5) or 0.0) * us, "p99": (lateness.quantile(0.99) or 0.0) * us,
        "max": (lateness.max or 0.0) * us, "misses": misses, "cycles": lateness.count,
        "refused": refused,
    }))  # fmt: skip


def run_floor(period_s: float, duration_s: float, bound_s: float, priority: int) -> dict[str, Any]:
    argv = [sys.executable, __file__, "--floor", str(period_s), str(duration_s), str(SPIN_S),
            str(bound_s), str(priority)]  # fmt: skip
    proc = subprocess.run(argv, capture_output=True, text=True, check=False, timeout=600)
    if proc.returncode != 0:
        sys.exit(f"bench_loop: the floor loop failed ({proc.returncode}): {proc.stderr.strip()}")
    result: dict[str, Any] = json.loads(proc.stdout)
    return result


def run(
    config: Path, out: Path, sets: list[str], lockstep: bool, telemetry: bool = False
) -> tuple[dict[str, Any], float, float]:
    """One `vfc-hil run`; returns its summary, wall time and CPU time (user + system); the
    summary's `_steal` is the machine's steal time over the run."""
    zenoh = (["--zenoh-listen", f"tcp/127.0.0.1:{free_port()}"] if telemetry
             else ["--no-telemetry"])  # fmt: skip
    argv = [sys.executable, "-m", "vfc_hil", "run", "-c", str(config), "--out", str(out),
            "--no-figures", "--set", f"bus.channel=bench-{uuid.uuid4().hex[:8]}",
            *zenoh]  # fmt: skip
    for s in sets:
        argv += ["--set", s]
    if lockstep:
        argv.append("--lockstep")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    ticks = cpu_ticks()
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, check=False, timeout=600)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0 and not (out / "summary.json").is_file():
        sys.exit(f"bench_loop: vfc-hil run failed ({proc.returncode}): {proc.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    if proc.returncode != 0:  # it stopped (starved at a rate too high, say): said, and counted
        print(f"  stopped: {summary.get('stop_reason')}")
    summary["_steal"] = steal_percent(ticks, cpu_ticks())
    for warning in summary.get("warnings", []):
        if warning not in WARNED:
            WARNED.add(warning)
            print(f"  warning: {warning}")
    return summary, wall, cpu


def frame_bits(dlc: int, stuffing: bool = False) -> int:
    """A classic frame's bit times on the wire, interframe space in; with `stuffing`, the
    worst case of its stuff bits too."""
    stuffed = (STUFFED_BITS + BYTE_BITS * dlc - 1) // STUFF_RUN if stuffing else 0
    return FRAME_BITS + BYTE_BITS * dlc + IFS_BITS + stuffed


def bus_bits(config: Path, tmp: Path) -> tuple[float, float, float]:
    """(frames, bit times without stuffing, with the worst case of it) a cycle on the bus,
    both directions, from the CAN logs of two short lockstep runs (their difference: the
    start-up's frames cancel)."""
    got = []
    for duration in (BUS_SHORT_S, BUS_LONG_S):
        out, log = tmp / f"{config.stem}-bus-{duration}", tmp / f"{config.stem}-{duration}.csv"
        argv = [sys.executable, "-m", "vfc_hil", "run", "-c", str(config), "--out", str(out),
                "--no-figures", "--no-telemetry", "--lockstep", "--duration", str(duration),
                "--can-log", str(log), "--set", "stop.controlled=false",
                "--set", f"bus.channel=bench-{uuid.uuid4().hex[:8]}"]  # fmt: skip
        proc = subprocess.run(argv, capture_output=True, text=True, check=False, timeout=600)
        if proc.returncode != 0:
            sys.exit(f"bench_loop: the bus run failed ({proc.returncode}): {proc.stderr.strip()}")
        dlcs = [int(line.split(",")[5]) for line in log.read_text().splitlines()[1:]]
        cycles = json.loads((out / "summary.json").read_text())["cycles"]
        bare, worst = sum(frame_bits(n) for n in dlcs), sum(frame_bits(n, True) for n in dlcs)
        got.append((cycles, len(dlcs), bare, worst))
    (c1, f1, b1, w1), (c2, f2, b2, w2) = got
    return (f2 - f1) / (c2 - c1), (b2 - b1) / (c2 - c1), (w2 - w1) / (c2 - c1)


def cycle_cpu(summary: dict[str, Any]) -> str:
    """The cyclic phase's CPU a cycle, and its parts: the spin, the embedded arm, the rest."""
    t = summary["timing"]
    cycles = max(1, summary["cycles"])
    cpu, thread, spun = t["cpu_s"], t["thread_cpu_s"], t["spun_s"]
    arm = summary.get("simulator_busy_s") or 0.0
    work = thread - spun - arm

    def us(v: float) -> str:
        return f"{1e6 * v / cycles:.0f} us"

    return (f"CPU a cycle {us(cpu)} = spin {us(spun)} + arm {us(arm)} + loop's work {us(work)} "
            f"+ other threads {us(cpu - thread)}  spin settled {t['spin_us']:.0f} us (widened "
            f"{t['spin_widened']})")  # fmt: skip


def bench(config: Path, duration: float, priority: int, tmp: Path) -> bool:
    """Every rate in real time (telemetry off and on, then the floor), then lockstep, for one
    configuration (one drive protocol); whether it met the targets."""
    ok = True
    frames, bits, worst = bus_bits(config, tmp)
    bus_hz, worst_hz = BITRATE / bits, BITRATE / worst
    print(f"  bus: {frames:.1f} frames a cycle, {bits:.0f} bit times ({worst:.0f} with the worst "
          f"case of stuffing): 1 Mbit/s classic CAN carries at most {bus_hz:.0f} cycles a second "
          f"({worst_hz:.0f})")  # fmt: skip
    # No controlled stop: lowering the arm takes longer than the run, and its cycles are not
    # the run's figures.
    base = [f"run.duration_s={duration}", f"run.steady_state_from_s={duration / 2}",
            f"loop.realtime_priority={priority}", "stop.controlled=false"]  # fmt: skip
    for hz in RATES_HZ:
        if hz > bus_hz:
            print(f"  {hz:5d} Hz  not run: beyond what the bus carries ({bus_hz:.0f} Hz)")
            continue
        if hz > worst_hz:
            print(f"  {hz:5d} Hz  at the bus's limit: {100 * hz / bus_hz:.0f} % of 1 Mbit/s "
                  "without stuffing, beyond it with the worst case (on a real bus: CAN FD, or "
                  "fewer frames)")  # fmt: skip
        period = 1.0 / hz
        substeps = math.ceil(period / MAX_SUBSTEP_S)  # the plant's step as at 400 Hz
        feedback_s = FEEDBACK_FRACTION * period
        tolerance = (
            SYNC_TOLERANCE_S
            if feedback_s > SYNC_TOLERANCE_S
            else (SYNC_TOLERANCE_FRACTION * period)
        )
        sets = [*base, f"loop.period_s={period}", f"loop.feedback_timeout_s={feedback_s}",
                f"plant.substeps={substeps}", f"loop.sync_send_tolerance_s={tolerance}",
                f"loop.max_missed_cycles={MISSES_TOLERATED}",
                f"loop.max_gap_s={GAP_TOLERATED_S}", *PATIENT_DRIVES]  # fmt: skip
        compute_p50: dict[bool, float] = {}
        for spin, telemetry in (("fixed", False), ("adaptive", False), ("adaptive", True)):
            out = tmp / f"{config.stem}-rt{hz}-{spin}{'-tel' if telemetry else ''}"
            adaptive = f"loop.spin_adaptive={'true' if spin == 'adaptive' else 'false'}"
            s, wall, cpu = run(config, out, [*sets, adaptive], lockstep=False, telemetry=telemetry)
            t = s["timing"]
            lat = t["lateness_us"]
            # The targets are on deadline misses (feedback late or lost, deadlines skipped
            # after a stall); the samples the loop itself chose not to use are printed too.
            misses = t["deadline_misses"]
            rate = misses / max(1, s["cycles"])
            unused = t["uncertain_syncs"] + t["implausible_samples"]
            ok &= s["outcome"] == "completed"
            if hz == 400:
                ok &= misses == 0 and lat["p99"] < P99_TARGET_US_400
            elif hz == 1000:
                ok &= rate < MISS_TARGET_1K
            if spin == "adaptive":
                compute_p50[telemetry] = t["compute_us"]["p50"]
            tel = s.get("telemetry") or {}
            drops = f"  dropped {tel.get('dropped')}" if telemetry else ""
            print(
                f"  {hz:5d} Hz  spin {spin:8s} telemetry {'on ' if telemetry else 'off'}  "
                f"lateness p50 {lat['p50']:6.1f} us  p99 {lat['p99']:7.1f} us  max "
                f"{lat['max']:7.0f} us  misses {misses} ({100 * rate:.3f} %)  samples not used "
                f"{unused} (slow start {t['uncertain_syncs']}, implausible "
                f"{t['implausible_samples']})  compute p50 {t['compute_us']['p50']:.0f} us  "
                f"{cycle_cpu(s)}  (process CPU {100 * cpu / wall:.0f} % of a core, start-up "
                f"included){drops}  steal {s['_steal']}  [{s['outcome']}]"
            )
        cost = compute_p50[True] - compute_p50[False]
        print(f"  {hz:5d} Hz  publisher cost in the loop: {cost:+.1f} us a cycle (compute p50)")
        f = run_floor(period, duration, feedback_s, priority)
        refused = f"  (SCHED_FIFO refused: {f['refused']})" if f["refused"] else ""
        print(
            f"  {hz:5d} Hz  floor: bare sleep-and-spin loop  lateness p50 {f['p50']:6.1f} us  "
            f"p99 {f['p99']:7.1f} us  max {f['max']:7.0f} us  misses {f['misses']} "
            f"({100 * f['misses'] / max(1, f['cycles']):.3f} %, later than "
            f"{feedback_s * 1e6:.0f} us){refused}"
        )
    s, wall, _ = run(config, tmp / f"{config.stem}-lockstep", base, lockstep=True)
    loop_s = s["timing"]["loop_s"]
    speed = s["duration_s"] / loop_s
    ok &= speed >= LOCKSTEP_TARGET
    print(f"  lockstep  {s['duration_s']:g} s simulated in {loop_s:.2f} s of cyclic phase "
          f"({s['wall_s']:.2f} s with start-up): {speed:.1f} x real time "
          f"(target >= {LOCKSTEP_TARGET:g} x)  steal {s['_steal']}")  # fmt: skip
    return bool(ok)


PROFILE_TOP = 25  # functions printed by --profile
ARM_CODE = ("firmware_sim/", "vfc_hil/plant/")  # the embedded arm's: not the service's work
SERVICE_CODE = ("vfc_hil/", "site-packages/can/")  # the service's, and python-can's it calls


def profile(config: Path, duration: float, tmp: Path) -> None:
    """One lockstep run under cProfile (a child process); the service's functions by own time."""
    import pstats

    out, stats = tmp / "profile-run", tmp / "profile.pstats"
    argv = [sys.executable, "-m", "cProfile", "-o", str(stats), "-m", "vfc_hil", "run", "-c",
            str(config), "--out", str(out), "--no-figures", "--no-telemetry", "--lockstep",
            "--duration", str(duration), "--set", "stop.controlled=false",
            "--set", f"bus.channel=bench-{uuid.uuid4().hex[:8]}"]  # fmt: skip
    proc = subprocess.run(argv, capture_output=True, text=True, check=False, timeout=600)
    if proc.returncode != 0:
        sys.exit(f"bench_loop: the profiled run failed ({proc.returncode}): {proc.stderr.strip()}")
    cycles = json.loads((out / "summary.json").read_text())["cycles"]
    rows = []
    # Stats.stats, keyed by (file, line, function): get_stats_profile keys by name alone, and
    # "send" or "append" of two modules would be one.
    table = pstats.Stats(str(stats)).stats  # type: ignore[attr-defined]
    for (path, line, name), (_, calls, own, _, _) in table.items():
        ours = any(part in path for part in SERVICE_CODE)
        if calls >= cycles and ours and not any(part in path for part in ARM_CODE):
            rows.append((own, calls, f"{Path(path).name}:{line} {name}"))
    rows.sort(reverse=True)
    print(f"{config}: {cycles} lockstep cycles under cProfile; the service's functions (and "
          "python-can's) called at least once a cycle, by own time a cycle (us, profiled; the "
          "built-ins they call not included):")  # fmt: skip
    for own, calls, where in rows[:PROFILE_TOP]:
        print(f"  {1e6 * own / cycles:7.1f} us  {calls / cycles:5.1f} calls  {where}")
    total = sum(own for own, _, _ in rows)
    print(f"  {1e6 * total / cycles:7.1f} us a cycle in all of them")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, action="append",
                    help="a configuration to run, repeatable (default: one per drive protocol, "
                    f"{', '.join(str(c) for c in CONFIGS)})")  # fmt: skip
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of each real-time run")
    ap.add_argument("--priority", type=int, default=DEFAULT_PRIORITY,
                    help=f"SCHED_FIFO priority (default {DEFAULT_PRIORITY}; 0: none)")  # fmt: skip
    ap.add_argument("--profile", action="store_true",
                    help="profile one lockstep run of the first configuration instead")  # fmt: skip
    ap.add_argument("--floor", nargs=5, type=float, help=argparse.SUPPRESS)  # the child's mode
    args = ap.parse_args()
    if args.floor is not None:
        period, duration, spin, bound, priority = args.floor
        floor(period, duration, spin, bound, int(priority))
        return 0
    if args.profile:
        with tempfile.TemporaryDirectory() as tmp:
            profile((args.config or CONFIGS)[0], args.duration, Path(tmp))
        return 0
    ok = True
    prio = args.priority or "off"
    print(f"real time, embedded simulated arm, {args.duration:g} s per rate, "
          f"SCHED_FIFO priority {prio}; each protocol's bus limit from its frames")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        for config in args.config or CONFIGS:
            print(f"{config}:")
            ok &= bench(config, args.duration, args.priority, Path(tmp))
    print("all targets met" if ok else "TARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
