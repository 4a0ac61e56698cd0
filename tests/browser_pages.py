"""The browser tests' page helpers: a page opened on the app, and waits that end on what
the page says (its DOM attributes, its stream, its file choosers).

The page's Content-Security-Policy stays on (playwright's string evaluation would need
'unsafe-eval'), so waits poll attributes the page keeps for people and tests
(``data-frames``, ``data-frame-id``, ``data-results``...) from inside playwright
(:func:`until`). The fixtures (the server, the browser) are tests/test_browser.py's.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np

CHROMIUM = Path("/usr/bin/chromium")
LAUNCH_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
VIEWPORT = {"width": 980, "height": 640}
# Waits end on their signal; this deadline only turns a hang into a failure, so it is far
# past what the slowest wait takes on two loaded cores (a few seconds), for playwright's own
# waits (clicks, navigations) as for the tests' (:func:`until`).
TIMEOUT = 120.0


def open_page(browser, server, fragment: str = "", viewport: dict = VIEWPORT):
    context = browser.new_context(viewport=viewport, accept_downloads=True)
    context.set_default_timeout(TIMEOUT * 1000)
    page = context.new_page()
    page.problems = []
    page.on("pageerror", lambda error: page.problems.append(f"page error: {error}"))

    def console(message):
        # Chromium logs every non-2xx fetch ("Failed to load resource"); the page handles
        # those (409 superseded previews, 400 for a bad import). Anything else is a bug,
        # e.g. "Refused to ..." for a Content-Security-Policy violation.
        if message.type == "error" and "Failed to load resource" not in message.text:
            page.problems.append(message.text)

    page.on("console", console)
    page.goto(server.url + fragment)
    wait_attr(page, "body", "data-ready", lambda v: v == "true")
    return page


def until(page, probe, what: str, timeout: float = TIMEOUT):
    """The first truthy value ``probe()`` returns, asked again every 50 ms of waiting.

    The wait between two asks is playwright's own (``page.wait_for_timeout``): playwright's
    sync API hands events (``framesent``, ``console``, ``download``) to their handlers only
    while the test is inside one of its calls, so a ``time.sleep`` here would keep every
    event that arrives meanwhile from the lists and flags the probe reads. The deadline only
    turns a hang into a failure: it is generous, for a loaded machine."""
    deadline = time.monotonic() + timeout
    while True:
        value = probe()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} after {timeout:g} s")
        page.wait_for_timeout(50)


def wait_attr(page, selector: str, name: str, predicate, timeout: float = TIMEOUT) -> str:
    """The value of ``selector``'s attribute ``name`` once ``predicate`` holds for it."""
    seen = []

    def probe():
        value = page.locator(selector).get_attribute(name)
        seen[:] = [value]
        return value if value is not None and predicate(value) else None

    try:
        return until(page, probe, f"{selector}[{name}]", timeout)
    except AssertionError as exc:
        raise AssertionError(f"{exc}: it is {seen[0]!r}") from None


def wait_value(page, label: str, wanted: str, timeout: float = TIMEOUT) -> None:
    """Wait until the input labelled ``label`` shows ``wanted``."""
    box = page.get_by_label(label, exact=True)
    until(page, lambda: box.input_value() == wanted, f"{label} never became {wanted}",
          timeout)


def record_stream(page) -> tuple[list[dict], list[dict]]:
    """(every JSON message the page sends on its stream, the header of every reply it
    receives: a frame's or an error's), in order, from a reload of the page (the stream
    opens before ``open_page`` returns). The lists fill while the test waits inside
    playwright (:func:`until`)."""
    from stylize.server.stream import unpack_frame

    sent: list[dict] = []
    received: list[dict] = []

    def on_socket(ws):
        def on_sent(payload):
            if isinstance(payload, str):
                sent.append(json.loads(payload))

        def on_received(payload):
            received.append(unpack_frame(payload)[0] if isinstance(payload, bytes)
                            else json.loads(payload))

        ws.on("framesent", on_sent)
        ws.on("framereceived", on_received)

    page.on("websocket", on_socket)
    page.reload()
    wait_attr(page, "body", "data-ready", lambda v: v == "true")
    return sent, received


def watch_attributes(page, selector: str) -> None:
    """Log every attribute change of ``selector``'s element in the page, with the page's own
    clock, for :func:`attribute_log`. An attribute that is on for a moment (a busy state of
    a few hundred ms) can fall between two polls from here, whose round trips take as long
    on a loaded machine; the page's observer sees each change."""
    page.evaluate("""(selector) => {
        const element = document.querySelector(selector), log = [];
        new MutationObserver((records) => {
            for (const r of records) {
                log.push({ t: performance.now(), name: r.attributeName,
                           value: element.getAttribute(r.attributeName) });
            }
        }).observe(element, { attributes: true });
        (window.testAttributeLogs ||= {})[selector] = log;
    }""", selector)


def attribute_log(page, selector: str) -> list[dict]:
    """The changes :func:`watch_attributes` logged: ``{"t": ms, "name", "value"}``, the
    value after the change (None once removed)."""
    return page.evaluate("(selector) => window.testAttributeLogs[selector]", selector)


def open_chooser(page, button, refusals: int = 100):
    """Focus ``button``, press Enter, and return the file chooser it opens.

    Chromium lets a page have one file chooser at a time and releases an answered one a
    little after the page has its files: an opening meanwhile is refused at once, and the
    input says so with a ``cancel`` event. So each press waits for one of two signals, the
    chooser (playwright's ``filechooser`` event) or that refusal, and only a refusal
    presses again."""
    opened = []
    listener = opened.append
    target = "#" + button.get_attribute("data-opens")
    page.locator(target).evaluate(
        "input => { if (input.dataset.refusals) return; input.dataset.refusals = '0';"
        " input.addEventListener('cancel', () =>"
        " { input.dataset.refusals = String(Number(input.dataset.refusals) + 1); }); }")

    def answered(before: str | None):
        return lambda: opened or page.locator(target).get_attribute("data-refusals") != before

    page.on("filechooser", listener)
    try:
        for _ in range(refusals):
            refused = answered(page.locator(target).get_attribute("data-refusals"))
            button.focus()
            page.keyboard.press("Enter")
            until(page, refused, f"{target} neither opened a chooser nor refused one")
            if opened:
                return opened[0]
    finally:
        page.remove_listener("filechooser", listener)
    raise AssertionError(f"{target}: {refusals} openings refused")


def frame_id(page) -> int:
    return int(page.locator("#tex-canvas").get_attribute("data-frame-id") or 0)


def next_frame(page, after: int | None = None) -> int:
    """Wait for a texture frame newer than ``after`` (default: the one shown now)."""
    after = frame_id(page) if after is None else after
    return int(wait_attr(page, "#tex-canvas", "data-frame-id", lambda v: int(v) > after))


def settled_frame(page) -> int:
    """Wait until the frame on screen is the full-resolution render of the current window,
    preset and settings (the page says so in ``data-frame-current``)."""
    wait_attr(page, "#tex-canvas", "data-frame-current", lambda v: v == "true")
    return frame_id(page)


def shot(page, selector: str, margin: int = 6) -> np.ndarray:
    """An element as the browser shows it, (H, W, 3) RGB uint8, less a margin (the stage's
    rounded corners show the page behind)."""
    data = page.locator(selector).screenshot()
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
    return image[margin:-margin, margin:-margin]


def open_texture(browser, server, viewport: dict = VIEWPORT):
    page = open_page(browser, server, "#texture", viewport)
    wait_attr(page, "body", "data-tab", lambda v: v == "texture")
    next_frame(page, 0)
    settled_frame(page)
    return page


def key_slider(page, key: str, press: str) -> None:
    slider = page.locator(f'input[type=range][data-key="{key}"]')
    slider.focus()
    slider.press(press)
