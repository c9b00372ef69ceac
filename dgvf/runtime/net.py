"""Zenoh sessions and process plumbing shared by the router, agents, target, monitor and launcher.

Pitfalls handled here (notes/zenoh.md): multicast scouting is off and endpoints are explicit;
SIGINT/SIGTERM become a flag so the main loop leaves through ``finally`` and closes its session
(a callback subscriber otherwise hangs interpreter exit); child processes exit when the launcher
that started them is gone, so no process is left behind.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def config(mode: str, connect: list[str] = (), listen: list[str] = (), config_file: str | None = None):
    import zenoh

    c = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    if connect:
        c.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if listen:
        c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    return c


def open_session(mode: str, connect: list[str] = (), listen: list[str] = (), config_file: str | None = None,
                 stop: Stop | None = None):
    """A Zenoh session. A client retries until its router answers, then gives up with a clear error."""
    import zenoh

    zenoh.init_log_from_env_or("error")
    # a client waits for its router: containers and processes start in any order
    timeout = float(os.environ.get("DGVF_CONNECT_TIMEOUT", "20"))
    deadline = time.monotonic() + timeout
    while True:
        try:
            return zenoh.open(config(mode, connect, listen, config_file))
        except zenoh.ZError as e:
            if mode != "client" or time.monotonic() > deadline or (stop is not None and stop.stopped):
                where = ", ".join(connect or listen) or "the configured endpoints"
                raise SystemExit(f"error: no Zenoh {'router' if mode == 'client' else 'session'} at {where} "
                                 f"(tried for {timeout:g} s, DGVF_CONNECT_TIMEOUT): {str(e).split(' at /')[0]}") from None
            time.sleep(0.25)


class Stop:
    """Set by SIGINT/SIGTERM or when ``parent_pid`` is gone; ``wait(t)`` sleeps until t or a stop."""

    def __init__(self, parent_pid: int | None = None):
        self._event = threading.Event()
        self.parent_pid = parent_pid
        self.reason = ""
        self._last_parent_check = 0.0
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        self.reason = signal.Signals(signum).name
        self._event.set()

    def set(self, reason: str = "stopped") -> None:
        self.reason = reason
        self._event.set()

    @property
    def stopped(self) -> bool:
        if not self._event.is_set() and self.parent_pid is not None:
            now = time.monotonic()
            if now - self._last_parent_check > 0.5:
                self._last_parent_check = now
                if os.getppid() != self.parent_pid:
                    self.set("parent exited")
        return self._event.is_set()

    def wait_until(self, deadline: float) -> bool:
        """Sleep until wall time ``deadline`` (time.time()); False if stopped meanwhile."""
        while True:
            if self.stopped:
                return False
            remaining = deadline - time.time()
            if remaining <= 0:
                return True
            # time.sleep, not Event.wait (no lock and condition per wake); waking at least every
            # 0.2 s notices a signal, since PEP 475 resumes the sleep after the handler
            time.sleep(min(remaining, 0.2))


def fetch_epoch(session, key: str, stop: Stop, announce=None) -> float | None:
    """Ask ``key`` (the launcher's queryable) for the shared epoch until it answers or we stop.

    The launcher answers once every agent is up, which is the start barrier; an agent that
    starts later (a restart) gets the same epoch at once.
    """
    told = False
    while not stop.stopped:
        for reply in session.get(key, timeout=0.5):
            if reply.ok is not None:
                try:
                    return float(reply.ok.payload.to_bytes().decode())
                except ValueError:
                    continue
        if not told and announce is not None:
            announce(f"waiting for the start signal on {key}")
            told = True
        stop.wait_until(time.time() + 0.2)
    return None
