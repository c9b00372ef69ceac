"""The docs' tables of `dgvf sweep` results, from the sweeps' runs.csv.

    python bench/sweep_tables.py table1 [--out out/table1]   # runs the four Table I sweeps
    python bench/sweep_tables.py map DIR                     # a two-key sweep already in DIR

``table1``: `dgvf sweep table1-caseK --seeds 0..99` for K = 1..4 (a rerun skips the points it has),
then one markdown row per case: converged runs, the median converged_at with its 95 % interval
(aggregates.csv), the min / 10 % / 90 % / max of converged_at and the largest final errors
(runs.csv); docs/results.md. ``map``: a sweep over two grid keys (docs/faults.md's delay x loss map)
as a markdown table, one cell per point: converged at / final path error / final coordination error.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
from pathlib import Path


def read(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def table1(out: Path) -> None:
    print("| case | runs | converged | converged_at median [95 % CI] (s) | min / 10 % / 90 % / max (s) "
          "| largest final path error (m) | largest final coord error |")
    print("|---|---|---|---|---|---|---|")
    for k in range(1, 5):
        folder = out / f"case{k}"
        subprocess.run([sys.executable, "-m", "dgvf.cli", "sweep", f"table1-case{k}", "--seeds",
                        "0..99", "--out", str(folder)], check=True, capture_output=True)
        (agg,) = read(folder / "aggregates.csv")
        rows = read(folder / "runs.csv")
        at = sorted(float(r["converged_at"]) for r in rows if r["converged_at"])
        n = len(at)
        spread = " / ".join(f"{v:.1f}" for v in (at[0], at[n // 10], at[int(n * 0.9)], at[-1]))
        path = max(float(r["path_error_max"]) for r in rows)
        coord = max(float(r["coord_error_max"]) for r in rows)
        print(f"| {k} | {agg['runs']} | {agg['converged']} ({float(agg['converged_fraction_lo']):.3f}"
              f"-{float(agg['converged_fraction_hi']):.3g}) | {float(agg['converged_at_median']):.4g} "
              f"[{float(agg['converged_at_lo']):.3g}, {float(agg['converged_at_hi']):.3g}] | {spread} "
              f"| {path:.1e} | {coord:.1e} |")


def two_key_map(folder: Path) -> None:
    rows = read(folder / "runs.csv")
    keys = [k for k in rows[0] if k != "seed"][:2]
    xs = list(dict.fromkeys(r[keys[1]] for r in rows))
    ys = list(dict.fromkeys(r[keys[0]] for r in rows))
    print(f"| {keys[0]} \\ {keys[1]} | " + " | ".join(xs) + " |")
    print("|---|" + "---|" * len(xs))
    for y in ys:
        cells = []
        for x in xs:
            r = next(r for r in rows if r[keys[0]] == y and r[keys[1]] == x)
            cells.append(f"{float(r['converged_at']):.1f} / {float(r['path_error_max']):.1e} / "
                         f"{float(r['coord_error_max']):.1e}" if r["converged_at"] else r["status"])
        print(f"| {y} | " + " | ".join(cells) + " |")
    print(f"statuses: {sorted({r['status'] for r in rows})}; closest two robots: "
          f"{min(float(r['min_distance']) for r in rows if r['min_distance']):.2f} m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    t = sub.add_parser("table1")
    t.add_argument("--out", type=Path, default=Path("out/table1"))
    m = sub.add_parser("map")
    m.add_argument("folder", type=Path)
    args = ap.parse_args()
    if args.what == "table1":
        table1(args.out)
    else:
        two_key_map(args.folder)


if __name__ == "__main__":
    main()
