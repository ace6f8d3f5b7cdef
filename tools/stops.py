#!/usr/bin/env python3
"""The stop of each row of docs/faults.md's fault table, measured on the simulated arm.

Runs `vfc-hil run --lockstep` with the embedded arm once per row (the end of the run at points
of the paper's circle, a joint limit on it, one drive's fault with its joint braked, a phase
past its bound, a silent drive, both drives' faults) and prints, from each summary.json, the
stop's category, how long it took, the tip's true peak speed from the decision to torque off
(the plant's own state) and the posture the arm was left in. The issue's target: a category 1
stop keeps the tip under 0.15 m/s. About a second of wall time a row.

    python tools/stops.py [--config configs/arm.yaml]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path
from typing import Final

TARGET_MPS: Final = 0.15
RUN_TIMEOUT_S: Final = 300.0
ROWS: Final = (
    ("the run's end, 6 s", ["--duration", "6"]),
    ("the run's end, 9.2 s", ["--duration", "9.2"]),
    ("the run's end, 12.4 s", ["--duration", "12.4"]),
    ("the run's end, 15.6 s", ["--duration", "15.6"]),
    ("joint 1 at its limit", ["--duration", "20",
                              "--set", "limits.joint_deg=[[-170, 95], [-170, 170]]"]),
    ("drive 2's fault, braked", ["--duration", "10", "--inject", "drive-fault:2@7.5",
                                 "--set", "simulator.brakes=[false, true]"]),
    ("a phase past its bound", ["--duration", "8", "--set", "stop.rest_within_s=0.01"]),
    ("drive 1 silent", ["--duration", "10", "--inject", "silent-drive:1@7.5"]),
    ("both drives' faults", ["--duration", "10", "--inject", "drive-fault@7.5"]),
)  # fmt: skip


def run_row(config: Path, out: Path, args: list[str]) -> dict[str, object]:
    argv = [sys.executable, "-m", "vfc_hil", "run", "-c", str(config), "--lockstep",
            "--no-figures", "--no-telemetry", "--out", str(out),
            "--set", f"bus.channel=stops-{uuid.uuid4().hex[:8]}", *args]  # fmt: skip
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, check=False)
    summary = out / "summary.json"
    if not summary.is_file():
        raise RuntimeError(f"vfc-hil run exited {proc.returncode}: {proc.stderr.strip()}")
    data: dict[str, object] = json.loads(summary.read_text())
    return data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", type=Path, default=Path("configs/arm.yaml"))
    args = ap.parse_args(argv)
    print(f"{'row':26} {'cat':>3} {'s':>6} {'peak m/s':>9}  posture (deg)  reason")
    worst = 0.0
    with tempfile.TemporaryDirectory(prefix="vfc-stops-") as tmp:
        for k, (label, row) in enumerate(ROWS):
            try:
                s = run_row(args.config, Path(tmp) / f"row{k}", row)
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                print(f"stops: {label}: {exc}", file=sys.stderr)
                return 1
            stop = s["stop"]
            assert isinstance(stop, dict)
            peak = stop["true_peak_tip_speed_mps"]
            q = stop["final_q_deg"]
            posture = "" if q is None else f"({q[0]:.1f}, {q[1]:.1f})"
            why = stop["escalated"] or s.get("stop_reason") or "completed"
            print(f"{label:26} {stop['category']:>3} {stop['duration_s']:6.2f} {peak:9.4f}  "
                  f"{posture:13}  {why}")  # fmt: skip
            if stop["category"] == 1:
                worst = max(worst, peak)
    verdict = "under" if worst < TARGET_MPS else "OVER"
    print(
        f"category 1: the tip's true peak speed at most {worst:.4f} m/s, {verdict} the "
        f"target {TARGET_MPS:g} m/s"
    )
    return 0 if worst < TARGET_MPS else 1


if __name__ == "__main__":
    sys.exit(main())
