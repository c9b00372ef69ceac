"""`dgvf sweep --plot DIR`: the distributions per grid point (matplotlib, written as PNG)."""

from __future__ import annotations

import math
from pathlib import Path


def write_all(table: list[dict], agg: list[dict], keys: list[str], folder: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    labels = [", ".join(f"{k}={r[k]}" for k in keys) or "(scenario)" for r in agg]
    by_point = [[t["converged_at"] for t in table if tuple(t[k] for k in keys) ==
                 tuple(r[k] for k in keys) and t["converged_at"] is not None] for r in agg]
    written = []

    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(agg) + 2), 4.5))
    ax.boxplot([v if v else [math.nan] for v in by_point], showfliers=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("converged_at (s)")
    ax.set_title("time to converge per grid point (never converged: counted, not drawn)")
    for j, r in enumerate(agg, start=1):
        if r["never_converged"] or r["failed"]:
            ax.annotate(f"{r['never_converged']} never, {r['failed']} failed", (j, 0),
                        textcoords="offset points", xytext=(0, 4), ha="center", fontsize=7)
    fig.tight_layout()
    written.append(folder / "converged_at_box.png")
    fig.savefig(written[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for label, values, r in zip(labels, by_point, agg, strict=True):
        xs = sorted(values)
        if xs:  # the CDF over all runs: the never-converged keep it below 1
            ax.step(xs, [(j + 1) / r["runs"] for j in range(len(xs))], where="post", label=label)
    ax.set_xlabel("converged_at (s)")
    ax.set_ylabel("fraction of runs converged")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=7)
    fig.tight_layout()
    written.append(folder / "converged_at_cdf.png")
    fig.savefig(written[-1], dpi=120)
    plt.close(fig)

    if len(keys) == 2:
        xs = list(dict.fromkeys(r[keys[0]] for r in agg))
        ys = list(dict.fromkeys(r[keys[1]] for r in agg))
        grid = [[math.nan] * len(xs) for _ in ys]
        for r in agg:
            grid[ys.index(r[keys[1]])][xs.index(r[keys[0]])] = r["converged_at_median"]
        fig, ax = plt.subplots(figsize=(6.5, 5))
        im = ax.imshow(grid, origin="lower", cmap="viridis")
        ax.set_xticks(range(len(xs)), xs)
        ax.set_yticks(range(len(ys)), ys)
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1])
        for r in agg:
            ax.text(xs.index(r[keys[0]]), ys.index(r[keys[1]]),
                    f"{r['converged']}/{r['runs']}", ha="center", va="center", color="w", fontsize=7)
        fig.colorbar(im, label="median converged_at (s); cells: runs converged")
        fig.tight_layout()
        written.append(folder / "converged_at_map.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    return written
