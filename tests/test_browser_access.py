"""The app in a real browser for people on narrow screens, with keyboards and screen readers,
and after a mistake: narrow layouts, a bad file that must not wipe the work, keyboard use and
an axe-core audit. Same browser and server as tests/test_browser.py.
"""

from __future__ import annotations

import json
import urllib.request

import cv2
import numpy as np
import pytest

from stylize.io.images import write_image

from . import test_browser
from .browser_pages import (
    CHROMIUM,
    TIMEOUT,
    key_slider,
    open_chooser,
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
