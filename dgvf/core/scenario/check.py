"""`dgvf check`: what a scenario implies before it runs, and warnings about its numbers.

The estimates follow from the field's structure (dgvf.core.field), for m behaviours f_k:
- stiffness: the path error decays at up to k (1 + sum_k |f_k'|^2); an explicit step must stay
  below ~3.3 / that rate (Dormand-Prince, used for fleets with unicycles);
- coordination on the path runs at about kc_k lambda_2 / (1 + sum_k |f_k'|^2) (the field pulls
  w back to the robot), which sets how long consensus takes; lambda_2 is the smallest nonzero
  real part of the Laplacian's eigenvalues (directed graphs too), and with a pinned target w1
  locks on it at about the smallest eigenvalue of kc1 L + kc_L H (H: the robots that hear it)
  over the same factor. Both are conservative: f' turning along a curved path helps (measured in
  paper-enclosing: consensus ~3x, the leader's lock ~15x faster than these estimates);
- neighbour values: each agent integrates its own state continuously and holds its neighbours'
  last values, so only neighbour terms are delayed; consensus then tolerates any constant delay
  given a spanning tree (Atay 2013), but holding a value of age tau biases the offsets by about
  w*' tau unless the agent predicts it (network.prediction = "nominal");
- event-triggered coordination (network.trigger = "event"): each receiver's prediction of a
  neighbour is off by at most the threshold e (``_trigger_gain`` turns that into a bound on the
  coordination error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dgvf.core.backend import array_backend
from dgvf.core.graph import format_ids
from dgvf.core.scenario import Scenario, ScenarioError
from dgvf.core.scenario.links import dead_links


@dataclass
class Report:
    facts: list[tuple[str, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def _max_sq_speed(curve, s) -> float:
    xp = array_backend()
    d = curve.jet(s, xp)[1]
    return float(np.max(sum(np.asarray(c) ** 2 for c in d)))


def _pinned_rate(s: Scenario) -> float:
    """Smallest real part of the eigenvalues of kc1 L + kc_L H: how fast w1 locks on the leader."""
    H = np.diag([1.0 if s.leader.hears(i) else 0.0 for i in range(s.count)])
    ev = np.linalg.eigvals(s.kc[0] * s.graph.laplacian() + s.leader.kc * H)
    return float(ev.real.min())


def _trigger_gain(s: Scenario) -> float:
    """The coordination error (max over edges |w_a - w_b - Delta_ab|) that a prediction error of
    up to 1 in every neighbour value every robot uses can hold up, at worst, for any coordinate.

    Why: on the path, with x_i = w_i - w*_i - w*' t and receiver i using w_j + e_ij for each
    neighbour j, the consensus is x' = -c (L x - b), b_i = sum_j e_ij, c = kc / (1 + |f'|^2). For
    constant errors it settles where L x = b - (l^T b) 1 (l: L's left null vector, l^T 1 = 1; the
    fleet drifts together at c l^T b, which moves no edge), so x = L^+ (I - 1 l^T) b = M b, and
    with |e_ij| <= e the worst edge error is e max_(a,b) sum_i |M_ai - M_bi| d_i (each b_i is a
    sum of d_i errors of free signs). Neither c nor the path enters: gain and slowdown cancel. A
    pinned target adds kc_L/kc1 H to w1's L, which only makes M smaller, so the unpinned M is the
    bound for every coordinate. The trigger keeps |e_ij| below c0 + c1 exp(-alpha t); errors that
    change sign over time average out, so this static worst case is a conservative estimate.
    """
    L = s.graph.laplacian()
    w, v = np.linalg.eig(L.T)
    ell = np.real(v[:, np.argmin(np.abs(w))])
    ell = ell / ell.sum()
    M = np.linalg.pinv(L) @ (np.eye(s.count) - np.outer(np.ones(s.count), ell))
    d = np.diag(L)
    return max(float(np.abs(M[a] - M[b]) @ d) for a, b in s.graph.edges)


def analyse(s: Scenario) -> Report:
    r = Report()
    spec = s.spec
    r.facts.append(("robots", f"{s.count} in {len(s.groups)} group(s): "
                    + ", ".join(f"{g.name} ({g.count}, {type(g.dynamics.model).__name__})"
                                for g in s.groups)))
    r.facts.append(("behaviours", f"m = {s.m}: " + ", ".join(
        f"w{q + 1} {name} (w*' = {v:g}, kc = {kc:g})"
        for q, (name, v, kc) in enumerate(zip(s.behaviour_names, s.speeds, s.kc, strict=True)))))
    small = s.count <= 3000
    l2, lmax = s.graph.spectrum() if small else (float("nan"), float("nan"))
    degrees = [len(nb) for nb in s.graph.neighbours]
    kind = "directed " if s.graph.directed else ""
    roots = ""
    if s.graph.directed:
        roots = f", spanning tree from robot(s) {format_ids(s.graph.roots)}"
    r.facts.append(("graph", f"{len(s.graph.edges)} {kind}edges, in-degree {min(degrees)}-"
                    f"{max(degrees)}, lambda_2 = {l2:.3g}, lambda_max = {lmax:.3g}{roots}"))
    spans = []
    for q, ref in enumerate(s.w_ref):
        if q == 1:  # orbits: one period and the run's drift
            spans.append(np.linspace(-math.pi, math.pi + abs(s.speeds[1]) * spec.duration, 4000))
        else:
            spans.append(np.linspace(min(ref) - 1 - (math.pi if q else 0),
                                     max(ref) + abs(s.speeds[q]) * spec.duration + 1
                                     + (math.pi if q else 0), 4000))
    worst_rate, worst_gain, worst_slow = 0.0, math.inf, 1.0
    for g in s.groups:
        d = g.dynamics
        sq = [0.0 if c is None else _max_sq_speed(c.select(0), span)
              for c, span in zip(d.curves, spans, strict=True)]
        slow = 1 + sum(sq)
        rate = max(d.k) * slow
        worst_rate = max(worst_rate, rate)
        worst_slow = max(worst_slow, slow)
        worst_gain = min(worst_gain, min(d.kc) * l2 / slow if all(d.kc) else math.inf)
        tangents = ", ".join(f"max |{'fg'[q] if q < 2 else 'f' + str(q + 1)}'| = {math.sqrt(v):.3g}"
                             for q, v in enumerate(sq))
        r.facts.append((f"group {g.name}", f"{tangents}, path-error rate up to {rate:.3g}/s"))
    r.facts.append(("stiffness", f"explicit Euler would need dt < {2 / worst_rate:.3g} s; "
                    "dgvf integrates with an error-controlled stable scheme (dgvf.core.integrate)"))
    if s.leader is not None:
        pinned = _pinned_rate(s) / worst_slow if small else float("nan")
        heard = ("every robot" if len(s.leader.robots) == s.count
                 else f"robots {format_ids(s.leader.robots)}")
        # Only a fact: this estimate is the most conservative of all (paper-enclosing locks ~15x
        # faster than it says, the unpinned consensus ~3x faster than its estimate).
        r.facts.append(("leader", f"the target is pinned: heard by {heard} "
                        f"(kc_L = {s.leader.kc:g}), w1_L(t) = {s.leader.start:g} + "
                        f"{s.leader.rate:g} t; every robot is reached from it; w1 locks on it at "
                        f">~{pinned:.3g}/s on the path"))
    explicit = not all(g.dynamics.model.exact_transport for g in s.groups)
    ig = spec.integration
    if not explicit and ig.accuracy == "trajectory" and ig.max_step > 3.3 / worst_rate:
        # a cost, not a problem: the robot processes still take the split step
        r.facts.append(("sim steps", f"`dgvf sim` steps explicitly (integration.accuracy = "
                        f"trajectory): about {3.3 / worst_rate:.2g} s at the stability limit, "
                        f"~{spec.duration * worst_rate / 3.3:.0f} steps for the run"))
    if explicit and ig.max_step > 3.3 / worst_rate:
        r.warnings.append(
            f"integration.max_step = {ig.max_step:g} s is above the explicit stability limit "
            f"~{3.3 / worst_rate:.2g} s for these gains (fleets with unicycles step explicitly): "
            f"steps will shrink to about that, ~{spec.duration * worst_rate / 3.3:.0f} steps for "
            f"the run")
    if math.isfinite(worst_gain) and worst_gain > 0:
        tol = spec.tolerances.coord
        t_consensus = math.log(max(1.0, 2 * math.pi / tol)) / worst_gain
        r.facts.append(("coordination", f"on the path ~{worst_gain:.3g}/s; reaching {tol:g} takes "
                        f"~{t_consensus:.3g} s"))
        if t_consensus > spec.duration:
            r.warnings.append(
                f"coordination is slow for these gains: about {t_consensus:.0f} s to reach "
                f"{tol:g}, "
                f"longer than duration = {spec.duration:g} s (raise the kc gains or use a "
                f"better-connected graph)")
    net = spec.network
    T = 1.0 / net.rate_hz
    age = 0.5 * T + 0.002  # half a period of holding plus a loopback latency
    drift = max(abs(v) for v in s.speeds)
    note = ("predicted to the present (nominal), so the drift is compensated"
            if net.prediction == "nominal"
            else f"held: expect a bias of ~{drift * age:.2g} in the offsets")
    if net.trigger == "event":
        _event(s, r)
    else:
        r.facts.append(("network", f"{net.rate_hz:g} Hz; neighbour values are ~{age * 1e3:.0f} ms "
                        f"old on average, {note}"))
    if net.prediction == "none" and drift * age > spec.tolerances.coord:
        r.warnings.append(f"network.prediction = none holds neighbour values ~{age * 1e3:.0f} "
                          f"ms old: a bias of ~{drift * age:.2g} exceeds tolerances.coord = "
                          f"{spec.tolerances.coord:g}")
    if net.neighbour_timeout < 2.5 * T:
        r.warnings.append(f"network.neighbour_timeout = {net.neighbour_timeout:g} s is under "
                          f"2.5 periods ({2.5 * T:.3g} s): one late message drops a neighbour")
    _faults(s, r)
    _safety(s, r)
    from dgvf.core.limits import derive

    lim = derive(s)
    if not all(map(math.isfinite, (*lim.w_deviation, *lim.w_rate))):
        # the receivers' reachability check would be off: refuse the scenario rather than run blind
        raise ScenarioError(s.source, "gains", "the gains, speeds and curves give receive limits of "
                            f"{', '.join(f'{v:.3g}' for v in (*lim.w_deviation, *lim.w_rate))}: "
                            "every one must be finite")
    lo, hi = lim.workspace
    r.facts.append(("limits", f"receivers refuse w further than {', '.join(f'{w:.3g}' for w in lim.w_deviation)} "
                    f"from nominal or moving faster than {', '.join(f'{v:.3g}' for v in lim.w_rate)}/s beyond "
                    f"w*'; positions outside [{', '.join(f'{c:.3g}' for c in lo)}] .. "
                    f"[{', '.join(f'{c:.3g}' for c in hi)}] m; a target faster than {lim.target_speed:.3g} m/s; "
                    f"clocks more than {lim.clock_skew:g} s ahead"))
    if s.tracks_target and spec.target.rate_hz < net.rate_hz:
        r.warnings.append(f"target.rate_hz = {spec.target.rate_hz:g} is below the control rate "
                          f"{net.rate_hz:g} Hz: the robots see the target less often than they act")
    return r


def _safety(s: Scenario, r: Report) -> None:
    """The safety filter's speed cap (dgvf.core.safety): a robot may not outrun its sensor."""
    spec = s.spec
    safety, plant = spec.safety, spec.plant
    if safety.distance <= 0:
        return
    if plant.kind != "external":
        r.warnings.append("safety.distance is set but the plant is internal: the filter runs only with "
                          "plant.kind = \"external\" (the robots' sensors are in the plant)")
        return
    from dgvf.core.safety import SafetyFilter
    from dgvf.core.safety import horizon as in_force

    unicycles = any(not g.dynamics.model.exact_transport for g in s.groups)
    f = SafetyFilter(safety.distance, safety.gamma, lookahead=safety.lookahead if unicycles else 0.0,
                     sensing_range=safety.sensing_range)
    # the longest a command is in force after the positions it used: a sensed sample's age, the
    # actuation latency and one period of holding
    horizon = in_force(1.0 / safety.sensed_rate_hz, plant.latency_ms / 1000.0, 1.0 / spec.network.rate_hz)
    cap = f.speed_cap(horizon)
    r.facts.append(("safety", f"pairs kept {f.keep:g} m apart (D = {safety.distance:g} m); commands in force up to "
                    f"{horizon * 1e3:.0f} ms after what they sense, so gamma <= {f.rate(horizon):.3g}/s and "
                    f"speeds <= {cap:.3g} m/s (sensing range {safety.sensing_range:g} m)"))
    if cap <= 0:
        r.warnings.append(f"safety.sensing_range = {safety.sensing_range:g} m does not reach past the kept "
                          f"distance {f.keep:g} m: every robot is held still")
        return
    close = unsafe_start(s)
    if close:
        (i, j, d), more = close[0], len(close) - 1
        r.warnings.append(f"robots {i} and {j} start with their filtered points {d:.3g} m apart, inside the kept "
                          f"{f.keep:g} m" + (f" ({more} more pairs)" if more else "") + ": the filter keeps D "
                          "from a start outside it; from inside, they are pushed apart but may first come closer "
                          "than D (set [initial] positions, or a smaller D)")
    slow = [g.name for g in s.groups if g.dynamics.model.v_max > cap]
    if slow:
        r.warnings.append(f"the safety filter caps speeds at {cap:.3g} m/s (safety.sensing_range "
                          f"{safety.sensing_range:g} m over a {horizon * 1e3:.0f} ms horizon), below the robots' "
                          f"v_max in {', '.join(slow)}: a longer range or a faster rate lets them go faster")


def unsafe_start(s: Scenario, limit: int = 2000) -> list[tuple[int, int, float]]:
    """Pairs (i, j, distance) whose filtered points (the centre, or a unicycle's lookahead point)
    start closer than the distance the safety filter keeps: the filter's guarantee, no pair
    closer than D, holds from a start outside that. Closest first; not checked over ``limit`` robots."""
    from dgvf.core.safety import unicycle_point

    safety = s.spec.safety
    if safety.distance <= 0 or s.count > limit:
        return []
    pts = []
    for i in range(s.count):
        y = s.initial_state(i)
        unicycle = not s.robot_dynamics(i).model.exact_transport
        pts.append((*unicycle_point(y[0], y[1], y[s.n], safety.lookahead), *y[2:s.n]) if unicycle else y[:s.n])
    keep = safety.distance + (2 * safety.lookahead if any(not g.dynamics.model.exact_transport for g in s.groups)
                              else 0.0)
    close = [(i, j, math.dist(pts[i], pts[j])) for i in range(s.count) for j in range(i + 1, s.count)]
    return sorted((c for c in close if c[2] < keep), key=lambda c: c[2])


def _event(s: Scenario, r: Report) -> None:
    net, spec = s.spec.network, s.spec
    ev, T, tol = net.event, 1.0 / net.rate_hz, spec.tolerances.coord
    end = ev.c0 + ev.c1 * math.exp(-ev.alpha * spec.duration)
    gain = _trigger_gain(s) if s.count <= 1000 else math.nan
    r.facts.append(("network", f"{net.rate_hz:g} Hz ticks, w published on events: when the "
                    f"neighbours' prediction is off by more than {ev.c0:g} + {ev.c1:g} exp(-{ev.alpha:g} t) "
                    f"({end:.3g} at the end of the run), and at least every {ev.heartbeat:g} s; "
                    f"neighbour values are up to ~{(ev.heartbeat + T) * 1e3:.0f} ms old, predicted to the "
                    f"present; a prediction error e in every neighbour value holds the coordination error "
                    f"at up to {gain:.3g} e on this graph"))
    if net.prediction == "none":
        r.warnings.append("network.trigger = event with network.prediction = none: a held value drifts "
                          "from the sender's by w*' per second, so every agent publishes about every "
                          f"{ev.c0:g} / |w*'| s; use prediction = nominal")
    if net.neighbour_timeout < ev.heartbeat + 2.5 * T:
        r.warnings.append(f"network.neighbour_timeout = {net.neighbour_timeout:g} s is under a heartbeat "
                          f"({ev.heartbeat:g} s) plus 2.5 periods: one late heartbeat drops a neighbour")
    if math.isfinite(gain) and gain * end > tol:
        r.warnings.append(
            f"the event threshold at the end of the run, network.event.c0 + c1 exp(-alpha duration) "
            f"= {end:.3g}, is too large for tolerances.coord = {tol:g}: a prediction error that "
            f"large in every neighbour value can hold the coordination error at up to "
            f"{gain:.3g} x {end:.3g} = {gain * end:.3g} on this graph (keep c0 below "
            f"{tol / gain:.2g})")


def _reached(count: int, links: set[tuple[int, int]]) -> list[int]:
    """The roots of a directed spanning tree of ``links`` (sender, receiver): the robots from
    which every other robot can be reached. None: no spanning tree."""
    out = [[] for _ in range(count)]
    for a, b in links:
        out[a].append(b)
    roots = []
    for root in range(count):
        seen, stack = {root}, [root]
        while stack:
            for j in out[stack.pop()]:
                if j not in seen:
                    seen.add(j)
                    stack.append(j)
        if len(seen) == count:
            roots.append(root)
    return roots


def _faults(s: Scenario, r: Report) -> None:
    """Links that carry nothing: consensus needs a spanning tree of the links that work."""
    links = {(j, i) for i in range(s.count) for j in s.graph.neighbours[i]}
    dead = set(dead_links(s))
    if dead and not _reached(s.count, links - dead):
        shown = ", ".join(f"{a}->{b}" for a, b in sorted(dead)[:8]) + (" ..." if len(dead) > 8 else "")
        r.warnings.append(f"static faults lose every message on {len(dead)} links ({shown}): what is left has "
                          "no spanning tree, so the fleet cannot reach consensus")
    faults = s.spec.faults
    for j, e in enumerate(faults.schedule if faults is not None else []):
        cut = set(dead_links(s, e.at)) - dead
        if cut:
            split = not _reached(s.count, links - dead - cut)
            until = "the end" if e.duration is None else f"t = {e.at + e.duration:g} s"
            r.facts.append((f"faults.schedule[{j}]", f"cuts {len(cut)} links from t = {e.at:g} s to {until}"
                            + ("; the graph is split meanwhile (each part agrees within itself)" if split else "")))
