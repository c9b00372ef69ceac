"""Subcommands of the distributed runtime: router, agent, target, monitor, run."""

from __future__ import annotations

import argparse
from pathlib import Path

from dgvf.runtime.net import DEFAULT_ENDPOINT


def _common(p: argparse.ArgumentParser, scenario_option: bool = True) -> None:
    if scenario_option:
        p.add_argument("--scenario", required=True, help="a scenario file or a built-in name")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"Zenoh router endpoint (repeatable; default {DEFAULT_ENDPOINT})")
    p.add_argument("--time-scale", type=float, default=1.0, metavar="X",
                   help="simulated seconds per wall second (default 1)")
    p.add_argument("--epoch", type=float, help="UNIX time of simulated t = 0 (default: ask the launcher)")
    p.add_argument("--exit-with-parent", type=int, metavar="PID", help="exit when process PID is gone")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (as for `dgvf sim`)")


def _load(args):
    from dgvf.core.scenario.build import load

    return load(args.scenario, args.overrides)


def _connect(args) -> list[str]:
    return args.connect or [DEFAULT_ENDPOINT]


def _positive_scale(args) -> None:
    if args.time_scale <= 0:
        raise SystemExit("error: --time-scale must be positive")


def cmd_router(args) -> int:
    from dgvf.runtime.router import run

    return run(args.listen or [DEFAULT_ENDPOINT], args.config, args.exit_with_parent)


def cmd_agent(args) -> int:
    from dgvf.agent.main import run

    _positive_scale(args)
    return run(_load(args), args.id, _connect(args), args.epoch, args.time_scale, args.exit_with_parent)


def cmd_target(args) -> int:
    from dgvf.target.main import run

    _positive_scale(args)
    return run(_load(args), _connect(args), args.epoch, args.time_scale, args.exit_with_parent)


def cmd_monitor(args) -> int:
    from dgvf.monitor.main import run

    _positive_scale(args)
    return run(_load(args), _connect(args), record=args.record, summary=args.summary, spawn=args.spawn,
               serve=args.serve, until=args.until, parent_pid=args.exit_with_parent,
               status=not args.no_status, epoch=args.epoch, time_scale=args.time_scale)


def cmd_run(args) -> int:
    from dgvf.runtime.launch import run

    if args.time_scale <= 0:
        raise SystemExit("error: --time-scale must be positive")
    return run(args.scenario, args.overrides, duration=args.duration, time_scale=args.time_scale,
               record=args.record, summary=args.summary, out_dir=args.out, delay_ms=args.delay_ms,
               jitter_ms=args.jitter_ms, loss_pct=args.loss_pct, start_timeout=args.start_timeout)


def add_commands(sub) -> None:
    p = sub.add_parser("router", help="run an embedded Zenoh router")
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help=f"endpoint to listen on (repeatable; default {DEFAULT_ENDPOINT})")
    p.add_argument("--config", help="a Zenoh JSON5 configuration file (ACL, authentication, ...)")
    p.add_argument("--exit-with-parent", type=int, metavar="PID", help="exit when process PID is gone")
    p.set_defaults(func=cmd_router)

    p = sub.add_parser("agent", help="run one robot as its own process")
    p.add_argument("--id", type=int, required=True, help="the robot's id (0-based)")
    _common(p)
    p.set_defaults(func=cmd_agent)

    p = sub.add_parser("target", help="publish the target's pose")
    _common(p)
    p.set_defaults(func=cmd_target)

    p = sub.add_parser("monitor", help="observe a swarm: errors, statistics, Rerun recording, summary")
    _common(p)
    p.add_argument("--record", help="write a Rerun recording (.rrd) here")
    p.add_argument("--summary", help="write the summary JSON here (at the end, and every 5 s)")
    view = p.add_mutually_exclusive_group()
    view.add_argument("--spawn", action="store_true", help="open a Rerun viewer")
    view.add_argument("--serve", action="store_true", help="serve a Rerun web viewer")
    p.add_argument("--until", type=float, metavar="T", help="finish after the sample at simulated time T")
    p.add_argument("--no-status", action="store_true", help="no live status line")
    p.set_defaults(func=cmd_monitor)

    p = sub.add_parser("run", help="run a scenario with every robot its own process")
    p.add_argument("scenario", help="a scenario file or a built-in name (see `dgvf list`)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("--time-scale", type=float, default=1.0, metavar="X",
                   help="simulated seconds per wall second (default 1)")
    p.add_argument("--record", help="the Rerun recording (default OUT/recording.rrd)")
    p.add_argument("--summary", help="the summary JSON (default OUT/summary.json)")
    p.add_argument("--out", help="directory for the recording, summary and logs (default out/NAME-TIME)")
    p.add_argument("--delay-ms", type=float, help="inject this delay on every link (ms, netem's delay)")
    p.add_argument("--jitter-ms", type=float, help="... with this jitter (ms)")
    p.add_argument("--loss-pct", type=float, help="inject this loss on every link (percent)")
    p.add_argument("--start-timeout", type=float, help="seconds to wait for every agent to come up")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (as for `dgvf sim`)")
    p.set_defaults(func=cmd_run)

    from dgvf.runtime.containers.cli import add_command as add_up

    add_up(sub)
