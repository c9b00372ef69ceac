"""Fault -> outcome, one `dgvf run` per row, for docs/reliability.md.

    python bench/reliability.py [--only NAME ...] [--duration 30]

Every row runs paper-experiment-circle (paper-enclosing for the partition) with every robot its
own process, a real router and the monitor, and injects one fault at t = 10 s: a scheduled
process fault executed by the launcher with real signals, a scheduled network fault, or an
attack from a plain Zenoh client (dgvf.runtime.redteam) that speaks the wire format. Printed:
when it healed (the attack ended), the first sample after that in which a robot reported, when
the fleet was back within tolerance (the first sample from which every later one is within
tolerance), the final errors, the share of real messages lost, what the links into robot 2's
receivers from the other robots received and their information age p99 (a flood on robot 2's key
must not starve them), the messages the fleet refused, by reason, and whether any process ended.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dgvf.monitor.series import read
from dgvf.runtime.harness import LiveRun, ask_epoch, wait_sim

CIRCLE = "paper-experiment-circle"


def schedule(*entries: str) -> list[str]:
    return ["--set", f"faults.schedule=[{', '.join(entries)}]"]


CASES = {
    "none": dict(args=[]),
    "kill -9 robot 2, restart after 3 s": dict(args=schedule("{kind='kill', at=10.0, duration=3.0, robots=[2]}")),
    "SIGSTOP robot 2 for 5 s": dict(args=schedule("{kind='pause', at=10.0, duration=5.0, robots=[2]}")),
    "router kill -9, restart after 3 s": dict(args=schedule("{kind='router_restart', at=10.0, duration=3.0}")),
    "target blackout 5 s": dict(args=schedule("{kind='target_blackout', at=10.0, duration=5.0}")),
    "paper-enclosing cut into halves for 10 s": dict(
        scenario="paper-enclosing", duration=50.0, at=25.0,
        args=schedule("{kind='partition', at=25.0, duration=10.0, groups=[[0,1,2,3,4],[5,6,7,8,9]]}")),
    "1. w2 = 1e308 (x10), target at (1e308, 1e308) (x10)": dict(attack="absurd"),
    "2. t_sim = 1e6 (coordination and target)": dict(attack="future"),
    "3. mirror robot 2 with w2 + 1 for 5 s": dict(attack="mirror", length=5.0),
    "3. forge robot 2 as agent-3 (--secure) for 5 s": dict(attack="forge", length=5.0, secure=True),
    "4. start signals nan, inf, now + 1e6 s": dict(attack="epoch", at=0.0),
    "5. flood: 1e5 junk messages on robot 2's key": dict(attack="flood"),
}


def attack(kind: str, session, s, epoch: float, at: float, length: float) -> float:
    """Runs the attack; returns the simulated time it ended."""
    from dgvf.runtime.redteam import Attacker

    att = Attacker(session, s.name, epoch)
    wait_sim(epoch, at)
    if kind == "absurd":
        att.absurd_coord(2, count=10)
        att.pose(s.spec.target.name, [1e308] * s.n, count=10)
    elif kind == "future":
        att.future_coord(2, [0.0, s.w2_ref[2] + s.spec.speeds.w2 * 1e6], t_sim=1e6)
        att.pose(s.spec.target.name, list(s.target_motion.position(1e6)), t_sim=1e6)
    elif kind == "mirror":
        att.mirror(2, (0.0, 1.0), duration=length)
    elif kind == "forge":
        end = time.time() + length
        while time.time() < end:
            t = att.now()
            att.future_coord(2, [0.0, s.w2_ref[2] + s.spec.speeds.w2 * t + 1.0], t_sim=t)
            time.sleep(1.0 / 30)
    elif kind == "flood":
        att.flood(2, count=100_000)
    att.close()
    return att.now()


def case(name: str, spec: dict, duration: float, out: Path) -> dict:
    import zenoh

    from dgvf.core.scenario import load
    from dgvf.runtime import security
    from dgvf.runtime.net import open_session
    from dgvf.runtime.redteam import NOT_A_TIME, Attacker, far_future_epoch

    scenario = spec.get("scenario", CIRCLE)
    T = spec.get("duration", duration)
    s = load(scenario)
    args = [scenario, "--duration", str(T), *spec.get("args", [])]
    if spec.get("secure"):
        args.append("--secure")
    run = LiveRun(args, out)
    ended = None
    try:
        kind = spec.get("attack")
        if kind is not None:
            endpoint = run.endpoint()
            creds = None
            if spec.get("secure"):
                for _ in range(200):
                    if (out / "credentials" / "agent-3.key").exists():
                        break
                    time.sleep(0.05)
                creds = security.Credentials(out / "credentials", "agent-3")
            session = open_session("client", [endpoint], credentials=creds)
            try:
                if kind == "epoch":
                    fake = Attacker(session, s.name)
                    fake.fake_epoch([*NOT_A_TIME, far_future_epoch()])
                    ended = 0.0
                epoch = ask_epoch(session, s.name)
                if kind != "epoch":
                    ended = attack(kind, session, s, epoch, spec.get("at", 10.0), spec.get("length", 0.0))
                else:
                    wait_sim(epoch, T)
                    fake.close()
            finally:
                session.close()
        code, summary, _ = run.wait(T + 180)
    except (zenoh.ZError, AssertionError) as e:
        run.stop()
        return {"case": name, "error": str(e)}
    finally:
        run.stop()
    tol = summary["tolerances"]
    t, path, coord = (np.array(v) for v in read(out / "recording.rrd").maxima())
    ok = (path <= tol["path"]) & (coord <= tol["coord"])
    faults = summary.get("faults", [])
    healed = faults[0]["healed_at"] if faults else ended
    back = None
    if healed is not None:
        for j in range(len(t)):
            if t[j] >= healed - 1e-9 and ok[j:].all():
                back = float(t[j])
                break
    died = summary["processes"]["died"]
    reported = t[(t >= (healed if healed is not None else math.inf) - 1e-9) & np.isfinite(path)]
    m = summary["messages"]
    # the links into robot 2's receivers from everyone else: what a flood on robot 2's key costs them
    receivers = s.graph.out_neighbours[2]
    others = [v for k, v in m["links"].items() if int(k.split("->")[1]) in receivers and k.split("->")[0] != "2"]
    return {"case": name, "scenario": scenario, "status": summary["status"], "exit": code,
            "healed_at": healed, "back_within_tolerance_at": back,
            # the first sample with a report after the heal, and the share of real messages lost
            "first_report_after_heal": float(reported[0]) if reported.size else None,
            "lost_pct": 100.0 * m["lost"] / max(1, m["received"] + m["lost"]),
            "others_received": sum(v["received"] for v in others),
            "others_age_p99_ms": max((v["age_ms"]["p99"] for v in others), default=None),
            "path": summary["final"]["path_error_max"], "coord": max(c for c in summary["final"]["coord_error_max"]
                                                                     if c is not None),
            "rejected": summary["messages"]["rejected_by_reason"], "died": died,
            "converged_at": summary["converged_at"], "restarts": summary["agents"]["restarts"]}


def cell(v, fmt="{:.1f}"):
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="substrings of the case names to run")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--json", type=Path, help="also write the rows here")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="dgvf-reliability-") as tmp:
        for j, (name, spec) in enumerate(CASES.items()):
            if args.only and not any(o in name for o in args.only):
                continue
            t0 = time.monotonic()
            row = case(name, spec, args.duration, Path(tmp) / f"case-{j}")
            print(f"{name}: {json.dumps(row)} ({time.monotonic() - t0:.0f} s)", file=sys.stderr, flush=True)
            rows.append(row)
    print("| fault | scenario | healed at (s) | first report after it (s) | back within tolerance at (s) | "
          "final path error (m) | final coord error | real messages lost (%) | other links into robot 2's "
          "receivers: received, age p99 (ms) | rejected by reason | processes that ended |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| {r['case']} | error: {r['error']} | | | | | | | | | |")
            continue
        rejected = ", ".join(f"{k}: {v}" for k, v in r["rejected"].items()) or "none"
        died = "; ".join(r["died"]) or "none"
        print(f"| {r['case']} | {r['scenario']} | {cell(r['healed_at'])} | {cell(r['first_report_after_heal'])} | "
              f"{cell(r['back_within_tolerance_at'])} | {cell(r['path'], '{:.1e}')} | {cell(r['coord'], '{:.1e}')} | "
              f"{cell(r['lost_pct'], '{:.2f}')} | {r['others_received']}, {cell(r['others_age_p99_ms'])} | "
              f"{rejected} | {died} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
