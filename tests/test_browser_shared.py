"""The app's one working preset, shared by the tabs with one undo history, each tab's
overrides shown; and the Mesh tab's uploaded .glb and its phone layout. Chromium through
playwright, as tests/test_browser.py (whose server and browser fixtures these are).

What the Mesh tab renders is read from the stream messages the page sends (playwright's
``framesent``): the preset in a mesh request is what the server shades.
"""

from __future__ import annotations

import pytest

from . import test_browser
from .browser_pages import (
    CHROMIUM,
    TIMEOUT,
    key_slider,
    next_frame,
    open_chooser,
    open_page,
    record_stream,
    settled_frame,
    shot,
    until,
    wait_attr,
    wait_value,
)
from .test_server import channel_std, mesh_available

server = test_browser.server
browser = test_browser.browser

pytestmark = [
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed "
                                                     "(apt-get install -y chromium)"),
    pytest.mark.skipif(not mesh_available(), reason="stylize.mesh / stylize.live not installed"),
]
WIDE = {"width": 1280, "height": 800}
PHONE = {"width": 390, "height": 844}


def next_mesh_request(page, sent: list[dict], after: int, timeout: float = TIMEOUT) -> dict:
    """The newest mesh request among the messages sent after the first ``after``, once the
    frame that answers it is on screen. ``sent`` fills while the test waits inside
    playwright (:func:`~tests.browser_pages.until`)."""
    def requests():
        return [m for m in sent[after:] if m.get("type") == "mesh"]

    wanted = until(page, requests, "no mesh request", timeout)[-1]["id"]
    wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) >= wanted, timeout)
    return requests()[-1]


def density_box(page):
    return page.get_by_label("density value", exact=True)


def test_an_edit_in_texture_follows_to_mesh_and_undo_there_reverts_it(browser, server):
    page = open_page(browser, server, "#texture/leopard", WIDE)
    sent, _ = record_stream(page)
    next_frame(page, 0)
    settled_frame(page)
    original = float(density_box(page).input_value())
    key_slider(page, "density", "ArrowLeft")  # 1 % of the slider's 0..1 range
    edited = round(original - 0.01, 6)
    wait_value(page, "density value", f"{edited:g}")
    page.locator("#tab-mesh").click()
    wait_attr(page, "body", "data-tab", lambda v: v == "mesh")
    request = next_mesh_request(page, sent, 0)
    # The Mesh tab renders the preset edited in Texture, not a preset of its own.
    assert request["preset"]["name"] == "leopard"
    assert request["preset"]["density"] == pytest.approx(edited)
    assert page.locator("#override-list").text_content() == "Mesh uses the shared preset."

    # One history for every tab: undo in Mesh reverts the edit made in Texture.
    count = len(sent)
    page.get_by_role("button", name="undo", exact=True).click()
    request = next_mesh_request(page, sent, count)
    assert request["preset"]["density"] == pytest.approx(original)
    page.locator("#tab-texture").click()
    wait_attr(page, "body", "data-tab", lambda v: v == "texture")
    assert float(density_box(page).input_value()) == pytest.approx(original)
    assert page.locator("#preset-select").input_value() == "b:leopard"
    assert page.problems == []
    page.context.close()


def test_a_tab_overrides_visibly_and_goes_back_to_the_shared_preset(browser, server, artifacts):
    page = open_page(browser, server, "#mesh/leopard", WIDE)
    sent, _ = record_stream(page)
    wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) >= 1)
    frequency = page.get_by_label("frequency value", exact=True)
    shared = float(frequency.input_value())
    page.get_by_label("edits apply to this tab only").check()
    count = len(sent)
    key_slider(page, "frequency", "PageUp")
    request = next_mesh_request(page, sent, count)
    mine = request["preset"]["frequency"]
    # The box shows 4 significant digits (app/sliders.js round).
    assert mine > shared and float(frequency.input_value()) == pytest.approx(mine, rel=1e-3)
    assert page.locator("#override-list").text_content().startswith("Mesh overrides frequency")
    assert page.locator("#tab-mesh").get_attribute("data-overrides") == "true"
    assert page.locator("#tab-mesh").get_attribute("title") == "overrides frequency"
    # The gallery's thumbnails render on the server (seconds on a CPU): the picture waits
    # for them, up to a while; the test does not depend on them.
    until(page, lambda: page.evaluate(
        "[...document.querySelectorAll('#gallery img')].every(i => i.naturalWidth > 0)"),
        "the gallery's thumbnails", timeout=TIMEOUT)
    page.screenshot(path=artifacts / "shared_preset.png")

    # The other tabs keep the shared value; the override shows only where it applies.
    page.locator("#tab-texture").click()
    wait_attr(page, "body", "data-tab", lambda v: v == "texture")
    assert float(frequency.input_value()) == pytest.approx(shared, rel=1e-3)
    assert page.locator("#tab-texture").get_attribute("data-overrides") == "false"
    assert page.locator("#override-list").text_content() == "Texture uses the shared preset."
    page.locator("#tab-mesh").click()
    wait_attr(page, "body", "data-tab", lambda v: v == "mesh")
    count = len(sent)
    page.get_by_role("button", name="Use the shared preset here").click()
    request = next_mesh_request(page, sent, count)
    assert request["preset"]["frequency"] == pytest.approx(shared, rel=1e-3)
    assert page.locator("#tab-mesh").get_attribute("data-overrides") == "false"
    assert page.get_by_role("button", name="Use the shared preset here").is_hidden()
    # Dropping the override was one step of the history too.
    count = len(sent)
    page.get_by_role("button", name="undo", exact=True).click()
    assert next_mesh_request(page, sent, count)["preset"]["frequency"] == pytest.approx(mine)
    assert page.problems == []
    page.context.close()


def test_the_phone_stacks_the_mesh_panels_in_the_preview(browser, server, artifacts):
    page = open_page(browser, server, "#mesh", PHONE)
    wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) >= 1)
    assert page.locator("#mesh-canvas").get_attribute("data-layout") == "rows"
    stage = page.locator("#mesh-stage").bounding_box()
    panel = page.locator("#panel").bounding_box()
    assert panel["y"] >= stage["y"] + stage["height"] - 1, "the editor is below the preview"
    assert page.evaluate("document.documentElement.scrollWidth <= innerWidth")
    image = shot(page, "#mesh-canvas")
    height = image.shape[0]
    # Two panels, one above the other: each half of the stage shows a sphere.
    for half in (image[: height // 2], image[height // 2 :]):
        assert channel_std(half) > 10
    page.screenshot(path=artifacts / "app-mesh-phone-stacked.png")
    assert page.problems == []
    page.context.close()


def test_the_mesh_tab_uploads_a_glb_by_keyboard_and_sees_through_its_camera(
        browser, server, tmp_path):
    from .test_gltf_scene import glb

    path = tmp_path / "scene.glb"
    path.write_bytes(glb())
    page = open_page(browser, server, "#mesh", {"width": 760, "height": 480})
    sent, _ = record_stream(page)
    wait_attr(page, "#mesh-canvas", "data-frame-id", lambda v: int(v) >= 1)
    button = page.get_by_role("button", name="Open .glb…", exact=True)
    chooser = open_chooser(page, button)
    assert chooser.element.get_attribute("id") == "mesh-file"
    count = len(sent)
    chooser.set_files(str(path))
    wait_attr(page, "#mesh-canvas", "data-camera", lambda v: v == "file")
    request = next_mesh_request(page, sent, count)
    assert request["mesh"].startswith("upload:") and request["camera"] == "file"
    assert page.locator("#mesh-shape").input_value() == request["mesh"]
    info = page.locator("#mesh-file-info").text_content()
    assert info.startswith("scene.glb: 5120 triangles, its perspective camera, 1 light")
    # A file that is not a GLB: one error, the uploaded mesh stays shown.
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"not a glb at all")
    open_chooser(page, button).set_files(str(bad))
    page.locator("#error").wait_for(state="visible", timeout=TIMEOUT * 1000)
    assert "bad.glb: not a GLB file" in page.locator("#error-text").text_content()
    assert page.locator("#mesh-shape").input_value() == request["mesh"]
    assert page.problems == []
    page.context.close()
