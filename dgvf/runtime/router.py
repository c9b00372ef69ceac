"""`dgvf router`: an embedded Zenoh router (a Python session in router mode).

Every process of a run is a client of it (80 clients at 50 Hz were delivered in
full on 2 cores, where an 80-peer mesh collapsed). zenohd can replace it:
``zenohd -l tcp/0.0.0.0:7447 --no-multicast-scouting`` (deploy/ has configurations).
"""

from __future__ import annotations

import sys
import time

from dgvf.runtime.net import Stop, open_session


def run(listen: list[str], config_file: str | None = None, parent_pid: int | None = None) -> int:
    stop = Stop(parent_pid)
    session = open_session("router", listen=listen, config_file=config_file)
    try:
        print(f"router: listening on {', '.join(listen) or 'the endpoints of ' + str(config_file)}",
              file=sys.stderr, flush=True)
        while stop.wait_until(time.time() + 1.0):
            pass
        return 0
    finally:
        session.close()
