#!/usr/bin/env python3
"""Benchmark: the real-time loop against the embedded simulated arm, and the lockstep speed.

For each rate it runs `vfc-hil run` in real time (a child process, so that its CPU time can be
measured), with telemetry over Zenoh off and on (the difference in compute time is the
publisher's cost per cycle in the loop), and prints the SYNC lateness p50/p99/max, the deadline
misses, the CPU used (a cycle: the whole process's, and without the embedded arm's, which
answers inside the loop's sends: what the service alone costs), the samples the publisher
dropped, then
a lockstep run's speed in simulated seconds per wall-clock second. The physical limit beside
them: two drives on 1 Mbit/s classic CAN saturate the bus at about 2 kHz (docs/performance.md).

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

RATES_HZ = (400, 1000)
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
BUS_LIMIT_HZ = 2000  # two drives, 1 Mbit/s classic CAN: ~450 bit times per cycle
SPIN_S = 0.0003  # the loop's loop.spin_s default: the floor waits as the loop does
FEEDBACK_FRACTION = 0.85  # the feedback deadline, a fraction of the period at 1 kHz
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
    if proc.returncode != 0:
        sys.exit(f"bench_loop: vfc-hil run failed ({proc.returncode}): {proc.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    summary["_steal"] = steal_percent(ticks, cpu_ticks())
    for warning in summary.get("warnings", []):
        if warning not in WARNED:
            WARNED.add(warning)
            print(f"  warning: {warning}")
    return summary, wall, cpu


def bench(config: Path, duration: float, priority: int, tmp: Path) -> bool:
    """Every rate in real time (telemetry off and on, then the floor), then lockstep, for one
    configuration (one drive protocol); whether it met the targets."""
    ok = True
    base = [f"run.duration_s={duration}", f"run.steady_state_from_s={duration / 2}",
            f"loop.realtime_priority={priority}"]  # fmt: skip
    for hz in RATES_HZ:
        period = 1.0 / hz
        substeps = math.ceil(period / MAX_SUBSTEP_S)  # the plant's step as at 400 Hz
        feedback_s = FEEDBACK_FRACTION * period
        sets = [*base, f"loop.period_s={period}", f"loop.feedback_timeout_s={feedback_s}",
                f"plant.substeps={substeps}",
                f"loop.max_missed_cycles={MISSES_TOLERATED}",
                f"loop.max_gap_s={GAP_TOLERATED_S}", *PATIENT_DRIVES]  # fmt: skip
        compute_p50: dict[bool, float] = {}
        for telemetry in (False, True):
            out = tmp / f"{config.stem}-rt{hz}{'-tel' if telemetry else ''}"
            s, wall, cpu = run(config, out, sets, lockstep=False, telemetry=telemetry)
            t = s["timing"]
            lat = t["lateness_us"]
            # The targets are on deadline misses (feedback late or lost, deadlines skipped
            # after a stall); the samples the loop itself chose not to use are printed too.
            misses = t["deadline_misses"]
            rate = misses / max(1, s["cycles"])
            unused = t["uncertain_syncs"] + t["implausible_samples"]
            if hz == 400:
                ok &= misses == 0 and lat["p99"] < P99_TARGET_US_400
            else:
                ok &= rate < MISS_TARGET_1K
            compute_p50[telemetry] = t["compute_us"]["p50"]
            tel = s.get("telemetry") or {}
            drops = f"  dropped {tel.get('dropped')}" if telemetry else ""
            cycles = max(1, s["cycles"])
            arm_s = s.get("simulator_busy_s") or 0.0
            per_cycle = (f"  service CPU a cycle {1e6 * cpu / cycles:.0f} us (its spin "
                         "before each deadline included), without the embedded arm's "
                         f"{1e6 * (cpu - arm_s) / cycles:.0f} us")  # fmt: skip
            print(
                f"  {hz:5d} Hz  telemetry {'on ' if telemetry else 'off'}  lateness p50 "
                f"{lat['p50']:6.1f} us  p99 {lat['p99']:7.1f} us  max {lat['max']:7.0f} us  "
                f"misses {misses} ({100 * rate:.3f} %)  samples not used {unused} (slow "
                f"start {t['uncertain_syncs']}, implausible {t['implausible_samples']})  "
                f"compute p50 {t['compute_us']['p50']:.0f} us  "
                f"CPU {100 * cpu / wall:.0f} % of a core{per_cycle}"
                f"{drops}  steal {s['_steal']}  [{s['outcome']}]"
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, action="append",
                    help="a configuration to run, repeatable (default: one per drive protocol, "
                    f"{', '.join(str(c) for c in CONFIGS)})")  # fmt: skip
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of each real-time run")
    ap.add_argument("--priority", type=int, default=DEFAULT_PRIORITY,
                    help=f"SCHED_FIFO priority (default {DEFAULT_PRIORITY}; 0: none)")  # fmt: skip
    ap.add_argument("--floor", nargs=5, type=float, help=argparse.SUPPRESS)  # the child's mode
    args = ap.parse_args()
    if args.floor is not None:
        period, duration, spin, bound, priority = args.floor
        floor(period, duration, spin, bound, int(priority))
        return 0
    ok = True
    prio = args.priority or "off"
    print(f"real time, embedded simulated arm, {args.duration:g} s per rate, "
          f"SCHED_FIFO priority {prio}; bus limit ~{BUS_LIMIT_HZ} Hz")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        for config in args.config or CONFIGS:
            print(f"{config}:")
            ok &= bench(config, args.duration, args.priority, Path(tmp))
    print("all targets met" if ok else "TARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
