"""The Video tab in a real browser (Chromium through playwright, the server and browser
fixtures of tests/test_browser.py): a clip opened from the keyboard, its preview of coherent
and screen-fixed frames, a render with progress and its MP4 downloaded; a bad file after a
good one; the wide and phone layouts (screenshots in samples/app/).

The clip is made here: the astronaut photograph panned (3, 1) pixels a frame
(:mod:`stylize.video.synthetic`), 8 frames of 320x180, encoded with PyAV.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from . import test_browser
from .test_browser import CHROMIUM, TIMEOUT, open_page, shot, wait_attr
from .test_browser_access import open_chooser
from .test_server import channel_std

server = test_browser.server
browser = test_browser.browser
ROOT = Path(__file__).resolve().parent.parent
WIDE = {"width": 1280, "height": 800}
PHONE = {"width": 390, "height": 844}
CLIP_SIZE = (320, 180)
CLIP_FRAMES = 8
RENDER_TIMEOUT = 240.0  # 8 frames at long side 320 on a two-core CPU renderer: about 10 s

pytestmark = [
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed "
                                                     "(apt-get install -y chromium)"),
]


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> Path:
    pytest.importorskip("av")
    pytest.importorskip("stylize.photo")
    from stylize.io.images import read_image
    from stylize.video.synthetic import MOTIONS, synthetic_clip

    from .test_server_video import make_clip

    source = read_image(ROOT / "samples" / "photos" / "astronaut.png").rgb()
    frames, _, _ = synthetic_clip(source, CLIP_SIZE, CLIP_FRAMES, MOTIONS["pan"])
    return make_clip(tmp_path_factory.mktemp("video") / "astronaut-pan.mp4", frames, rate=24)


def open_clip(page, clip: Path) -> None:
    """The clip opened as a keyboard user does: the button, Enter, the file chooser."""
    chooser = open_chooser(page, page.get_by_role("button", name="Open video…", exact=True))
    assert chooser.element.get_attribute("id") == "video-file"
    chooser.set_files(str(clip))
    wait_attr(page, "#video-canvas", "data-preview-for", lambda v: v == clip.name,
              timeout=120)


def halves(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two panels of a side-by-side preview (the stage's middle column is their gap)."""
    width = image.shape[1]
    return image[:, : width // 2 - 4], image[:, width // 2 + 4:]


def test_open_preview_render_and_download_by_keyboard(browser, server, clip, tmp_path):
    import av

    page = open_page(browser, server, "#video", WIDE)
    wait_attr(page, "body", "data-tab", lambda v: v == "video")
    assert page.locator("#video-hint").is_visible()
    assert page.locator("#video-render").is_disabled(), "nothing to render before a clip"
    open_clip(page, clip)
    assert page.locator("#video-hint").is_hidden()
    info = page.locator("#video-info").text_content()
    assert info == f"{clip.name} 320×180, {CLIP_FRAMES} frames at 24 fps"
    # Coherent and screen-fixed side by side: two stylized pictures, not one flat colour.
    assert page.locator("#video-canvas").get_attribute("data-layout") == "columns"
    left, right = halves(shot(page, "#video-canvas"))
    assert channel_std(left) > 10 and channel_std(right) > 10
    # The scrubber moves through the frames: the last one differs from the first (the pan).
    first = shot(page, "#video-canvas").astype(float)
    scrub = page.get_by_label("preview frame", exact=True)
    scrub.focus()
    page.keyboard.press("End")
    assert scrub.input_value() == "3"
    assert np.abs(shot(page, "#video-canvas").astype(float) - first).mean() > 2
    # The tab uses the shared working preset and says so.
    assert page.locator("#override-list").text_content() == "Video uses the shared preset."

    # Render from the keyboard at long side 320, watch the progress, download the MP4.
    page.get_by_label("render size", exact=True).select_option("320")
    render = page.get_by_role("button", name="Render", exact=True)
    render.focus()
    page.keyboard.press("Enter")
    page.locator("#video-progress").wait_for(state="visible")
    seen = set()
    wait_attr(page, "#video-progress", "data-state",
              lambda v: seen.add((v, page.locator("#video-progress").get_attribute("value")))
              or v in ("done", "failed", "cancelled"), timeout=RENDER_TIMEOUT)
    assert page.locator("#video-progress").get_attribute("data-state") == "done", \
        page.locator("#error-text").text_content()
    progress = page.locator("#video-progress")
    assert float(progress.get_attribute("value")) == float(progress.get_attribute("max")) \
        == CLIP_FRAMES
    assert page.locator("#video-cancel").is_hidden()
    page.screenshot(path=ROOT / "samples" / "app" / "video_tab.png")
    link = page.get_by_role("link", name="Download MP4")
    link.focus()
    with page.expect_download() as download:
        page.keyboard.press("Enter")
    assert download.value.suggested_filename.endswith(".mp4")
    path = tmp_path / "out.mp4"
    download.value.save_as(path)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
        assert (stream.codec_context.width, stream.codec_context.height) == CLIP_SIZE
    assert len(frames) == CLIP_FRAMES and np.ptp(frames[-1]) > 100

    # axe-core on the tab with everything shown: the preview, the progress, the link (the
    # audit of every tab in tests/test_browser_access.py sees it empty).
    axe_module = pytest.importorskip("axe_playwright_python.sync_playwright")
    violations = axe_module.Axe().run(page).response["violations"]
    bad = [(v["id"], v["impact"], [n["target"] for n in v["nodes"]][:3])
           for v in violations if v["impact"] in ("serious", "critical")]
    assert bad == [], bad

    # A bad file after the good one: an error that stays, the clip and preview stay.
    previews = page.locator("#video-canvas").get_attribute("data-previews")
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"\0\0\0\x18ftypisom" + b"garbage" * 100)
    open_chooser(page, page.get_by_role("button", name="Open video…", exact=True)) \
        .set_files(str(bad))
    page.locator("#error").wait_for(state="visible", timeout=TIMEOUT * 1000)
    text = page.locator("#error-text").text_content()
    assert "broken.mp4" in text and f"still showing {clip.name}" in text
    assert page.locator("#video-info").text_content() == info
    assert page.locator("#video-canvas").get_attribute("data-preview-for") == clip.name
    assert page.locator("#video-canvas").get_attribute("data-previews") == previews
    assert page.get_by_role("link", name="Download MP4").is_visible()
    page.get_by_role("button", name="dismiss the error").click()
    assert page.locator("#error").is_hidden()
    assert page.problems == []
    page.context.close()


def test_the_phone_stacks_the_video_panels_without_sideways_scroll(browser, server, clip,
                                                                   artifacts):
    page = open_page(browser, server, "#video", PHONE)
    wait_attr(page, "body", "data-tab", lambda v: v == "video")
    open_clip(page, clip)
    assert page.evaluate("document.documentElement.scrollWidth <= innerWidth")
    stage = page.locator("#video-stage").bounding_box()
    assert stage["width"] >= 0.9 * PHONE["width"]
    # A tall stage: coherent above screen-fixed, each as wide as the stage allows.
    assert page.locator("#video-canvas").get_attribute("data-layout") == "rows"
    panel = page.locator("#panel").bounding_box()
    assert panel["y"] >= stage["y"] + stage["height"] - 1, "the editor is below the preview"
    page.screenshot(path=ROOT / "samples" / "app" / "video_tab_phone.png")
    assert page.problems == []
    page.context.close()
