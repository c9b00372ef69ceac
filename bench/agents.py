"""dgvf's agent processes on this machine against bare zenoh-python agents, in one run.

    python bench/agents.py [--sizes 10 20 40 82] [--rates 25 50] [--window 15] [--rounds 2]
                           [--no-formation] [--set KEY=VALUE ...] [--trigger periodic|event]
                           [--formation-rate 25] [--no-bare] [--agent-start fork|exec]

For each fleet size N and rate, alternately (``--rounds`` times; medians are reported):
- bare: N bench/bare_agent.py processes (put 32 bytes, poll two ring neighbours) and a router;
- dgvf: N `dgvf agent` processes of bench/ring-fleet.toml (a ring, so two neighbours too), a
  router, and `dgvf monitor` (summary only);
and finally paper-formation's 82 agents (a circulant graph, four neighbours each) at 25 Hz
(``--formation-rate``). ``--trigger event`` runs every dgvf fleet with network.trigger = event
(docs/runtime.md); ``--no-bare`` leaves the bare agents out (their columns read "-").

Measured over a steady window after a warm-up: the machine's busy fraction from /proc/stat
deltas without steal time (docs/performance.md says why both are read); the agents' CPU per tick from the scheduler's
own runtime of every thread (/proc/PID/task/*/schedstat); ticks on time (started within half a
period of their deadline); the information age of neighbour values (p50, p99); memory per agent
(RSS and PSS).

Why two CPU measures: this kernel accounts /proc/stat (and utime/stime) by sampling the task
running at each 4 ms timer tick (CONFIG_TICK_CPU_ACCOUNTING, HZ = 250). Agents all wake on one
20 or 40 ms grid, a multiple of the tick, so a small fleet's burst of work can sit between
samples run after run (or on them): 10 agents at 50 Hz read 1 % to 18 % busy in different runs.
The scheduler's runtime is kept in nanoseconds at every switch and does not alias; the ratio
of dgvf to bare uses it.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dgvf.runtime.net import free_port

HERE = Path(__file__).resolve().parent
DGVF = [sys.executable, "-m", "dgvf.cli"]


def cpu_times() -> tuple[float, float]:
    """(busy, total) jiffies over all cores.

    Busy is user + nice + system + irq + softirq. Steal (time the hypervisor gave to other
    tenants) and idle/iowait are not busy; counting steal doubled the noise on this machine.
    """
    with open("/proc/stat") as fh:
        user, nice, system, idle, iowait, irq, softirq, steal = (float(v) for v in fh.readline().split()[1:9])
    busy = user + nice + system + irq + softirq
    return busy, busy + idle + iowait + steal


def sched_cpu(pids: list[int]) -> float:
    """Seconds on a CPU of every thread of these processes, by the scheduler's clock."""
    total = 0
    for pid in pids:
        for path in Path(f"/proc/{pid}/task").glob("*/schedstat"):
            with contextlib.suppress(OSError, ValueError, IndexError):  # a thread that just exited
                total += int(path.read_text().split()[0])
    return total / 1e9


def proc_cpu(pid: int) -> float:
    """utime + stime of one process, seconds (used only for the monitor's share)."""
    try:
        parts = open(f"/proc/{pid}/stat").read().rsplit(") ", 1)[1].split()
        return (float(parts[11]) + float(parts[12])) / os.sysconf("SC_CLK_TCK")
    except OSError:
        return 0.0


def memory_mb(pids: list[int]) -> tuple[float, float]:
    rss, pss = [], []
    for pid in pids:
        try:
            for line in open(f"/proc/{pid}/smaps_rollup"):
                if line.startswith("Rss:"):
                    rss.append(float(line.split()[1]) / 1024)
                elif line.startswith("Pss:"):
                    pss.append(float(line.split()[1]) / 1024)
        except OSError:
            continue
    return (statistics.median(rss) if rss else float("nan"), statistics.median(pss) if pss else float("nan"))


def start_router(log: Path):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    fh = open(log, "wb")
    router = subprocess.Popen([*DGVF, "router", "--listen", endpoint], stdout=fh, stderr=subprocess.STDOUT)
    deadline = time.time() + 20
    while time.time() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return router, endpoint
        time.sleep(0.05)
    raise RuntimeError("router did not start")


def stop_all(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


# perf's samples by the library they fell in
PROFILE_PARTS = {"python": "the Python interpreter (libpython)",
                 "extensions": "compiled extension modules (msgspec, math, ...)",
                 "zenoh": "Zenoh (zenoh.abi3.so)", "kernel": "the kernel", "other": "libc and the rest"}
PERF_HZ = 499  # not a multiple of the agents' rates, so the samples do not alias with their grid


def profile_part(dso: str) -> str:
    name = dso.removesuffix(" (deleted)").rsplit("/", 1)[-1]
    if name.startswith(("libpython", "python")):
        return "python"
    if ".cpython-" in name:
        return "extensions"
    if name.startswith("zenoh"):
        return "zenoh"
    if name.startswith("[") and name != "[vdso]":  # the kernel and its modules; the vdso runs in user space
        return "kernel"
    return "other"


def perf_split(data: Path, pids: list[int], ticks: float) -> dict[str, float]:
    """ms of CPU per agent tick, by PROFILE_PARTS, from `perf record -a` samples of these processes."""
    wanted = set(pids)
    out = subprocess.run(["perf", "script", "-i", str(data), "-F", "pid,ip,dso"], capture_output=True, text=True,
                         check=True).stdout
    counts = dict.fromkeys(PROFILE_PARTS, 0)
    for line in out.splitlines():  # "PID IP (DSO)"
        pid, _ip, dso = [*line.split(None, 2), "", ""][:3]
        if pid.isdigit() and int(pid) in wanted:
            counts[profile_part(dso.strip().removeprefix("(").removesuffix(")"))] += 1
    return {part: c / PERF_HZ * 1000 / ticks for part, c in counts.items()}


def window(start: float, seconds: float, agents: list[int], extra_pid: int | None = None,
           profile: Path | None = None):
    """Over [start, start + seconds]: the machine's busy fraction, the agents' CPU seconds per
    second by the scheduler, and one more process's share (tick-accounted, the monitor's).
    With ``profile``, `perf record` samples the whole machine into that file meanwhile."""
    time.sleep(max(0.0, start - time.time()))
    b0, t0 = cpu_times()
    s0, w0 = sched_cpu(agents), time.monotonic()
    p0 = proc_cpu(extra_pid) if extra_pid else 0.0
    # -B: no build-id pass at the end, which would fall in the next reading of /proc/stat
    perf = None
    if profile is not None:
        perf = subprocess.Popen(["perf", "record", "-q", "-B", "-e", "cpu-clock", "-F", str(PERF_HZ), "-a",
                                 "-o", str(profile), "--", "sleep", str(seconds)], stdout=subprocess.DEVNULL)
    time.sleep(seconds)
    if perf is not None:
        try:
            if perf.wait(timeout=60) != 0:
                raise RuntimeError(f"perf record failed ({perf.returncode})")
        finally:
            if perf.poll() is None:
                perf.kill()
    b1, t1 = cpu_times()
    s1, w1 = sched_cpu(agents), time.monotonic()
    p1 = proc_cpu(extra_pid) if extra_pid else 0.0
    ncpu = os.cpu_count() or 1
    wall = (t1 - t0) / ncpu / os.sysconf("SC_CLK_TCK")
    return (b1 - b0) / (t1 - t0), (s1 - s0) / (w1 - w0), (p1 - p0) / wall if wall > 0 else 0.0


def quantiles(values: list[float]) -> tuple[float, float]:
    if not values:
        return float("nan"), float("nan")
    v = sorted(values)
    return v[len(v) // 2], v[min(len(v) - 1, int(0.99 * len(v)))]


def run_bare(n: int, rate: float, warmup: float, seconds: float, tmp: Path, features: tuple[str, ...] = (),
             profile: Path | None = None) -> dict:
    router, endpoint = start_router(tmp / "bare-router.log")
    epoch = time.time() + 3.0 + 0.06 * n
    duration = warmup + seconds + 2.0
    agents = [subprocess.Popen([sys.executable, str(HERE / "bare_agent.py"), str(i), str(n), str(rate),
                                endpoint, repr(epoch), repr(duration), *(["--with", *features] if features else [])],
                               stdout=subprocess.PIPE)
              for i in range(n)]
    try:
        busy, sched, _ = window(epoch + warmup, seconds, [p.pid for p in agents], profile=profile)
        rss, pss = memory_mb([p.pid for p in agents])
        results = [json.loads(p.communicate(timeout=60)[0]) for p in agents]
    finally:
        stop_all([*agents, router])
    ticks = sum(r["ticks"] for r in results)
    late = sum(r["late"] for r in results)
    ages = [a * 1000 for r in results for a in r["ages"]]
    p50, p99 = quantiles(ages)
    ncpu = os.cpu_count() or 1
    return {"busy": busy, "ms_per_tick": busy * ncpu / (n * rate) * 1000,
            "sched_ms_per_tick": sched / (n * rate) * 1000,
            "on_time": 100 * (ticks - late) / ticks,
            "age_p50": p50, "age_p99": p99, "rss": rss, "pss": pss,
            **({"split": perf_split(profile, [p.pid for p in agents], n * rate * seconds)} if profile else {})}


def run_dgvf(n: int, rate: float, warmup: float, seconds: float, tmp: Path, scenario: str,
             overrides: list[str], fork: bool = True, profile: Path | None = None) -> dict:
    router, endpoint = start_router(tmp / "dgvf-router.log")
    epoch = time.time() + 4.0 + 0.25 * n  # every agent process must be up by then
    T = (warmup + seconds + 2.0)
    sets, settings = [], [*overrides, f"network.rate_hz={rate}", f"duration={T}"]
    for o in settings:
        sets += ["--set", o]
    common = ["--scenario", scenario, "--connect", endpoint, "--epoch", repr(epoch), *sets]
    summary = tmp / f"summary-{n}-{rate}.json"
    monitor = subprocess.Popen([*DGVF, "monitor", *common, "--no-status", "--until", repr(T), "--summary",
                                str(summary)], stdout=subprocess.DEVNULL, stderr=open(tmp / "monitor.log", "wb"))
    agents = []
    try:
        if fork:  # as `dgvf run` starts agents (--agent-start fork, its default)
            from dgvf.runtime.forkserver import ForkServer

            server = ForkServer(dict(os.environ), tmp / "forkserver.log", scenario, settings)
            try:
                for i in range(n):
                    agents.append(server.start(["agent", "--id", str(i), *common], tmp / f"agent-{i}.log"))
            finally:
                server.close()
        else:
            agents += [subprocess.Popen([*DGVF, "agent", "--id", str(i), *common], stdout=subprocess.DEVNULL,
                                        stderr=open(tmp / f"agent-{i}.log", "wb")) for i in range(n)]
        busy, sched, monitor_share = window(epoch + warmup, seconds, [p.pid for p in agents], monitor.pid,
                                            profile)
        rss, pss = memory_mb([p.pid for p in agents])
        monitor.wait(timeout=T + 60)
        data = json.loads(summary.read_text())
    finally:
        stop_all([*agents, monitor, router])
    late_starts = [i for i in range(n) if "from tick 0;" not in (tmp / f"agent-{i}.log").read_text()]
    m = data["messages"]
    ncpu = os.cpu_count() or 1
    return {"busy": busy, "ms_per_tick": busy * ncpu / (n * rate) * 1000,
            "agents_ms_per_tick": max(0.0, busy * ncpu - monitor_share) / (n * rate) * 1000,
            "sched_ms_per_tick": sched / (n * rate) * 1000,
            "on_time": m["ticks"]["on_time_pct"], "skipped": m["ticks"]["skipped"],
            "age_p50": m["information_age_ms"]["p50"], "age_p99": m["information_age_ms"]["p99"],
            "rss": rss, "pss": pss, "late_starts": len(late_starts),
            "path_error": data["final"]["path_error_max"],
            "sent_per_s": m["sent"] / n / max(data["sim_time"], 1e-9),  # coordination messages per agent
            **({"split": perf_split(profile, [p.pid for p in agents], n * rate * seconds)} if profile else {})}


def print_header() -> None:
    print("| N | rate | machine busy: bare / dgvf | agent ms CPU/tick (scheduler): bare / dgvf | ratio | "
          "ms CPU/tick (/proc/stat): bare / dgvf agents | on time: bare / dgvf | "
          "age p50/p99 (ms): bare / dgvf | RSS / PSS per agent (MB): bare / dgvf | dgvf messages per agent per s |",
          flush=True)
    print("|---|---|---|---|---|---|---|---|---|---|", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[10, 20, 40, 82], help="none: only the formation")
    ap.add_argument("--rates", type=float, nargs="+", default=[25.0, 50.0])
    ap.add_argument("--window", type=float, default=15.0)
    ap.add_argument("--warmup", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=2, help="alternations of bare and dgvf per configuration")
    ap.add_argument("--no-formation", action="store_true")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override for the dgvf runs (repeatable), e.g. network.telemetry_hz=0.5")
    ap.add_argument("--trigger", choices=["periodic", "event"], default="periodic",
                    help="network.trigger of every dgvf run (the ring fleets and the formation)")
    ap.add_argument("--formation-rate", type=float, default=25.0, help="paper-formation's rate (Hz)")
    ap.add_argument("--no-bare", action="store_true", help="dgvf fleets only")
    ap.add_argument("--agent-start", choices=["fork", "exec"], default="fork",
                    help="how dgvf's agents start: forked from a fork server, as `dgvf run` does by "
                         "default, or each its own `dgvf agent` program (the tables before 2026-12-15)")
    args = ap.parse_args()
    trigger = [f"network.trigger={args.trigger}"]
    fork = args.agent_start == "fork"
    tmp = Path(tempfile.mkdtemp(prefix="dgvf-bench-"))
    print(f"# {os.cpu_count()} cores; window {args.window:g} s after {args.warmup:g} s warm-up; "
          f"machine busy from /proc/stat; trigger {args.trigger}; dgvf agents started by {args.agent_start}; "
          f"logs in {tmp}", flush=True)
    if args.sizes:
        print_header()
    ring = str(HERE / "ring-fleet.toml")
    def median(runs):
        if not runs:
            return None
        return {k: statistics.median(r[k] for r in runs) for k in runs[0]}

    def bare_cols(b, d):
        if b is None:
            return [f"- / {100 * d['busy']:.0f} %", f"- / {d['sched_ms_per_tick']:.3f}", "-",
                    f"- / {d['agents_ms_per_tick']:.3f}", f"- / {d['on_time']:.2f} %",
                    f"- / {d['age_p50']:.0f}/{d['age_p99']:.0f}", f"- / {d['rss']:.1f}/{d['pss']:.1f}"]
        return [f"{100 * b['busy']:.0f} % / {100 * d['busy']:.0f} %",
                f"{b['sched_ms_per_tick']:.3f} / {d['sched_ms_per_tick']:.3f}",
                f"{d['sched_ms_per_tick'] / b['sched_ms_per_tick']:.2f}",
                f"{b['ms_per_tick']:.3f} / {d['agents_ms_per_tick']:.3f}",
                f"{b['on_time']:.2f} % / {d['on_time']:.2f} %",
                f"{b['age_p50']:.0f}/{b['age_p99']:.0f} / {d['age_p50']:.0f}/{d['age_p99']:.0f}",
                f"{b['rss']:.1f}/{b['pss']:.1f} / {d['rss']:.1f}/{d['pss']:.1f}"]

    for rate in args.rates:
        for n in args.sizes:
            bares, dgvfs = [], []
            for _ in range(args.rounds):  # alternate, so drifts in the machine's load hit both
                if not args.no_bare:
                    bares.append(run_bare(n, rate, args.warmup, args.window, tmp))
                dgvfs.append(run_dgvf(n, rate, args.warmup, args.window, tmp, ring,
                                      [f"groups[0].count={n}", *trigger, *args.set], fork))
            b, d = median(bares), median(dgvfs)
            print(f"| {n} | {rate:g} Hz | " + " | ".join(bare_cols(b, d)) + f" | {d['sent_per_s']:.2f} |", flush=True)
    if not args.no_formation:
        rate = args.formation_rate
        d = run_dgvf(82, rate, args.warmup, args.window, tmp, "paper-formation",
                     [*(trigger if args.trigger != "periodic" else []), *args.set], fork)
        print(f"\npaper-formation, 82 agents (4 neighbours each) at {rate:g} Hz, trigger {args.trigger}: "
              f"machine busy {100 * d['busy']:.0f} %, "
              f"{d['sched_ms_per_tick']:.3f} ms CPU per agent tick by the scheduler "
              f"({d['agents_ms_per_tick']:.3f} from /proc/stat without the monitor), "
              f"ticks on time {d['on_time']:.2f} % ({d['skipped']} skipped), "
              f"information age p50 {d['age_p50']:.0f} ms, "
              f"p99 {d['age_p99']:.0f} ms, RSS / PSS per agent {d['rss']:.1f} / {d['pss']:.1f} MB, "
              f"final path error {d['path_error']:.2e} m, {d['late_starts']} agents started after the epoch, "
              f"{d['sent_per_s']:.2f} coordination messages per agent per s", flush=True)


if __name__ == "__main__":
    main()
