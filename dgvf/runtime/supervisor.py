"""The launcher's children: started, watched, restarted and stopped by their pids.

Children are started with ``subprocess`` (never a fork after a Zenoh session is open: that hangs
the child), agents by default from a fork server that has imported their code once
(dgvf.runtime.forkserver: they share its pages and skip the imports); each carries
``--exit-with-parent``, so none outlives the launcher. A child that exits when nobody asked it
to is a death; with a restart policy it is started again with the same arguments after a
backoff (0.5 s, doubling to 8 s).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from dgvf.runtime.forkserver import Forked, ForkServer

BACKOFF = (0.5, 8.0)     # s: first delay, largest delay
MAX_RESTARTS = 10        # per child, for deaths (scheduled kills do not count)


@dataclass
class Child:
    name: str
    args: list[str]
    log: Path
    proc: subprocess.Popen | Forked | None = None
    restartable: bool = False        # restarted after a death when the policy says so
    expected_exit: bool = False      # killed on purpose (a scheduled kill, or the end of the run)
    paused: bool = False
    deaths: int = 0
    restart_at: float | None = None  # monotonic time of a pending restart

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None


@dataclass
class Supervisor:
    log_dir: Path
    env: dict
    restart: str = "never"            # or "on-failure"
    children: dict[str, Child] = field(default_factory=dict)
    history: list[dict] = field(default_factory=list)   # deaths and restarts, for the summary
    pids: dict[str, list[int]] = field(default_factory=dict)
    fork_agents: bool = False         # agents from a fork server (started with the first agent)
    preload: tuple[str, list[str]] | None = None   # the scenario and overrides the server loads
    _fork_server: ForkServer | None = field(default=None, repr=False)

    def spawn(self, name: str, args: list[str], restartable: bool = False) -> Child:
        child = self.children.get(name) or Child(name, list(args), self.log_dir / f"{name}.log",
                                                  restartable=restartable)
        self.children[name] = child
        self._start(child)
        return child

    def _start(self, child: Child) -> None:
        child.proc = None
        if self.fork_agents and child.args[0] == "agent":
            try:
                if self._fork_server is None:
                    scenario, overrides = self.preload or (None, ())
                    self._fork_server = ForkServer(self.env, self.log_dir / "forkserver.log",
                                                   scenario, overrides)
                child.proc = self._fork_server.start(child.args, child.log)
            except (OSError, ValueError) as e:  # agents start as their own programs from now on
                with open(child.log, "a") as fh:
                    print(f"the fork server failed ({e}); starting agents with exec", file=fh)
                self.fork_agents = False
        if child.proc is None:
            with open(child.log, "ab") as fh:
                child.proc = subprocess.Popen([sys.executable, "-m", "dgvf.cli", *child.args], stdout=fh,
                                              stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                              env=self.env)
        child.expected_exit = child.paused = False
        child.restart_at = None
        self.pids.setdefault(child.name, []).append(child.proc.pid)

    def get(self, name: str) -> Child:
        return self.children[name]

    def signal(self, name: str, sig: signal.Signals) -> bool:
        child = self.children.get(name)
        if child is None or not child.running:
            return False
        if sig == signal.SIGKILL:
            child.expected_exit = True
        child.proc.send_signal(sig)
        if sig == signal.SIGSTOP:
            child.paused = True
        elif sig == signal.SIGCONT:
            child.paused = False
        return True

    def restart_now(self, name: str, why: str, t_sim: float) -> Child:
        child = self.children[name]
        if child.running:
            return child
        self._start(child)
        self.history.append({"t": round(t_sim, 3), "process": name, "event": "restarted", "why": why,
                             "pid": child.pid})
        return child

    def watch(self, t_sim: float) -> list[tuple[Child, str]]:
        """Deaths since the last call, restarts that are due; returns (child, message) to report."""
        out = []
        now = time.monotonic()
        for c in self.children.values():
            if c.proc is not None and c.proc.poll() is not None and c.restart_at is None and not c.expected_exit:
                c.deaths += 1
                code = c.proc.returncode
                entry = {"t": round(t_sim, 3), "process": c.name, "event": "died", "exit_code": code, "pid": c.pid}
                self.history.append(entry)
                c.expected_exit = True   # reported once
                text = f"{c.name} (pid {c.pid}) exited with code {code} at sim time {t_sim:.1f} s (see {c.log})"
                if self.restart == "on-failure" and c.restartable and c.deaths <= MAX_RESTARTS:
                    delay = min(BACKOFF[1], BACKOFF[0] * 2 ** (c.deaths - 1))
                    c.restart_at = now + delay
                    text += f"; restarting in {delay:g} s"
                out.append((c, text))
            if c.restart_at is not None and now >= c.restart_at:
                self.restart_now(c.name, "on-failure", t_sim)
                out.append((c, f"{c.name} restarted (pid {c.pid})"))
        return out

    def dead(self) -> list[Child]:
        """Children that are not running and will not be restarted."""
        return [c for c in self.children.values()
                if not c.running and c.restart_at is None]

    def stop(self, names: list[str], grace: float) -> None:
        """SIGCONT (a stopped process cannot act on SIGTERM), SIGTERM, wait up to ``grace``
        seconds, then SIGKILL what is left; reap everything."""
        children = [self.children[n] for n in names if n in self.children]
        for c in children:
            c.restart_at = None
            if c.running:
                c.expected_exit = True
                if c.paused:
                    c.proc.send_signal(signal.SIGCONT)
                c.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace
        for c in children:
            if c.proc is None:
                continue
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                c.proc.kill()
                c.proc.wait()

    def close(self) -> None:
        """Stop the fork server (after the agents: it starts nothing once they are stopped)."""
        if self._fork_server is not None:
            self._fork_server.close()
            self._fork_server = None
