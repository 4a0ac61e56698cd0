"""The app's Live view on this machine: the frame rate and the adaptive resolution it settles
on, for each photo preset, measured in Chromium. A benchmark: it prints and records numbers.

    .venv/bin/python benchmarks/live_rate.py [--presets stipple,painterly] [--seconds 6]
        [--viewport 1280x800] [--json live_rate.json]

It starts ``stylize serve``, opens the Live tab with the adaptive resolution (the default)
in a fresh page, picks each preset in turn, waits until the level has held for SETTLED
frames (at most SETTLE_S seconds), then counts the frames that arrive in ``--seconds``. The
page's own readouts are what it reads (``data-frame-id``, ``data-scale``, ``data-size`` of
the live canvas), as scripts/make_app_screenshots.py does.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
from make_app_screenshots import (  # noqa: E402
    CHROMIUM,
    LAUNCH_ARGS,
    View,
    start_server,
    stop_server,
)

from stylize.engine.model import parse_size  # noqa: E402
from stylize.engine.presets import photo_preset_names  # noqa: E402

SETTLED = 10  # frames at one level before the rate is counted
SETTLE_S = 60.0


def measure(view: View, preset: str, seconds: float) -> dict:
    page = view.page
    canvas = page.locator("#live-canvas")

    def frame_id() -> int:
        return view.number("#live-canvas", "data-frame-id")

    page.select_option("#preset-select", f"b:{preset}")
    start = time.monotonic()
    level, since = None, frame_id()
    while time.monotonic() - start < SETTLE_S:
        scale = canvas.get_attribute("data-scale")
        if scale != level:
            level, since = scale, frame_id()
        elif frame_id() - since >= SETTLED:
            break
        page.wait_for_timeout(100)  # playwright hands the page's events over in its calls
    first, began = frame_id(), time.monotonic()
    page.wait_for_timeout(1000 * seconds)
    count, elapsed = frame_id() - first, time.monotonic() - began
    return {"preset": preset, "frames_per_s": round(count / elapsed, 2),
            "scale": float(canvas.get_attribute("data-scale") or 0),
            "size": canvas.get_attribute("data-size"),
            "settled": frame_id() - since >= SETTLED,
            "settle_s": round(began - start, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--presets", help="comma-separated (default: every photo preset)")
    parser.add_argument("--seconds", type=float, default=6.0, help="counting time per preset")
    parser.add_argument("--viewport", default="1280x800", help="browser window WxH")
    parser.add_argument("--json", type=Path, help="write the rows here")
    args = parser.parse_args()
    presets = args.presets.split(",") if args.presets else photo_preset_names()
    width, height = parse_size(args.viewport, "--viewport")
    from playwright.sync_api import sync_playwright

    server, url = start_server()
    rows = []
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=LAUNCH_ARGS)
            view = View(browser, url, "#live", {"width": width, "height": height})
            view.wait("first live frame", lambda: view.number("#live-canvas", "data-frame-id") >= 1)
            canvas = view.page.evaluate("[document.getElementById('live-canvas').width, "
                                        "document.getElementById('live-canvas').height]")
            print(f"live view, canvas {canvas[0]}x{canvas[1]}, adaptive resolution")
            for preset in presets:
                row = measure(view, preset, args.seconds)
                rows.append(row)
                note = "" if row["settled"] else " (level still changing)"
                print(f"{preset:12s} {row['frames_per_s']:6.2f} frames/s at {row['size']} "
                      f"({row['scale']:.3g} of the canvas, settled in {row['settle_s']} s)"
                      f"{note}", flush=True)
            view.context.close()
            browser.close()
    finally:
        stop_server(server)
    if args.json:
        args.json.write_text(json.dumps({"canvas": canvas, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
