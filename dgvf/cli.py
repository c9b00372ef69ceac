"""The `dgvf` command. Each subcommand imports what it needs when it runs, so a robot process
(`dgvf agent`) never pays for matplotlib, rich or sympy."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key before validation, e.g. robot.heading_law=proportional "
                        "(repeatable; the value in TOML syntax)")


def _load(name: str, overrides: list[str]):
    from dgvf.core.scenario import load

    return load(name, overrides)


def cmd_list(args) -> int:
    from dgvf.core.scenario import builtin_names, load

    for name in builtin_names():
        print(f"{name:28s} {load(name).spec.description}")
    return 0


def cmd_check(args) -> int:
    from dgvf.core.scenario.check import analyse

    s = _load(args.scenario, args.overrides)
    report = analyse(s)
    print(f"{s.source}: valid scenario {s.name!r} ({s.n}D, {s.spec.duration:g} s)")
    for key, text in report.facts:
        print(f"  {key}: {text}")
    for w in report.warnings:
        print(f"warning: {w}")
    return 0


def cmd_sim(args) -> int:
    from dgvf.core.metrics import write_summary
    from dgvf.core.sim import EngineError, simulate
    from dgvf.progress import Progress

    s = _load(args.scenario, args.overrides)
    T = s.spec.duration if args.duration is None else args.duration
    progress = Progress(f"sim {s.name}", T)
    try:
        result = simulate(s, T, on_progress=lambda t, total: progress.update(t),
                          engine=args.engine)
    except EngineError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    finally:
        progress.close()
    summary = result.summary()
    if args.summary:
        write_summary(summary, args.summary)
    if args.plot:
        from dgvf.core.plots import write_all

        for p in write_all(result, args.plot):
            print(f"figure: {p}")
    print(json.dumps(summary, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from dgvf.runtime.argtypes import out_dir, positive

    parser = argparse.ArgumentParser(
        prog="dgvf", description="Distributed guiding vector fields: formations, enclosing and "
        "circumnavigation for fleets of robots, one process per robot over Zenoh.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("check", help="validate a scenario and report what its numbers imply")
    p.add_argument("scenario", help="a scenario file or a built-in name (see `dgvf list`)")
    _scenario_args(p)
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("sim", help="simulate all robots in one process (vectorized)")
    p.add_argument("scenario", help="a scenario file or a built-in name (see `dgvf list`)")
    p.add_argument("--duration", type=positive, help="simulated seconds (default: the scenario's)")
    p.add_argument("--summary", type=Path, help="write the summary JSON here")
    p.add_argument("--plot", type=lambda text: Path(out_dir(text)), metavar="DIR", help="write PNG figures into DIR")
    p.add_argument("--engine", choices=("auto", "compiled", "numpy"), default="auto",
                   help="compiled: one numba kernel (the first run of a scenario compiles it, "
                   "then it is cached); numpy: the reference; auto (default): compiled where "
                   "numba is installed and the scenario steps Dormand-Prince")
    _scenario_args(p)
    p.set_defaults(func=cmd_sim)

    from dgvf.runtime import cli as runtime_cli
    from dgvf.sweep import cli as sweep_cli

    runtime_cli.add_commands(sub)
    sweep_cli.add_command(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from dgvf.core.scenario import ScenarioError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
