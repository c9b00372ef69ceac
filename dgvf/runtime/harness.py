"""Driving a whole `dgvf run` from a test or a benchmark: start it in the background, learn its
router endpoint and epoch while it runs, wait for its exit status and summary; its errors are
read back from its Rerun recording with dgvf.monitor.series.read. Used by the tests and the
benchmarks; a user's own fault-injection tests can use it the same way.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

DGVF = [sys.executable, "-m", "dgvf.cli"]


def wait_until(condition, timeout: float, step: float = 0.1) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(step)
    return condition()


class LiveRun:
    """`dgvf run` in the background: its router endpoint and epoch while it runs, its exit
    status and summary at the end. Stopped by its pid (and its children with it) in stop(), or
    at the end of a ``with LiveRun(...) as run:`` block however it ends."""

    def __init__(self, args: list[str], out: Path, env: dict | None = None):
        self.out = out
        self.err = out / "launcher.err"
        out.mkdir(parents=True, exist_ok=True)
        with open(self.err, "wb") as fh:
            self.proc = subprocess.Popen([*DGVF, "run", *args, "--out", str(out)], stdout=subprocess.PIPE,
                                         stderr=fh, env=env if env is not None else dict(os.environ))

    def endpoint(self, timeout: float = 60.0) -> str:
        def found():
            text = self.err.read_text() if self.err.exists() else ""
            return "router at " in text or self.proc.poll() is not None
        assert wait_until(found, timeout), self.err.read_text()
        return self.err.read_text().split("router at ")[1].split()[0]

    def wait(self, timeout: float) -> tuple[int, dict, str]:
        stdout, _ = self.proc.communicate(timeout=timeout)
        path = self.out / "summary.json"
        return self.proc.returncode, json.loads(path.read_text()) if path.exists() else {}, stdout.decode()

    def __enter__(self) -> LiveRun:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def ask_epoch(session, swarm: str, timeout: float = 60.0) -> float:
    """The launcher's epoch, asked and believed as an agent does (no signal handlers here)."""
    from dgvf.runtime.net import believable_epoch
    from dgvf.runtime.protocol import Validator

    validator = Validator()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for reply in session.get(f"dgvf/{swarm}/epoch", timeout=0.5):
            if reply.ok is not None:
                value = validator.epoch(reply.ok.payload.to_bytes())
                if believable_epoch(value, time.time()):
                    return value
        time.sleep(0.1)
    raise AssertionError("no epoch")


def wait_sim(epoch: float, t_sim: float, time_scale: float = 1.0) -> None:
    """Until the swarm's simulated clock reads t_sim (the clock is the condition)."""
    time.sleep(max(0.0, epoch + t_sim / time_scale - time.time()))
