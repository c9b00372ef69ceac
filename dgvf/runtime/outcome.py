"""What `dgvf run` tells at the end: the monitor's summary merged with the launcher's own view
(which processes died, which faults it executed), the exit status it implies, and the summary
in a few lines; and the progress line meanwhile."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from dgvf.core.scenario import Scenario

EXIT_COMPLETED, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130


def say(text: str) -> None:
    print(f"dgvf run: {text}", file=sys.stderr, flush=True)


def _fmt(v, unit: str = "") -> str:
    return "n/a" if v is None else f"{v:.2e}{unit}"


def report(data: dict) -> list[str]:
    """The summary in a few lines, with units (the JSON file has everything)."""
    f, tol, m = data["final"], data["tolerances"], data.get("messages", {})
    conv = data.get("converged_at")
    lines = [f"{data['scenario']}: {data.get('status', '?')}, {data['robots']} robots, "
             f"{data['sim_time']:.1f} s simulated",
             f"  converged at {'never' if conv is None else f'{conv:.1f} s'}; final path error "
             f"{_fmt(f['path_error_max'], ' m')} (tolerance {tol['path']:g} m), coordination error "
             f"{' / '.join(_fmt(c) for c in f['coord_error_max'])} (tolerance {tol['coord']:g})"]
    if m:
        lat, age = m["latency_ms"], m["information_age_ms"]
        lines.append(f"  messages: {m['sent']} sent, {m['received']} received, {m['lost']} lost, "
                     f"{m['dropped_by_faults']} dropped by injected faults, {m['rejected']} rejected"
                     + (f" ({', '.join(f'{k}: {v}' for k, v in m['rejected_by_reason'].items())})"
                        if m.get("rejected_by_reason") else ""))
        lines.append(f"  latency p50 {lat['p50']} ms, p99 {lat['p99']} ms; information age p50 {age['p50']} ms, "
                     f"p99 {age['p99']} ms; ticks on time {m['ticks']['on_time_pct']} %")
    a = data.get("agents", {})
    if a:
        lines.append(f"  agents: {a.get('reporting')} of {data['robots']} reporting at the end, "
                     f"{a.get('restarts')} restarts" + (f", holding: {a['holding']}" if a.get("holding") else ""))
    plant = data.get("plant")
    if plant and plant.get("heard"):
        closest = plant["closest"]
        lines.append(f"  plant ({plant['engine']}): its world at {plant['real_time_factor']:g} times real time, "
                     f"{plant['seconds_behind']} s behind the clock; closest pair "
                     + ("n/a" if closest is None else f"{closest:.3f} m at t = {plant['closest_at']:g} s")
                     + ("" if plant["collisions"] is None else
                        f"; {plant['collisions']} collisions ({plant['contact_time']:g} s touching)"))
    for rc in data.get("reconfigurations", []):
        back = rc.get("back_within_tolerance_at")
        lines.append(f"  reconfiguration {rc['seq']} ({rc['what']}): applied at {rc['applied_at']} s, within "
                     "tolerance of the new formation "
                     + ("never" if back is None else f"at {back} s ({rc['time_to_formation_s']} s after)")
                     + (f"; robots {rc['robots_not_switched']} did not switch" if rc.get("robots_not_switched")
                        else ""))
    for fault in data.get("faults", []):
        back = fault.get("back_within_tolerance_at")
        if fault["started_at"] is None:
            lines.append(f"  fault {fault['index']} ({fault['what']}): not executed")
            continue
        lines.append(f"  fault {fault['index']} ({fault['what']}): started {fault['started_at']} s, healed "
                     f"{fault['healed_at']} s, back within tolerance "
                     + ("never" if back is None else f"at {back} s ({fault['recovery_s']} s after the heal)"))
    for died in data.get("processes", {}).get("died", []):
        lines.append(f"  died: {died}")
    return lines


class LiveStatus:
    """Progress from the summary the monitor rewrites every second (rich on a terminal)."""

    def __init__(self, summary: Path, total: float):
        from dgvf.progress import Progress

        self.summary, self.total = summary, total
        self.bar = Progress("dgvf run", total, delay=0.0)
        self.last = 0.0

    def update(self, t_sim: float, up: int, count: int) -> None:
        if time.monotonic() - self.last < 0.5:
            return
        self.last = time.monotonic()
        note = f"agents {up}/{count}"
        try:
            d = json.loads(self.summary.read_text())
            conv = d.get("converged_at")
            note += (f"  path {_fmt(d['final']['path_error_max'], ' m')}  coord "
                     f"{_fmt(max((c for c in d['final']['coord_error_max'] if c is not None), default=None))}"
                     f"  converged {'-' if conv is None else f'at {conv:.1f} s'}")
        except (OSError, ValueError, KeyError, TypeError):
            pass
        self.bar.update(min(max(t_sim, 0.0), self.total), note)

    def close(self) -> None:
        self.bar.close()


def finish(s: Scenario, summary_path: Path, record: str, mcap: str | None, logs: Path, sup, executed: list,
           robots_alive: set[str], interrupted: bool, not_executed: list = ()) -> int:
    """Merge the launcher's view into the monitor's summary, print it, and choose the exit status.

    Completed means: the monitor says so, every robot runs at the end, every fault planned before
    the end was executed, and the monitor closed every sample from t = 0 to the end (the launcher
    never restarts it), so a monitor that believed another clock cannot call a short run complete."""
    try:
        data = json.loads(summary_path.read_text())
    except (OSError, ValueError):
        say(f"no summary was written (see {logs / 'monitor.log'})")
        return EXIT_INTERRUPTED if interrupted else EXIT_FAILED
    robots = {f"agent-{i}" for i in range(s.count)}
    lost = sorted(robots - robots_alive, key=lambda n: int(n.split("-")[1]))
    died = [f"{h['process']} (pid {h['pid']}) exit code {h['exit_code']} at t = {h['t']} s"
            for h in sup.history if h["event"] == "died"]
    planned = s.planned_samples(s.spec.duration)
    covered = data.get("samples", {}).get("total", 0)
    if interrupted:
        status = "interrupted"
    elif lost:
        status = "failed"
        died.append(f"not running at the end: {', '.join(lost)}")
    elif not_executed:
        status = "failed"
        say("the run ended before its schedule did: " + "; ".join(
            f"fault {a['index']} ({a['kind']}) {a['phase']} planned at t = {a['planned']} s" for a in not_executed))
    elif covered < planned:
        status = "failed"
        say(f"the monitor closed {covered} of the {planned} samples from t = 0 to {s.spec.duration:g} s: "
            "the run did not cover its time (was the monitor on another clock?)")
    elif data.get("status") != "completed":
        status = "failed"
    else:
        status = "completed"
    data["status"] = status
    data["processes"] = {"died": died, "history": sup.history, "faults_executed": executed,
                         "faults_not_executed": list(not_executed),
                         "logs": str(logs), "pids": sup.pids}
    summary_path.write_text(json.dumps(data, indent=2) + "\n")
    for line in report(data):
        print(line)
    print(f"summary: {summary_path}")
    print(f"recording: {record}")
    if mcap is not None and Path(mcap).is_file():
        from dgvf.recorder.writer import ros2_path

        print(f"log: {mcap} (and the ROS 2 bag {ros2_path(Path(mcap))})")
    return {"completed": EXIT_COMPLETED, "interrupted": EXIT_INTERRUPTED}.get(status, EXIT_FAILED)
