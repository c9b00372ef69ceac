"""Agents forked from the fork server: children of the launcher, waited for and signalled by pid,
their output in their logs; the supervisor falls back to exec when the server is gone.

The fleets that `dgvf run` starts in the other process tests use the fork server too (it is the
default); tests/test_runtime.py runs one with --agent-start exec."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from runtime_helpers import processes_with, run_env, wait_until

from dgvf.runtime.forkserver import ForkServer, become_subreaper
from dgvf.runtime.supervisor import Supervisor

pytestmark = pytest.mark.fleet   # processes and a subreaper: with the other process tests


@pytest.fixture(autouse=True)
def not_a_subreaper_afterwards():
    """The fork server makes this process a subreaper; later tests' orphans must not become our
    zombies."""
    yield
    assert become_subreaper(False)


def parent_of(pid: int) -> int:
    return int(open(f"/proc/{pid}/stat").read().rsplit(") ", 1)[1].split()[1])


def test_a_forked_agent_is_the_launchers_child_and_is_waited_for_by_pid(tmp_path):
    env = run_env()
    env["DGVF_CONNECT_TIMEOUT"] = "60"   # no router: the agent keeps trying to reach it
    server = ForkServer(env, tmp_path / "forkserver.log")
    agents = []
    try:
        bad = server.start(["agent", "--scenario", "no-such-scenario", "--id", "0"], tmp_path / "bad.log")
        assert bad.wait(30) == 2                       # the CLI's exit code for a scenario error
        assert "no-such-scenario" in (tmp_path / "bad.log").read_text()
        waiting = server.start(["agent", "--scenario", "paper-experiment-circle", "--id", "1",
                                "--connect", "tcp/127.0.0.1:9", "--exit-with-parent", str(os.getpid())],
                               tmp_path / "waiting.log")
        agents += [bad, waiting]
        assert parent_of(waiting.pid) == os.getpid()   # not the server's: ours to wait for
        assert waiting.poll() is None
        with pytest.raises(subprocess.TimeoutExpired):
            waiting.wait(0.2)
        assert wait_until(lambda: "router" in (tmp_path / "waiting.log").read_text(), 30)
        assert waiting.poll() is None   # it took us, not the middle process, for its parent
        waiting.send_signal(signal.SIGKILL)
        assert waiting.wait(10) == -signal.SIGKILL
        assert waiting.poll() == -signal.SIGKILL
        waiting.send_signal(signal.SIGTERM)            # a finished process: nothing to signal
    finally:
        for a in agents:
            if a.poll() is None:
                a.kill()
                a.wait()
        server.close()
    assert server.proc.returncode == 0
    assert wait_until(lambda: processes_with(env) == [], 10), processes_with(env)


def test_the_supervisor_starts_agents_with_exec_once_the_fork_server_is_gone(tmp_path):
    env = run_env()
    env["DGVF_CONNECT_TIMEOUT"] = "60"
    sup = Supervisor(tmp_path, env, fork_agents=True)
    try:
        first = sup.spawn("agent-0", ["agent", "--scenario", "paper-experiment-circle", "--id", "0",
                                      "--connect", "tcp/127.0.0.1:9", "--exit-with-parent", str(os.getpid())])
        server = sup._fork_server
        assert server is not None and parent_of(first.pid) == os.getpid() and first.running
        assert sup.signal("agent-0", signal.SIGKILL)
        assert first.proc.wait(10) == -signal.SIGKILL and sup.watch(0.0) == []  # a kill on purpose
        server.proc.kill()
        server.proc.wait()
        second = sup.spawn("agent-1", ["agent", "--scenario", "no-such-scenario", "--id", "1"])
        assert isinstance(second.proc, subprocess.Popen) and second.proc.wait(30) == 2
        assert not sup.fork_agents
        log = (tmp_path / "agent-1.log").read_text()
        assert "the fork server failed" in log and "no-such-scenario" in log
    finally:
        sup.stop(list(sup.children), grace=5.0)
        sup.close()
    assert wait_until(lambda: processes_with(env) == [], 10), processes_with(env)
