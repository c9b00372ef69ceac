"""The built-in scenarios in `dgvf sim`, and the comparisons docs/results.md quotes.

    python bench/paper_results.py [--figures docs/figures]

Prints markdown tables: each built-in scenario's convergence (and, with a target, the distance
from the target to the robots' centroid at the end); paper-enclosing with the target pinned and
unpinned, the distance from the target to the formation's centre over time; the m = 3
scenario's coordination errors per behaviour over time; directed graphs (leader-follower, a
chain and a cycle led by the pinned target); paper-circumnavigation with the paper's
proportional heading law against the feed-forward law; the experiments with and without the
target-velocity feed-forward. With --figures, writes the figures of README.md and
docs/results.md there (`dgvf sim --plot`'s final.png of one scenario per maneuver and of the
m = 3 scenario) and the pinned/unpinned comparison.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np

from dgvf.core.scenario import builtin_names, load
from dgvf.core.sim import simulate

HEADER = ("| run | robots | duration | converged at | final path error (m) | final coord error | "
          "final speed error | target to centroid (m) | steps | wall |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
#: one scenario per maneuver for the README (formation tracking, enclosing, circumnavigation),
#: and the m = 3 scenario for docs/results.md
FIGURES = ("paper-formation", "paper-enclosing", "paper-circumnavigation", "enclosing-wave")


def run(name: str, overrides: list[str] = ()):
    s = load(name, list(overrides))
    return s, simulate(s)


def row(label: str, s, r) -> str:
    m = r.summary()
    f = m["final"]
    conv = "never" if m["converged_at"] is None else f"{m['converged_at']:.1f} s"
    target = m.get("target", {}).get("distance_to_centroid_m")
    target = "-" if target is None else f"{target:.2e}"
    return (f"| {label} | {s.count} | {s.spec.duration:g} s | {conv} | {f['path_error_max']:.2e} | "
            f"{max(f['coord_error_max']):.2e} | {max(f['speed_error_max']):.2e} | {target} | "
            f"{m['integration']['steps']} | {m['integration']['wall_time_s']:.1f} s |")


def at(r, times) -> list[int]:
    return [int(np.argmin(np.abs(r.times - t))) for t in times]


def pinned_against_unpinned(figures: Path | None) -> None:
    print("\n## paper-enclosing: the target pinned (virtual leader of w1) or not\n")
    runs = {"pinned (target.leader = true, the default)": run("paper-enclosing"),
            "unpinned (--set target.leader=false, the paper's DGVF)":
                run("paper-enclosing", ["target.leader=false"])}
    print(HEADER)
    for label, (s, r) in runs.items():
        print(row(label, s, r), flush=True)
    times = [0, 5, 10, 15, 20, 30, 45, 60]
    print("\nDistance (m) from the target to the robots' centroid, and to the centroid of their "
          "interception points f(w1_i):\n")
    print("| t (s) | " + " | ".join(f"{t:g}" for t in times) + " |")
    print("|---|" + "---|" * len(times))
    for label, (_, r) in runs.items():
        for col, what in ((0, "robots"), (1, "f(w1_i)")):
            d = r.target_distance[at(r, times), col]
            print(f"| {label.split(' (')[0]}, {what} | " + " | ".join(f"{v:.2g}" for v in d) + " |")
    if figures is not None:
        from dgvf.core.plots import target_distance_comparison

        path = target_distance_comparison({k.split(" (")[0]: r for k, (_, r) in runs.items()},
                                          figures / "enclosing-pinned-vs-unpinned.png",
                                          "paper-enclosing: the target pinned, and not")
        print(f"\nfigure: {path}")


def three_behaviours() -> None:
    print("\n## enclosing-wave (m = 3): coordination per behaviour over time\n")
    s, r = run("enclosing-wave")
    print(HEADER)
    print(row("enclosing-wave", s, r), flush=True)
    times = [0, 5, 10, 15, 20, 30, 60]
    names = s.behaviour_names
    print("\n| t (s) | path error (m) | " + " | ".join(f"coord w{q + 1} ({names[q]})"
                                                    for q in range(s.m)) + " | leader |")
    print("|---|---|" + "---|" * (s.m + 1))
    for j, t in zip(at(r, times), times, strict=True):
        coords = " | ".join(f"{r.coord_error[j, q].max():.1e}" for q in range(s.m))
        print(f"| {t:g} | {r.path_max[j]:.1e} | {coords} | {r.leader_error[j]:.1e} |")
    speeds = r.summary()["final"]["speed_error_max"]
    print(f"\nFinal speed errors |w_k' - w_k*'| per behaviour: "
          f"{', '.join(f'{v:.1e}' for v in speeds)}.")


def directed() -> None:
    print("\n## Directed graphs (table1-case1's nine robots)\n")
    print(HEADER)
    cases = [
        ("undirected circulant (the built-in), target pinned", []),
        ("directed star: robot 0 leads, target not pinned",
         ['graph={type="star", directed=true}', "target.leader=false"]),
        ("directed star: the target leads robot 0, robot 0 the others",
         ['graph={type="star", directed=true}', "target.leader={robots=[0]}"]),
        # information crosses eight links: slower, so these run for 90 s
        ("directed chain 0 -> 1 -> ... -> 8, the target leads robot 0",
         ['graph={type="path", directed=true}', "target.leader={robots=[0]}", "duration=90"]),
        ("directed cycle i -> i + 1, the target leads robot 0",
         ['graph={type="ring", directed=true}', "target.leader={robots=[0]}", "duration=90"]),
    ]
    for label, overrides in cases:
        s, r = run("table1-case1", overrides)
        print(row(label, s, r), flush=True)


def readme_figures(figures: Path) -> None:
    from dgvf.core.plots import write_all

    for name in FIGURES:
        with tempfile.TemporaryDirectory() as tmp:
            _, r = run(name)
            out = dict((p.name, p) for p in write_all(r, tmp))
            shutil.copy(out["final.png"], figures / f"{name}-final.png")
            if name == "paper-formation":
                shutil.copy(out["trajectories.png"], figures / f"{name}-trajectories.png")
        print(f"figure: {figures / f'{name}-final.png'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figures", type=Path, help="write the README's and results' figures here")
    args = ap.parse_args()
    print("## Built-in scenarios\n")
    print(HEADER)
    for name in builtin_names():
        print(row(name, *run(name)), flush=True)
    pinned_against_unpinned(args.figures)
    three_behaviours()
    directed()
    print("\n## paper-circumnavigation: heading laws (same gains, k_theta = 10)\n")
    print(HEADER)
    print(row("paper's proportional law", *run("paper-circumnavigation",
                                               ["robot.heading_law=proportional"])), flush=True)
    print(row("feed-forward law", *run("paper-circumnavigation")), flush=True)
    print("\n## Experiments: target-velocity feed-forward\n")
    print(HEADER)
    for name in ("paper-experiment-circle", "paper-experiment-star"):
        print(row(f"{name}, paper's law (position only)",
                  *run(name, ["interception.target.feed_forward=false"])), flush=True)
        print(row(f"{name}, velocity estimated and fed forward", *run(name)), flush=True)
    if args.figures is not None:
        readme_figures(args.figures)


if __name__ == "__main__":
    main()
