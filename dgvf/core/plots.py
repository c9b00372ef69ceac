"""Figures like the paper's Figs. 1-3, from a simulation (`dgvf sim S --plot DIR`).

- ``trajectories.png``: thin lines, hollow squares at the initial positions, filled circles at
  the last drawn ones, the target's path dashed red; a 3D view beside the top view when the motion
  leaves the plane. Where the formation repeats itself for long after it formed (an enclosing
  orbit turned many times), the lines stop one formation-size of travel after the formation
  formed, so the approach stays readable; the title says where.
- ``final.png``: the formation at the final instant: robots, each group's orbit g around its
  centres f(w1_i) (the formed orbits), further behaviours' displacements as thin stems from the
  orbit to the robot, the target; a 3D view, a top and a side view when it is 3D. Axes fit the
  formation, not the whole run.
- ``errors.png``: the coordination errors |w_k,i - w_k,j - Delta_k,ij| per behaviour (and a pinned
  target's |w1_i - w1*_i - w1_L|), the path errors |phi_i|, and, with a target, the distance from
  the target to the formation's centre: magnitudes on log scales with the scenario's tolerances.

Colours: one per robot; robots of a group share a hue in shades (red is the target's).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from dgvf.core.backend import array_backend
from dgvf.core.sim import SimResult

TARGET = "#d62728"
#: a hue per group (sequential colormaps, no reds)
GROUP_MAPS = ("Blues", "Greens", "Purples", "Oranges", "Greys", "YlGnBu", "copper", "pink", "BuPu")
#: distinct colours for a single group of up to 18 robots (tab20 without its reds: dark, then light)
SINGLE = [plt.get_cmap("tab20")(j) for j in (0, 2, 4, 8, 10, 12, 16, 18, 14,
                                             1, 3, 5, 9, 11, 13, 17, 19, 15)]


def robot_colors(scenario) -> list:
    """One RGBA colour per robot: distinct for one group, shades of a hue per group otherwise."""
    groups = scenario.groups
    if len(groups) == 1:
        N = scenario.count
        if len(SINGLE) >= N:
            return SINGLE[:N]
        cmap = plt.get_cmap("viridis")
        return [cmap(v) for v in np.linspace(0.0, 0.92, N)]
    out = []
    for g in groups:
        cmap = plt.get_cmap(GROUP_MAPS[g.index % len(GROUP_MAPS)])
        shades = [0.7] if g.count == 1 else np.linspace(0.45, 0.95, g.count)
        out.extend(cmap(v) for v in shades)
    return out


def group_color(scenario, colors, g):
    """The colour of a group's orbit: its middle robot's (grey when every robot has its own)."""
    if len(scenario.groups) == 1:
        return "0.35"
    return colors[g.start + (g.count - 1) // 2]


# --- geometry --------------------------------------------------------------------------------

def _coordinates(result: SimResult, j: int) -> np.ndarray:
    """(m, N) virtual coordinates at sample j (the final state when none were recorded)."""
    if result.coordinates is not None:
        return result.coordinates[j]
    if j not in (-1, len(result.times) - 1):
        raise ValueError("coordinates were not recorded (fleets over 2000 robots)")
    n, N = result.scenario.n, result.scenario.count
    return np.array([np.broadcast_to(c, (N,)) for c in result.final_state[n + 1:]])


def formed_orbits(result: SimResult, j: int = -1, merge: float = 0.0):
    """The formed orbits at sample j: (group, centre, points (P, n)) for each distinct centre
    f(w1_i) of each group with a closed orbit g (the target's position for robots that track
    it). Orbits of one shape whose centres are within ``merge`` (m) are drawn once."""
    xp = array_backend()
    s, n = result.scenario, result.scenario.n
    w = _coordinates(result, j)
    out = []
    for g in s.groups:
        d = g.dynamics
        if d.g.period is None:
            continue
        grid = np.linspace(0.0, d.g.period, 241)
        seen = []  # (curve, centre) drawn
        for k in range(g.count):
            i = g.start + k
            if d.f is None:
                centre = np.asarray(result.target[j][:n], dtype=float)
            else:
                centre = np.array(d.f.select(k).jet(float(w[0][i]), xp)[0][:n], dtype=float)
            curve = d.g.select(k)
            if any(c == curve and np.linalg.norm(centre - p) <= merge + 1e-9 * (1 + abs(p).max())
                   for c, p in seen):
                continue
            seen.append((curve, centre))
            orbit = np.stack(np.broadcast_arrays(*curve.jet(grid, xp)[0]), axis=1)[:, :n]
            out.append((g, centre, orbit + centre))
    return out


def extra_displacements(result: SimResult, j: int = -1):
    """Per robot, the sum of behaviours 3..m at sample j, sum_k f_k(w_k,i): (N, n)."""
    s, n = result.scenario, result.scenario.n
    out = np.zeros((s.count, n))
    if s.m <= 2:
        return out
    w = _coordinates(result, j)
    xp = array_backend()
    for g in s.groups:
        d = g.dynamics
        for k in range(g.count):
            i = g.start + k
            for q in range(2, s.m):
                p = d.curves[q].select(k).jet(float(w[q][i]), xp)[0][:n]
                out[i] += np.asarray(p, dtype=float)
    return out


def _travelled(P: np.ndarray) -> np.ndarray:
    """Mean distance the robots have travelled at each sample, (T,)."""
    steps = np.linalg.norm(np.diff(P, axis=0), axis=2).mean(axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def scene_size(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.nanmax(points, axis=0) - np.nanmin(points, axis=0))) or 1.0


def draw_window(result: SimResult) -> int:
    """Index of the last sample drawn in trajectories.png.

    The formation has formed when every path error is below 5 % of the scene's size. The whole
    run is drawn, unless the robots then travel more than three sizes of the scene (an orbit
    turned many times): then only until one size of travel after it formed.
    """
    P = result.positions
    size = scene_size(P.reshape(-1, P.shape[-1]))
    j0 = _formed_index(result, size)
    j0 = len(result.times) // 3 if j0 is None else j0
    after = _travelled(P) - _travelled(P)[j0]
    if after[-1] <= 3.0 * size:
        return len(result.times) - 1
    return int(min(len(result.times) - 1, np.searchsorted(after, size)))


def _limits(points: np.ndarray, margin: float = 0.08, floor: float = 1.0):
    """(lo, hi) per axis around ``points`` (K, d) with a margin; flat axes get ``floor`` width."""
    lo, hi = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
    span = np.maximum(hi - lo, 0.0)
    pad = margin * np.maximum(span, span.max() * 0.05) + 0.5 * np.maximum(floor - span, 0.0)
    return lo - pad, hi + pad


def _is_3d(points: np.ndarray) -> bool:
    if points.shape[1] < 3:
        return False
    span = np.ptp(points, axis=0)
    return span[2] > 0.05 * max(span[0], span[1], 1e-9)


def _set_box(ax, lo, hi, min_share: float = 0.25):
    """Limits of a 3D view: true proportions, but no axis below ``min_share`` of the longest."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    half = np.maximum(half, min_share * half.max())
    lo, hi = mid - half, mid + half
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    share = (hi - lo) / (hi - lo).max()
    for axis, part in zip((ax.xaxis, ax.yaxis, ax.zaxis), share, strict=True):
        axis.set_major_locator(matplotlib.ticker.MaxNLocator(max(2, round(5 * part))))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def _set_plane(ax, lo, hi, dims, labels=("x (m)", "y (m)", "z (m)")):
    a, b = dims
    ax.set_xlim(lo[a], hi[a])
    ax.set_ylim(lo[b], hi[b])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(labels[a])
    ax.set_ylabel(labels[b])
    ax.grid(True, lw=0.3, alpha=0.5)


def _flat(lo, hi, dims) -> bool:
    """A plane view in which one axis holds almost nothing (an orbit seen edge-on)."""
    a, b = dims
    sa, sb = hi[a] - lo[a], hi[b] - lo[b]
    return min(sa, sb) < 0.08 * max(sa, sb)


def _positive(v):
    """Values for a log axis: zeros (exact agreement) are left out rather than drawn at a floor."""
    v = np.asarray(v, dtype=float)
    return np.where(v > 0, v, np.nan)


def _plane_size(lo, hi, dims, width):
    a, b = dims
    ratio = (hi[b] - lo[b]) / max(hi[a] - lo[a], 1e-9)
    return width, float(np.clip(width * ratio, 2.2, 1.1 * width))


# --- figures ---------------------------------------------------------------------------------

def _formed_index(result: SimResult, size: float, coordinated: bool = False) -> int | None:
    """First sample at which every path error is below 5 % of the scene's size (the robots
    are on their paths) and, if ``coordinated``, every coordination error below 0.05 (they
    are in formation)."""
    ok = result.path_max < 0.05 * size
    if coordinated:
        ok &= result.coord_max < 0.05
    formed = np.flatnonzero(ok)
    return int(formed[0]) if formed.size else None


def _snapshot(ax, result: SimResult, j: int, dims, colors, kind: str, strong: bool) -> None:
    """The formation at sample j: its formed orbits, the robots, the target (paper Fig. 4)."""
    s = result.scenario
    in_formation = result.coord_max[j] < 0.05
    if in_formation and (strong or s.count <= 12):  # mid-run orbits only for small fleets
        merge = 0.01 * scene_size(result.positions[j])
        for g, _, orbit in formed_orbits(result, j, merge):
            ax.plot(*(orbit[:, d] for d in dims), "-", lw=1.0 if strong else 0.8,
                    color=group_color(s, colors, g), alpha=0.8 if strong else 0.55, zorder=3)
    kw = {"depthshade": False} if kind == "3d" else {}
    X = result.positions[j]
    ax.scatter(*(X[:, d] for d in dims), marker="o", s=26 if strong else 16, c=colors,
               edgecolors="k" if strong else "w", linewidths=0.4, zorder=5,
               label=f"t = {result.times[j]:.0f} s" + (" (formed orbits)" if in_formation else "")
               if strong else f"t = {result.times[j]:.0f} s", **kw)
    if result.target is not None:
        ax.plot(*([result.target[j, d]] for d in dims), "*", color=TARGET,
                ms=13 if strong else 9, mec="k", mew=0.5, zorder=6,
                label="target" if strong else None)


def trajectories(result: SimResult, path: Path) -> Path:
    s = result.scenario
    if result.positions is None:
        raise ValueError("trajectories need a full record (fleets up to 2000 robots)")
    colors = robot_colors(s)
    j = draw_window(result)
    P = result.positions[: j + 1]
    T = result.target[: j + 1] if result.target is not None else None
    pts = P.reshape(-1, s.n) if T is None else np.concatenate([P.reshape(-1, s.n), T])
    lo, hi = _limits(pts)
    three_d = _is_3d(P.reshape(-1, s.n))
    # a second snapshot of the formation halfway between its forming and the last drawn sample
    j0 = _formed_index(result, scene_size(pts), coordinated=True)
    mid = None if j0 is None or j - j0 < 0.2 * j else (j0 + j) // 2
    w, h = _plane_size(lo, hi, (0, 1), 7.5)
    wide = three_d and w > 2.2 * h
    if not three_d:
        fig = plt.figure(figsize=(w + 0.6, h + 1.6))
        axes = [("xy", fig.add_subplot(1, 1, 1))]
    elif wide:  # a long run: the 3D view above the top view
        fig = plt.figure(figsize=(w + 1.5, h + 6.5))
        grid = fig.add_gridspec(2, 1, height_ratios=(5.0, h))
        axes = [("3d", fig.add_subplot(grid[0], projection="3d")), ("xy", fig.add_subplot(grid[1]))]
    else:
        fig = plt.figure(figsize=(w + 7.6, max(h, 5.5) + 1.6))
        grid = fig.add_gridspec(1, 2, width_ratios=(1.1, 1.0))
        axes = [("3d", fig.add_subplot(grid[0, 0], projection="3d")),
                ("xy", fig.add_subplot(grid[0, 1]))]
    lw, alpha = (0.9, 0.8) if s.count <= 12 else (0.5, 0.55)
    for kind, ax in axes:
        dims = [0, 1, 2] if kind == "3d" else [0, 1]
        if T is not None:
            ax.plot(*(T[:, d] for d in dims), "--", color=TARGET, lw=1.4, label="target's path",
                    zorder=4)
        for i in range(s.count):
            ax.plot(*(P[:, i, d] for d in dims), lw=lw, color=colors[i], alpha=alpha)
        kw = {"depthshade": False} if kind == "3d" else {}
        ax.scatter(*(P[0, :, d] for d in dims), marker="s", s=22, facecolors="none",
                   edgecolors=colors, linewidths=1.0, label="initial", zorder=5, **kw)
        if mid is not None:
            _snapshot(ax, result, mid, dims, colors, kind, strong=False)
        _snapshot(ax, result, j, dims, colors, kind, strong=True)
        if kind == "3d":
            _set_box(ax, lo, hi)
            ax.set_title("3D view")
        else:
            _set_plane(ax, lo, hi, (0, 1))
            if three_d:
                ax.set_title("top view")
    handles, labels = axes[-1][1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    until = "" if j == len(result.times) - 1 else \
        (f", t = 0-{result.times[j]:.0f} s of {result.times[-1]:.0f} s: until the robots are "
         f"on their paths (then they circle many times; final.png shows the formation)")
    fig.suptitle(f"{s.name}: trajectories{until}\n{s.spec.description}", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def final_formation(result: SimResult, path: Path) -> Path:
    """The formation at the final instant, with the formed orbits (paper Fig. 3)."""
    s = result.scenario
    n = s.n
    colors = robot_colors(s)
    X = result.positions[-1]
    orbits = formed_orbits(result, -1, merge=1e-3 * scene_size(X))
    extra = extra_displacements(result)
    target = result.target[-1] if result.target is not None else None
    parts = [X] + [o for _, _, o in orbits] + ([target[None, :n]] if target is not None else [])
    pts = np.concatenate(parts)
    lo, hi = _limits(pts, margin=0.1, floor=0.05 * max(np.ptp(pts[:, :2], axis=0).max(), 1e-3))
    three_d = _is_3d(pts)
    if three_d:  # a 3D view, and the top and side views that are not edge-on
        spans = np.ptp(pts, axis=0)
        planes = [("top view", (0, 1)), ("side view", (0, 2) if spans[0] >= spans[1] else (1, 2))]
        planes = [(name, dims) for name, dims in planes if not _flat(lo, hi, dims)]
        fig = plt.figure(figsize=(11.5 if planes else 7.0, 6.2))
        grid = fig.add_gridspec(max(1, len(planes)), 2 if planes else 1, width_ratios=(1.35, 1.0)
                                if planes else None)
        views = [("3d", None, fig.add_subplot(grid[:, 0], projection="3d"))]
        views += [(name, dims, fig.add_subplot(grid[r, 1]))
                  for r, (name, dims) in enumerate(planes)]
    else:
        w, h = _plane_size(lo, hi, (0, 1), 9.0)
        fig = plt.figure(figsize=(w, h + 1.0))
        views = [("", (0, 1), fig.add_subplot(1, 1, 1))]
    # a short trail (6 % of the formation's size of travel) shows where each robot heads
    travelled = _travelled(result.positions)
    trail0 = int(np.searchsorted(travelled, travelled[-1] - 0.06 * scene_size(pts)))
    trail0 = min(trail0, len(result.times) - 2)
    for kind, dims, ax in views:
        dd = [0, 1, 2] if kind == "3d" else list(dims)
        for g, _, orbit in orbits:
            ax.plot(*(orbit[:, d] for d in dd), "-", lw=1.0, color=group_color(s, colors, g),
                    alpha=0.75)
        if s.m > 2:  # stems: from the orbit point f(w1) + g(w2) to the robot
            names = ", ".join(s.behaviour_names[2:])
            for i in range(s.count):
                base = X[i] - extra[i]
                ax.plot(*([base[d], X[i][d]] for d in dd), "-", lw=0.8, color=colors[i],
                        alpha=0.7, label=f"stems: {names}" if i == 0 else None)
        if trail0 >= 0:
            tr = result.positions[trail0:]
            for i in range(s.count):
                ax.plot(*(tr[:, i, d] for d in dd), "-", lw=1.6, color=colors[i], alpha=0.45,
                        label="each robot's recent path" if i == 0 else None)
        kw = {"depthshade": False} if kind == "3d" else {}
        ax.scatter(*(X[:, d] for d in dd), s=30, c=colors, edgecolors="k", linewidths=0.3,
                   zorder=5, **kw)
        if target is not None:
            ax.plot(*([target[d]] for d in dd), "*", color=TARGET, ms=15, mec="k", mew=0.6,
                    zorder=6, label="target")
        if kind == "3d":
            _set_box(ax, lo, hi)
            ax.set_title("3D view")
        else:
            _set_plane(ax, lo, hi, dims)
            ax.set_title(kind, fontsize=10)
    handles, labels = [], []
    for _, _, ax in views:  # one legend for the figure, below the views
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="lower center", ncol=max(1, len(labels)), fontsize=8,
               frameon=False)
    notes = []
    if target is not None and result.target_distance is not None:
        notes.append(f"target to the robots' centroid: {result.target_distance[-1, 0]:.3g} m")
    if s.leader is not None:
        notes.append("target pinned (virtual leader of w1)")
    elif target is not None and s.spec.target is not None and not s.tracks_target:
        notes.append("target not pinned")
    fig.suptitle(f"{s.name} at t = {result.times[-1]:.0f} s" + (": formed orbits" if orbits else "")
                 + (f"\n{'; '.join(notes)}" if notes else ""), fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _log_panel(ax, t, series, tolerance, label_tol):
    """Series (label, values, style) on a log axis with a tolerance line; a panel whose values
    are all exactly 0 (a coordinate that drives nothing) says so instead."""
    if not any(np.any(np.asarray(v) > 0) for _, v, _ in series):
        ax.set_yticks([])
        ax.text(0.5, 0.5, "0 throughout", transform=ax.transAxes, ha="center", va="center",
                fontsize=9)
        return
    for label, v, style in series:
        ax.semilogy(t, _positive(v), label=label, **style)
    if tolerance is not None:
        ax.axhline(tolerance, color="k", ls=":", lw=1, label=label_tol)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)


def errors(result: SimResult, path: Path) -> Path:
    """Coordination errors per behaviour, path errors, and the target's distance to the centre."""
    s = result.scenario
    tol = s.spec.tolerances
    t = result.times
    colors = robot_colors(s)
    edges = s.graph.edges
    full = result.coord_error.shape[2] == len(edges) and result.path_error.shape[1] == s.count
    panels = s.m + 1 + (result.target_distance is not None)
    fig, axes = plt.subplots(panels, 1, figsize=(8.5, 1.9 * panels + 0.8), sharex=True)
    for q in range(s.m):
        ce = result.coord_error[:, q, :]
        series = [(None, ce[:, e], {"lw": 0.6, "alpha": 0.55,
                                    "color": colors[edges[e][1]] if full else "C0"})
                  for e in range(ce.shape[1])]
        if q == 0 and result.leader_error is not None:
            series.append(("max |w1_i - w1*_i - w1_L| (the pinned target)", result.leader_error,
                           {"ls": "--", "color": TARGET, "lw": 1.3}))
        _log_panel(axes[q], t, series, tol.coord, f"tolerance {tol.coord:g}")
        axes[q].set_ylabel(f"|w{q + 1}_i - w{q + 1}_j - Δ{q + 1}_ij|\n({s.behaviour_names[q]})",
                           fontsize=8)
    series = [(None, result.path_error[:, i], {"lw": 0.7, "alpha": 0.7,
                                               "color": colors[i] if full else "C0"})
              for i in range(result.path_error.shape[1])]
    _log_panel(axes[s.m], t, series, tol.path, f"tolerance {tol.path:g} m")
    axes[s.m].set_ylabel("path error |φ_i| (m)", fontsize=8)
    if result.target_distance is not None:
        d = result.target_distance
        _log_panel(axes[-1], t, [("to the robots' centroid", d[:, 0], {"color": "k", "lw": 1.1}),
                                 ("to the centroid of the f(w1_i)", d[:, 1],
                                  {"color": TARGET, "lw": 1.1, "ls": "--"})], None, None)
        axes[-1].set_ylabel("target to the\nformation's centre (m)", fontsize=8)
    for ax in axes:
        ax.grid(True, which="major", lw=0.3, alpha=0.5)
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(f"{s.name}: coordination errors ({len(edges)} edges), path errors "
                      f"({s.count} robots)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def target_distance_comparison(results: dict[str, SimResult], path: Path, title: str = "") -> Path:
    """Distance from the target to the formation's centre over time, per labelled run: to the
    robots' centroid (solid) and to the centroid of their interception points f(w1_i) (dashed)."""
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for (label, r), c in zip(results.items(), ("k", TARGET, "C0", "C2"), strict=False):
        ax.semilogy(r.times, _positive(r.target_distance[:, 0]), color=c, lw=1.3,
                    label=f"{label}: robots' centroid")
        ax.semilogy(r.times, _positive(r.target_distance[:, 1]), color=c, lw=1.0, ls="--",
                    label=f"{label}: centroid of the f(w1_i)")
    if title:
        ax.set_title(title, fontsize=10)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("target to the formation's centre (m)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_all(result: SimResult, directory: str | Path) -> list[Path]:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return [trajectories(result, directory / "trajectories.png"),
            final_formation(result, directory / "final.png"),
            errors(result, directory / "errors.png")]
