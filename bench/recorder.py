"""What the message log costs: `dgvf run` with the recorder (the default) against `--no-mcap`.

    python bench/recorder.py [--scenario paper-enclosing] [--duration 30] [--window 15]
                             [--rounds 3] [--input-log-only]

Each round runs the scenario twice, with and without the log (which first alternates). Over a steady window
(from a third of the run) it reads the scheduler's own runtime of every thread
(/proc/PID/task/*/schedstat, ns: this kernel's tick-sampled utime does not serve, see
docs/performance.md) of the recorder and of the agents (whose input logs are the other cost),
and the machine's busy fraction from /proc/stat. After the run: the log's size (run.mcap and
run.ros2.mcap) per robot and simulated minute. Medians over the rounds are printed, and last
the agents' input log alone, in-process (``--input-log-only``: only that).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from agents import cpu_times

from dgvf.core.scenario import load
from dgvf.runtime.harness import LiveRun, wait_until


def runtime_ns(pid: int) -> int:
    """The scheduler's runtime of every thread of ``pid`` (0 once it is gone)."""
    total = 0
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            total += int((task / "schedstat").read_text().split()[0])
    except (OSError, ValueError):
        pass
    return total


def pid_in(log: Path) -> int | None:
    text = log.read_text() if log.exists() else ""
    if "running as pid " not in text:
        return None
    return int(text.split("running as pid ")[1].split()[0].rstrip(":"))


def one_run(scenario: str, duration: float, window: float, logged: bool, out: Path) -> dict:
    s = load(scenario)
    args = [scenario, "--duration", repr(duration), *([] if logged else ["--no-mcap"])]
    with LiveRun(args, out) as run:
        logs = out / "logs"
        names = [f"agent-{i}" for i in range(s.count)] + (["recorder"] if logged else [])
        assert wait_until(lambda: all(pid_in(logs / f"{n}.log") for n in names), 120), run.err.read_text()
        pids = {n: pid_in(logs / f"{n}.log") for n in names}
        time.sleep(duration / 3)                      # past the start (wall = simulated time here)
        busy0, total0 = cpu_times()
        before = {n: runtime_ns(p) for n, p in pids.items()}
        time.sleep(window)
        after = {n: runtime_ns(p) for n, p in pids.items()}
        busy1, total1 = cpu_times()
        code, summary, _ = run.wait(duration + 120)
    assert code == 0, (code, run.err.read_text()[-2000:])
    ticks = window * s.spec.network.rate_hz
    agents = sum(after[n] - before[n] for n in names if n.startswith("agent-")) / s.count / ticks
    row = {"machine_busy": (busy1 - busy0) / (total1 - total0),
           "agent_ms_per_tick": agents * 1e-6, "sent": summary["messages"]["sent"]}
    if logged:
        row["recorder_cpu"] = (after["recorder"] - before["recorder"]) * 1e-9 / window
        size = sum((out / f).stat().st_size for f in ("run.mcap", "run.ros2.mcap"))
        row["mb_per_robot_minute"] = size / 1e6 / s.count / (duration / 60)
        row["ros2_share"] = (out / "run.ros2.mcap").stat().st_size / size
    return row


def input_log_us_per_tick(taken: int, ticks_per_message: int, repeats: int = 20000) -> float:
    """One agent's input log in-process: µs per tick to name ``taken`` messages and send the log
    every ``ticks_per_message`` ticks (the fleet's runs cannot resolve a cost this small)."""
    from dgvf.agent.inputs import InputLog
    from dgvf.runtime import protocol as P

    payload = P.encode(P.Coord(P.VERSION, 1, 0xDEADBEEF, 12345, 1.0, 1.7e9, [0.5, 1.5]))

    class Ring:
        def payloads(self) -> list[bytes]:
            return [payload] * taken

    log = InputLog(0, 1)
    ring = log.wrap(Ring(), 1)
    start = time.perf_counter()
    for k in range(repeats):
        log.begin(k, 1.7e9 + k)
        ring.payloads()
        if k % ticks_per_message == 0:
            log.payload()
    return (time.perf_counter() - start) / repeats * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper-enclosing")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--window", type=float, default=15.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--input-log-only", action="store_true")
    a = ap.parse_args()
    s = load(a.scenario)
    if not a.input_log_only:
        fleet(a, s)
    taken = max(len(nb) for nb in s.graph.neighbours) + 1   # the neighbours' and the target's messages
    rate = round(s.spec.network.rate_hz)
    cost = statistics.median(input_log_us_per_tick(taken, rate) for _ in range(5))
    print(f"input log alone, in-process: {cost:.1f} us per tick ({taken} messages a tick, sent every {rate} ticks)")


def fleet(a, s) -> None:
    """The runs with and without the log, alternately, and their table."""
    rows: dict[bool, list[dict]] = {True: [], False: []}
    with tempfile.TemporaryDirectory(prefix="dgvf-bench-recorder-") as tmp:
        for r in range(a.rounds):
            for logged in (True, False) if r % 2 == 0 else (False, True):   # alternately first
                rows[logged].append(one_run(a.scenario, a.duration, a.window, logged, Path(tmp) / f"{r}-{logged}"))
                print(f"round {r + 1} {'log' if logged else 'no log'}: {json.dumps(rows[logged][-1])}",
                      file=sys.stderr, flush=True)

    def med(logged: bool, key: str) -> float:
        return statistics.median(row[key] for row in rows[logged])

    print(f"{a.scenario}: {s.count} robots at {s.spec.network.rate_hz:g} Hz, {a.duration:g} s runs, "
          f"a {a.window:g} s window, median of {a.rounds} rounds")
    print("| | without the log | with the log |")
    print("|---|---|---|")
    print(f"| machine busy (2 cores) | {med(False, 'machine_busy'):.1%} | {med(True, 'machine_busy'):.1%} |")
    print(f"| agent CPU per tick (ms) | {med(False, 'agent_ms_per_tick'):.3f} | {med(True, 'agent_ms_per_tick'):.3f} |")
    print(f"| recorder CPU (of one core) | - | {med(True, 'recorder_cpu'):.1%} |")
    print(f"| log size (MB per robot-minute) | - | {med(True, 'mb_per_robot_minute'):.3f} "
          f"({med(True, 'ros2_share'):.0%} of it the ROS 2 bag) |")


if __name__ == "__main__":
    main()
