"""The app in a real browser for people on narrow screens, with keyboards and screen readers,
and after a mistake: narrow layouts, a bad file that must not wipe the work, keyboard use and
an axe-core audit. Same browser and server as tests/test_browser.py.
"""

from __future__ import annotations

import json
import re
import time
import urllib.request

import cv2
import numpy as np
import pytest

from stylize.io.images import write_image

from . import test_browser
from .test_browser import (
    CHROMIUM,
    TIMEOUT,
    key_slider,
    open_page,
    open_texture,
    shot,
    wait_attr,
)
from .test_server import channel_std, mesh_available, photo_available


def video_available() -> bool:
    """The Video tab shows when PyAV imports (the server's video feature)."""
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True

# The same module-scoped server and browser fixtures.
server = test_browser.server
browser = test_browser.browser

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="Debian's chromium is not installed (apt-get install -y chromium)",
)

BUSY_S = 0.3  # app/api.js BUSY_MS: actions longer than this say they are busy
PHONE = {"width": 390, "height": 844}
SMALL = {"width": 800, "height": 600}
WIDE = {"width": 1280, "height": 800}


def preview_selector(page) -> str:
    return {"photo": "#photo-canvas", "texture": "#tex-canvas", "mesh": "#mesh-canvas",
            "live": "#live-canvas", "video": "#video-stage",
            }[page.locator("body").get_attribute("data-tab")]


def close(page) -> None:
    assert page.problems == []
    page.context.close()


def gradient(tmp_path):
    y, x = np.mgrid[0:90, 0:120]
    picture = np.dstack([x / 120.0, y / 90.0, 0.5 + 0.4 * np.sin(x / 7.0)]).astype(np.float32)
    path = tmp_path / "gradient.png"
    write_image(path, picture)
    return path


def picture(image: np.ndarray) -> np.ndarray:
    """The part of a stage screenshot that is not black letterbox, at 64×48."""
    ys, xs = np.nonzero(image.max(axis=2) > 8)
    crop = image[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
    return cv2.resize(crop, (64, 48), interpolation=cv2.INTER_AREA).astype(float)


def health(server) -> dict:
    with urllib.request.urlopen(server.url + "healthz", timeout=TIMEOUT) as response:
        return json.loads(response.read())


def header_is_one_line(page) -> None:
    """The brand, the tabs and the status side by side, in a bar of one line."""
    boxes = [page.locator(s).bounding_box() for s in (".brand", "#tabs", "#status")]
    assert max(b["y"] for b in boxes) - min(b["y"] for b in boxes) < 12
    assert page.locator(".topbar").bounding_box()["height"] < 48


def no_sideways_scroll(page) -> None:
    scroll_width, inner_width = page.evaluate(
        "[document.documentElement.scrollWidth, window.innerWidth]")
    assert scroll_width <= inner_width, "nothing is wider than the window"


def serious_violations(axe, page) -> list:
    results = axe.run(page)
    return [(v["id"], v["impact"], [n["target"] for n in v["nodes"]][:3])
            for v in results.response["violations"] if v["impact"] in ("serious", "critical")]


# -- layouts --------------------------------------------------------------------------------
@pytest.mark.parametrize("viewport", [PHONE, SMALL, WIDE], ids=["390x844", "800x600", "1280x800"])
@pytest.mark.parametrize("tab", ["photo", "texture", "mesh", "live", "video"])
def test_narrow_windows_keep_the_preview_wide_and_never_scroll_sideways(
        browser, server, artifacts, viewport, tab):
    """Narrow windows put the preview first at nearly the full width; a wide one keeps the
    editor beside it. None scrolls sideways."""
    needs = {"photo": photo_available(), "mesh": mesh_available(), "live": mesh_available(),
             "video": photo_available() and video_available()}
    if not needs.get(tab, True):
        pytest.skip(f"no {tab} tab on this server")
    page = open_page(browser, server, "#" + tab, viewport)
    wait_attr(page, "body", "data-tab", lambda v: v == tab)
    no_sideways_scroll(page)
    preview = page.locator(preview_selector(page)).bounding_box()
    assert preview["height"] >= 0.3 * viewport["height"]
    panel = page.locator("#panel").bounding_box()
    if viewport is WIDE:
        # The editor beside the preview, on its left, and the preview the larger part.
        assert panel["x"] + panel["width"] <= preview["x"] + 1, "the editor is on the left"
        assert panel["y"] < preview["y"] + preview["height"], "and beside, not above or below"
        assert preview["width"] >= 0.5 * viewport["width"]
    else:
        # The preview comes first and takes nearly the whole width (on a phone at least
        # 90 %); the editor follows below.
        assert preview["width"] >= (0.9 if viewport is PHONE else 0.8) * viewport["width"]
    if viewport is PHONE:
        assert panel["y"] >= preview["y"] + preview["height"] - 1, "the editor is below"
    else:
        header_is_one_line(page)
    page.screenshot(path=artifacts / f"app-{tab}-{viewport['width']}.png")
    close(page)


# -- a bad file -----------------------------------------------------------------------------
@pytest.mark.skipif(not photo_available(), reason="stylize.photo.stylize_photo not installed")
def test_a_bad_file_keeps_the_last_good_photo_and_result(browser, server, tmp_path):
    page = open_page(browser, server, "#photo/mosaic")
    wait_attr(page, "#photo-canvas", "data-results", lambda v: int(v) >= 1)
    good = gradient(tmp_path)
    page.locator("#photo-file").set_input_files(str(good))
    wait_attr(page, "#photo-canvas", "data-result-for", lambda v: v == "gradient.png")
    before = shot(page, "#photo-canvas")
    assert channel_std(before) > 10

    # A truncated PNG (the browser cannot decode it) and garbage named as a format only the
    # server reads (the server refuses it): neither replaces the photo on show.
    truncated = tmp_path / "truncated.png"
    truncated.write_bytes(good.read_bytes()[:80])
    garbage = tmp_path / "garbage.exr"
    garbage.write_bytes(b"not an image at all" * 50)
    for bad in (truncated, garbage):
        if page.locator("#error").is_visible():
            page.locator("#error-close").click()
        results = int(page.locator("#photo-canvas").get_attribute("data-results"))
        page.locator("#photo-file").set_input_files(str(bad))
        page.locator("#error").wait_for(state="visible")
        text = page.locator("#error-text").text_content()
        assert bad.name in text and "still showing gradient.png" in text
        page.locator("#photo-busy").wait_for(state="hidden")
        assert page.locator("#photo-canvas").get_attribute("data-result-for") == "gradient.png"
        assert page.locator("#photo-info").text_content() == "gradient.png 120×90"
        # The same picture (the error banner makes the stage a little shorter).
        assert np.abs(picture(shot(page, "#photo-canvas")) - picture(before)).mean() < 4
        assert page.locator("#drop-hint").is_hidden()

        # The next change stylizes the good photo again, never the bad file.
        canvas = page.locator("#photo-canvas")
        if bad.suffix == ".exr":  # sent once, to find out: the server refused it
            assert canvas.get_attribute("data-sent-for") == bad.name
        key_slider(page, "density", "ArrowLeft")
        wait_attr(page, "#photo-canvas", "data-sent-for", lambda v: v == "gradient.png")
        wait_attr(page, "#photo-canvas", "data-results", lambda v, n=results: int(v) > n)
        assert canvas.get_attribute("data-sent-for") == "gradient.png"
        assert page.locator("#photo-canvas").get_attribute("data-result-for") == "gradient.png"
        # The message stays until dismissed, by a named button.
        assert page.locator("#error").is_visible()
    dismiss = page.get_by_role("button", name="dismiss the error")
    dismiss.click()
    assert page.locator("#error").is_hidden()
    close(page)


def test_a_bad_first_photo_leaves_the_drop_hint(browser, server, tmp_path):
    if not photo_available():
        pytest.skip("no photo tab without stylize.photo")
    page = open_page(browser, server, "#texture")
    # The photo tab opens its first sample when first shown: give it a bad file before.
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"\xff\xd8\xff garbage")
    page.locator("#photo-file").set_input_files(str(bad))
    page.locator("#error").wait_for(state="visible")
    assert "bad.jpg" in page.locator("#error-text").text_content()
    page.locator("#tab-photo").click()
    wait_attr(page, "#photo-canvas", "data-results", lambda v: int(v) >= 1)
    assert page.locator("#photo-canvas").get_attribute("data-result-for") != "bad.jpg"
    close(page)


def open_chooser(page, button):
    """Focus ``button``, press Enter, and return the file chooser it opens. Chromium opens one
    chooser at a time and forgets a dismissed one a moment later: a press meanwhile does
    nothing, so it is pressed again."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    for _ in range(5):
        button.focus()
        try:
            with page.expect_file_chooser(timeout=2000) as chooser:
                page.keyboard.press("Enter")
            return chooser.value
        except PlaywrightTimeout:
            continue
    raise AssertionError(f"{button} opens no file chooser")


# -- keyboard ---------------------------------------------------------------------------------
def test_keyboard_reaches_and_works_every_part(browser, server, tmp_path):
    page = open_texture(browser, server)
    # The first Tab reaches the skip link; it moves the focus to the preview.
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.id") == "skip-link"
    page.keyboard.press("Enter")
    assert page.evaluate("document.activeElement.id") == "view-texture"
    assert page.url.endswith("#texture")

    # The tab list: one tab in the Tab order, arrows move between tabs and show them.
    tabs = page.get_by_role("tablist")
    visible = [t for t in tabs.get_by_role("tab").all() if t.is_visible()]
    for tab in visible:
        panel = page.locator("#" + tab.get_attribute("aria-controls"))
        assert panel.get_attribute("role") == "tabpanel"
        assert panel.get_attribute("aria-labelledby") == tab.get_attribute("id")
    selected = page.locator("#tab-texture")
    assert selected.get_attribute("aria-selected") == "true"
    assert selected.get_attribute("tabindex") == "0"
    if len(visible) > 1:
        index = visible.index(next(t for t in visible if t.get_attribute("id") == "tab-texture"))
        target = visible[(index + 1) % len(visible)]
        selected.focus()
        page.keyboard.press("ArrowRight")
        wait_attr(page, "body", "data-tab", lambda v: v == target.get_attribute("data-tab"))
        assert target.get_attribute("aria-selected") == "true"
        assert page.evaluate("document.activeElement.id") == target.get_attribute("id")
        assert selected.get_attribute("tabindex") == "-1"
        page.keyboard.press("ArrowLeft")
        wait_attr(page, "body", "data-tab", lambda v: v == "texture")

    # Sliders: an arrow moves 1 % of the range, Shift+arrow 0.1 %.
    density = page.locator('input[type=range][data-key="density"]')
    start = float(density.input_value())
    density.focus()
    page.keyboard.press("ArrowLeft")
    assert float(density.input_value()) == pytest.approx(start - 10)
    page.keyboard.press("Shift+ArrowRight")
    assert float(density.input_value()) == pytest.approx(start - 9)
    shown = float(page.get_by_label("density value", exact=True).input_value())
    assert shown == pytest.approx((start - 9) / 1000, abs=1e-4)

    # File pickers are buttons: Enter opens the file chooser.
    pickers = ["Import JSON"]
    if photo_available():
        page.locator("#tab-photo").click()
        page.locator("#mapping-box summary").click()
        pickers += ["Open photo…", "Control image…"]
    for name in pickers:
        button = page.get_by_role("button", name=name, exact=True)
        chooser = open_chooser(page, button)
        assert chooser.element.get_attribute("id") == button.get_attribute("data-opens")
        chooser.set_files([])

    # Symbol buttons have names of words; every focused control shows a ring, the active
    # gallery tile too.
    for name in ("undo", "redo"):
        assert page.get_by_role("button", name=name, exact=True).count() == 1
    page.locator("#tab-texture").click()
    for name in ("zoom in", "zoom out"):
        assert page.get_by_role("button", name=name, exact=True).count() == 1
    active = page.locator("#gallery button.active")
    for control in (active, page.locator("#tex-png"), density, page.locator("#tab-texture")):
        control.focus()
        page.keyboard.press("Shift+Tab")
        page.keyboard.press("Tab")  # a keyboard focus: :focus-visible applies
        style = control.evaluate(
            "e => [getComputedStyle(e).outlineStyle, getComputedStyle(e).outlineWidth]")
        assert style[0] != "none" and float(style[1].rstrip("px")) >= 2, style
    close(page)


# -- axe-core -------------------------------------------------------------------------------
def test_no_serious_accessibility_violations_on_any_tab(browser, server):
    axe_module = pytest.importorskip("axe_playwright_python.sync_playwright")
    axe = axe_module.Axe()
    page = open_page(browser, server)
    tabs = [t.get_attribute("data-tab") for t in page.locator("#tabs button").all()
            if t.is_visible()]
    for tab in tabs:
        page.locator(f"#tab-{tab}").click()
        wait_attr(page, "body", "data-tab", lambda v, tab=tab: v == tab)
        bad = serious_violations(axe, page)
        assert bad == [], json.dumps(bad, indent=1)
    # The server's info panel, open over the last tab.
    page.get_by_role("button", name="about this server", exact=True).click()
    page.locator("#info-panel").wait_for(state="visible")
    bad = serious_violations(axe, page)
    assert bad == [], json.dumps(bad, indent=1)
    close(page)


# -- the server's info panel ----------------------------------------------------------------
def test_the_info_panel_says_what_the_server_is_from_the_keyboard(browser, server, artifacts):
    said = health(server)
    renderer = said["gl"]["renderer"]
    page = open_texture(browser, server, SMALL)
    header = page.locator("header")
    assert renderer not in header.text_content(), "the renderer is not in the top bar"
    button = page.get_by_role("button", name="about this server", exact=True)
    assert button.text_content().strip() in ("ⓘ", "info")
    assert button.get_attribute("aria-expanded") == "false"
    panel = page.locator("#" + button.get_attribute("aria-controls"))
    assert panel.is_hidden()

    button.focus()
    page.keyboard.press("Enter")
    panel.wait_for(state="visible")
    assert button.get_attribute("aria-expanded") == "true"
    assert page.evaluate("document.getElementById('info-panel').contains(document.activeElement)")
    assert page.locator("#info-gl-renderer").text_content() == renderer
    text = panel.inner_text()
    for key in ("vendor", "version"):
        if said["gl"].get(key):
            assert said["gl"][key] in text
    words = {"texture": "textures", "photo": "photos", "mesh": "meshes", "video": "videos"}
    features = page.locator("#info-features").text_content()
    for name, on in said["features"].items():
        if on and name in words:
            assert words[name] in features.split(";")[0], (name, features)
    # Every limit, in words and rounded: MiB, megapixels, seconds; no raw byte counts.
    limits = page.locator("#info-limits")
    assert limits.locator("dt").count() == len(said["limits"])
    limits_text = limits.inner_text()
    assert f"{said['limits']['max_upload_bytes'] / 2 ** 20:.3g} MiB" in limits_text
    assert f"{said['limits']['max_upload_pixels'] / 1e6:.3g} Mpx" in limits_text
    assert f"{said['limits']['header_timeout_s']:g} s" in limits_text
    assert re.search(r"\d{5,}", limits_text) is None, limits_text
    # Open, it lies over the page: the top bar stays one line, nothing scrolls sideways, and
    # the renderer is still not in the header.
    header_is_one_line(page)
    no_sideways_scroll(page)
    box = panel.bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= SMALL["width"]
    assert renderer not in header.text_content()
    page.screenshot(path=artifacts / "app-info-panel.png")

    # Escape closes it and gives the focus back to the button.
    page.keyboard.press("Escape")
    panel.wait_for(state="hidden")
    assert button.get_attribute("aria-expanded") == "false"
    assert page.evaluate("document.activeElement.id") == "info-toggle"

    # So does its close button, the next stop of Tab in the panel.
    page.keyboard.press("Enter")
    panel.wait_for(state="visible")
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.id") == "info-close"
    assert page.evaluate("document.activeElement.getAttribute('aria-label')") == \
        "close the server information"
    page.keyboard.press("Enter")
    panel.wait_for(state="hidden")
    assert page.evaluate("document.activeElement.id") == "info-toggle"

    # On a phone it fits the window too.
    page.set_viewport_size(PHONE)
    button.click()
    panel.wait_for(state="visible")
    no_sideways_scroll(page)
    box = panel.bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= PHONE["width"]
    # A click elsewhere puts it away.
    page.locator("#panel h2").first.click()
    panel.wait_for(state="hidden")
    assert button.get_attribute("aria-expanded") == "false"
    close(page)


# -- the mesh tab without a filter ----------------------------------------------------------
def canvas_range(page, selector: str) -> list[int]:
    """The lowest and highest RGB value of a 2D canvas's pixels, as the page drew them."""
    return page.locator(selector).evaluate(
        "c => { const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;"
        " let lo = 255, hi = 0;"
        " for (let i = 0; i < d.length; i += 4) for (let k = 0; k < 3; k++) {"
        " lo = Math.min(lo, d[i + k]); hi = Math.max(hi, d[i + k]); }"
        " return [lo, hi]; }")


@pytest.mark.skipif(not mesh_available(), reason="stylize.mesh / stylize.live not installed")
def test_mesh_without_a_filter_clears_the_stage_and_says_so(browser, server, artifacts):
    page = open_page(browser, server, "#mesh", {"width": 760, "height": 480})
    first = int(wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) >= 1,
                          timeout=60))
    message = page.locator("#mesh-message")
    assert message.is_hidden()
    lo, hi = canvas_range(page, "#mesh-canvas")
    assert hi - lo > 50, "a frame on the stage"

    # Both filters unticked one after the other: the frame asked for with one filter left
    # may still be on its way, and must not land on the cleared stage.
    for box in page.locator(".mesh-filter").all():
        box.uncheck()
    message.wait_for(state="visible")
    assert message.text_content() == "Tick at least one filter (analytic, none, mipmap) to render."
    time.sleep(1.5)
    assert message.is_visible()
    assert canvas_range(page, "#mesh-canvas") == [0, 0], "no stale frame: the canvas is cleared"
    canvas = page.locator("#mesh-canvas")
    assert canvas.get_attribute("data-frame-id") is None
    assert canvas.get_attribute("data-filters") == ""
    assert page.locator("#mesh-busy").is_hidden()
    page.screenshot(path=artifacts / "app-mesh-no-filter.png")

    page.locator('.mesh-filter[value="analytic"]').check()
    wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) > first, timeout=60)
    assert message.is_hidden()
    assert canvas.get_attribute("data-filters") == "analytic"
    assert channel_std(shot(page, "#mesh-canvas")) > 10
    close(page)


# -- honest feedback ------------------------------------------------------------------------
def test_readouts_say_what_they_are(browser, server):
    page = open_texture(browser, server)
    sizes = page.locator("#tex-size option").all_text_contents()
    assert sizes and all(s.startswith("long side ") for s in sizes)
    # The size named is the download's long side, whatever the preview's shape.
    page.locator("#tex-size").select_option("512")
    button = page.locator("#tex-png")
    start, busy_seen = time.monotonic(), False
    with page.expect_download() as download:
        button.click()
        while not button.is_enabled() and time.monotonic() - start < TIMEOUT:
            busy_seen = busy_seen or button.get_attribute("data-busy") == "true"
            time.sleep(0.02)
    took = time.monotonic() - start
    image = cv2.imread(download.value.path(), cv2.IMREAD_COLOR)
    assert max(image.shape[:2]) == 512
    if took > 2 * BUSY_S:
        assert busy_seen, f"a {took:.1f} s download showed no busy state"
    assert button.get_attribute("data-busy") is None

    # No rounding noise in number boxes and readouts.
    box = page.get_by_label("rotation value", exact=True)
    box.fill("-1.11e-16")
    box.press("Enter")
    assert box.input_value() == "0"
    assert "e-" not in page.locator("#tex-uv").text_content()
    # A frame rate only while frames stream: a dash, not "0.0 fps", once they stop.
    time.sleep(2.5)
    assert page.locator("#status-fps").text_content() == "– fps"
    if photo_available():
        page.locator("#tab-photo").click()
        wait_attr(page, "body", "data-tab", lambda v: v == "photo")
        assert page.locator("#status-fps").is_hidden(), "single results have no frame rate"
    close(page)
