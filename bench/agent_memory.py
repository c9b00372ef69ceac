"""Where a robot process's own memory goes: private memory added by each step of its imports.

    python bench/agent_memory.py [--scenario bench/ring-fleet.toml]

One fresh interpreter imports, in order, zenoh (all the bare agent imports), msgspec (dgvf's
wire codec and validation, which the bare agent does not use), then dgvf's modules the way
`dgvf agent` reaches them (each step's new modules are listed), then loads the scenario and
builds the agent. After each step it reads the process's private memory
(Private_Clean + Private_Dirty of /proc/self/smaps_rollup): pages no other agent shares, which
is about what PSS adds per agent in a fleet (it also counts the few private pages of each
extension module's mapping, about 0.3 MB for msgspec, which a fleet shares).
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from pathlib import Path

STEPS = ("zenoh", "msgspec", "dgvf.core.curves", "dgvf.core.models", "dgvf.core.scenario.schema",
         "dgvf.core.scenario", "dgvf.runtime.protocol", "dgvf.runtime.net", "dgvf.agent.main")


def private_mb() -> float:
    text = Path("/proc/self/smaps_rollup").read_text()
    return sum(int(v) for v in re.findall(r"Private_(?:Clean|Dirty):\s+(\d+)", text)) / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(Path(__file__).with_name("ring-fleet.toml")))
    args = ap.parse_args()
    start = last = private_mb()
    after_bare = None
    print(f"{'step':28s} {'+MB':>6} {'total':>6}  new modules")
    for name in STEPS:
        before = set(sys.modules)
        importlib.import_module(name)
        now = private_mb()
        new = sorted(m for m in set(sys.modules) - before if not m.startswith("_"))
        print(f"{name:28s} {now - last:6.2f} {now - start:6.2f}  {len(new)}: {' '.join(new)[:150]}")
        last = now
        if name == "msgspec":
            after_bare = now
    from dgvf.agent.main import Agent
    from dgvf.core.scenario import load

    s = load(args.scenario, [])
    Agent(s, 0, 1.0)
    now = private_mb()
    print(f"{'scenario and Agent':28s} {now - last:6.2f} {now - start:6.2f}")
    print(f"dgvf's part (everything after msgspec): {now - after_bare:.2f} MB; "
          f"the process's private memory in all: {now:.2f} MB")


if __name__ == "__main__":
    main()
