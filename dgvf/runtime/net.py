"""Zenoh sessions and process plumbing shared by the router, agents, target, monitor and launcher.

Pitfalls handled here: multicast scouting is off and endpoints are explicit; a client comes
back to a returning router within a second (Zenoh's default retry backs off to 4 s); SIGINT and
SIGTERM become a flag so the main loop leaves through ``finally`` and closes its session (a
callback subscriber otherwise hangs interpreter exit); child processes exit when the launcher
that started them is gone, so no process is left behind.

Credentials (dgvf.runtime.security): with ``credentials``, a client presents its identity's
certificate over mutual TLS (endpoints ``tls/HOST:PORT``). Any other Zenoh setting comes from a
configuration file (``config_file``, or the ``ZENOH_CONFIG`` environment variable), on top of
which the endpoints and mode given here are set.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
# Reconnect quickly: every period the router is away, the fleet is blind.
RETRY = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}
# Batches a link may queue per priority (Zenoh's default: 2). A process that gets no CPU for a few
# milliseconds, as 80 robot processes on 2 cores do, otherwise finds its queue full and drops every
# put after 1 ms (wait_before_drop): 2 % of the coordination messages and bursts of a robot's
# commands long enough for its watchdog to stop it. Batches are allocated only when used.
TX_QUEUE = {"real_time": 8, "data": 8}
EPOCH_HORIZON = 120.0         # s: a start signal further ahead than this is not believed
EPOCH_MAX_AGE = 7 * 86400.0   # s: a restart a week into a run still gets its epoch


def config(mode: str, connect: list[str] = (), listen: list[str] = (), config_file: str | None = None,
           credentials=None):
    import zenoh

    if config_file:
        c = zenoh.Config.from_file(config_file)
    elif os.environ.get("ZENOH_CONFIG"):
        c = zenoh.Config.from_env()
    else:
        c = zenoh.Config()
        for priority, batches in TX_QUEUE.items():
            c.insert_json5(f"transport/link/tx/queue/size/{priority}", str(batches))
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    if connect:
        c.insert_json5("connect/endpoints", json.dumps(list(connect)))
        c.insert_json5("connect/retry", json.dumps(RETRY))
    if listen:
        c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if credentials is not None:
        bad = [e for e in (*connect, *listen) if not e.startswith("tls/")]
        if bad:
            raise SystemExit(f"error: with credentials every endpoint is tls/HOST:PORT, not {', '.join(bad)}")
        credentials.check()
        tls = credentials.router_tls() if mode == "router" else credentials.client_tls()
        c.insert_json5("transport/link/tls", json.dumps(tls))
    return c


def open_session(mode: str, connect: list[str] = (), listen: list[str] = (), config_file: str | None = None,
                 stop: Stop | None = None, credentials=None, announce=None):
    """A Zenoh session. A client retries until its router answers (telling so after a second),
    then gives up with an error that names the router."""
    import zenoh

    zenoh.init_log_from_env_or("error")
    # a client waits for its router: containers and processes start in any order
    timeout = float(os.environ.get("DGVF_CONNECT_TIMEOUT", "20"))
    start = time.monotonic()
    told = False
    where = ", ".join(connect or listen) or "the configured endpoints"
    while True:
        try:
            return zenoh.open(config(mode, connect, listen, config_file, credentials))
        except zenoh.ZError as e:
            waited = time.monotonic() - start
            if mode != "client" or waited > timeout or (stop is not None and stop.stopped):
                reason = str(e).split(" at /")[0]
                hint = " (is the router started with these credentials?)" if credentials is not None else ""
                raise SystemExit(f"error: no Zenoh {'router' if mode == 'client' else 'session'} at {where} "
                                 f"(tried for {timeout:g} s, DGVF_CONNECT_TIMEOUT): {reason}{hint}") from None
            if not told and waited > 1.0 and announce is not None:
                announce(f"waiting for the router at {where} (up to {timeout:g} s, DGVF_CONNECT_TIMEOUT)")
                told = True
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


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nobody listens on now (for a router started next)."""
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def serve(loop, connect: list[str], epoch: float | None, keys, stop: Stop, credentials=None,
          config_file: str | None = None, announce=None) -> bool:
    """The network shell of a process loop (the target's, the plant's): a client session, the
    loop attached to it (dgvf.runtime.transport), the epoch (asked of the launcher unless given),
    then a wake at every deadline until a stop; the session closed however it ends. False if it
    stopped before it had an epoch."""
    from dgvf.runtime.transport import ZenohTransport

    session = open_session("client", connect, stop=stop, credentials=credentials, config_file=config_file,
                           announce=announce)
    try:
        net = ZenohTransport(session)
        loop.attach(net)
        if epoch is None:
            epoch = fetch_epoch(net, keys, stop, announce)
            if epoch is None:
                return False
        loop.begin(epoch)
        import gc

        gc.freeze()  # start-up objects never die: keep collections from walking them every tick
        while loop.clock.sleep_until(loop.next_wake(), stop):
            loop.wake()
        loop.token.undeclare()
        return True
    finally:
        session.close()


def believable_epoch(value: float | None, now: float) -> bool:
    return value is not None and now - EPOCH_MAX_AGE <= value <= now + EPOCH_HORIZON


def fetch_epoch(net, keys, stop: Stop, announce=None, run_key: bytes | None = None) -> float | None:
    """Ask the launcher's queryable (``keys.epoch``, dgvf.runtime.protocol.Keys) over ``net``
    (dgvf.runtime.transport) for the shared epoch until it answers or we stop.

    The launcher answers once every agent is up, which is the start barrier; an agent that
    starts later (a restart) gets the same epoch at once. A reply that is not a finite time
    between a week ago and two minutes ahead is not believed, nor, for a process the launcher
    started (its run key in the environment, dgvf.runtime.signing), one that is not tagged under
    that key; each refusal is told once per reason and value.
    """
    from dgvf.runtime import signing
    from dgvf.runtime.protocol import Validator

    key = keys.epoch
    secret = run_key if run_key is not None else signing.run_key()
    validator = Validator()
    told_wait, told = False, set()
    started = time.monotonic()
    while not stop.stopped:
        for payload in net.query(key, 0.5):
            value = validator.epoch(payload, secret, keys.swarm)
            if believable_epoch(value, time.time()):
                return value
            why = validator.last if value is None else "not a believable time"
            # told once per reason and value (a few at most: a stranger may answer anything)
            epoch_text = payload.split(b" ")[0][:32].decode("ascii", "replace")
            if (why, epoch_text) not in told and len(told) < 8 and announce is not None:
                announce(f"ignored a start signal on {key}: {why} (epoch {epoch_text})")
                told.add((why, epoch_text))
        if not told_wait and announce is not None and time.monotonic() - started > 1.0:
            announce(f"waiting for the start signal on {key}: `dgvf run` gives it once every agent "
                     "is up; without a launcher, give every process the same --epoch UNIX_TIME")
            told_wait = True
        stop.wait_until(time.time() + 0.2)
    return None
