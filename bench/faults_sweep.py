"""Convergence under injected delay and loss, with and without neighbour prediction.

    python bench/faults_sweep.py [--scenario paper-experiment-circle] [--delays 0 50 100 200]
                                 [--losses 0 10 20 40] [--duration 40] [--time-scale 1]

Each cell is one `dgvf run` (every robot its own process, faults on every link, jitter a fifth of
the delay); it prints markdown tables of convergence time and final errors.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path


def one(scenario: str, delay: float, loss: float, predict: bool, duration: float, scale: float, out: Path) -> dict:
    args = [sys.executable, "-m", "dgvf.cli", "run", scenario, "--duration", str(duration), "--time-scale",
            str(scale), "--out", str(out), "--set", f"network.prediction={'nominal' if predict else 'none'}"]
    if delay:
        args += ["--delay-ms", str(delay), "--jitter-ms", str(delay / 5)]
    if loss:
        args += ["--loss-pct", str(loss)]
    subprocess.run(args, capture_output=True, text=True, timeout=duration / scale + 300)
    return json.loads((out / "summary.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-experiment-circle")
    ap.add_argument("--delays", type=float, nargs="+", default=[0, 50, 100, 200])
    ap.add_argument("--losses", type=float, nargs="+", default=[0, 10, 20, 40])
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--time-scale", type=float, default=1.0)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="dgvf-sweep-"))
    print(f"# {args.scenario}, {args.duration:g} s simulated, time scale {args.time_scale:g}; jitter = delay / 5; "
          f"cells: converged at (s) / final path error (m) / final coordination error\n")
    for predict in (True, False):
        print(f"## neighbour prediction {'on (nominal)' if predict else 'off (hold)'}\n")
        print("| delay \\ loss | " + " | ".join(f"{loss:g} %" for loss in args.losses) + " |")
        print("|---|" + "---|" * len(args.losses))
        for delay in args.delays:
            cells = []
            for loss in args.losses:
                out = tmp / f"{int(predict)}-{delay:g}-{loss:g}"
                try:
                    s = one(args.scenario, delay, loss, predict, args.duration, args.time_scale, out)
                    conv = "never" if s["converged_at"] is None else f"{s['converged_at']:.1f}"
                    m = s["messages"]
                    drop = m["dropped_by_faults"] / max(1, m["received"])
                    final = s["final"]
                    cells.append(f"{conv} / {final['path_error_max']:.1e} / {max(final['coord_error_max']):.1e}"
                                 + (f" ({100 * drop:.0f} % dropped)" if loss else ""))
                except (OSError, ValueError, subprocess.TimeoutExpired) as e:
                    cells.append(f"failed: {type(e).__name__}")
            print(f"| {delay:g} ms | " + " | ".join(cells) + " |", flush=True)
        print()


if __name__ == "__main__":
    main()
