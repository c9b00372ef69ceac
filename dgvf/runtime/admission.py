"""Whether a well-formed message is believable: what a receiver admits from one sender.

dgvf.runtime.protocol checks a message's form; this module checks its values against what the
receiver can expect (dgvf.core.limits), so that no message can stop or steer a robot:

- time: a message never comes from the future: t_sim <= the receiver's clock + ``lead`` (a
  period or two and the allowed clock skew); t_wall likewise. Old messages pass here; the
  receiver keeps the newest and counts older ones as stale;
- range: each coordinate within W_k of its nominal value, |w_k - w_k*' t_sim - w*_k,j| <= W_k;
  a position inside the workspace;
- reachability: from the last value admitted from the same incarnation of the sender, no
  coordinate moved further than the sender could have, |dw_k - w_k*' dt| <= R_k dt; no position
  further than the top speed allows (plus measurement noise);
- sequence: within an incarnation, sequence numbers only increase, so a replay is refused, and
  by at most one per period of the sender since its last admitted message, so one forged number
  cannot make every later real message look like a replay;
- a new incarnation (a restarted sender) only once the current one has been silent for
  ``silence`` (network.neighbour_timeout: a live sender speaks more often than that), and only
  with a value reachable from the last one admitted from the key, whichever incarnation sent
  it. So nobody can take over a live robot's key by starting fresh incarnations, and a key
  changes incarnation at most once per ``silence``; each change is counted (``incarnations``).

None of this can lock a real sender out: the reachable band grows with the time since its last
admitted value, so after a partition heals or a pause ends its values are admitted again, and a
restarted robot (it resumes from its state file, or starts again from its scenario start in a
container, seconds later) is well inside the band. A plausible lie from someone who can publish
on the sender's key while it is silent still passes these checks; that is what the closed
network (dgvf.runtime.security: mutual TLS and access control) is for.
"""

from __future__ import annotations

import math
from collections import OrderedDict

from dgvf.core.limits import Limits

# Incarnations remembered per sender; more than a few only happens when someone forges them.
INCARNATIONS = 4


class _Incarnations(OrderedDict):
    """The last admitted (seq, t_sim, values) per incarnation, least recently used first out."""

    def remember(self, inc: int, record: tuple) -> None:
        self[inc] = record
        self.move_to_end(inc)
        while len(self) > INCARNATIONS:
            self.popitem(last=False)


MAX_TRANSIT = 60.0  # s of wall time: a message older than this is not from a working network


def _untimely(msg, t_now: float, wall_now: float, lead: float, skew: float) -> str | None:
    if msg.t_sim > t_now + lead or msg.t_wall > wall_now + skew + lead:
        return "from the future"
    if msg.t_wall < wall_now - MAX_TRANSIT:
        return "too old"
    return None


def _too_many(seq: int, last_seq: int, dt: float, period: float) -> bool:
    """More messages than one per period since the last one (and a margin of two)."""
    return seq - last_seq > dt / period + 2


class CoordAdmission:
    """Admits one neighbour's coordination messages (``ref``: its offsets w*_j)."""

    def __init__(self, limits: Limits, speeds: tuple[float, ...], ref: tuple[float, ...], lead: float,
                 period: float, silence: float = 0.0):
        self.limits, self.speeds, self.ref, self.lead, self.period = limits, speeds, ref, lead, period
        self.silence = silence
        self.seen = _Incarnations()
        self.current: int | None = None   # the incarnation admitted last
        self.incarnations = 0             # changes of incarnation admitted (restarts)

    def check(self, msg, t_now: float, wall_now: float) -> str | None:
        """None if believable, else the reason (a short phrase, counted by the receiver)."""
        lim = self.limits
        if (late := _untimely(msg, t_now, wall_now, self.lead, lim.clock_skew)) is not None:
            return late
        # the bounds of the first len(ref) coordinates (a pinned target's leader has w1 only); the
        # validator checked that the message has as many. Indexing, not zip: this runs per message
        t_sim, speeds, bounds = msg.t_sim, self.speeds, lim.w_deviation
        w = msg.w
        for k, r in enumerate(self.ref):
            if abs(w[k] - speeds[k] * t_sim - r) > bounds[k]:
                return "out of range"
        last = self.seen.get(msg.inc)
        if last is not None:
            seq, t, w_last = last
            if msg.seq <= seq:
                return "replayed"
            dt = t_sim - t
            if dt < 0:
                return "replayed"  # a newer number with an older time: not from a real sender
            if _too_many(msg.seq, seq, dt, self.period):
                return "unreachable"
        elif self.current is not None:  # a new incarnation on a key that had one
            seq, t, w_last = self.seen[self.current]
            dt = t_sim - t
            if dt < self.silence:
                return "incarnation still speaking"
        else:
            return None  # the key's first message: in range and on time is all one can ask
        rates = lim.w_rate
        for k in range(len(self.ref)):
            wk = w[k]
            if abs(wk - w_last[k] - speeds[k] * dt) > rates[k] * dt + 1e-9 * (1.0 + abs(wk)):
                return "unreachable"
        return None

    def admit(self, msg) -> tuple[int, int, float] | None:
        """Remember an admitted message; returns (incarnation, previous seq, previous t_sim) when
        it has one."""
        last = self.seen.get(msg.inc)
        if last is None and self.current is not None:
            self.incarnations += 1
        self.current = msg.inc
        self.seen.remember(msg.inc, (msg.seq, msg.t_sim, tuple(msg.w)))
        return None if last is None else (msg.inc, last[0], last[1])


class PoseAdmission:
    """Admits measured positions of something that moves at most ``speed`` (the target)."""

    def __init__(self, limits: Limits, speed: float, noise_std: float, lead: float, period: float):
        self.limits, self.speed, self.lead, self.period = limits, speed, lead, period
        # two noisy samples differ by up to ~6 sigma sqrt(2) without any motion
        self.jitter = 8.5 * noise_std + 1e-3
        self.seen = _Incarnations()

    def check(self, msg, t_now: float, wall_now: float) -> str | None:
        if (late := _untimely(msg, t_now, wall_now, self.lead, self.limits.clock_skew)) is not None:
            return late
        if not self.limits.inside(msg.p):
            return "out of range"
        last = self.seen.get(msg.inc)
        if last is not None:
            seq, t, p = last
            if msg.seq is None:  # a message without sequence numbers (ROS): ordered by time alone
                if msg.t_sim <= t:
                    return "replayed"
            elif msg.seq <= seq or msg.t_sim < t:
                return "replayed"
            elif _too_many(msg.seq, seq, msg.t_sim - t, self.period):
                return "unreachable"
            if math.dist(msg.p, p) > self.speed * (msg.t_sim - t) + self.jitter:
                return "unreachable"
        return None

    def admit(self, msg) -> None:
        self.seen.remember(msg.inc, (msg.seq, msg.t_sim, tuple(msg.p)))
