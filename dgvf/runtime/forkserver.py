"""Agents forked from one process that has already imported their modules (a fork server).

Started as its own process (``python -m dgvf.runtime.forkserver``), it imports the agent's code
(dgvf.core, the protocol, zenoh, msgspec) once, freezes those objects out of the garbage
collector's reach, and then forks every agent it is asked for. The agents share the pages of
that code and data copy-on-write instead of each holding its own copy, and none pays the
imports at start-up. It never opens a Zenoh session, so forking stays safe (a fork after a
session is open hangs the child).

Each agent is forked twice (the middle process exits at once) so that it becomes a child of
the launcher, which marks itself a child subreaper (prctl): the launcher waits for it, reads
its exit code and signals it by its pid exactly as it does a process it started itself
(:class:`Forked` has the part of subprocess.Popen the supervisor uses).

Given the run's scenario and overrides (``--scenario S --set KEY=VALUE ...``), it also loads that
scenario once, and an agent started with exactly those takes it (dgvf.runtime.cli.PRELOADED)
instead of parsing the file again, so its objects are shared too.

Protocol on the server's stdin / stdout, one JSON object per line: ``{"args": [...], "log":
path}`` -> ``{"pid": N}`` or ``{"error": text}``. It exits when its stdin closes.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import select
import signal
import subprocess
import sys
import threading
from pathlib import Path

PR_SET_NAME = 15               # linux/prctl.h
PR_SET_CHILD_SUBREAPER = 36


def become_subreaper(on: bool = True) -> bool:
    """Orphaned descendants of this process are re-parented to it (Linux >= 3.4), or no longer."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_CHILD_SUBREAPER, int(on), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class Forked:
    """A forked agent, a child of this process: poll, wait, signal, as subprocess.Popen."""

    def __init__(self, pid: int, args: list[str]):
        self.pid = pid
        self.args = args
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:   # reaped elsewhere (SIGCHLD ignored): 0, as Popen says
                self.returncode = 0
                return self.returncode
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if self.poll() is None:
            fd = os.pidfd_open(self.pid)   # readable once the process has exited
            try:
                readable = select.select([fd], [], [], timeout)[0]
            finally:
                os.close(fd)
            if not readable:
                raise subprocess.TimeoutExpired(self.args, timeout)
        return self.poll()   # it has exited: the poll reaps it

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class ForkServer:
    """The launcher's handle on a fork server; :meth:`start` returns a :class:`Forked`."""

    def __init__(self, env: dict, log: Path, scenario: str | None = None, overrides: list[str] = ()):
        if not become_subreaper():
            raise OSError("cannot mark the launcher a child subreaper (prctl), so it could not wait "
                          "for forked agents")
        preload = [] if scenario is None else ["--scenario", scenario]
        for o in overrides:
            preload += ["--set", o]
        with open(log, "ab") as fh:
            self.proc = subprocess.Popen([sys.executable, "-m", "dgvf.runtime.forkserver", *preload],
                                         env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=fh)
        self._lock = threading.Lock()
        if self._read() != {"ready": True}:
            self.proc.kill()   # whatever it is doing, it is no fork server
            self.proc.wait()
            raise OSError(f"the fork server did not start (see {log})")

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        return json.loads(line) if line else {"error": "the fork server exited"}

    def start(self, args: list[str], log: Path) -> Forked:
        with self._lock:
            if self.proc.poll() is not None:
                raise OSError(f"the fork server exited with code {self.proc.returncode}")
            self.proc.stdin.write(json.dumps({"args": list(args), "log": str(log)}).encode() + b"\n")
            self.proc.stdin.flush()
            reply = self._read()
        if "pid" not in reply:
            raise OSError(f"the fork server could not start {args[:1]}: {reply.get('error')}")
        return Forked(reply["pid"], args)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc.stdout.close()


# --- the server process ---------------------------------------------------------------------------

def _preload(argv: list[str]) -> None:
    """What every agent imports before its first tick (dgvf.runtime.cli imports it lazily), and
    the run's scenario."""
    import argparse
    import importlib

    for name in ("msgspec", "zenoh", "zenoh.handlers", "dgvf.cli", "dgvf.core.scenario.build",
                 "dgvf.agent.main"):
        importlib.import_module(name)
    from dgvf.core.scenario.build import load
    from dgvf.runtime.cli import PRELOADED

    ap = argparse.ArgumentParser(prog="dgvf.runtime.forkserver")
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
