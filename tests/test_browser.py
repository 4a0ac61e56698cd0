"""End-to-end tests of the app in a real browser: Debian's chromium driven by playwright,
against a server on 127.0.0.1. The page's Content-Security-Policy stays on (playwright's
string evaluation would need 'unsafe-eval'), so waits poll DOM attributes the page keeps for
people and tests (``data-frames``, ``data-frame-id``, ``data-results``...).

Screenshots are kept in the ``artifacts`` folder.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from stylize.engine.kernel_pack import analytic_mean
from stylize.engine.model import preset_from_dict
from stylize.engine.presets import load_preset_data
from stylize.io.images import srgb_encode, write_image
from stylize.server import BackgroundServer, create_app

from .test_server import channel_std, mesh_available, photo_available

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="Debian's chromium is not installed (apt-get install -y chromium)",
)
LAUNCH_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
VIEWPORT = {"width": 980, "height": 640}
TIMEOUT = 30.0


@pytest.fixture(scope="module")
def server():
    with BackgroundServer(create_app()) as s:
        yield s


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=str(CHROMIUM), args=LAUNCH_ARGS)
        yield chromium
        chromium.close()


def open_page(browser, server, fragment: str = "", viewport: dict = VIEWPORT):
    context = browser.new_context(viewport=viewport, accept_downloads=True)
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


@pytest.fixture
def page(browser, server):
    page = open_page(browser, server)
    yield page
    assert page.problems == []
    page.context.close()


def wait_attr(page, selector: str, name: str, predicate, timeout: float = TIMEOUT) -> str:
    deadline = time.monotonic() + timeout
    while True:
        value = page.locator(selector).get_attribute(name)
        if value is not None and predicate(value):
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{selector}[{name}] is {value!r} after {timeout} s")
        time.sleep(0.05)


def wait_value(page, label: str, wanted: str, timeout: float = TIMEOUT) -> None:
    deadline = time.monotonic() + timeout
    while page.get_by_label(label, exact=True).input_value() != wanted:
        assert time.monotonic() < deadline, f"{label} never became {wanted}"
        time.sleep(0.05)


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


# -- tests ------------------------------------------------------------------------------------
def test_page_opens_on_a_result(page, artifacts):
    """The README's run command ends here: the page shows a result with no clicks."""
    if photo_available():
        assert page.locator("body").get_attribute("data-tab") == "photo"
        wait_attr(page, "#photo-canvas", "data-results", lambda v: int(v) >= 1)
        image = shot(page, "#photo-canvas")
        page.screenshot(path=artifacts / "app-photo.png")
        height, width = image.shape[:2]
        left, right = image[:, : width // 2 - 4], image[:, width // 2 + 4 :]
        # The split shows the photo on the left and the stylized photo on the right: both
        # are pictures (not flat), and not the same picture.
        assert channel_std(left) > 10 and channel_std(right) > 10
        assert page.locator("#tab-photo").is_visible()
    else:
        assert page.locator("#tab-photo").is_hidden(), "no dead Photo tab without the feature"
        next_frame(page, 0)
        assert channel_std(shot(page, "#tex-canvas")) > 10
    # The renderer's name is in the server's info panel (closed: it is not in the top bar).
    gl = page.locator("#info-gl-renderer").text_content()
    assert gl not in ("", "…") and "unavailable" not in gl
    assert gl not in page.locator("header").text_content()


def test_slider_changes_the_preview_and_undo_restores_it(browser, server, artifacts):
    page = open_texture(browser, server)
    before = shot(page, "#tex-canvas")
    assert channel_std(before) > 10, "hive: bright spots on a dark background"
    page.screenshot(path=artifacts / "app-texture.png")

    shown = frame_id(page)
    key_slider(page, "density", "Home")  # density 0: no impulses, only the background
    next_frame(page, shown)
    settled_frame(page)
    empty = shot(page, "#tex-canvas")
    background = np.round(srgb_encode(np.array(load_preset_data("hive")["background"])) * 255)
    # One flat colour, the preset's background, to within JPEG and scaling rounding.
    assert channel_std(empty) < 1.5
    assert np.abs(empty.reshape(-1, 3).mean(axis=0) - background).max() < 3
    assert page.locator("#undo").is_enabled()

    shown = frame_id(page)
    page.locator("#undo").click()
    next_frame(page, shown)
    settled_frame(page)
    restored = shot(page, "#tex-canvas")
    assert channel_std(restored) > 10
    # The same preset and window again: the same picture (JPEG of the same render).
    assert np.abs(restored.astype(int) - before.astype(int)).mean() < 2
    assert page.problems == []
    page.context.close()


def test_zoom_pan_and_filter_switch(browser, server, artifacts):
    # A smaller window: four renders of a 600x zoomed-out view, unfiltered, cost the most.
    page = open_texture(browser, server, {"width": 720, "height": 540})
    u0, v0, u1, v1 = map(float, page.locator("#tex-canvas").get_attribute("data-frame-uv")
                         .split(","))
    box = page.locator("#tex-canvas").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    # One wheel step zooms by exp(0.0015 deltaY): 600x, to about ten cells per pixel.
    page.mouse.wheel(0, math.log(600) / 0.0015)
    settled_frame(page)
    z0, _, z1, _ = map(float, page.locator("#tex-canvas").get_attribute("data-frame-uv")
                       .split(","))
    assert (z1 - z0) / (u1 - u0) == pytest.approx(600, rel=1e-3), "the frame shows the new window"
    filtered = shot(page, "#tex-canvas")
    page.screenshot(path=artifacts / "app-zoomed-filtered.png")

    page.locator("#tex-filter").uncheck()
    wait_attr(page, "#tex-canvas", "data-frame-filter", lambda v: v == "none")
    settled_frame(page)
    aliased = shot(page, "#tex-canvas")
    page.screenshot(path=artifacts / "app-zoomed-unfiltered.png")
    # Ten cells per pixel: a point sample hits a spot or misses it at random (aliasing noise),
    # the analytic filter gives each pixel the average, the same colour everywhere.
    assert channel_std(aliased) > 10
    assert channel_std(filtered) < 3
    # ... and that colour is the noise's expected albedo (docs/MATH.md, "Far field"), to within
    # two 8-bit codes (JPEG of a flat colour, canvas scaling). The aliased frame's own mean is
    # not compared: JPEG's chroma subsampling of pixel noise biases it by several per cent.
    expected = srgb_encode(analytic_mean(preset_from_dict(load_preset_data("hive")))[1]) * 255
    assert np.abs(filtered.reshape(-1, 3).mean(axis=0) - expected).max() < 2

    page.locator("#tex-filter").check()
    page.locator("#tex-reset").click()
    settled_frame(page)
    before = page.locator("#tex-canvas").get_attribute("data-frame-uv")
    page.mouse.move(box["x"] + 200, box["y"] + 200)
    page.mouse.down()
    page.mouse.move(box["x"] + 100, box["y"] + 150, steps=5)
    page.mouse.up()
    settled_frame(page)
    p0, q0, p1, _ = map(float, page.locator("#tex-canvas").get_attribute("data-frame-uv")
                        .split(","))
    b0, c0, b1, _ = map(float, before.split(","))
    # Dragging left and up by 100 and 50 CSS pixels moves the window right and down.
    assert p0 > b0 and q0 > c0 and p1 - p0 == pytest.approx(b1 - b0, rel=1e-6)
    assert page.problems == []
    page.context.close()


def test_kernel_drawing_and_live_texture_frames(browser, server):
    page = open_texture(browser, server)
    kernel = shot(page, "#kernel-canvas")
    shown = frame_id(page)
    key_slider(page, "angle", "PageUp")
    turned = shot(page, "#kernel-canvas")
    assert np.abs(turned.astype(int) - kernel.astype(int)).max() > 50, "the ellipse turned"
    next_frame(page, shown)
    box = page.locator("#kernel-canvas").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 30, cy, steps=4)
    page.mouse.up()
    offset = float(page.get_by_label("offset x value").input_value())
    assert offset > 0.05, "dragging right moved the Gaussian to +x"

    # Animate: the window drifts, frames keep streaming, the page counts them per second.
    start = int(page.locator("body").get_attribute("data-frames"))
    page.locator("#tex-animate").check()
    wait_attr(page, "body", "data-frames", lambda v: int(v) >= start + 5)
    fps = float(page.locator("#status-fps").text_content().split()[0])
    assert fps > 0
    assert page.locator("#status-conn").text_content() == "live"
    page.locator("#tex-animate").uncheck()
    settled_frame(page)
    assert page.problems == []
    page.context.close()


def test_tabs_switch_and_two_pages_get_their_own_results(browser, server):
    second = open_texture(browser, server)
    if photo_available():
        first = open_page(browser, server, "#photo/mosaic")
        wait_attr(first, "#photo-canvas", "data-results", lambda v: int(v) >= 1)
        assert first.locator("#view-photo").is_visible()
        first.locator("#tab-texture").click()
        wait_attr(first, "body", "data-tab", lambda v: v == "texture")
        assert first.locator("#view-texture").is_visible()
        assert first.locator("#view-photo").is_hidden()
        assert first.url.endswith("#texture")
        next_frame(first, 0)
        settled_frame(first)
    else:
        first = open_texture(browser, server)
    shown = frame_id(first)
    key_slider(first, "density", "Home")
    next_frame(first, shown)
    settled_frame(first)
    settled_frame(second)
    assert channel_std(shot(first, "#tex-canvas")) < 1.5, "the edited page: background only"
    assert channel_std(shot(second, "#tex-canvas")) > 10, "the other page: unchanged"
    if photo_available():
        first.locator("#tab-photo").click()
        wait_attr(first, "body", "data-tab", lambda v: v == "photo")
        assert first.locator("#view-photo").is_visible()
        # One working preset for every tab: the photo tab has the edit made in Texture.
        assert first.get_by_label("density value", exact=True).input_value() == "0"
        first.locator("#tab-texture").click()
        assert first.get_by_label("density value", exact=True).input_value() == "0"
    for page in (first, second):
        assert page.problems == []
        page.context.close()


def test_errors_show_in_the_page_and_it_keeps_working(browser, server, tmp_path):
    page = open_texture(browser, server)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**load_preset_data("hive"), "density": 5}))
    page.locator("#import").set_input_files(str(bad))
    page.locator("#error").wait_for(state="visible")
    assert "density" in page.locator("#error-text").text_content()
    shown = frame_id(page)
    key_slider(page, "jitter", "End")
    next_frame(page, shown)  # still rendering after the error

    good = tmp_path / "good.json"
    good.write_text(json.dumps(load_preset_data("sparkles")))
    page.locator("#import").set_input_files(str(good))
    wait_value(page, "impulses/cell value", "10")  # sparkles' 10 impulses per cell
    with page.expect_download() as download:
        page.locator("#export").click()
    exported = json.loads(Path(download.value.path()).read_text())
    assert exported["kernel"] == load_preset_data("sparkles")["kernel"]
    page.locator("#save-name").fill("my sparkles")
    page.locator("#save").click()
    page.reload()
    wait_attr(page, "body", "data-ready", lambda v: v == "true")
    assert page.locator('#preset-select option[value="s:my sparkles"]').count() == 1
    assert page.problems == []
    page.context.close()


@pytest.mark.skipif(not photo_available(), reason="stylize.photo.stylize_photo not installed")
def test_upload_a_photo_and_download_the_result(browser, server, tmp_path, artifacts):
    page = open_page(browser, server, "#photo/mosaic")  # a quick preset, named in the address
    wait_attr(page, "#photo-canvas", "data-results", lambda v: int(v) >= 1)
    assert page.locator("#preset-select").input_value() == "b:mosaic"
    y, x = np.mgrid[0:90, 0:120]
    picture = np.dstack([x / 120.0, y / 90.0, 0.5 + 0.4 * np.sin(x / 7.0)]).astype(np.float32)
    path = tmp_path / "gradient.png"
    write_image(path, picture)
    page.locator("#photo-file").set_input_files(str(path))
    wait_attr(page, "#photo-canvas", "data-result-for", lambda v: v == "gradient.png")
    assert page.locator("#photo-info").text_content() == "gradient.png 120×90"
    result = shot(page, "#photo-canvas")
    assert channel_std(result) > 10
    page.screenshot(path=artifacts / "app-photo-upload.png")
    with page.expect_download() as download:
        page.locator("#photo-png").click()
    out = cv2.imread(download.value.path(), cv2.IMREAD_COLOR)
    assert out.shape == (90, 120, 3), "the download is the full-size result"
    assert download.value.suggested_filename == "gradient-mosaic.png"
    assert page.problems == []
    page.context.close()


@pytest.mark.skipif(not mesh_available(), reason="stylize.mesh / stylize.live not installed")
def test_mesh_orbits_by_dragging_and_live_frames_keep_coming(browser, server, artifacts):
    small = {"width": 760, "height": 480}  # mesh frames cost the most per pixel
    page = open_page(browser, server, "#mesh", small)
    wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) >= 1)
    assert page.locator("#mesh-canvas").get_attribute("data-filters") == "analytic,none"
    camera = page.locator("#mesh-canvas").get_attribute("data-camera")
    box = page.locator("#mesh-canvas").bounding_box()
    page.mouse.move(box["x"] + 300, box["y"] + 200)
    page.mouse.down()
    page.mouse.move(box["x"] + 200, box["y"] + 160, steps=4)
    page.mouse.up()
    # Dragging 100 px left and 40 up turns the orbit by +50 degrees and -20 degrees.
    wait_attr(page, "#mesh-canvas", "data-camera", lambda v: v == "80,0,2.8", timeout=60)
    assert camera == "30,20,2.8"
    assert channel_std(shot(page, "#mesh-canvas")) > 10
    page.screenshot(path=artifacts / "app-mesh.png")

    page.locator("#tab-live").click()
    wait_attr(page, "body", "data-tab", lambda v: v == "live")
    first = int(wait_attr(page, "#live-canvas", "data-frame-id", lambda v: int(v) >= 1,
                          timeout=60))
    wait_attr(page, "#live-canvas", "data-frame-id", lambda v: int(v) >= first + 3, timeout=60)
    assert float(page.locator("#status-fps").text_content().split()[0]) > 0
    page.screenshot(path=artifacts / "app-live.png")
    assert page.problems == []
    page.context.close()
