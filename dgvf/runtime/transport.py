"""What a process loop needs of the network, and Zenoh's implementation of it.

Agent, target, plant and monitor talk to the network only through these calls, so that the same
loops run over a Zenoh session in real processes and over the in-memory bus of
dgvf.runtime.lockstep in a test:

- ``publisher(key, ...)``: ``put(payload, attachment=None)`` on one key;
- ``ring(key_expr, size)``: the newest ``size`` samples on a key expression, taken by the loop
  when it wakes (``payloads()`` or ``samples()``): bounded, so a flood on one key costs only
  that key's messages, and polled, so no callback thread takes the GIL per message;
- ``token(key)`` and ``liveliness(key_expr, size)``: a process's presence, and others' comings
  and goings (``Sample.put`` False for a token gone);
- ``query(key, timeout)``: the payloads of the replies (the launcher's epoch and fleet config), and
  ``queryable(key, answer)``: answer them (``answer()`` gives the reply, or None for none yet).

Publishers' options say what the traffic is, not how Zenoh carries it: ``realtime`` (the highest
priority), ``express`` (sent at once, not batched), ``reliable`` (blocks rather than drops: the
launcher's events, few and each one needed).
"""

from __future__ import annotations

from typing import NamedTuple


class Sample(NamedTuple):
    key: str
    payload: bytes
    attachment: bytes | None = None
    put: bool = True          # liveliness: False when the token is gone


class ZenohRing:
    def __init__(self, subscriber):
        self._sub = subscriber

    def payloads(self) -> list[bytes]:
        return [s.payload.to_bytes() for s in iter(self._sub.try_recv, None)]

    def samples(self) -> list[Sample]:
        import zenoh

        put = zenoh.SampleKind.PUT
        return [Sample(str(s.key_expr), s.payload.to_bytes(),
                       None if s.attachment is None else s.attachment.to_bytes(), s.kind == put)
                for s in iter(self._sub.try_recv, None)]

    def undeclare(self) -> None:
        self._sub.undeclare()


class ZenohTransport:
    """The calls above on an open Zenoh session (which its owner closes)."""

    def __init__(self, session):
        self.session = session

    def publisher(self, key: str, realtime: bool = False, express: bool = False, reliable: bool = False):
        import zenoh

        kw = {"congestion_control": zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP}
        if realtime:
            kw["priority"] = zenoh.Priority.REAL_TIME
        if express:
            kw["express"] = True
        if reliable:
            kw["reliability"] = zenoh.Reliability.RELIABLE
        return self.session.declare_publisher(key, **kw)

    def ring(self, key_expr: str, size: int) -> ZenohRing:
        from zenoh.handlers import RingChannel

        return ZenohRing(self.session.declare_subscriber(key_expr, RingChannel(size)))

    def token(self, key: str):
        return self.session.liveliness().declare_token(key)

    def liveliness(self, key_expr: str, size: int) -> ZenohRing:
        from zenoh.handlers import RingChannel

        return ZenohRing(self.session.liveliness().declare_subscriber(key_expr, RingChannel(size), history=True))

    def query(self, key: str, timeout: float) -> list[bytes]:
        return [r.ok.payload.to_bytes() for r in self.session.get(key, timeout=timeout) if r.ok is not None]

    def queryable(self, key: str, answer):
        """Replies with ``answer()`` (called on Zenoh's thread: it must only read what is there)."""
        def reply(query):
            payload = answer()
            if payload is not None:
                query.reply(query.key_expr, payload)

        return self.session.declare_queryable(key, reply)
