"""Fuzz every decoder of the wire protocol with hypothesis, and the whole agent input path.

    python bench/fuzz.py [--payloads 100000] [--sequences 2000]

Runs the tests' own properties with large example counts: each decoder of dgvf.runtime.protocol
(coordination, pose, telemetry, statistics, events, the start signal) against payloads of any
content (random bytes and msgpack arrays of any shape and values), asserting that none raises and
that every drop is counted; and a real Agent driven through sequences of such messages between
ticks, asserting that none ends it or moves its state out of bounds. Prints payloads per decoder,
exceptions (0 if the run passed), time, and the reasons the decoders gave. Both cores (pytest-xdist).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--payloads", type=int, default=100_000, help="per decoder")
    ap.add_argument("--sequences", type=int, default=2000, help="message sequences per scenario for the agent")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "fuzz.jsonl"
        env = dict(os.environ, DGVF_FUZZ_EXAMPLES=str(args.payloads), DGVF_FUZZ_REPORT=str(report),
                   DGVF_AGENT_FUZZ_EXAMPLES=str(args.sequences))
        t0 = time.monotonic()
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "2",
                               "tests/test_protocol.py::test_no_payload_makes_a_decoder_raise",
                               "tests/test_agent_inputs.py"], cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.monotonic() - t0
        rows = [json.loads(line) for line in report.read_text().splitlines()] if report.exists() else []
    print(proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr[-2000:])
    print("| decoder | payloads | exceptions | seconds | rejected by reason |")
    print("|---|---|---|---|---|")
    for r in rows:
        reasons = ", ".join(f"{k}: {v}" for k, v in sorted(r["rejected"].items(), key=lambda kv: -kv[1]))
        print(f"| {r['decoder']} | {r['payloads']} | {0 if proc.returncode == 0 else 'see above'} | "
              f"{r['seconds']:.0f} | {reasons} |")
    print(f"agent input sequences: {args.sequences} per scenario ({'passed' if proc.returncode == 0 else 'FAILED'}); "
          f"total {wall:.0f} s")
    sys.exit(proc.returncode)


if __name__ == "__main__":
    main()
