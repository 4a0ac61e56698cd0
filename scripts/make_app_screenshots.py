"""Regenerate the README's screenshots of the browser app (run from the repo root):

    .venv/bin/python scripts/make_app_screenshots.py [--out DIR] [--only NAME[,NAME]]

It starts ``stylize serve --port 0``, opens each view in Debian's Chromium (Playwright) as a
first-time user sees it (a fresh browser context: no saved presets, the default preset and
settings) and writes, into samples/app/ by default:

- photo.png, texture.png, mesh.png, live.png: the Photo, Texture, Mesh (its default filter
  panels) and Live tabs at 1280×800;
- medium.png: the Texture tab at 800×600;
- narrow.png: the Photo tab on a phone, 390×844 (the window, not the whole page);
- info.png: the Texture tab at 1280×800 with the "about this server" panel open (the GL
  renderer, the features and the limits).

Each picture is taken once its view has rendered its result, judged by the attributes the
page keeps for people and tests (``data-results``, ``data-frame-current``, ``data-frame-id``
...), as the browser tests wait for them (tests/browser_pages.py). shared_preset.png,
video_tab.png and video_tab_phone.png come from the browser tests, which write them into
test-artifacts/ (tests never write into samples/): copy them from there after ./test.sh.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = Path("/usr/bin/chromium")
LAUNCH_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
WIDE = {"width": 1280, "height": 800}
MEDIUM = {"width": 800, "height": 600}
PHONE = {"width": 390, "height": 844}
TIMEOUT = 180.0  # seconds for one view to render: mesh and live frames are slow on llvmpipe
QUIET = 1.0  # seconds a view must stay settled, so that a follow-up render is not missed


class View:
    """One page of the app, with what it asks of the server while it renders."""

    def __init__(self, browser, url: str, fragment: str, viewport: dict):
        self.context = browser.new_context(viewport=viewport)
        self.page = self.context.new_page()
        self.problems: list[str] = []
        self.asked: set = set()  # requests to the server's API not answered yet
        self.stream: list[dict] = []
        page = self.page
        page.on("pageerror", lambda error: self.problems.append(f"page error: {error}"))
        # Chromium logs every non-2xx fetch; the page handles those itself (409 for a
        # superseded preview). Any other console error is a broken page.
        page.on("console", lambda m: self.problems.append(m.text) if m.type == "error"
                and "Failed to load resource" not in m.text else None)
        page.on("request", lambda r: self.asked.add(r) if "/api/" in r.url else None)
        page.on("requestfinished", self.asked.discard)
        page.on("requestfailed", self.asked.discard)
        page.on("websocket", lambda ws: ws.on("framesent", self.sent))
        page.goto(url + fragment)
        self.wait("the page to start", lambda: self.attr("body", "data-ready") == "true")

    def sent(self, payload) -> None:
        if isinstance(payload, str):  # a JSON request (frames come back as bytes)
            self.stream.append(json.loads(payload))

    def attr(self, selector: str, name: str) -> str | None:
        return self.page.locator(selector).get_attribute(name)

    def number(self, selector: str, name: str) -> int:
        return int(self.attr(selector, name) or 0)

    def wait(self, what: str, ready) -> None:
        """Poll ``ready()``: the page's CSP forbids playwright's wait_for_function."""
        self.settle(what, lambda: "" if ready() else what, 0.0)

    def settled(self, what: str, ready) -> None:
        """``ready()``, with nothing more asked of the server and every visible picture
        (the gallery's thumbnails, the sample photos) loaded, for QUIET seconds."""
        def missing() -> str:
            if not ready():
                return what
            if self.asked:
                return "answers to " + ", ".join(sorted(r.url for r in self.asked))
            return ", ".join(self.page.evaluate(
                "[...document.images].filter(i => i.offsetParent && !(i.complete &&"
                " i.naturalWidth > 0)).map(i => i.src)"))

        self.settle(what, missing, QUIET)

    def settle(self, what: str, missing, quiet: float) -> None:
        """Wait until ``missing()`` (what is still awaited, in words) has been empty for
        ``quiet`` seconds; fail on a page error or after TIMEOUT."""
        deadline = time.monotonic() + TIMEOUT
        since = None
        while True:
            if self.problems:
                raise RuntimeError(f"the page broke waiting for {what}: {self.problems[0]}")
            awaited = missing()
            if not awaited:
                since = since or time.monotonic()
                if time.monotonic() - since >= quiet:
                    return
            else:
                since = None
            if time.monotonic() > deadline:
                raise RuntimeError(f"no {what} after {TIMEOUT:.0f} s: still waiting for {awaited}")
            # Playwright's sync API delivers the page's events only inside its own calls.
            self.page.wait_for_timeout(100)

    def save(self, path: Path) -> None:
        self.page.screenshot(path=path)
        self.context.close()


def still(view: View) -> bool:
    """The top bar's frame rate, over the last two seconds, has gone back to a dash: the
    first frames of a view are no stream, and a rate for them would read as one."""
    return view.page.locator("#status-fps").text_content().startswith("–")


def photo(view: View) -> None:
    # The first result may be followed by a larger preview once its render time is known.
    view.settled("stylized photo", lambda: view.number("#photo-canvas", "data-results") >= 1
                 and view.page.locator("#photo-busy").is_hidden())


def texture(view: View) -> None:
    view.settled("full-resolution texture frame", lambda: view.number("#tex-canvas",
                 "data-frame-id") >= 1 and view.attr("#tex-canvas", "data-frame-current") == "true"
                 and still(view))


def mesh(view: View) -> None:
    # The frame on show must answer the last request the page sent, not an earlier size.
    def answered() -> bool:
        ids = [m["id"] for m in view.stream if m.get("type") == "mesh"]
        return bool(ids) and view.number("#mesh-canvas", "data-frame-id") >= max(ids)

    view.settled("mesh frame", lambda: answered() and view.page.locator("#mesh-busy").is_hidden()
                 and still(view))


def grazing(view: View) -> None:
    """The plane seen along to its horizon at uv ×4, where unfiltered noise aliases: the view
    that shows what the analytic filter is for."""
    mesh(view)
    view.page.select_option("#mesh-camera", "grazing")
    view.page.select_option("#mesh-uv", "4")
    mesh(view)


def live(view: View) -> None:
    # A few frames in, so that the turning mesh and the frame rate in the top bar are real.
    view.wait("first live frame", lambda: view.number("#live-canvas", "data-frame-id") >= 1)
    first = view.number("#live-canvas", "data-frame-id")
    view.settled("live frames", lambda: view.number("#live-canvas", "data-frame-id") >= first + 3
                 and view.page.locator("#status-fps").text_content()[:1].isdigit())


def info(view: View) -> None:
    texture(view)
    view.page.locator("#info-toggle").click()
    view.page.locator("#info-panel").wait_for(state="visible")
    view.wait("server information", lambda: view.page.locator("#info-gl-renderer")
              .text_content() not in ("", "…"))


# name: (address fragment, window, how to wait for its result)
SHOTS = {
    "photo": ("#photo", WIDE, photo),
    "texture": ("#texture", WIDE, texture),
    "mesh": ("#mesh/weave", WIDE, grazing),
    "live": ("#live", WIDE, live),
    "medium": ("#texture", MEDIUM, texture),
    "narrow": ("#photo", PHONE, photo),
    "info": ("#texture", WIDE, info),
}


def start_server() -> tuple[subprocess.Popen, str]:
    server = subprocess.Popen([sys.executable, "-m", "stylize", "serve", "--port", "0"],
                              cwd=ROOT, stdout=subprocess.PIPE, text=True)
    line = server.stdout.readline()  # "stylize: serving on URL (Ctrl+C to stop)", or EOF
    if "serving on " not in line:
        server.wait()
        sys.exit(f"make_app_screenshots: stylize serve did not start (status {server.returncode})")
    # Keep reading its output, so that a full pipe never blocks the server.
    threading.Thread(target=server.stdout.read, daemon=True).start()
    return server, line.split("serving on ")[1].split()[0]


def stop_server(server: subprocess.Popen) -> None:
    # Ctrl+C, as a person stops it: the server closes its GL context and sockets.
    server.send_signal(signal.SIGINT)
    try:
        server.wait(timeout=20)
    except subprocess.TimeoutExpired:
        server.kill()
        server.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description="Regenerate the app screenshots in samples/app.")
    parser.add_argument("--out", type=Path, default=ROOT / "samples" / "app",
                        help="folder for the pictures (default samples/app)")
    parser.add_argument("--only", metavar="NAME[,NAME]",
                        help=f"make only these pictures, of {', '.join(SHOTS)}")
    args = parser.parse_args()
    names = args.only.split(",") if args.only else list(SHOTS)
    unknown = [n for n in names if n not in SHOTS]
    if unknown:
        parser.error(f"--only: no picture {', '.join(unknown)} (known: {', '.join(SHOTS)})")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sys.exit("make_app_screenshots: playwright is not installed (pip install -e '.[dev]')")
    if not CHROMIUM.exists():
        sys.exit(f"make_app_screenshots: no Chromium at {CHROMIUM} (apt-get install -y chromium)")
    args.out.mkdir(parents=True, exist_ok=True)

    server, url = start_server()
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=LAUNCH_ARGS)
            for name in names:
                fragment, viewport, ready = SHOTS[name]
                start = time.monotonic()
                try:
                    view = View(browser, url, fragment, viewport)
                    ready(view)
                except RuntimeError as error:
                    sys.exit(f"make_app_screenshots: {name}.png: {error}")
                path = args.out / f"{name}.png"
                view.save(path)
                print(f"{path} {viewport['width']}x{viewport['height']}: "
                      f"{time.monotonic() - start:.1f} s", flush=True)
            browser.close()
    finally:
        stop_server(server)


if __name__ == "__main__":
    main()
