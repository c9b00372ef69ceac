"""The paper's scenarios in `dgvf sim`, and the comparisons docs/results.md quotes.

    python bench/paper_results.py

Prints markdown tables: each built-in scenario's convergence; paper-circumnavigation with the
paper's proportional heading law against the feed-forward law (same gains); the experiments
with and without the target-velocity feed-forward.
"""

from __future__ import annotations

from dgvf.core.scenario.build import builtin_names, load
from dgvf.core.sim import simulate


def row(label: str, name: str, overrides: list[str] = ()) -> str:
    s = load(name, list(overrides))
    r = simulate(s)
    m = r.summary()
    f = m["final"]
    conv = "never" if m["converged_at"] is None else f"{m['converged_at']:.1f} s"
    return (f"| {label} | {s.count} | {s.spec.duration:g} s | {conv} | {f['path_error_max']:.2e} | "
            f"{max(f['coord_error_max']):.2e} | {max(f['speed_error_max']):.2e} | "
            f"{m['integration']['steps']} | {m['integration']['wall_time_s']:.1f} s |")


HEADER = ("| run | robots | duration | converged at | final path error (m) | final coord error | "
          "final speed error | steps | wall |\n|---|---|---|---|---|---|---|---|---|")


def main() -> None:
    print("## Paper scenarios\n")
    print(HEADER)
    for name in builtin_names():
        print(row(name, name), flush=True)
    print("\n## paper-circumnavigation: heading laws (same gains, k_theta = 10)\n")
    print(HEADER)
    print(row("paper's proportional law", "paper-circumnavigation", ["robot.heading_law=proportional"]), flush=True)
    print(row("feed-forward law", "paper-circumnavigation"), flush=True)
    print("\n## Experiments: target-velocity feed-forward\n")
    print(HEADER)
    for name in ("paper-experiment-circle", "paper-experiment-star"):
        print(row(f"{name}, paper's law (position only)", name,
                  ["interception.target.feed_forward=false"]), flush=True)
        print(row(f"{name}, velocity estimated and fed forward", name), flush=True)


if __name__ == "__main__":
    main()
