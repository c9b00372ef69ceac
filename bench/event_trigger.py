"""Periodic against event-triggered coordination, side by side: messages sent and what they buy.

    python bench/event_trigger.py [--scenarios paper-experiment-circle paper-formation]
                                  [--duration 60] [--time-scale 1] [--set KEY=VALUE ...]
                                  [--delay-ms D] [--loss-pct P]

For each scenario, one `dgvf run` with network.trigger = periodic and one with event (every robot
its own process, a real router); ``--set`` overrides go to both (network.event.* only matter to
the event run). From each summary: coordination messages sent (the agents' own counters), final
path and coordination errors against the scenario's tolerances, converged_at, ticks on time and
the information age. The goals of issue 9 part 1: at least 80 % fewer messages, errors within
tolerance, converged_at at most 1.2 x periodic's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

DGVF = [sys.executable, "-m", "dgvf.cli"]


def one(scenario: str, trigger: str, args, out: Path) -> dict:
    cmd = [*DGVF, "run", scenario, "--duration", str(args.duration), "--time-scale", str(args.time_scale),
           "--out", str(out), "--set", f"network.trigger={trigger}"]
    for o in args.set:
        cmd += ["--set", o]
    if args.delay_ms:
        cmd += ["--delay-ms", str(args.delay_ms), "--jitter-ms", str(args.delay_ms / 5)]
    if args.loss_pct:
        cmd += ["--loss-pct", str(args.loss_pct)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.duration / args.time_scale + 600)
    path = out / "summary.json"
    if not path.exists():
        raise RuntimeError(f"{' '.join(cmd)} wrote no summary:\n{proc.stderr[-2000:]}")
    return json.loads(path.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["paper-experiment-circle", "paper-formation"])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--time-scale", type=float, default=1.0, help="simulated seconds per wall second")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--delay-ms", type=float, default=0.0, help="on every link, jitter a fifth of it")
    ap.add_argument("--loss-pct", type=float, default=0.0)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="dgvf-event-"))
    faults = f"; delay {args.delay_ms:g} ms, loss {args.loss_pct:g} %" if args.delay_ms or args.loss_pct else ""
    print(f"# {args.duration:g} s runs at time scale {args.time_scale:g}{faults}; "
          f"overrides {args.set or 'none'}; runs in {tmp}", flush=True)
    print("| scenario | trigger | messages sent | per agent per s | fewer | final path error (tol) | "
          "final coord error (tol) | converged at | ratio | ticks on time | information age p50/p99 (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    for scenario in args.scenarios:
        runs = {t: one(scenario, t, args, tmp / f"{scenario}-{t}") for t in ("periodic", "event")}
        base = runs["periodic"]
        for trigger, s in runs.items():
            m, f, tol = s["messages"], s["final"], s["tolerances"]
            fewer = 100 * (1 - m["sent"] / base["messages"]["sent"])
            conv, conv0 = s["converged_at"], base["converged_at"]
            ratio = f"{conv / conv0:.2f}" if conv is not None and conv0 else "-"
            age = m["information_age_ms"]
            coord = [c for c in f["coord_error_max"] if c is not None]  # None: a robot missed the last sample
            print(f"| {scenario} | {trigger} | {m['sent']} | {m['sent'] / s['robots'] / s['sim_time']:.2f} | "
                  f"{fewer:.1f} % | {f['path_error_max']:.2e} ({tol['path']:g}) | "
                  f"{max(coord) if coord else float('nan'):.2e} ({tol['coord']:g}) | "
                  f"{'-' if conv is None else f'{conv:.1f} s'} | {ratio} | {m['ticks']['on_time_pct']:.2f} % | "
                  f"{age['p50']:.0f}/{age['p99']:.0f} |" + ("" if s["status"] == "completed" else f" {s['status']}"),
                  flush=True)


if __name__ == "__main__":
    main()
