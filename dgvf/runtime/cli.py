"""Subcommands of the distributed runtime: router, agent, target, plant, monitor, run, command,
credentials."""

from __future__ import annotations

import argparse
from pathlib import Path

from dgvf.runtime.argtypes import existing_dir, existing_file, finite, out_dir, positive, recording_file, time_scale
from dgvf.runtime.net import DEFAULT_ENDPOINT


def _network(p: argparse.ArgumentParser) -> None:
    p.add_argument("--credentials", metavar="DIR", type=existing_dir,
                   help="present this process's certificate from DIR (mutual TLS; `dgvf credentials`)")
    p.add_argument("--zenoh-config", metavar="FILE", type=existing_file,
                   help="a Zenoh JSON5 configuration to start from (default: $ZENOH_CONFIG if set)")


def _common(p: argparse.ArgumentParser, scenario_required: bool = True) -> None:
    p.add_argument("--scenario", required=scenario_required, help="a scenario file or a built-in name")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"Zenoh router endpoint (repeatable; default {DEFAULT_ENDPOINT})")
    p.add_argument("--time-scale", type=time_scale, default=1.0, metavar="X",
                   help="simulated seconds per wall second (default 1)")
    p.add_argument("--epoch", type=finite, help="UNIX time of simulated t = 0 (default: ask the launcher)")
    p.add_argument("--exit-with-parent", type=int, metavar="PID", help="exit when process PID is gone")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (as for `dgvf sim`)")
    _network(p)


#: (scenario, overrides) -> Scenario, loaded by the fork server before it forks the agents
#: (dgvf.runtime.forkserver), so that they share it
PRELOADED: dict = {}


def _load(args):
    from dgvf.core.scenario import load

    preloaded = PRELOADED.get((args.scenario, tuple(args.overrides)))
    return preloaded if preloaded is not None else load(args.scenario, args.overrides)


def _loader(args):
    """The scenario with a live reconfiguration's overrides after this process's own."""
    from dgvf.core.scenario import load

    return lambda extra: load(args.scenario, [*args.overrides, *extra])


def _connect(args) -> list[str]:
    return args.connect or [DEFAULT_ENDPOINT]


def _credentials(args, identity: str):
    from dgvf.runtime.security import Credentials

    return Credentials(Path(args.credentials), identity) if args.credentials else None


def cmd_router(args) -> int:
    from dgvf.runtime.router import run

    # a configuration file keeps its own endpoints unless --listen is given
    listen = args.listen or ([] if args.config else [DEFAULT_ENDPOINT])
    return run(listen, args.config, args.exit_with_parent)


def cmd_agent(args) -> int:
    from dgvf.agent.main import run

    return run(_load(args), args.id, _connect(args), args.epoch, args.time_scale, args.exit_with_parent,
               credentials=_credentials(args, f"agent-{args.id}"), zenoh_config=args.zenoh_config,
               external_faults=args.external_faults, state_file=args.state_file, loader=_loader(args),
               log_inputs=args.log_inputs)


def cmd_target(args) -> int:
    from dgvf.target.main import run

    return run(_load(args), _connect(args), args.epoch, args.time_scale, args.exit_with_parent,
               credentials=_credentials(args, "target"), zenoh_config=args.zenoh_config)


def cmd_plant(args) -> int:
    from dgvf.plant.main import run

    if args.engine is not None:
        args.overrides = [*args.overrides, "plant.kind=external", f"plant.engine={args.engine}"]
    return run(_load(args), _connect(args), args.epoch, args.time_scale, args.exit_with_parent,
               credentials=_credentials(args, "plant"), zenoh_config=args.zenoh_config)


def cmd_monitor(args) -> int:
    if args.log is not None:
        from dgvf.runtime.rebuild import rebuild

        return rebuild(args.log, record=args.record, summary=args.summary, spawn=args.spawn, serve=args.serve)
    if args.scenario is None:
        raise SystemExit("error: give --scenario S (or --from RUN.mcap)")
    from dgvf.monitor.main import run

    return run(_load(args), _connect(args), record=args.record, summary=args.summary, spawn=args.spawn,
               serve=args.serve, until=args.until, parent_pid=args.exit_with_parent,
               status=not args.no_status, epoch=args.epoch, time_scale=args.time_scale,
               credentials=_credentials(args, "monitor"), zenoh_config=args.zenoh_config, loader=_loader(args))


def cmd_run(args) -> int:
    from dgvf.runtime.launch import RunOptions, run

    if args.credentials and args.secure:
        raise SystemExit("error: give --credentials DIR (existing ones) or --secure (make new ones), not both")
    return run(args.scenario, args.overrides, RunOptions(
        duration=args.duration, time_scale=args.time_scale, record=args.record, summary=args.summary,
        out_dir=args.out, delay_ms=args.delay_ms, jitter_ms=args.jitter_ms, loss_pct=args.loss_pct,
        start_timeout=args.start_timeout, router=args.router, credentials=args.credentials, secure=args.secure,
        restart=args.restart, zenoh_config=args.zenoh_config, plant=args.plant, agent_start=args.agent_start,
        mcap=args.mcap, no_mcap=args.no_mcap))


def cmd_record(args) -> int:
    from dgvf.recorder.main import run

    return run(_load(args), args.scenario, args.overrides, args.out, _connect(args), args.epoch, args.time_scale,
               args.until, args.exit_with_parent, credentials=_credentials(args, "recorder"),
               zenoh_config=args.zenoh_config)


def cmd_replay(args) -> int:
    from dgvf.runtime.replay import replay_robot
    from dgvf.runtime.republish import republish

    if args.robot is not None:
        return replay_robot(args.log, args.robot)
    return republish(args.log, _connect(args), args.speed, zenoh_config=args.zenoh_config)


def cmd_command(args) -> int:
    from dgvf.runtime.command import command
    from dgvf.runtime.net import open_session

    if not args.overrides:
        raise SystemExit("error: give the change as --set KEY=VALUE (as for a scenario)")
    creds = _credentials(args, "commander")
    return command(args.scenario, args.overrides,
                   lambda: open_session("client", _connect(args), credentials=creds, config_file=args.zenoh_config),
                   margin=args.margin, timeout=args.timeout)


def cmd_credentials(args) -> int:
    from dgvf.core.scenario import load
    from dgvf.runtime import security

    s = load(args.scenario, args.overrides)
    hosts = args.router_host or ["localhost", "127.0.0.1"]
    listen = args.listen or ["tls/0.0.0.0:7447"]
    written = security.make(s, Path(args.out), hosts, listen)
    print(f"{len(written) - 1} certificates of {s.name} (CA: {written[0]}) and the router's configuration "
          f"{written[-1]}: start the router with `dgvf router --config {written[-1]}` or "
          f"`zenohd -c {written[-1]}`, and every process with `--credentials {args.out}` and "
          f"`--connect tls/{hosts[0]}:PORT`")
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("router", help="run an embedded Zenoh router")
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help=f"endpoint to listen on (repeatable; default {DEFAULT_ENDPOINT}, or the file's)")
    p.add_argument("--config", type=existing_file, help="a Zenoh JSON5 configuration file (ACL, authentication, ...)")
    p.add_argument("--exit-with-parent", type=int, metavar="PID", help="exit when process PID is gone")
    p.set_defaults(func=cmd_router)

    p = sub.add_parser("agent", help="run one robot as its own process")
    p.add_argument("--id", type=int, required=True, help="the robot's id (0-based)")
    _common(p)
    p.add_argument("--state-file", metavar="FILE",
                   help="keep the simulated plant's state here, and resume from it after a restart")
    p.add_argument("--external-faults", action="store_true",
                   help="scheduled network faults (partition, isolate, link loss) are made in the network "
                        "(containers), so do not apply them here")
    p.add_argument("--log-inputs", action="store_true",
                   help="publish which messages each tick took (agent/ID/inputs), for `dgvf replay --robot`")
    p.set_defaults(func=cmd_agent)

    p = sub.add_parser("target", help="publish the target's pose")
    _common(p)
    p.set_defaults(func=cmd_target)

    p = sub.add_parser("plant", help="simulate the robots' hardware and motion capture (external plant)")
    _common(p)
    p.add_argument("--engine", choices=["kinematic", "mujoco"],
                   help="kinematic: a command is the robot's velocity at once; mujoco: robots with mass, motors "
                        "and onboard controllers in one physics world (default: the scenario's plant.engine)")
    p.set_defaults(func=cmd_plant)

    p = sub.add_parser("monitor", help="observe a swarm: errors, statistics, Rerun recording, summary")
    _common(p, scenario_required=False)
    p.add_argument("--record", type=recording_file, help="write a Rerun recording (.rrd) here")
    p.add_argument("--summary", help="write the summary JSON here (every second, and at the end)")
    p.add_argument("--from", dest="log", type=existing_file, metavar="RUN.mcap",
                   help="rebuild the recording and summary of a recorded run from its message log "
                        "(no network; the scenario, its overrides and the clock are the log's)")
    view = p.add_mutually_exclusive_group()
    view.add_argument("--spawn", action="store_true", help="open a Rerun viewer")
    view.add_argument("--serve", action="store_true", help="serve a Rerun web viewer (on every interface)")
    p.add_argument("--until", type=positive, metavar="T", help="finish after the sample at simulated time T")
    p.add_argument("--no-status", action="store_true", help="no live status line")
    p.set_defaults(func=cmd_monitor)

    p = sub.add_parser("record", help="write every message of a swarm to MCAP (and its ROS 2 channels "
                                      "to a second file, a ROS 2 bag)")
    _common(p)
    p.add_argument("--out", required=True, metavar="RUN.mcap", help="the log (and RUN.ros2.mcap beside it)")
    p.add_argument("--until", type=positive, metavar="T", help="finish a few seconds after simulated time T")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("replay", help="send a recorded run's messages again, or run one robot again on "
                                      "exactly its recorded inputs and compare")
    p.add_argument("log", type=existing_file, metavar="RUN.mcap", help="a log `dgvf run` or `dgvf record` wrote")
    p.add_argument("--robot", type=int, metavar="I",
                   help="run robot I's agent on a virtual clock with the inputs it took at each tick, and "
                        "report the first message it sends differently (no network)")
    p.add_argument("--speed", type=positive, default=1.0, metavar="X",
                   help="re-publish X times faster than recorded (default 1)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"the router to publish on, an open one (repeatable; default {DEFAULT_ENDPOINT})")
    p.add_argument("--zenoh-config", metavar="FILE", type=existing_file,
                   help="a Zenoh JSON5 configuration to start from (default: $ZENOH_CONFIG if set)")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("run", help="run a scenario with every robot its own process")
    p.add_argument("scenario", help="a scenario file or a built-in name (see `dgvf list`)")
    p.add_argument("--duration", type=positive, help="simulated seconds (default: the scenario's)")
    p.add_argument("--time-scale", type=time_scale, default=1.0, metavar="X",
                   help="simulated seconds per wall second (default 1)")
    p.add_argument("--record", type=recording_file, help="the Rerun recording (default OUT/recording.rrd)")
    mcap = p.add_mutually_exclusive_group()
    mcap.add_argument("--mcap", metavar="RUN.mcap",
                      help="the message log (default OUT/run.mcap; its ROS 2 channels also in OUT/run.ros2.mcap)")
    mcap.add_argument("--no-mcap", action="store_true", help="no message log (and the agents log no inputs)")
    p.add_argument("--summary", help="the summary JSON (default OUT/summary.json)")
    p.add_argument("--out", type=out_dir, help="directory for the recording, summary and logs (default out/NAME-TIME)")
    p.add_argument("--delay-ms", type=positive, help="inject this delay on every link (ms, netem's delay)")
    p.add_argument("--jitter-ms", type=positive, help="... with this jitter (ms)")
    p.add_argument("--loss-pct", type=finite, help="inject this loss on every link (percent)")
    p.add_argument("--start-timeout", type=positive, help="seconds to wait for every agent to come up")
    p.add_argument("--plant", choices=["internal", "external", "mujoco"],
                   help="internal: each agent simulates its robot; external: `dgvf plant` does, and the "
                        "agents only read poses and send commands, as with real robots; mujoco: external, "
                        "with `dgvf plant --engine mujoco` (robots with mass) (default: the scenario's plant.kind)")
    p.add_argument("--restart", choices=["never", "on-failure"], default="never",
                   help="restart an agent (or the target) that dies, with backoff (default never)")
    p.add_argument("--agent-start", choices=["fork", "exec"], default="fork",
                   help="fork: every agent forked from one process that has imported their code (they "
                        "share its memory and start at once); exec: each agent its own `dgvf agent` "
                        "program (default fork)")
    p.add_argument("--router", metavar="ENDPOINT",
                   help="use this running router (zenohd, say) instead of starting one")
    p.add_argument("--secure", action="store_true",
                   help="make credentials (OUT/credentials) and run a closed network: mutual TLS, "
                        "access control from the scenario")
    _network(p)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (as for `dgvf sim`)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("command", help="change a running fleet's formation (offsets, orbits, speeds, groups) "
                                       "at one future tick of every robot")
    p.add_argument("scenario", help="the scenario the fleet runs (a file or a built-in name)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="the change, as a scenario override (repeatable)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"the fleet's router (repeatable; default {DEFAULT_ENDPOINT})")
    p.add_argument("--margin", type=positive, default=1.0, metavar="S",
                   help="apply this many wall seconds from now, so that every agent has it in time (default 1)")
    p.add_argument("--timeout", type=positive, default=10.0, metavar="S",
                   help="seconds to wait for the launcher's answer (default 10), once connected; reaching "
                        "the router is retried for DGVF_CONNECT_TIMEOUT (20 s)")
    _network(p)
    p.set_defaults(func=cmd_command)

    p = sub.add_parser("credentials", help="make a CA, a certificate per process and the router's "
                                           "access control for a scenario")
    p.add_argument("scenario", help="a scenario file or a built-in name")
    p.add_argument("--out", required=True, metavar="DIR", help="where to write them")
    p.add_argument("--router-host", action="append", metavar="NAME",
                   help="a name or address clients dial the router by (repeatable; default localhost, "
                        "127.0.0.1)")
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="the router's listen endpoint (default tls/0.0.0.0:7447)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (as for `dgvf sim`)")
    p.set_defaults(func=cmd_credentials)

    from dgvf.runtime.containers.cli import add_command as add_up

    add_up(sub)
