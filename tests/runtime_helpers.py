"""Helpers for tests with real processes: start and stop them by pid, find leftovers.

Runs as a whole are driven with dgvf.runtime.harness (also used by the benchmarks)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import uuid
from pathlib import Path

from dgvf.runtime.harness import (  # noqa: F401 (for tests)
    DGVF,
    LiveRun,
    ask_epoch,
    wait_sim,
    wait_until,
)
from dgvf.runtime.net import free_port  # noqa: F401 (for tests)


def run_env() -> dict:
    return dict(os.environ, DGVF_RUN_ID=uuid.uuid4().hex)


def processes_with(env: dict) -> list[int]:
    """Pids of live processes whose environment carries env's DGVF_RUN_ID."""
    marker = f"DGVF_RUN_ID={env['DGVF_RUN_ID']}".encode()
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            if marker in (d / "environ").read_bytes().split(b"\0"):
                stat = (d / "stat").read_text()
                if stat.split(") ", 1)[1][0] != "Z":
                    out.append(int(d.name))
        except OSError:
            continue
    return out


def dgvf_run(args: list[str], out: Path, env: dict, timeout: float) -> tuple[subprocess.CompletedProcess, dict]:
    proc = subprocess.run([*DGVF, "run", *args, "--out", str(out)], capture_output=True, text=True,
                          env=env, timeout=timeout)
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    return proc, summary


class Processes:
    """Processes a test starts; stop() terminates them by pid (then kills), always."""

    def __init__(self, env: dict):
        self.env = env
        self.procs: list[subprocess.Popen] = []

    def start(self, args: list[str], log: Path) -> subprocess.Popen:
        fh = open(log, "wb")
        p = subprocess.Popen([*DGVF, *args], stdout=fh, stderr=subprocess.STDOUT, env=self.env)
        fh.close()
        self.procs.append(p)
        return p

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


