"""The memory of photo jobs: ``--memory`` refuses, from the header and before decoding, a
photo whose estimated peak is over the budget, naming the file and the option to raise;
the estimate itself, and the budget's sizes."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from stylize.base.errors import FieldError, StylizeError
from stylize.base.fields import parse_memory
from stylize.io.images import write_image
from stylize.photo import jobs
from stylize.photo.jobs import PhotoFile, check_memory, photo_memory, stylize_photo_file


@pytest.mark.parametrize(("text", "want"), [
    ("1G", 2**30), ("512M", 2**29), ("1.5GiB", 3 * 2**29), ("64k", 2**16), ("4096", 4096),
    (" 2 gb ", 2**31)])
def test_memory_sizes(text, want):
    assert parse_memory(text) == want


@pytest.mark.parametrize("text", ["", "0", "-1G", "G", "1X", "nan", "inf", "1e99"])
def test_bad_memory_sizes_are_refused(text):
    with pytest.raises(FieldError, match="expected a size such as 1G"):
        parse_memory(text)


def test_the_estimate_grows_with_the_pixels_and_holds_the_fixed_cost():
    small, large = photo_memory((16, 16), (16, 16)), photo_memory((4000, 3000), (4000, 3000))
    assert jobs.MEMORY_FIXED < small < jobs.MEMORY_FIXED + 2**20
    # 12 Mpx: 112 bytes a pixel on top of the fixed cost, 1682 MiB, above the 1536 MiB
    # measured for painterly, the hungriest preset.
    assert large - jobs.MEMORY_FIXED == 112 * 12_000_000
    assert 1536 * 2**20 < large < 1.2 * 1536 * 2**20


def test_over_the_budget_is_refused_before_decoding(tmp_path, monkeypatch):
    path = write_image(tmp_path / "big.png", np.zeros((500, 1000, 3), np.float32))
    need = photo_memory((1000, 500), (1000, 500))

    def never(*args, **kwargs):
        raise AssertionError("the pixels were decoded")

    monkeypatch.setattr(jobs, "read_image_quietly", never)
    job = PhotoFile(path, tmp_path / "out.png")
    with pytest.raises(StylizeError) as caught:
        stylize_photo_file(None, job, jobs.photo_preset("stipple"), memory=need - 1)
    message = str(caught.value)
    assert message.startswith(f"{path}: stylizing 1000x500 into 1000x500 needs about "), message
    assert "raise --memory, or ask for a smaller --size" in message
    # A smaller output needs less: half the size fits where the whole does not.
    check_memory(path, (1000, 500), (500, 250), need - 1)
    assert not job.target.exists()


def test_the_command_line_refuses_in_one_line(tmp_path):
    path = write_image(tmp_path / "in.png", np.zeros((300, 400, 3), np.float32))
    out = tmp_path / "out.png"
    done = subprocess.run([sys.executable, "-m", "stylize", "photo", str(path), "-o", str(out),
                           "--preset", "stipple", "--memory", "100M"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"stylize: error: {path}: stylizing 400x300"), lines[0]
    assert "raise --memory" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.png"]
