"""A hostile client for fault-injection tests: it speaks the wire format of dgvf.runtime.protocol.

Each method is one attack of docs/reliability.md against a running swarm, from a plain Zenoh
session (with or without credentials): values no robot could send, times from the future,
mirrored messages with a lie in them, a flood of junk on one key, and start signals that are
not a time. Nothing in the runtime imports this module.
"""

from __future__ import annotations

import math
import random
import threading
import time

from dgvf.runtime import protocol as P


class Attacker:
    def __init__(self, session, swarm: str, epoch: float | None = None, time_scale: float = 1.0):
        self.session, self.keys = session, P.Keys(swarm)
        self.epoch, self.scale = epoch, time_scale
        self.inc = P.new_incarnation()
        self.seq = 0
        self._threads: list[threading.Thread] = []
        self._queryables = []

    def now(self) -> float:
        return (time.time() - self.epoch) * self.scale if self.epoch is not None else 0.0

    def _coord(self, sender: int, w: list[float], t_sim: float | None = None) -> bytes:
        self.seq += 1
        return P.encode(P.Coord(P.VERSION, sender, self.inc, self.seq, self.now() if t_sim is None else t_sim,
                                time.time(), w))

    def absurd_coord(self, sender: int, count: int = 10, value: float = 1e308, gap: float = 0.0) -> None:
        """Well-formed messages under ``sender``'s key with a finite but absurd w2, ``gap`` s apart."""
        for _ in range(count):
            self.session.put(self.keys.coord(sender), self._coord(sender, [0.0, value]))
            time.sleep(gap)

    def future_coord(self, sender: int, w: list[float], t_sim: float = 1e6, count: int = 1) -> None:
        for _ in range(count):
            self.session.put(self.keys.coord(sender), self._coord(sender, w, t_sim))

    def pose(self, target: str, p: list[float], t_sim: float | None = None, count: int = 1,
             gap: float = 0.0) -> None:
        for _ in range(count):
            self.seq += 1
            msg = P.Pose(P.VERSION, self.inc, self.seq, self.now() if t_sim is None else t_sim, time.time(), p)
            self.session.put(self.keys.pose(target), P.encode(msg))
            time.sleep(gap)

    def mirror(self, sender: int, shift: tuple[float, ...], duration: float) -> None:
        """For ``duration`` wall seconds, republish every message of ``sender`` with w + shift
        (same id, incarnation and sequence number: what a naive man in the middle does)."""
        from zenoh.handlers import FifoChannel

        sub = self.session.declare_subscriber(self.keys.coord(sender), FifoChannel(1024))
        pub = self.session.declare_publisher(self.keys.coord(sender))

        def run():
            end = time.time() + duration
            validator = P.Validator()
            mirrored = set()  # our own puts come back to our subscriber: mirror each message once
            while time.time() < end:
                sample = sub.try_recv()
                if sample is None:
                    time.sleep(0.002)
                    continue
                msg = validator.coord(sample.payload.to_bytes(), sender, len(shift))
                if msg is not None and (msg.inc, msg.seq) not in mirrored:
                    mirrored.add((msg.inc, msg.seq))
                    lie = P.Coord(msg.v, msg.id, msg.inc, msg.seq, msg.t_sim, msg.t_wall,
                                  [w + d for w, d in zip(msg.w, shift, strict=True)])
                    pub.put(P.encode(lie))
            sub.undeclare()
            pub.undeclare()

        self._start(run)

    def flood(self, sender: int, count: int = 100_000, size: int = 48, seed: int = 0) -> float:
        """``count`` junk payloads on ``sender``'s key as fast as possible; returns the seconds it took."""
        import zenoh

        rng = random.Random(seed)
        junk = [bytes(rng.getrandbits(8) for _ in range(size)) for _ in range(64)]
        pub = self.session.declare_publisher(self.keys.coord(sender), congestion_control=zenoh.CongestionControl.DROP,
                                             priority=zenoh.Priority.REAL_TIME, express=True)
        t0 = time.perf_counter()
        for k in range(count):
            pub.put(junk[k % len(junk)])
        pub.undeclare()
        return time.perf_counter() - t0

    def fake_epoch(self, answers: list[bytes]) -> None:
        """Answer start-signal queries with these payloads (e.g. b"nan", b"inf", b"now + 1e6")."""
        def on_query(query):
            for a in answers:
                query.reply(query.key_expr, a)

        self._queryables.append(self.session.declare_queryable(self.keys.epoch, on_query))

    def _start(self, fn) -> None:
        th = threading.Thread(target=fn, daemon=True)
        th.start()
        self._threads.append(th)

    def close(self) -> None:
        for th in self._threads:
            th.join(timeout=30)
        for q in self._queryables:
            q.undeclare()


def far_future_epoch() -> bytes:
    return repr(time.time() + 1e6).encode()


NOT_A_TIME = [b"nan", b"inf", b"-inf", b"soon", repr(math.nan).encode()]
