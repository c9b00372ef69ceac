"""Agents forked from one process that has already imported their modules (a fork server).

Started as its own process (``python -m dgvf.runtime.forkserver_main``), it imports the agent's code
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
            self.proc = subprocess.Popen([sys.executable, "-m", "dgvf.runtime.forkserver_main", *preload],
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
