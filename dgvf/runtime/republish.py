"""`dgvf replay RUN.mcap [--speed X]`: a recorded run again, onto a router.

Every recorded message is put again on its key at its recorded pace (``speed`` times faster),
liveliness tokens come and go when they did, wall-clock stamps are moved to now, and the epoch
and fleet config are answered as the launcher did, so `dgvf monitor --scenario S` (with
``--time-scale`` the run's times the speed), a Rerun viewer or any subscriber sees the run as it
went. A message the recorder kept whole goes as it came.
"""

from __future__ import annotations

import sys
import time

import msgspec

from dgvf.recorder import channels as C
from dgvf.recorder.log import LogError, RunLog
from dgvf.runtime import protocol as P
from dgvf.runtime import signing


def say(text: str) -> None:
    print(f"replay: {text}", file=sys.stderr, flush=True)


def _restamped(cls: type, payload: bytes, shift: float, speed: float, t0: float) -> bytes:
    """The message with its wall-clock stamp moved as the replay moves time."""
    msg = msgspec.msgpack.decode(payload, type=cls)   # the recorder checked it decodes as dgvf writes it
    if not hasattr(msg, "t_wall"):
        return payload
    return P.encode(msgspec.structs.replace(msg, t_wall=t0 + shift + (msg.t_wall - t0) / speed))


def republish(path: str, connect: list[str], speed: float = 1.0, zenoh_config: str | None = None) -> int:
    from dgvf.runtime.net import Stop, open_session
    from dgvf.runtime.transport import ZenohTransport

    try:
        log = RunLog(path)
        records = list(log.messages())
    except LogError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if not records:
        print(f"error: {path}: no messages", file=sys.stderr)
        return 2
    keys = P.Keys(log.swarm)
    t0 = records[0].recv
    stop = Stop()
    session = open_session("client", connect, stop=stop, config_file=zenoh_config, announce=say)
    try:
        net = ZenohTransport(session)
        start = time.time() + 0.5
        shift = start - t0     # recorded wall time t -> now: start + (t - t0) / speed
        epoch = None if log.epoch is None else start + (log.epoch - t0) / speed
        reply = None if epoch is None else signing.epoch_reply(epoch, log.swarm, None)
        queryables = [net.queryable(keys.epoch, lambda: reply)]
        config = log.fleet_config()
        if config is not None and epoch is not None:
            moved = P.encode(msgspec.structs.replace(config, epoch=epoch, time_scale=config.time_scale * speed))
            queryables.append(net.queryable(keys.config, lambda: moved))
        say(f"{len(records)} messages of {log.swarm} from {path} at {speed:g}x"
            + (f"; epoch {epoch!r} (a monitor: --time-scale {log.time_scale * speed:g})" if epoch else ""))
        publishers, tokens = {}, {}
        for rec in records:
            if not stop.wait_until(start + (rec.recv - t0) / speed):
                break
            if rec.payload is None:
                if rec.put and rec.key not in tokens:
                    tokens[rec.key] = net.token(rec.key)
                elif not rec.put and rec.key in tokens:
                    tokens.pop(rec.key).undeclare()
                continue
            # one the recorder kept whole (malformed, or not as dgvf writes it) goes as it came
            payload = rec.payload if rec.kept_whole else _restamped(C.kind_of(log.swarm, rec.key), rec.payload,
                                                                   shift, speed, t0)
            if rec.key not in publishers:
                publishers[rec.key] = net.publisher(rec.key, reliable=True)
            publishers[rec.key].put(payload)
        for token in tokens.values():
            token.undeclare()
        say("done" if not stop.stopped else f"stopped ({stop.reason})")
        return 0
    finally:
        session.close()
