"""The app's panels in a real browser: the server's info panel from the keyboard, the mesh tab
without a filter, and readouts that say what they are. Same browser and server as
tests/test_browser.py."""

from __future__ import annotations

import re

import cv2
import pytest

from . import test_browser
from .browser_pages import (
    CHROMIUM,
    attribute_log,
    open_page,
    open_texture,
    record_stream,
    shot,
    until,
    wait_attr,
    watch_attributes,
)
from .test_browser_access import (
    BUSY_S,
    PHONE,
    SMALL,
    close,
    header_is_one_line,
    health,
    no_sideways_scroll,
)
from .test_server import channel_std, mesh_available, photo_available

# The same module-scoped server and browser fixtures.
server = test_browser.server
browser = test_browser.browser

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="Debian's chromium is not installed (apt-get install -y chromium)",
)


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
    sent, received = record_stream(page)
    first = int(wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) >= 1))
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
    # The stream answers a tab's newest request (older ones may be dropped, never answered
    # after it): once the last mesh request sent has its answer, no frame is on its way.
    last = until(page, lambda: [m["id"] for m in sent if m.get("type") == "mesh"],
                 "a mesh request")[-1]
    until(page, lambda: any(r.get("id") == last for r in received),
          f"an answer to mesh request {last}")
    assert message.is_visible()
    assert canvas_range(page, "#mesh-canvas") == [0, 0], "no stale frame: the canvas is cleared"
    canvas = page.locator("#mesh-canvas")
    assert canvas.get_attribute("data-frame-id") is None
    assert canvas.get_attribute("data-filters") == ""
    assert page.locator("#mesh-busy").is_hidden()
    page.screenshot(path=artifacts / "app-mesh-no-filter.png")

    page.locator('.mesh-filter[value="analytic"]').check()
    wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) > first)
    assert message.is_hidden()
    assert canvas.get_attribute("data-filters") == "analytic"
    assert channel_std(shot(page, "#mesh-canvas")) > 10

    # The mipmap panel bakes the UVs: with another mapping it is unticked and not offered,
    # and the request carries the mapping.
    mipmap = page.locator('.mesh-filter[value="mipmap"]')
    mipmap.check()
    page.locator("#mesh-mapping").select_option("triplanar")
    assert mipmap.is_disabled() and not mipmap.is_checked()
    until(page, lambda: [m for m in sent if m.get("type") == "mesh"
                         and m.get("mapping") == "triplanar" and m["filters"] == ["analytic"]],
          "a triplanar mesh request")
    page.locator("#mesh-mapping").select_option("uv")
    assert mipmap.is_enabled()
    close(page)


# -- honest feedback ------------------------------------------------------------------------
def test_readouts_say_what_they_are(browser, server):
    page = open_texture(browser, server)
    sizes = page.locator("#tex-size option").all_text_contents()
    assert sizes and all(s.startswith("long side ") for s in sizes)
    # The size named is the download's long side, whatever the preview's shape.
    page.locator("#tex-size").select_option("512")
    button = page.locator("#tex-png")
    watch_attributes(page, "#tex-png")
    with page.expect_download() as download:
        button.click()
        until(page, button.is_enabled, "the download button stays disabled")
    image = cv2.imread(download.value.path(), cv2.IMREAD_COLOR)
    assert max(image.shape[:2]) == 512
    # How long the page kept the button disabled, by its own clock: a download that took
    # twice the busy delay must have said it was busy.
    log = attribute_log(page, "#tex-png")
    disabled = [e["t"] for e in log if e["name"] == "disabled"]
    assert len(disabled) >= 2, log
    took = (disabled[-1] - disabled[0]) / 1000.0
    busy_seen = any(e["name"] == "data-busy" and e["value"] == "true" for e in log)
    if took > 2 * BUSY_S:
        assert busy_seen, f"a {took:.1f} s download showed no busy state"
    assert button.get_attribute("data-busy") is None

    # No rounding noise in number boxes and readouts.
    box = page.get_by_label("rotation value", exact=True)
    box.fill("-1.11e-16")
    box.press("Enter")
    assert box.input_value() == "0"
    assert "e-" not in page.locator("#tex-uv").text_content()
    # A frame rate only while frames stream: a dash, not "0.0 fps", once they stop (the
    # rate is over the last two seconds of arrivals, shown again every second).
    fps = page.locator("#status-fps")
    until(page, lambda: fps.text_content() == "– fps", "no dash for the frame rate")
    if photo_available():
        page.locator("#tab-photo").click()
        wait_attr(page, "body", "data-tab", lambda v: v == "photo")
        assert page.locator("#status-fps").is_hidden(), "single results have no frame rate"
    close(page)
