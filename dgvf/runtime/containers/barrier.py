"""The start barrier of a container run: ``python -m dgvf.runtime.containers.barrier``.

It answers the agents' and the target's query for the shared epoch (``dgvf/<swarm>/epoch``, as
`dgvf run` does) once every agent's liveliness token (and the target's, with ``--target``, and
the plant's, with ``--plant``) is up,
and keeps answering with the same epoch, so a container restarted later joins the same clock at
once. It prints ``barrier: epoch E`` when it has chosen E (``dgvf up`` reads that line to time the
fault schedule), and runs until it is stopped.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

START_DELAY = 0.5  # s from "everyone is up" to t = 0, as in `dgvf run`


def say(text: str) -> None:
    print(f"barrier: {text}", file=sys.stderr, flush=True)


def run(swarm: str, agents: int, target: bool, connect: list[str], credentials: str | None = None,
        plant: bool = False, recorder: bool = False) -> int:
    import zenoh
    from zenoh.handlers import FifoChannel

    from dgvf.runtime import protocol
    from dgvf.runtime.net import Stop, open_session
    from dgvf.runtime.security import Credentials

    keys = protocol.Keys(swarm)
    stop = Stop()
    # in a closed network only the launcher's identity may answer the start signal
    creds = Credentials(Path(credentials), "launcher") if credentials else None
    session = open_session("client", connect, stop=stop, credentials=creds)
    epoch: list[float] = []
    try:
        def on_query(query):
            if epoch:
                query.reply(query.key_expr, repr(epoch[0]).encode())

        queryable = session.declare_queryable(keys.epoch, on_query)
        alive = session.liveliness().declare_subscriber(keys.alive_all, FifoChannel(4096), history=True)
        up_agents: set[int] = set()
        up_target: set[str] = set()
        up_plant: set[str] = set()
        up_recorder: set[str] = set()
        told = 0.0
        while not stop.stopped and not epoch:
            while (smp := alive.try_recv()) is not None:
                key = str(smp.key_expr)
                put = smp.kind == zenoh.SampleKind.PUT
                i = protocol.Keys.agent_id(key)
                if i is not None:
                    (up_agents.add if put else up_agents.discard)(i)
                elif "/alive/target/" in key:
                    (up_target.add if put else up_target.discard)(key)
                elif "/alive/plant/" in key:
                    (up_plant.add if put else up_plant.discard)(key)
                elif "/alive/recorder/" in key:
                    (up_recorder.add if put else up_recorder.discard)(key)
            if (len(up_agents) >= agents and (up_target or not target) and (up_plant or not plant)
                    and (up_recorder or not recorder)):
                epoch.append(time.time() + START_DELAY)
                print(f"barrier: epoch {epoch[0]!r}", flush=True)
                break
            if time.monotonic() - told > 5.0:
                missing = sorted(set(range(agents)) - up_agents)
                say(f"waiting for agents {missing}" + (" and the target" if target and not up_target else "")
                    + (" and the plant" if plant and not up_plant else "")
                    + (" and the recorder" if recorder and not up_recorder else ""))
                told = time.monotonic()
            stop.wait_until(time.time() + 0.05)
        while stop.wait_until(time.time() + 1.0):
            pass
        del queryable, alive
        return 0
    finally:
        session.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m dgvf.runtime.containers.barrier",
                                description=__doc__.split("\n")[0])
    p.add_argument("--swarm", required=True, help="the scenario's name (the key prefix)")
    p.add_argument("--agents", type=int, required=True, help="how many agents to wait for")
    p.add_argument("--target", action="store_true", help="wait for the target too")
    p.add_argument("--plant", action="store_true", help="wait for the plant too (an external plant)")
    p.add_argument("--recorder", action="store_true", help="wait for the recorder too")
    p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT")
    p.add_argument("--credentials", metavar="DIR", help="present the launcher's certificate from DIR (mutual TLS)")
    args = p.parse_args(argv)
    return run(args.swarm, args.agents, args.target, args.connect, args.credentials, args.plant, args.recorder)


if __name__ == "__main__":
    sys.exit(main())
