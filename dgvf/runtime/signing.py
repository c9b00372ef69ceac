"""The run key: what only the launcher of this run and its children know.

`dgvf run` draws a fresh random key for every run and hands it to the processes it starts in
their environment (DGVF_RUN_KEY, hex), never over the network. The launcher tags its start
signal (the epoch reply) and its fault events with an HMAC-SHA256 of the message under that key
(truncated to 128 bits); a process that has the key believes only tagged ones. So, even without
`--secure`, a stranger on the network cannot start the launcher's fleet on another clock or
write faults into its summary: it would need the key, and a tag from an earlier run is made with
another key. What the key does not cover (a process started by hand has no key and believes
any believable epoch; robots' own messages are not signed) is in docs/reliability.md.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets

RUN_KEY_ENV = "DGVF_RUN_KEY"
TAG_BYTES = 16


def new_key() -> str:
    """A fresh run key, as the hex text the environment carries."""
    return secrets.token_hex(16)


def run_key(environ=os.environ) -> bytes | None:
    """This process's run key, from its environment; None when it was not started by `dgvf run`."""
    text = environ.get(RUN_KEY_ENV)
    if not text:
        return None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SystemExit(f"error: {RUN_KEY_ENV} is not hex") from None
    if len(key) < 16:
        raise SystemExit(f"error: {RUN_KEY_ENV} is shorter than 128 bits")
    return key


def tag(key: bytes, kind: str, swarm: str, body: bytes) -> bytes:
    """The HMAC of one message: its kind and the swarm are in it, so that a tag for one kind or
    one fleet is not valid for another."""
    return hmac.new(key, f"{kind}\0{swarm}\0".encode() + body, hashlib.sha256).digest()[:TAG_BYTES]


def valid(key: bytes, kind: str, swarm: str, body: bytes, mac: bytes) -> bool:
    return len(mac) == TAG_BYTES and hmac.compare_digest(tag(key, kind, swarm, body), mac)


def epoch_reply(epoch: float, swarm: str, key: bytes | None) -> bytes:
    """The launcher's answer to the start query: the epoch as text, then its tag in hex."""
    text = repr(epoch).encode()
    return text if key is None else text + b" " + tag(key, "epoch", swarm, text).hex().encode()
