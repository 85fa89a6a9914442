"""Screenshot a recording in a headless Rerun viewer, after its data has loaded (the viewer's own
``--screenshot-to`` shoots at once, before the time series arrive). Needs a Vulkan driver (on Debian:
``apt-get install mesa-vulkan-drivers libvulkan1``).

    python scripts/screenshot.py out/paper/adaptive_robust/recording.rrd docs/recording.png [--wait 10]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rrd", type=Path, help="the recording")
    ap.add_argument("png", type=Path, help="the screenshot to write")
    ap.add_argument("--wait", type=float, default=10.0, help="seconds to let the data load (default 10)")
    ap.add_argument("--port", type=int, default=9871, help="the viewer's port (default 9871)")
    args = ap.parse_args()
    from rerun.experimental import ViewerClient

    viewer = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    cmd = [viewer, "--headless", "--window-size", "1280x720", "--port", str(args.port), "--hide-welcome-screen"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        client = None
        for _ in range(60):
            try:
                client = ViewerClient.connect(f"rerun+http://127.0.0.1:{args.port}/proxy")
                client.get_state()
                break
            except Exception:
                client = None
                time.sleep(0.5)
        if client is None:
            print("screenshot: the headless viewer did not start", file=sys.stderr)
            return 1
        client.open(str(args.rrd.resolve()))
        time.sleep(args.wait)
        client.save_screenshot(str(args.png))
        print(f"wrote {args.png}")
        return 0
    finally:
        proc.terminate()
        proc.wait(10)


if __name__ == "__main__":
    sys.exit(main())
