"""The fork server's own process (dgvf.runtime.forkserver starts it and says what it does):
imports every agent's code once, loads the run's scenario, then forks `dgvf agent ...` children
on request."""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import sys

from dgvf.runtime.forkserver import PR_SET_NAME


def _preload(argv: list[str]) -> None:
    """What every agent imports before its first tick (dgvf.runtime.cli imports it lazily), and
    the run's scenario."""
    import argparse
    import importlib

    for name in ("msgspec", "zenoh", "zenoh.handlers", "dgvf.cli", "dgvf.core.scenario",
                 "dgvf.agent.main"):
        importlib.import_module(name)
    from dgvf.core.scenario import load
    from dgvf.runtime.cli import PRELOADED

    ap = argparse.ArgumentParser(prog="dgvf.runtime.forkserver_main")
    ap.add_argument("--scenario")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args(argv)
    if args.scenario is not None:   # validated by the launcher already
        PRELOADED[(args.scenario, tuple(args.overrides))] = load(args.scenario, args.overrides)


def _name_process(args: list[str]) -> None:
    """`agent-ID` as the process name (ps -o comm, top): its command line is the server's."""
    name = f"agent-{args[args.index('--id') + 1]}" if "--id" in args[:-1] else args[0]
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(PR_SET_NAME, name.encode()[:15], 0, 0, 0)


def _run_agent(args: list[str], log: str) -> None:
    """In the forked process: the log as stdout and stderr, default signals, then `dgvf ARGS`."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        out = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(out, 1)
        os.dup2(out, 2)
        os.close(out)
        os.close(null)
        sys.argv = ["dgvf", *args]
        _name_process(args)
        from dgvf.cli import main

        code = main(args)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if not isinstance(e.code, int | None):
            print(e.code, file=sys.stderr)
    except BaseException:
        import traceback

        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(code if isinstance(code, int) else 1)


def _fork_agent(args: list[str], log: str, server_fds: tuple[int, ...]) -> int:
    """Fork twice; returns the agent's pid. The agent waits until the middle process has been
    reaped, so that it already is the launcher's (the nearest subreaper's) child when it starts:
    --exit-with-parent compares its parent's pid with the launcher's. ``server_fds``: the server's
    own descriptors, which the agent closes (holding the reply pipe would hide the server's end
    from the launcher)."""
    pid_r, pid_w = os.pipe()
    go_r, go_w = os.pipe()
    middle = os.fork()
    if middle == 0:
        try:
            agent = os.fork()
            if agent == 0:
                for fd in (pid_r, pid_w, go_w, *server_fds):
                    os.close(fd)
                os.read(go_r, 1)        # the middle is gone: our parent is the launcher
                os.close(go_r)
                _run_agent(args, log)   # never returns
            os.write(pid_w, b"%d\n" % agent)
        finally:
            os._exit(0)
    os.close(pid_w)
    os.close(go_r)
    try:
        with os.fdopen(pid_r, "rb") as fh:
            line = fh.readline()
        os.waitpid(middle, 0)
        if not line:
            raise OSError("the middle process exited before it forked the agent")
        os.write(go_w, b"g")
    finally:
        os.close(go_w)
    return int(line)


def serve(argv: list[str]) -> int:
    import gc

    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C reaches the launcher, which stops us
    # replies on a descriptor of their own; anything printed while importing goes to the log
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    requests = sys.stdin.buffer

    def reply(obj: dict) -> None:
        replies.write(json.dumps(obj).encode() + b"\n")
        replies.flush()

    _preload(argv)
    gc.collect()
    gc.freeze()   # the agents never walk (and so never write to) these objects' headers
    reply({"ready": True})
    for line in requests:
        try:
            req = json.loads(line)
            reply({"pid": _fork_agent([str(a) for a in req["args"]], str(req["log"]), (replies.fileno(),))})
        except (OSError, ValueError, KeyError, TypeError) as e:
            reply({"error": f"{type(e).__name__}: {e}"})
    return 0


if __name__ == "__main__":
    sys.exit(serve(sys.argv[1:]))
