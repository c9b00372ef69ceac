"""The baseline: a bare zenoh-python agent that only puts 32 bytes and polls two ring neighbours.

    python bench/bare_agent.py ID N RATE_HZ ENDPOINT EPOCH DURATION

Ticks on the same kind of drift-free grid as dgvf's agents; prints one JSON line at the end
(ticks, late ticks, information age samples of the neighbours' values).
"""

import json
import signal
import struct
import sys
import time

import zenoh
from zenoh.handlers import RingChannel


def main():
    i, n, rate, endpoint, epoch, duration = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), \
        sys.argv[4], float(sys.argv[5]), float(sys.argv[6])
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    s = zenoh.open(c)
    try:
        pub = s.declare_publisher(f"bare/{i}", congestion_control=zenoh.CongestionControl.DROP,
                                  priority=zenoh.Priority.REAL_TIME, express=True)
        subs = [s.declare_subscriber(f"bare/{(i + d) % n}", RingChannel(1)) for d in (-1, 1)]
        last = [None, None]
        period = 1.0 / rate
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
                smp = sub.try_recv()
                if smp is not None:
                    last[j] = struct.unpack("<d", smp.payload.to_bytes()[:8])[0]
                if last[j] is not None:
                    ages.append(now - last[j])
            pub.put(struct.pack("<d", time.time()) + bytes(24))
            k += 1
        print(json.dumps({"id": i, "ticks": ticks, "late": late, "ages": ages}), flush=True)
    finally:
        s.close()


if __name__ == "__main__":
    main()
