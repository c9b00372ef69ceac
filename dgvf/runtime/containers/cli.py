"""The `dgvf up` subcommand (registered by dgvf/runtime/cli.py)."""

from __future__ import annotations

import argparse
import sys

from dgvf.runtime.argtypes import out_dir, positive, time_scale


def _site(text: str) -> tuple[str, list[int]]:
    name, sep, ids = text.partition("=")
    try:
        if not sep or not name:
            raise ValueError
        return name, [int(i) for i in ids.split(",") if i.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=IDS such as b=3,4, got {text!r}") from None


def cmd_up(args) -> int:
    from dgvf.runtime.containers.docker import DockerError
    from dgvf.runtime.containers.up import Options, run

    opts = Options(scenario=args.scenario, overrides=args.overrides, sites=args.sites,
                   site_lists=dict(args.site or []), duration=args.duration, time_scale=args.time_scale,
                   out=args.out, base_image=args.base_image, start_timeout=args.start_timeout,
                   write_compose=args.write_compose, build_only=args.build_only,
                   secure=args.secure, plant=args.plant, no_mcap=args.no_mcap)
    if opts.site_lists and opts.sites != 1:
        raise SystemExit("error: give either --sites N or --site NAME=IDS")
    try:
        return run(opts)
    except DockerError as e:
        print(f"error: {e}", file=sys.stderr, flush=True)
        return 1


def add_command(sub) -> None:
    p = sub.add_parser("up", help="run a scenario with every process its own container (docker-compose)",
                       description="Build the images if needed, generate the compose file, run the scenario "
                       "in containers with its fault schedule, print the summary, remove everything. "
                       "See docs/deployment.md.")
    p.add_argument("scenario", nargs="?", help="a scenario file or a built-in name (see `dgvf list`)")
    p.add_argument("--sites", type=int, default=1, metavar="N",
                   help="split the robots into N sites, each a network with its own router (default 1)")
    p.add_argument("--site", action="append", type=_site, metavar="NAME=IDS",
                   help="put these robots in site NAME (b..z; repeatable; the others stay in site a)")
    p.add_argument("--duration", type=positive, help="simulated seconds (default: the scenario's)")
    p.add_argument("--time-scale", type=time_scale, default=1.0, metavar="X",
                   help="simulated seconds per wall second (default 1)")
    p.add_argument("--out", type=out_dir,
                   help="results folder (default out/NAME-containers), replaced only by a complete run")
    p.add_argument("--base-image", metavar="IMAGE",
                   help="build on this Python 3.11 image (e.g. python:3.11-slim) instead of the Debian one")
    p.add_argument("--start-timeout", type=positive, metavar="S",
                   help="seconds to wait for every agent to come up (default 60 + 1 per robot)")
    p.add_argument("--write-compose", metavar="FILE", help="only write the compose file (and what it mounts)")
    p.add_argument("--build-only", action="store_true", help="only build (or find) the images")
    p.add_argument("--secure", action="store_true",
                   help="a closed network: credentials in OUT/credentials, mutual TLS, access control per "
                   "identity, each container mounting only its own key")
    p.add_argument("--plant", choices=["internal", "external", "mujoco"],
                   help="as for `dgvf run`: external and mujoco add a `dgvf plant` container (mujoco: robots "
                        "with mass, in their own image) (default: the scenario's plant.kind)")
    p.add_argument("--no-mcap", action="store_true",
                   help="no recorder: the run's messages are not written to OUT/run.mcap")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (as for `dgvf sim`)")
    p.set_defaults(func=cmd_up)
