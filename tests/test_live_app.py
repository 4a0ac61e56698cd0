"""The app's Live view and its strokes toggle: the server's live job carries the strokes along
the orbit's exact motion vectors, draws them in the mesh's uv or fixes them to the screen as
the request asks; the stream echoes and checks the choice; the page's control is named,
reachable from the keyboard and changes what the stream renders."""

from __future__ import annotations

import json

import numpy as np
import pytest
from websockets.sync.client import connect

from stylize.engine.presets import parse_assignment
from stylize.mesh.jobs import LIVE_STROKES, LiveViewJob
from stylize.photo.jobs import photo_preset
from stylize.video.synthetic import warping_error

from .browser_pages import (
    open_page,
    wait_attr,
)
from .test_browser import browser  # noqa: F401  (fixtures)
from .test_server import mesh_available, server, worker  # noqa: F401
from .test_server_stream import next_frame, ws_url

pytestmark = pytest.mark.skipif(not mesh_available(),
                                reason="stylize.mesh / stylize.live not installed")

SIZE = (96, 72)
AZIMUTHS = (0.0, 5.0, 10.0, 15.0)
"""Five degrees a frame: the torus's points move by one or two pixels."""
SAME_SURFACE = 0.06
"""Relative distance within which the frame before shows the same point: a 5° turn of the
orbit moves a point of the torus (radius r, seen from 2.8 r) by at most 0.09 r, 5 % of the
nearest points' distance (1.8 r)."""
FREQUENCY = 24
"""Stipple cells per frame height: dots of several pixels, so that the warping error
measures how they move rather than the resampling of dots smaller than a pixel (the preset's
300 cells are a quarter of a pixel here)."""


class Resources:
    """The render worker's ``resource`` for a job run on the test's own renderer."""

    def __init__(self):
        self.made = {}

    def resource(self, name, make):
        if name not in self.made:
            self.made[name] = make()
        return self.made[name]

    def release(self):
        for value in reversed(self.made.values()):
            value.release()


def orbit(renderer, strokes: str, monkeypatch, seen: list | None = None) -> list[np.ndarray]:
    """The live job's frames along AZIMUTHS; ``seen`` collects each frame's (distance, motion
    vectors) as the job computed them (motion mode only)."""
    from stylize.server import scenes

    if seen is not None:
        exact = scenes.camera_motion

        def recorded(distance, *args):
            motion = exact(distance, *args)
            seen.append((np.array(distance), motion))
            return motion

        monkeypatch.setattr(scenes, "camera_motion", recorded)
    resources = Resources()
    preset = photo_preset("stipple", [parse_assignment(f"frequency={FREQUENCY}")])
    try:
        return [scenes.live_job(resources, LiveViewJob(preset, "torus", a, SIZE, strokes))(
            renderer).pixels for a in AZIMUTHS]
    finally:
        resources.release()
        monkeypatch.undo()


def masks_of(seen) -> list[np.ndarray]:
    """Torus pixels whose point the frame before shows too: covered there, at the target of
    the motion vector (nearest pixel), at the same distance."""
    masks = [np.zeros(SIZE[::-1], bool)]
    for (before, _), (now, motion) in zip(seen, seen[1:], strict=False):
        height, width = now.shape
        rows, columns = np.mgrid[0:height, 0:width]
        x = np.round(columns + motion[..., 0]).astype(int)
        y = np.round(rows + motion[..., 1]).astype(int)
        inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
        there = before[np.clip(y, 0, height - 1), np.clip(x, 0, width - 1)]
        masks.append(inside & (now > 0) & (np.abs(there - now) <= SAME_SURFACE * now))
    return masks


def test_camera_motion_is_the_orbit_reprojected():
    """A point in front of a camera that turns about it: its motion vector lands where the
    previous camera projects it (checked against a projection written out here), and no
    surface (distance 0) has none."""
    from stylize.server.scenes import camera_motion

    yfov, width, height = np.radians(40.0), 8, 6
    turn = np.radians(3.0)
    before = np.eye(4)
    now = np.eye(4)
    now[:3, :3] = [[np.cos(turn), 0, np.sin(turn)], [0, 1, 0], [-np.sin(turn), 0, np.cos(turn)]]
    distance = np.full((height, width), 5.0, np.float32)
    distance[0, 0] = 0.0
    motion = camera_motion(distance, now, before, yfov)
    row, column = 3, 5
    tan, aspect = np.tan(yfov / 2), width / height
    ndc = np.array([(column + 0.5) / width * 2 - 1, 1 - (row + 0.5) / height * 2])
    point = now @ np.array([ndc[0] * tan * aspect * 5.0, ndc[1] * tan * 5.0, -5.0, 1.0])
    x = (point[0] / (-point[2] * tan * aspect) + 1) / 2 * width
    y = (1 - point[1] / (-point[2] * tan)) / 2 * height
    assert motion[row, column] == pytest.approx([x - column - 0.5, y - row - 0.5], abs=1e-4)
    assert abs(motion[row, column, 0]) > 0.1  # a 3° turn moves it by a fraction of a pixel
    assert motion[0, 0].tolist() == [0.0, 0.0]


@pytest.mark.slow
def test_the_live_job_honours_the_strokes_toggle(renderer, monkeypatch):
    """Along the orbit, the warping error over the torus (its exact flow: the motion
    vectors the job computed) is at most 0.35x the screen-fixed strokes' with motion vectors
    (the README's goal) and under the screen-fixed strokes' in the mesh's uv."""
    seen = []
    frames = {"motion": orbit(renderer, "motion", monkeypatch, seen)}
    for strokes in ("uv", "screen"):
        frames[strokes] = orbit(renderer, strokes, monkeypatch)
    flows = [np.zeros((*SIZE[::-1], 2), np.float32)] + [m for _, m in seen[1:]]
    masks = masks_of(seen)
    assert all(m.mean() > 0.05 for m in masks[1:])  # the torus fills a good part of the frame
    errors = {s: warping_error(frames[s], flows, masks) for s in LIVE_STROKES}
    assert errors["motion"] <= 0.35 * errors["screen"], errors
    assert errors["uv"] < errors["screen"], errors


@pytest.mark.slow
def test_the_stream_echoes_and_checks_the_strokes(server):  # noqa: F811
    with connect(ws_url(server)) as ws:
        for request_id, strokes in enumerate(LIVE_STROKES, 1):
            ws.send(json.dumps({"type": "live", "id": request_id, "mesh": "torus",
                                "strokes": strokes, "azimuth": 10.0, "size": [64, 48]}))
            header, image = next_frame(ws)
            assert header["strokes"] == strokes and image.shape == (48, 64, 3)
        ws.send(json.dumps({"type": "live", "id": 9, "size": [64, 48]}))
        header, _ = next_frame(ws)
        assert header["strokes"] == "screen"  # as before the choice existed
        ws.send(json.dumps({"type": "live", "id": 10, "strokes": "wobbly", "size": [64, 48]}))
        reply = json.loads(ws.recv(timeout=60))
        assert reply["type"] == "error" and "strokes" in reply["error"], reply


def test_the_live_tab_toggle_is_named_reachable_and_streamed(browser, server):  # noqa: F811
    page = open_page(browser, server, "#live", {"width": 760, "height": 480})
    wait_attr(page, "body", "data-tab", lambda v: v == "live")
    page.locator("#live-scale").select_option("0.25")  # small frames: a software renderer
    wait_attr(page, "#live-canvas", "data-strokes", lambda v: v == "motion")
    toggle = page.get_by_role("combobox", name="strokes follow", exact=True)
    assert toggle.count() == 1 and toggle.is_visible()
    # From the keyboard: Tab reaches it from the control before it, an arrow picks the next
    # option, and the frames that come are drawn so.
    page.locator("#live-shape").focus()
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.id") == "live-strokes"
    page.keyboard.press("ArrowDown")
    wait_attr(page, "#live-canvas", "data-strokes", lambda v: v == "uv")
    toggle.select_option("screen")
    wait_attr(page, "#live-canvas", "data-strokes", lambda v: v == "screen")
    assert page.problems == []
    page.context.close()


def page_levels(page) -> list[float]:
    """The adaptive resolution's fractions of the view, as app/scene.js declares them."""
    return page.evaluate("async () => (await import('/scene.js')).LEVELS")


def test_the_adaptive_level_settles_where_frames_keep_up(browser, server):  # noqa: F811
    """The page's controller (app/scene.js ``nextLevel``) against frames whose time is an
    overhead plus a cost per pixel: it settles on the finest level whose frames take under
    200 ms (5 frames/s) and stays there, from a start too fine and from one too coarse."""
    page = open_page(browser, server, "#texture", {"width": 640, "height": 400})
    settled = page.evaluate("""async () => {
        const { LEVELS, adaptiveStart, nextLevel } = await import("/scene.js");
        const run = (overhead, full, level) => {
            let state = adaptiveStart(level), seen = [];
            for (let i = 0; i < 60; i++) {
                const s = LEVELS[state.level];
                state = nextLevel(state, overhead + full * s * s);
                seen.push(state.level);
            }
            return seen.slice(-20);
        };
        return [run(40, 1000, 2), run(40, 1000, 6), run(20, 100, 4), run(400, 50, 0)];
    }""")
    levels = page_levels(page)
    assert len(levels) > 1 and levels[0] == 1 and 0.35 in levels
    # 40 + 1000 s²: 0.35 takes 163 ms, under 0.9x the target, and 0.5 290 ms, over 1.1x;
    # 20 + 100 s²: even the full canvas keeps up; an overhead of 400 ms that no level
    # removes: the coarsest.
    expected = [levels.index(0.35), levels.index(0.35), 0, len(levels) - 1]
    for tail, level in zip(settled, expected, strict=True):
        assert tail == [level] * 20, (tail, level)
    page.context.close()


@pytest.mark.slow
def test_the_live_view_streams_at_an_adaptive_size_and_refines_when_still(
        browser, server):  # noqa: F811
    """With the default adaptive resolution, each frame is one of the levels' share of the
    canvas and the page says which; once the mesh stops turning, one frame at the full canvas
    comes. The frame rate seen is printed: a report, not a timed assertion."""
    page = open_page(browser, server, "#live", {"width": 640, "height": 400})
    wait_attr(page, "body", "data-tab", lambda v: v == "live")
    assert page.locator("#live-scale").input_value() == "auto"
    wait_attr(page, "#live-canvas", "data-frame-id", lambda v: v is not None and int(v) >= 3)
    width, height = page.evaluate("[document.getElementById('live-canvas').width, "
                                  "document.getElementById('live-canvas').height]")
    canvas = page.locator("#live-canvas")
    scale = float(canvas.get_attribute("data-scale"))
    assert scale in page_levels(page)[1:]
    shown = canvas.get_attribute("data-size")
    want = (max(16, round(width * scale)), max(16, round(height * scale)))
    assert shown == f"{want[0]}x{want[1]}"
    readout = page.locator("#live-resolution").text_content()
    assert readout.startswith(f"{want[0]}×{want[1]} ") and "adaptive" in readout
    rate = page.locator("#status-fps").text_content()
    print(f"live view: {rate} at {shown} of {width}x{height}")
    page.locator("#live-play").uncheck()
    wait_attr(page, "#live-canvas", "data-scale", lambda v: v == "1")
    assert canvas.get_attribute("data-size") == f"{width}x{height}"
    assert "still" in page.locator("#live-resolution").text_content()
    assert page.problems == []
    page.context.close()
