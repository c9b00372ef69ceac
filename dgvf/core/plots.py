"""Figures like the paper's, from a simulation: trajectories, coordination errors, path errors.

Trajectories: thin lines, squares at the initial positions, filled circles at the final ones, the
target's path dashed red (paper Figs. 1-3). Errors are drawn as magnitudes on a log scale with the
scenario's tolerance, which shows convergence better than the paper's linear axes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dgvf.core.backend import array_backend  # noqa: E402
from dgvf.core.sim import SimResult  # noqa: E402


def _group_colors(result: SimResult):
    cmap = plt.get_cmap("tab10")
    colors = np.empty(result.scenario.count, dtype=object)
    for g in result.scenario.groups:
        colors[g.start:g.stop] = [cmap(g.index % 10)] * g.count
    return colors


def _final_orbits(result: SimResult):
    """Each closed orbit around its robot's final centre: f(w1_i), or the target's position."""
    xp = array_backend()
    s = result.scenario
    y = result.final_state
    n = s.n
    centre_target = result.target[-1] if result.target is not None else None
    out = []
    for g in s.groups:
        if g.dynamics.g.period is None:
            continue
        sgrid = np.linspace(0.0, g.dynamics.g.period, 240)
        for k in range(g.count):
            i = g.start + k
            pts = np.stack(np.broadcast_arrays(*g.dynamics.g.select(k).jet(sgrid, xp)[0]), axis=1)[:, :n]
            if g.dynamics.f is None:
                centre = centre_target
            else:
                centre = np.array(g.dynamics.f.select(k).jet(float(y[n + 1][i]), xp)[0][:n])
            out.append((g, pts + centre))
            if g.dynamics.f is None or k == 0:
                break  # one orbit per group when the group shares its centre
    return out


def trajectories(result: SimResult, path: Path) -> Path:
    s = result.scenario
    P = result.positions  # (T, N, n)
    if P is None:
        raise ValueError("trajectories need a full record (fleets up to 2000 robots)")
    colors = _group_colors(result)
    three_d = s.n == 3
    fig = plt.figure(figsize=(13, 6) if three_d else (8, 7))
    axes = []
    if three_d:
        ax3 = fig.add_subplot(1, 2, 1, projection="3d")
        axes.append(("3d", ax3))
        axes.append(("xy", fig.add_subplot(1, 2, 2)))
    else:
        axes.append(("xy", fig.add_subplot(1, 1, 1)))
    for kind, ax in axes:
        dims = [0, 1, 2] if kind == "3d" else [0, 1]
        for i in range(s.count):
            ax.plot(*(P[:, i, d] for d in dims), lw=0.5, color=colors[i], alpha=0.7)
        ax.scatter(*(P[0, :, d] for d in dims), marker="s", s=14, facecolors="none",
                   edgecolors=list(colors), linewidths=0.8, label="initial")
        ax.scatter(*(P[-1, :, d] for d in dims), marker="o", s=18, c=list(colors), label="final")
        if result.target is not None:
            ax.plot(*(result.target[:, d] for d in dims), "r--", lw=1.2, label="target path")
        if kind == "xy":
            ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        if kind == "3d":
            ax.set_zlabel("z (m)")
            ax.set_title("trajectories")
        else:
            ax.set_title("top view" if three_d else "trajectories")
    handles, labels = axes[-1][1].get_legend_handles_labels()
    axes[-1][1].legend(handles, labels, loc="best", fontsize=8)
    fig.suptitle(f"{s.name}: {s.spec.description}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def final_formation(result: SimResult, path: Path) -> Path:
    """Top view of the fleet at the end, with the orbits around their centres (paper Figs. 3-4)."""
    s = result.scenario
    P = result.positions
    colors = _group_colors(result)
    wide = np.ptp(P[-1, :, 0]) > 2 * np.ptp(P[-1, :, 1])
    fig, ax = plt.subplots(figsize=(11, 4.5) if wide else (7, 7))
    for g, pts in _final_orbits(result):
        ax.plot(pts[:, 0], pts[:, 1], "-", lw=0.9, color=colors[g.start], alpha=0.8)
    ax.scatter(P[-1, :, 0], P[-1, :, 1], s=28, c=list(colors), zorder=3)
    if result.target is not None:
        ax.plot(*result.target[-1, :2], "r*", ms=12, zorder=4, label="target")
        ax.legend(loc="best", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{s.name} at t = {result.times[-1]:.0f} s" + (" (top view)" if s.n == 3 else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def errors(result: SimResult, directory: Path) -> list[Path]:
    s = result.scenario
    tol = s.spec.tolerances
    t = result.times
    floor = 1e-16
    out = []
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for m, ax in enumerate(axes):
        ce = result.coord_error[:, m, :]
        ax.semilogy(t, np.maximum(ce, floor), lw=0.6, alpha=0.6)
        ax.axhline(tol.coord, color="k", ls=":", lw=1, label=f"tolerance {tol.coord:g}")
        ax.set_ylabel(f"|w{m + 1}_i - w{m + 1}_j - Delta{m + 1}_ij|")
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{s.name}: coordination errors, {result.coord_error.shape[2]} edges")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    p = directory / "coordination_errors.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    out.append(p)

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.semilogy(t, np.maximum(result.path_error, floor), lw=0.6, alpha=0.6)
    ax.axhline(tol.path, color="k", ls=":", lw=1, label=f"tolerance {tol.path:g} m")
    ax.set_ylabel("|phi_i| (m)")
    ax.set_xlabel("t (s)")
    ax.set_title(f"{s.name}: path errors, {s.count} robots")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    p = directory / "path_errors.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    out.append(p)
    return out


def write_all(result: SimResult, directory: str | Path) -> list[Path]:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [trajectories(result, directory / "trajectories.png"),
             final_formation(result, directory / "final.png")]
    paths.extend(errors(result, directory))
    return paths
