"""The baseline: a bare zenoh-python agent that only puts 32 bytes and polls two ring neighbours.

    python bench/bare_agent.py ID N RATE_HZ ENDPOINT EPOCH DURATION [--with FEATURE ...]

Ticks on the same kind of drift-free grid as dgvf's agents; prints one JSON line at the end
(ticks, late ticks, information age samples of the neighbours' values).

``--with`` adds, one at a time, what a dgvf agent does on the Zenoh side beyond this, so that
bench/agent_gap.py can say where the difference in CPU goes (none of them computes anything):

- ``drain``: rings of 8 per neighbour, taken until empty (one more poll per neighbour per tick);
- ``command``: one more subscriber polled every tick (dgvf's reconfiguration key);
- ``telemetry``: a second publisher with 100 bytes at 5 Hz and a third with 310 bytes at 1 Hz
  (dgvf's state and stats at their default rates);
- ``token``: a liveliness token;
- ``imports``: dgvf's agent modules imported (and not used): the interpreter's size alone.
"""

import json
import signal
import struct
import sys
import time

import zenoh
from zenoh.handlers import RingChannel

FEATURES = ("drain", "command", "telemetry", "token", "imports")


def main():
    # sys.argv by hand: argparse would make the baseline's process larger than it was
    i, n, rate, endpoint, epoch, duration = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), \
        sys.argv[4], float(sys.argv[5]), float(sys.argv[6])
    features = set(sys.argv[8:]) if sys.argv[7:8] == ["--with"] else set()
    if (len(sys.argv) > 7 and sys.argv[7] != "--with") or not features <= set(FEATURES):
        sys.exit(f"usage: bare_agent.py ID N RATE_HZ ENDPOINT EPOCH DURATION [--with {' '.join(FEATURES)}]")
    if "imports" in features:
        import dgvf.agent.main  # noqa: F401
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    s = zenoh.open(c)
    try:
        drop = zenoh.CongestionControl.DROP
        pub = s.declare_publisher(f"bare/{i}", congestion_control=drop, priority=zenoh.Priority.REAL_TIME,
                                  express=True)
        ring = 8 if "drain" in features else 1
        subs = [s.declare_subscriber(f"bare/{(i + d) % n}", RingChannel(ring)) for d in (-1, 1)]
        command = s.declare_subscriber("bare/command", RingChannel(4)) if "command" in features else None
        if "telemetry" in features:
            pub_state = s.declare_publisher(f"bare/{i}/state", congestion_control=drop)
            pub_stats = s.declare_publisher(f"bare/{i}/stats", congestion_control=drop)
        token = s.liveliness().declare_token(f"bare/alive/{i}") if "token" in features else None
        last = [None, None]
        period = 1.0 / rate
        telemetry_every, stats_every = max(1, round(rate / 5.0)), max(1, round(rate))  # 5 Hz and 1 Hz
        k, ticks, late, ages = 0, 0, 0, []
        while not stop and time.time() < epoch + duration:
            deadline = epoch + k * period
            while (remaining := deadline - time.time()) > 0:
                time.sleep(remaining)
            now = time.time()
            if now - deadline > period:
                k += int((now - deadline) / period)
            if now - deadline > 0.5 * period:
                late += 1
            ticks += 1
            for j, sub in enumerate(subs):
                if ring == 1:
                    smp = sub.try_recv()
                    if smp is not None:
                        last[j] = struct.unpack("<d", smp.payload.to_bytes()[:8])[0]
                else:
                    while (smp := sub.try_recv()) is not None:
                        last[j] = struct.unpack("<d", smp.payload.to_bytes()[:8])[0]
                if last[j] is not None:
                    ages.append(now - last[j])
            if command is not None:
                while command.try_recv() is not None:
                    pass
            pub.put(struct.pack("<d", time.time()) + bytes(24))
            if "telemetry" in features:
                if k % telemetry_every == 0:
                    pub_state.put(bytes(100))
                if k % stats_every == 0:
                    pub_stats.put(bytes(310))
            k += 1
        if token is not None:
            token.undeclare()
        print(json.dumps({"id": i, "ticks": ticks, "late": late, "ages": ages}), flush=True)
    finally:
        s.close()


if __name__ == "__main__":
    main()
