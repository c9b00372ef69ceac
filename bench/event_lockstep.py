"""The fleet's real loops in one process, in lock step (dgvf.runtime.lockstep), to tune network.event.* quickly.

    python bench/event_lockstep.py paper-formation [--duration 60] [--set KEY=VALUE ...]

Every agent, the target and the monitor run on one virtual clock with the code of the real
processes, over an in-memory bus (no loss, no load); converged_at and the final errors are the
monitor's, as in `dgvf run`'s summary. It prints periodic and event side by side (``--set`` goes
to both). The numbers are the rule's, not the machine's (bench/event_trigger.py measures real runs).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from dgvf.runtime.lockstep import Lockstep


def run(name: str, overrides: list[str], duration: float) -> dict:
    options = [*overrides, f"duration={duration}"]
    fleet = Lockstep(name, options)
    summary = fleet.run()
    summary["sent"] = sum(a.sent for a in fleet.agents)
    summary["why"] = sum((a.trigger.why for a in fleet.agents if a.trigger is not None), start=Counter())
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--event-only", action="store_true")
    args = ap.parse_args()
    base = None
    for trigger in (["event"] if args.event_only else ["periodic", "event"]):
        t0 = time.perf_counter()
        r = run(args.scenario, [*args.set, f"network.trigger={trigger}"], args.duration)
        if base is None:
            base = r
        f = r["final"]
        conv, conv0 = r["converged_at"], base["converged_at"]
        print(f"{args.scenario} {trigger}: sent {r['sent']} ({100 * (1 - r['sent'] / base['sent']):.1f} % fewer; "
              f"{dict(r['why'])}), converged at {conv} (x{(conv / conv0) if conv and conv0 else float('nan'):.2f}), "
              f"final path {f['path_error_max']}, coord {f['coord_error_max']} "
              f"[{time.perf_counter() - t0:.0f} s]", flush=True)


if __name__ == "__main__":
    main()
