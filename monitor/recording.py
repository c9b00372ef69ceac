"""The monitor's Rerun recording: the world, error time series, and an event log.

Layout (entity paths), on the timeline ``sim_time``:
    world/robots            robots (labels = ids, colours = groups)
    world/trails            each robot's recent track
    world/orbits            each robot's desired orbit g(s) around its current centre f(w1_i)
    world/desired           desired positions f(w1_i) + g_i (groups whose g is not a closed orbit)
    world/target            the target, and world/target/track its published positions
    errors/path             |phi_i|, one series per robot ("robot i")
    errors/coord/w1 .. /wm  |w_k,i - w_k,j - Delta_k,ij|, one series per edge ("i-j", or "i->j" directed)
    errors/speed/w1 .. /wm  |w_k,i' - w_k*'|, one series per robot
    errors/leader           a pinned target: max_i |w1_i - w1*_i - w1_L(t)|
    samples/reported        how many robots reported in the sample (complete: all of them)
    safety/min_distance     the closest two robots (m)
    log                     joins, losses, restarts, faults
Each family is one multi-series call per sample (rerun's cost is per call: about 40 us).
Headless by default: a .rrd file; ``spawn`` starts a viewer, ``serve`` a web viewer.
monitor/series.py reads the error series back (``read``), as the monitor itself saw them.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from dgvf.core.backend import SCALAR, array_backend
from dgvf.core.scenario import Scenario

PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


class Recording:
    def __init__(self, scenario: Scenario, path: str | None = None, spawn: bool = False,
                 serve: bool = False, recording_id: str | None = None):
        import rerun as rr
        import rerun.blueprint as rrb

        self.rr = rr
        s = self.s = scenario
        self.n = s.n
        self.rec = rr.RecordingStream(f"dgvf-{s.name}", recording_id=recording_id)
        # the paper's panels (path and coordination errors) next to the world, then what a
        # distributed run adds: the leader's error when the target is pinned, the closest pair
        panels = [rrb.TimeSeriesView(origin="/errors/path", name="path errors |phi_i| (m)"),
                  rrb.TimeSeriesView(origin="/errors/coord", name="coordination errors"),
                  rrb.TimeSeriesView(origin="/errors/speed", name="speed errors |w' - w*'|")]
        if s.leader is not None:
            panels.append(rrb.TimeSeriesView(origin="/errors/leader", name="leader error"))
        panels.append(rrb.TimeSeriesView(origin="/safety", name="closest pair (m)"))
        if s.spec.plant.kind == "external":
            panels.append(rrb.TimeSeriesView(origin="/plant", name="plant: real-time factor, collisions"))
        panels.append(rrb.TextLogView(origin="/log", name="events"))
        blueprint = rrb.Blueprint(rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="world"), rrb.Vertical(*panels), column_shares=[3, 2]))
        self.url = None
        sinks = []
        if serve:
            server = rr.GrpcServerSink()  # viewers connect to it; the web viewer below is one
            self.url = server.uri.replace("0.0.0.0", "127.0.0.1")
            sinks.append(server)
        elif spawn:
            self.rec.spawn(default_blueprint=blueprint)  # starts a native viewer
            sinks.append(rr.GrpcSink())
        if path is not None:
            sinks.append(rr.FileSink(str(path)))
        if sinks:
            self.rec.set_sinks(*sinks, default_blueprint=blueprint)
        if serve:
            rr.serve_web_viewer(open_browser=False, connect_to=self.url)
        self.xp = array_backend()
        self.colors = np.zeros((s.count, 3), dtype=np.uint8)
        for g in s.groups:
            self.colors[g.start:g.stop] = PALETTE[g.index % len(PALETTE)]
        self.trails = [deque(maxlen=60) for _ in range(s.count)]
        self.target_track: deque = deque(maxlen=4000)
        self._dyn: dict = {}
        self._orbits: dict = {}
        self._static()

    def _static(self) -> None:
        rr, s, rec = self.rr, self.s, self.rec
        rec.log("errors/path", rr.SeriesLines(names=[f"robot {i}" for i in range(s.count)]), static=True)
        arrow = "->" if s.graph.directed else "-"
        names = [f"{a}{arrow}{b}" for a, b in s.graph.edges]
        for k in range(s.m):
            w = f"w{k + 1}"
            rec.log(f"errors/coord/{w}", rr.SeriesLines(names=[f"{w} {e}" for e in names]), static=True)
            rec.log(f"errors/speed/{w}", rr.SeriesLines(names=[f"robot {i}" for i in range(s.count)]),
                    static=True)
        if s.leader is not None:
            rec.log("errors/leader", rr.SeriesLines(names=["max |w1_i - w1*_i - w1_L|"]), static=True)
        rec.log("samples/reported", rr.SeriesLines(names=["robots reported"]), static=True)
        rec.log("safety/min_distance", rr.SeriesLines(names=["closest pair (m)"]), static=True)
        scale = max(1e-3, float(np.ptp(np.array([s.initial_state(i)[: s.n] for i in range(s.count)]))))
        self.radius = scale / 150.0
        motion = s.target_motion
        if motion is not None:
            ts = np.linspace(0.0, s.spec.duration, 600)
            pts = self._pad(np.array([motion.position(float(t)) for t in ts]))
            rec.log("world/target/path", rr.LineStrips3D([pts], colors=[(220, 30, 30)],
                                                       radii=[self.radius * 0.3]), static=True)

    def _pad(self, pts: np.ndarray) -> np.ndarray:
        """2D scenarios are drawn in the z = 0 plane of a 3D view (2D views point y down)."""
        if pts.shape[-1] == 3:
            return pts
        return np.concatenate([pts, np.zeros((*pts.shape[:-1], 1))], axis=-1)

    def event(self, t: float, text: str, level: str = "INFO") -> None:
        self.rec.set_time("sim_time", duration=t)
        self.rec.log("log", self.rr.TextLog(text, level=level))

    def plant(self, status) -> None:
        """The plant's account (protocol.PlantStatus): its world's speed and the collisions so far."""
        self.rec.set_time("sim_time", duration=status.t_sim)
        self.rec.log("plant/real_time_factor", self.rr.Scalars([status.real_time_factor]))
        self.rec.log("plant/collisions", self.rr.Scalars([sum(c[2] for c in status.collisions)]))

    def sample(self, sample) -> None:
        rr, rec = self.rr, self.rec
        rec.set_time("sim_time", duration=sample.t)
        rec.log("errors/path", rr.Scalars(sample.path))
        for k, (coord, speed) in enumerate(zip(sample.coord, sample.speed, strict=True)):
            rec.log(f"errors/coord/w{k + 1}", rr.Scalars(coord))
            rec.log(f"errors/speed/w{k + 1}", rr.Scalars(speed))
        if self.s.leader is not None:
            rec.log("errors/leader", rr.Scalars([sample.leader]))
        rec.log("samples/reported", rr.Scalars([len(sample.states)]))
        if np.isfinite(sample.min_distance):
            rec.log("safety/min_distance", rr.Scalars([sample.min_distance]))
        ids = sorted(sample.states)
        if not ids:
            return
        pos = self._pad(np.array([sample.states[i].x for i in ids]))
        for i, p in zip(ids, pos, strict=True):
            self.trails[i].append(p)
        rec.log("world/robots", rr.Points3D(pos, colors=self.colors[ids], radii=[self.radius],
                                            labels=[str(i) for i in ids]))
        rec.log("world/trails", rr.LineStrips3D([np.array(self.trails[i]) for i in ids],
                                                colors=self.colors[ids], radii=[self.radius * 0.2]))
        if sample.target is not None:
            tp = self._pad(np.array([sample.target]))
            self.target_track.append(tp[0])
            rec.log("world/target", rr.Points3D(tp, colors=[(220, 30, 30)], radii=[self.radius * 2]))
            rec.log("world/target/track", rr.LineStrips3D([np.array(self.target_track)],
                                                          colors=[(220, 30, 30)], radii=[self.radius * 0.3]))
        self._desired(sample, ids)

    def _desired(self, sample, ids) -> None:
        """Each robot's desired orbit around its current centre, or its desired position."""
        rr, s, n = self.rr, self.s, self.n
        strips, strip_colors, points, point_colors = [], [], [], []
        for i in ids:
            st = sample.states[i]
            # a live reconfiguration may change a robot's curves: the sample's formation has them
            if sample.formation is not None:
                dyn = sample.formation.dynamics[i]
            else:
                if i not in self._dyn:  # built once per robot
                    self._dyn[i] = s.robot_dynamics(i)
                dyn = self._dyn[i]
            if dyn.f is None:
                if sample.target is None:
                    continue
                centre = np.array(sample.target[:n])
            else:
                centre = np.array(dyn.f.jet(st.w[0], SCALAR)[0][:n])
            for k in range(2, self.s.m):  # further behaviours move the orbit's centre
                centre = centre + np.array(dyn.curves[k].jet(st.w[k], SCALAR)[0][:n])
            if dyn.g.period is not None:
                orbit = self._orbit(dyn.g)
                strips.append(self._pad(orbit + centre))
                strip_colors.append(self.colors[i])
            else:
                points.append(self._pad(centre + np.array(dyn.g.jet(st.w[1], SCALAR)[0][:n])))
                point_colors.append(self.colors[i])
        if strips:
            self.rec.log("world/orbits", rr.LineStrips3D(strips, colors=np.array(strip_colors),
                                                         radii=[self.radius * 0.15]))
        if points:
            self.rec.log("world/desired", rr.Points3D(np.array(points), colors=np.array(point_colors),
                                                      radii=[self.radius * 0.5]))

    def _orbit(self, curve) -> np.ndarray:
        """g(s) over one period, cached per curve (72 points)."""
        pts = self._orbits.get(id(curve))
        if pts is None:
            grid = np.linspace(0.0, curve.period, 72)
            pts = np.stack(np.broadcast_arrays(*curve.jet(grid, self.xp)[0]), axis=1)[:, : self.n]
            self._orbits[id(curve)] = pts
        return pts

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
