"""Screenshot a Rerun recording in the real Rerun viewer, headless (for docs/).

    python scripts/screenshot.py RECORDING.rrd OUT.png [--time SECONDS] [--size 1600]

The viewer needs a Vulkan adapter; without a GPU, Mesa's software one (lavapipe) works: Debian's
mesa-vulkan-drivers and libvulkan1 are fetched with `apt-get download` and unpacked into a cache
folder (no root, nothing installed), and the viewer is pointed at them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "dgvf" / "vulkan"


def lavapipe() -> dict:
    """Environment variables that give the viewer a software Vulkan device."""
    libdir = CACHE / "usr" / "lib" / "x86_64-linux-gnu"
    icd = CACHE / "lvp_icd.json"
    if not icd.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run(["apt-get", "download", "mesa-vulkan-drivers", "libvulkan1"], cwd=tmp, check=True)
            for deb in Path(tmp).glob("*.deb"):
                subprocess.run(["dpkg", "-x", str(deb), str(CACHE)], check=True)
        src = next((CACHE / "usr" / "share" / "vulkan" / "icd.d").glob("lvp_icd*.json"))
        data = json.loads(src.read_text())
        data["ICD"]["library_path"] = str(libdir / Path(data["ICD"]["library_path"]).name)
        icd.write_text(json.dumps(data))
    env = {"VK_ICD_FILENAMES": str(icd),
           "LD_LIBRARY_PATH": f"{libdir}:{os.environ.get('LD_LIBRARY_PATH', '')}"}
    return env


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording")
    ap.add_argument("out")
    ap.add_argument("--time", type=float, help="simulated time to show (default: the end)")
    ap.add_argument("--size", type=int, default=1600)
    args = ap.parse_args()
    os.environ.update(lavapipe())
    import rerun_cli
    from rerun.experimental import ViewerClient

    exe = str(Path(rerun_cli.__file__).parent / "rerun")
    vc = ViewerClient.spawn(headless=True, port=9877, hide_welcome_screen=True, executable_path=exe)
    try:
        vc.open(str(Path(args.recording).resolve()))
        deadline = time.time() + 120
        png = None
        while time.time() < deadline:
            try:
                vc.get_state()
                if args.time is not None:
                    vc.set_time("sim_time", duration=args.time, play_state="paused")
                else:
                    vc.set_time("sim_time", duration=1e6, play_state="paused")
                time.sleep(3.0)
                png = vc.take_screenshot(max_size=args.size)
                break
            except Exception as e:  # the first screenshot can time out while the viewer warms up
                print(f"waiting for the viewer: {e}", file=sys.stderr)
                time.sleep(2.0)
        if png is None:
            print("no screenshot", file=sys.stderr)
            return 1
        Path(args.out).write_bytes(png)
        print(f"screenshot: {args.out} ({len(png)} bytes)")
        return 0
    finally:
        with contextlib.suppress(Exception):
            vc.quit(wait=True, timeout=10)
        subprocess.run(["pkill", "-f", f"{exe}.*9877"], check=False)


if __name__ == "__main__":
    sys.exit(main())
