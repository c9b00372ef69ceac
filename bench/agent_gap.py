"""Where the CPU between a bare Zenoh agent and dgvf's agent goes, one Zenoh feature at a time.

    python bench/agent_gap.py [--sizes 40 82] [--rate 50] [--window 10] [--rounds 2] [--no-ladder] [--perf]

For each fleet size, alternately (``--rounds`` times; medians are reported): the bare agent
(bench/bare_agent.py), then the bare agent with dgvf's Zenoh-side features added one by one
(``--with``: drain, command, telemetry, token, imports; see that file), then N `dgvf agent`
processes of bench/ring-fleet.toml with a router and the monitor, as bench/agents.py runs them.
Prints, per step, the agents' CPU per tick by the scheduler, its ratio to the bare agent's, what
the step added, and the memory per agent. What is left between the last bare step and dgvf is
the agent's own Python work (bench/agent_tick.py measures it without the network).

``--perf`` also samples the whole machine with `perf record` (cpu-clock, 499 Hz) over each window
and splits every agent's CPU per tick by where it ran: the Python interpreter (libpython), the
compiled extension modules, Zenoh's library, the kernel, libc and the rest (needs perf: Debian's
linux-perf). ``--no-ladder`` runs only the bare agent and dgvf's.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
from pathlib import Path

from agents import PROFILE_PARTS, run_bare, run_dgvf
from bare_agent import FEATURES

HERE = Path(__file__).resolve().parent
LADDER = tuple(FEATURES[:i] for i in range(len(FEATURES) + 1))  # none, then one more at each step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[40, 82])
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--window", type=float, default=10.0)
    ap.add_argument("--warmup", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="for the dgvf runs")
    ap.add_argument("--no-ladder", action="store_true", help="only the bare agent and dgvf's")
    ap.add_argument("--perf", action="store_true", help="split each agent's CPU by library with perf")
    args = ap.parse_args()
    if args.perf and shutil.which("perf") is None:
        raise SystemExit("error: --perf needs perf (Debian: apt install linux-perf)")
    ladder = LADDER[:1] if args.no_ladder else LADDER
    tmp = Path(tempfile.mkdtemp(prefix="dgvf-gap-"))
    print(f"# {os.cpu_count()} cores; {args.rate:g} Hz; window {args.window:g} s after {args.warmup:g} s; "
          f"medians of {args.rounds} rounds; logs in {tmp}", flush=True)
    print("| N | agent | ms CPU/tick (scheduler) | ratio to bare | step adds (ms) | on time | RSS / PSS (MB) |")
    print("|---|---|---|---|---|---|---|")
    splits = []
    for n in args.sizes:
        runs: dict[str, list[dict]] = {}
        for _ in range(args.rounds):  # alternate, so drifts in the machine's load hit every step
            for features in ladder:
                name = "bare" + "".join(f" +{f}" for f in features)
                profile = tmp / f"perf-{n}-{len(features)}.data" if args.perf else None
                runs.setdefault(name, []).append(run_bare(n, args.rate, args.warmup, args.window, tmp, features,
                                                          profile))
            profile = tmp / f"perf-{n}-dgvf.data" if args.perf else None
            runs.setdefault("dgvf agent", []).append(
                run_dgvf(n, args.rate, args.warmup, args.window, tmp, str(HERE / "ring-fleet.toml"),
                         [f"groups[0].count={n}", *args.set], profile=profile))
        if args.perf:
            splits.append((n, {name: {part: statistics.median(r["split"][part] for r in rs) for part in PROFILE_PARTS}
                               for name, rs in runs.items()}))
        base = previous = None
        for name, rs in runs.items():
            ms = statistics.median(r["sched_ms_per_tick"] for r in rs)
            on_time = statistics.median(r["on_time"] for r in rs)
            rss = statistics.median(r["rss"] for r in rs)
            pss = statistics.median(r["pss"] for r in rs)
            base = ms if base is None else base
            step = "" if previous is None else f"{ms - previous:+.3f}"
            print(f"| {n} | {name} | {ms:.3f} | {ms / base:.2f} | {step} | {on_time:.2f} % | {rss:.1f} / {pss:.1f} |",
                  flush=True)
            previous = ms
    if splits:
        print("\nms of CPU per agent tick by where it ran (perf samples, medians of the rounds):\n")
        print("| N | agent | " + " | ".join(PROFILE_PARTS.values()) + " | total |")
        print("|---|---|" + "---|" * (len(PROFILE_PARTS) + 1))
        for n, by_agent in splits:
            for name, split in by_agent.items():
                print(f"| {n} | {name} | " + " | ".join(f"{split[p]:.3f}" for p in PROFILE_PARTS)
                      + f" | {sum(split.values()):.3f} |", flush=True)


if __name__ == "__main__":
    main()
