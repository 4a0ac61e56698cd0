"""samples/live_window.py, the moderngl-window program: headless, it draws its frames,
switches preset and strokes on its keys and labels each frame; without a display it says so
in one line and names the headless option."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stylize.io.images import read_image

pytest.importorskip("moderngl_window")

SAMPLE = Path(__file__).resolve().parent.parent / "samples" / "live_window.py"
SIZE = (128, 96)
BELOW_LABEL = 40  # rows: the label is 8 px from the top and about 25 px high


def run_sample(*args: str, env=None) -> subprocess.CompletedProcess:
    # The sample makes its own context through moderngl-window, so it runs in a subprocess.
    return subprocess.run([sys.executable, str(SAMPLE), *args], capture_output=True,
                          text=True, timeout=180, env=env)


@pytest.mark.slow
def test_headless_frames_follow_the_keys_and_carry_the_label(tmp_path):
    result = run_sample("--window", "headless", "--size", f"{SIZE[0]}x{SIZE[1]}",
                        "--preset", "stipple", "--frames", "3", "--keys", "right,s",
                        "--save", str(tmp_path))
    assert result.returncode == 0, result.stderr
    frames = [line.split()[-2:] for line in result.stdout.splitlines()
              if line.startswith("frame")]
    # photo presets in order: stipple is the last, so the next one wraps to the first.
    assert frames == [["stipple", "motion"], ["hatching", "motion"], ["hatching", "screen"]]
    shown = [read_image(tmp_path / f"window_{i:03d}.png").rgb() for i in range(3)]
    assert all(frame.shape == (SIZE[1], SIZE[0], 3) for frame in shown)
    scene = [frame[BELOW_LABEL:] for frame in shown]
    # Stipple's frame is ink on paper: light paper and dark dots.
    assert np.percentile(scene[0], 90) > 0.7 and np.percentile(scene[0], 5) < 0.1
    # Another preset is another picture.
    assert np.abs(scene[1] - scene[0]).mean() > 0.05
    # The label: white text (sRGB 1.0 is linear 1.0) on a backing darkened to 0.3 of the
    # frame in sRGB (linear about 0.07 of it), so it is darker than the paper below it.
    label = shown[0][8:30, 4:SIZE[0] - 4]
    assert label.max() > 0.95
    assert np.median(label) < 0.5 * np.median(scene[0])


def test_without_a_display_it_says_so_and_names_the_headless_option(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = run_sample("--frames", "1", env=env)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0] and "--window headless" in lines[0]
    assert not list(tmp_path.iterdir())
