"""`dgvf up SCENARIO`: the scenario with every process its own container, from nothing.

Builds (or finds) the images, generates the compose file, starts it with docker-compose, follows
the barrier (the shared epoch) and the monitor's status lines, acts out the fault schedule on the
containers, waits for the monitor's summary, prints it with when the fleet was back within
tolerance after each fault, and removes every container and network of the run, also on Ctrl-C
and on failures. A run writes into a fresh folder (OUT.partial-ID) that becomes OUT only once it
has completed, so an interrupted run never replaces the last complete results.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import signal
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from dgvf.runtime.argtypes import fleet_of_processes, plant_overrides
from dgvf.runtime.containers import compose as cp
from dgvf.runtime.containers import docker as dk
from dgvf.runtime.containers import images as im
from dgvf.runtime.containers import recovery
from dgvf.runtime.containers.driver import Step, steps
from dgvf.runtime.containers.project import Deployment, Follower, states, teardown
from dgvf.runtime.containers.scenario import Prepared, prepare

ROLES_LOGGED = ("barrier", "monitor")


def say(text: str) -> None:
    print(f"dgvf up: {text}", file=sys.stderr, flush=True)


@dataclass
class Options:
    scenario: str | None
    overrides: list[str] = field(default_factory=list)
    sites: int = 1
    site_lists: dict[str, list[int]] = field(default_factory=dict)
    duration: float | None = None
    time_scale: float = 1.0
    out: str | None = None
    base_image: str | None = None
    start_timeout: float | None = None
    write_compose: str | None = None
    build_only: bool = False
    secure: bool = False
    plant: str | None = None   # internal, external or mujoco, as `dgvf run --plant`
    no_mcap: bool = False      # no recorder (as `dgvf run --no-mcap`)

    def all_overrides(self) -> list[str]:
        extra = [] if self.duration is None else [f"duration={float(self.duration)}"]
        return [*self.overrides, *extra, *plant_overrides(self.plant)]


def plan_for(prepared: Prepared, opts: Options, cache: Path) -> cp.Plan:
    """The run's layout; raises SiteError for sites that do not fit the scenario."""
    s = prepared.scenario
    fleet_of_processes(s)
    mounts = []
    if prepared.path is not None:
        mounts.append(f"{prepared.path.parent}:/scenario:ro")
    if prepared.stripped_text is not None:
        mounts.append(f"./scenario/{prepared.file_name}:/scenario/{prepared.file_name}:ro")
    if cache.is_dir() and any(cache.rglob("*.json")):
        mounts.append("./cache:/var/cache/dgvf:ro")
    return cp.Plan(name=s.name, scenario=prepared.container_file, robots=s.count,
                   target=s.spec.target is not None, duration=s.spec.duration,
                   sites=cp.split(s.count, opts.sites, opts.site_lists),
                   overrides=tuple(opts.all_overrides()), time_scale=opts.time_scale, mounts=tuple(mounts),
                   secure=opts.secure, plant=s.spec.plant.engine if s.spec.plant.kind == "external" else None,
                   mcap=not opts.no_mcap)


def write(plan: cp.Plan, prepared: Prepared, cache: Path, folder: Path, file_name: str, origin: str) -> Path:
    """The compose file in ``folder``, with what its relative mounts need beside it."""
    folder.mkdir(parents=True, exist_ok=True)
    if prepared.stripped_text is not None:
        (folder / "scenario").mkdir(exist_ok=True)
        (folder / "scenario" / prepared.file_name).write_text(prepared.stripped_text)
    if cache.is_dir() and any(cache.rglob("*.json")) and cache.resolve() != (folder / "cache").resolve():
        shutil.copytree(cache, folder / "cache", dirs_exist_ok=True)
    if plan.secure:
        cp.issue_credentials(plan, prepared.scenario, folder / cp.CREDENTIALS)
    path = folder / file_name
    path.write_text(cp.render(plan, origin))
    return path


def _replaceable(out: Path) -> bool:
    """A folder a complete run may replace: absent, empty, or an earlier run's results."""
    return not out.exists() or (out.is_dir() and (not any(out.iterdir()) or (out / "summary.json").is_file()))


def publish(work: Path, out: Path) -> None:
    """Make ``work`` the results at ``out``, replacing an older complete run only now."""
    old = None
    if out.exists():
        old = out.with_name(f"{out.name}.old-{uuid.uuid4().hex[:8]}")
        os.replace(out, old)
    os.replace(work, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


class Interrupted(Exception):
    pass


def _raise_interrupt(signum, frame):
    raise Interrupted(signal.Signals(signum).name)


def run(opts: Options) -> int:

    if opts.build_only:
        images = im.ensure_images(say, opts.base_image)
        for tag in (images.robot, images.monitor, images.router):
            print(f"{tag}: {dk.image_size(tag) / 1e6:.0f} MB")
        return 0
    if opts.scenario is None:
        print("error: dgvf up needs a SCENARIO (or --build-only)", file=sys.stderr)
        return 2
    if opts.out and not _replaceable(Path(opts.out)):
        print(f"error: --out {opts.out}: exists and is not the results of a run (no summary.json); "
              "a complete run replaces its folder", file=sys.stderr)
        return 2
    run_id = uuid.uuid4().hex[:8]
    origin = " ".join(["dgvf up", opts.scenario, *_flags(opts)])
    with tempfile.TemporaryDirectory(prefix="dgvf-up-") as tmp:
        cache = Path(tmp) / "cache"  # the derivatives of the scenario's expressions, for the mounts
        prepared = prepare(opts.scenario, opts.all_overrides(), cache_dir=cache)
        try:
            plan = plan_for(prepared, opts, cache)
        except cp.SiteError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        if opts.write_compose:
            target = Path(opts.write_compose)
            path = write(plan, prepared, cache, target.parent, target.name,
                         f"{origin} --write-compose {opts.write_compose}")
            print(f"compose file: {path}")
            return 0
        project = f"dgvf-{run_id}"
        dep = Deployment(project, plan)
        timeline = steps(prepared.schedule, dep, prepared.scenario.source)  # ScenarioError: before anything runs
        images = im.ensure_images(say, opts.base_image, plant=plan.plant == "mujoco")
        s = prepared.scenario
        out = Path(opts.out) if opts.out else Path("out") / f"{s.name}-containers"
        work = out.with_name(f"{out.name}.partial-{run_id}")
        file = write(plan, prepared, cache, work, "docker-compose.yml", origin)
    for f in prepared.schedule:
        for what in f.ignored:
            say(f"{f.key}: ignored in containers: {what}")

    env = {**os.environ, **images.env(), "DGVF_OUT": str(work.resolve()),
           "DGVF_USER": f"{os.getuid()}:{os.getgid()}"}
    say(f"{s.count} robots in {len(plan.sites)} site(s) "
        f"({'; '.join(f'{x.name}: ' + ','.join(map(str, x.robots)) for x in plan.sites)}), project {project}, "
        f"results in {out}")
    result = Result()
    old_int, old_term = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGINT, _raise_interrupt)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    followers: list[Follower] = []
    try:
        _drive(opts, plan, file, project, env, dep, timeline, followers, result)
    except Interrupted as e:
        result.interrupted = True
        say(f"interrupted ({e}); removing the containers")
    except dk.DockerError as e:
        result.error = str(e)
        say(f"failed: {e}")
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # a second Ctrl-C must not stop the cleanup
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            for f in followers:
                f.stop()
            left = teardown(project, file, env, work / "logs")
            if left:
                result.error = f"could not remove: {', '.join(left)}"
                say(result.error)
        finally:
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)
    if result.interrupted or result.error:
        say(f"partial results in {work}")
        return 130 if result.interrupted else 1
    return _finish(prepared, plan, project, work, out, result)


def _flags(opts: Options) -> list[str]:
    flags = []
    if opts.sites != 1:
        flags += ["--sites", str(opts.sites)]
    for name, ids in sorted(opts.site_lists.items()):
        flags += ["--site", f"{name}={','.join(map(str, ids))}"]
    if opts.duration is not None:
        flags += ["--duration", f"{opts.duration:g}"]
    if opts.time_scale != 1.0:
        flags += ["--time-scale", f"{opts.time_scale:g}"]
    if opts.secure:
        flags.append("--secure")
    if opts.plant is not None:
        flags += ["--plant", opts.plant]
    if opts.no_mcap:
        flags.append("--no-mcap")
    for o in opts.overrides:
        flags += ["--set", o]
    return flags


@dataclass
class Result:
    epoch: float | None = None
    applied: list[dict] = field(default_factory=list)
    exited_early: list[str] = field(default_factory=list)
    interrupted: bool = False
    error: str | None = None


def _drive(opts: Options, plan: cp.Plan, file: Path, project: str, env: dict, dep: Deployment,
           timeline: list[Step], followers: list[Follower], result: Result) -> None:
    n = len(cp.document(plan)["services"])
    say(f"starting {n} containers")
    limit = opts.start_timeout if opts.start_timeout is not None else 60.0 + plan.robots
    deadline = time.monotonic() + limit  # from the start of the first container to the barrier's epoch
    dk.compose(project, file, "up", "--detach", "--no-build", env=env, timeout=600)
    lines: queue.Queue = queue.Queue()
    for service in ROLES_LOGGED:
        followers.append(Follower(service, dep.container(service), lines))
    scale = plan.time_scale
    pending = list(timeline)
    down: set[str] = set()       # services the schedule has stopped on purpose
    reported: set[str] = set()
    last_check = 0.0
    while True:
        try:
            service, line = lines.get(timeout=0.2)
        except queue.Empty:
            service, line = None, None
        if line is not None:
            if service == "barrier" and line.startswith("barrier: epoch "):
                result.epoch = float(line.split()[-1])
                start = time.strftime("%H:%M:%S", time.localtime(result.epoch))
                say(f"all {plan.robots} agents up; t = 0 at {start} "
                    f"(sim time runs {scale:g}x wall time for {plan.duration:g} s)")
            elif line.strip():
                print(line, file=sys.stderr, flush=True)
        now = time.time()
        if result.epoch is None and time.monotonic() > deadline:  # even while their logs flow
            raise dk.DockerError(f"the agents did not all come up within {limit:g} s (see the barrier's "
                                 "and the agents' logs)")
        if result.epoch is not None:
            _apply_due(pending, result, plan, down)
        if time.monotonic() - last_check < 1.0:
            continue
        last_check = time.monotonic()
        st = states(project)
        _report_exits(st, down, reported, result, scale)
        if st.get("monitor", ("", 0))[0] == "exited":
            code = st["monitor"][1]
            if code != 0:
                raise dk.DockerError(f"the monitor exited with code {code} (its log will be in logs/monitor.log)")
            if plan.mcap:
                _wait_for_recorder(project, dep)
            return
        if result.epoch is not None and now > result.epoch + plan.duration / scale + 30.0:
            say("the monitor did not finish within 30 s of the end; stopping it")
            dk.docker("stop", "--time", "15", dep.container("monitor"))
            if plan.mcap:
                _wait_for_recorder(project, dep)
            return


def _wait_for_recorder(project: str, dep: Deployment, limit: float = 20.0) -> None:
    """The recorder ends a few seconds after the monitor (--until and a grace): its files are
    closed and indexed when it exits, so the containers must not go before."""
    deadline = time.monotonic() + limit
    while states(project).get("recorder", ("exited", 0))[0] != "exited":
        if time.monotonic() > deadline:
            say(f"the recorder did not finish within {limit:g} s of the monitor; stopping it")
            dk.docker("stop", "--time", "15", dep.container("recorder"))
            return
        time.sleep(0.5)


def _apply_due(pending: list[Step], result: Result, plan: cp.Plan, down: set[str]) -> None:
    """Act out the steps whose time has come; keep ``down`` = the services stopped on purpose."""
    scale = plan.time_scale
    while pending and time.time() >= result.epoch + pending[0].t / scale:
        step = pending.pop(0)
        t = (time.time() - result.epoch) * scale
        say(f"t = {t:.1f} s: {step.describe()}")
        step.act()
        stopped = [f"agent-{i}" for i in step.fault.robots] if step.fault.kind == "kill" else \
            [f"router-{step.fault.site or plan.home.name}"] if step.fault.kind == "router_restart" else []
        for service in stopped:
            (down.discard if step.heal else down.add)(service)
        result.applied.append({"key": step.fault.key, "heal": step.heal, "t": round(t, 3),
                               "what": step.describe()})


def _report_exits(st: dict, down: set[str], reported: set[str], result: Result, scale: float) -> None:
    """Say once about each container that exited on its own (the monitor's exit ends the run)."""
    for service, (state, code) in sorted(st.items()):
        # the monitor's exit ends the run, and the recorder ends after it (with status 0)
        if state == "exited" and service not in down | reported | {"monitor"} and (service, code) != ("recorder", 0):
            reported.add(service)
            t = "" if result.epoch is None else f" at sim time {(time.time() - result.epoch) * scale:.1f} s"
            result.exited_early.append(f"{service} exited with code {code}{t}")
            say(f"{result.exited_early[-1]} (its log will be in logs/{service}.log)")


def _finish(prepared: Prepared, plan: cp.Plan, project: str, work: Path, out: Path, result: Result) -> int:
    s = prepared.scenario
    summary_path = work / "summary.json"
    try:
        data = json.loads(summary_path.read_text())
    except (OSError, ValueError):
        say(f"no summary was written (see {work / 'logs' / 'monitor.log'}); partial results in {work}")
        return 1
    tol = s.spec.tolerances
    report = []
    if prepared.schedule:
        series = recovery.read(work / "recording.rrd")
        report = recovery.report(series, prepared.schedule, tol.path, tol.coord)
    data["containers"] = {
        "project": project,
        "sites": {x.name: list(x.robots) for x in plan.sites},
        "exited_early": result.exited_early,
        "faults_applied": result.applied,
        "recovery": report,
        "logs": "logs/",
    }
    summary_path.write_text(json.dumps(data, indent=2) + "\n")
    publish(work, out)
    print(json.dumps({k: data[k] for k in ("scenario", "mode", "robots", "sim_time", "final", "converged_at",
                                            "tolerances", "agents") if k in data}, indent=2))
    m = data.get("messages", {})
    lat = m.get("latency_ms") or {}
    print(f"messages: {m.get('sent')} sent, {m.get('received')} received, {m.get('lost')} lost, "
          f"{m.get('dropped_by_faults')} dropped by faults, {m.get('rejected')} rejected; "
          f"latency p50 {lat.get('p50')} ms, p99 {lat.get('p99')} ms")
    for r in report:
        back = ("not back within tolerance" if r["back_within_tolerance_at"] is None else
                f"back within tolerance at t = {r['back_within_tolerance_at']:.1f} s "
                f"({r['recovery_s']:.1f} s after the heal)")
        if r["heals_at"] is None:
            back = "never healed"
        print(f"{r['key']}: {r['fault']}: peak path error {r['peak_path_error']:.3g} m, "
              f"coordination {r['peak_coord_error']:.3g}; {back}")
    print(f"summary: {out / 'summary.json'}")
    print(f"recording: {out / 'recording.rrd'}")
    if plan.mcap and (out / "run.mcap").is_file():
        print(f"log: {out / 'run.mcap'} (and the ROS 2 bag {out / 'run.ros2.mcap'})")
    print(f"logs: {out / 'logs'}")
    return 0
