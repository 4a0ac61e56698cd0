"""``stylize video --ray``: a clip cut into chunks on a Ray cluster of this machine (two CPUs,
llvmpipe) gives the unchunked run's frames, no seam at the chunk boundaries, a chunk redone
after its worker is killed and a resume that does only the chunks missing, both giving the
undisturbed run's video byte for byte.

Clips are synthetic pans (stylize.video.synthetic: exact flows known) of 96x72 pixels with
the cheap stipple preset; the cluster is the one of tests.test_cluster (RAY_ADDRESS)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stylize.cluster.pool import MANIFEST_NAME, TEST_DELAY_VARIABLE
from stylize.io.images import read_image, write_image
from tests import test_cluster

ROOT = Path(__file__).resolve().parent.parent
SIZE = (96, 72)
FAST = ["--preset", "stipple", "--set", "frequency=40"]
cluster_env = test_cluster.cluster_env  # the module's own cluster, as tests.test_cluster's


def video(*args, env=None, check=True) -> subprocess.CompletedProcess:
    result = subprocess.run([sys.executable, "-m", "stylize", "video", *map(str, args)],
                            capture_output=True, text=True, env=env, timeout=240, cwd=ROOT)
    if check:
        assert result.returncode == 0, result.stderr
    return result


@pytest.fixture(scope="module")
def pan(tmp_path_factory):
    """(folder of frames, exact backward flows, visible masks) of a 40-frame pan."""
    from stylize.video.synthetic import MOTIONS, synthetic_clip

    source = read_image(ROOT / "samples" / "photos" / "astronaut.png").rgb()
    frames, flows, masks = synthetic_clip(source, SIZE, 40, MOTIONS["pan"])
    folder = tmp_path_factory.mktemp("pan") / "frames"
    folder.mkdir()
    for index, frame in enumerate(frames):
        write_image(folder / f"f{index:03d}.png", frame)
    return folder, flows, masks


@pytest.fixture(scope="module")
def local(pan, tmp_path_factory):
    """The unchunked run's frames, the reference."""
    out = tmp_path_factory.mktemp("local") / "out"
    video(pan[0], "-o", out, *FAST, "--quiet")
    return out


def frames_of(folder: Path) -> dict[str, bytes]:
    """Every file but the manifest, hidden ones (temporaries) included."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != MANIFEST_NAME}


def manifest(folder: Path) -> list[dict]:
    """The chunks' records of the manifest (:func:`tests.test_cluster.manifest`)."""
    return [r for r in test_cluster.manifest(folder) if "chunk" in r]


def encoded(path: Path) -> np.ndarray:
    return np.round(read_image(path, raw=True).pixels * 255).astype(np.int32)


def test_plan_covers_the_clip_and_balances_the_tracking():
    """Chunks tile [0, count) in order, the last open-ended; each costs the same (tracking
    its prefix at 0.2 of a frame, warming up, then its own frames) to within one frame,
    the rounding of the lengths to whole frames."""
    from stylize.cluster.chunks import plan_chunks

    plan = plan_chunks(120, 3, 24, 0.2)
    assert len(plan) == 3 and plan[0][0] == 0 and plan[-1][1] is None
    ends = [end if end is not None else 120 for _, end in plan]
    assert [first for first, _ in plan[1:]] == ends[:-1]
    costs = [(0.2 * max(0, first - 24) + 24 if first else 0) + end - first
             for (first, _), end in zip(plan, ends, strict=True)]
    assert max(costs) - min(costs) <= 1.0 + 0.2, costs
    assert plan_chunks(50, 4, 24, 0.2, longest=20) == [(0, 20), (20, 40), (40, None)]
    assert plan_chunks(None, 4, 24, 0.2) == [(0, None)]


def test_chunked_run_gives_the_local_frames(pan, local, tmp_path, cluster_env):
    """Chunks of 15 frames (warm-up 24, so the third tracks frames 0-5 without rendering
    and warms up on 6-29): the same frame names, and the same bytes in the first chunk
    (it starts where the clip does). Later chunks hold exactly the local layers (tracking
    repeats the same deterministic steps); what differs is the control maps' smoothing,
    of which 0.6^24 = 5e-6 of its start is left: an 8-bit value can move only where it
    lies that close to a rounding boundary, so by at most one level, at a few pixels."""
    out = tmp_path / "out"
    result = video(pan[0], "-o", out, *FAST, "--ray", "--workers", "2",
                   "--chunk-frames", "15", env=cluster_env)
    assert "3 chunks" in result.stderr and "2 workers" in result.stderr
    got, want = frames_of(out), frames_of(local)
    assert sorted(got) == sorted(want)  # order and count; no temporaries left
    names = sorted(want)
    assert all(got[n] == want[n] for n in names[:15])
    for name in names[15:]:
        delta = np.abs(encoded(out / name) - encoded(local / name))
        assert delta.max() <= 1 and np.mean(delta > 0) <= 1e-3, name
    records = manifest(out)
    assert sorted((r["first"], r["frames"]) for r in records) == [(0, 15), (15, 15), (30, 10)]
    assert all(r["status"] == "done" and r["worker"] in (0, 1) for r in records)


def test_no_seam_at_the_chunk_boundaries(pan, tmp_path, cluster_env):
    """Warping error (exact flow) across each seam against the pairs inside the chunks: no
    more than the mean inside plus two standard deviations (the spread between pairs),
    even with a short warm-up of 4, since the advected layers are handed over exactly.
    The frames come back through the driver (--gather): all 40, in order."""
    from stylize.video.synthetic import warping_error

    folder, flows, masks = pan
    out = tmp_path / "out"
    video(folder, "-o", out, *FAST, "--ray", "--workers", "2", "--chunk-frames", "13",
          "--warmup", "4", "--gather", "--quiet", env=cluster_env)
    assert sorted(frames_of(out)) == [f"f{i:03d}.png" for i in range(40)]
    frames = [read_image(p).rgb() for p in sorted(out.glob("f*.png"))]
    pairs = [warping_error(frames[t - 1 : t + 1], [None, flows[t]], [None, masks[t]])
             for t in range(1, len(frames))]
    seams = {13, 26, 39}
    inside = [e for t, e in enumerate(pairs, start=1) if t not in seams]
    bound = np.mean(inside) + 2.0 * np.std(inside)
    for t in seams:
        assert pairs[t - 1] <= bound, (t, pairs[t - 1], np.mean(inside))


def slow_run(pan, out: Path, cluster_env, *extra) -> subprocess.Popen:
    """A background run over the pan in chunks of 8 frames on two workers, each kept frame
    delayed 0.15 s so that a test can act while it is surely in the middle."""
    env = dict(cluster_env, **{TEST_DELAY_VARIABLE: "0.15"})
    return subprocess.Popen([sys.executable, "-m", "stylize", "video", str(pan[0]), "-o",
                             str(out), *FAST, "--ray", "--workers", "2", "--chunk-frames", "8",
                             "--warmup", "4", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=ROOT)


def wait_for_chunks(folder: Path, count: int, process: subprocess.Popen) -> list[dict]:
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        done = [r for r in manifest(folder) if r["status"] == "done"]
        if len(done) >= count:
            return done
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError("the run did not get going")


@pytest.fixture(scope="module")
def undisturbed(pan, tmp_path_factory, cluster_env) -> bytes:
    """The MP4 of the plan that ``slow_run`` follows (chunks of 8, warm-up 4, two workers),
    run without delays or faults: what a killed worker's and an interrupted run's video
    must be, byte for byte."""
    out = tmp_path_factory.mktemp("undisturbed") / "whole.mp4"
    video(pan[0], "-o", out, *FAST, "--ray", "--workers", "2", "--chunk-frames", "8",
          "--warmup", "4", "--quiet", env=cluster_env)
    return out.read_bytes()


def test_a_killed_worker_has_its_chunk_done_again(pan, tmp_path, cluster_env, undisturbed):
    """A worker killed in its second chunk: that chunk is done again on a restarted worker,
    and the video is the undisturbed one byte for byte (each frame once, whole, in order),
    with the chunks' folder gone."""
    out = tmp_path / "out.mp4"
    process = slow_run(pan, out, cluster_env)
    try:
        victim = wait_for_chunks(tmp_path / ".out.mp4.stylize-chunks", 1, process)[0]["pid"]
        os.kill(victim, signal.SIGKILL)  # it is on its next chunk now
        _, stderr = process.communicate(timeout=240)
    finally:
        process.kill()
    assert process.returncode == 0, stderr
    assert "restarted" in stderr and "wrote 40 frames" in stderr
    assert out.read_bytes() == undisturbed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


def test_resume_does_only_the_missing_chunks_of_a_video(pan, tmp_path, cluster_env,
                                                        undisturbed):
    """An mp4 output interrupted after two chunks and resumed with another worker count is
    the uninterrupted run's file byte for byte: the plan is read back from the manifest,
    so the chunks and their warm-ups are the same, hence the same 8-bit frames in the same
    order through the same encoder."""
    out = tmp_path / "out.mp4"
    chunks = tmp_path / ".out.mp4.stylize-chunks"
    process = slow_run(pan, out, cluster_env)
    try:
        wait_for_chunks(chunks, 2, process)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 128 + signal.SIGINT, stderr
    assert not out.exists()
    first = manifest(chunks)
    done = {r["first"] for r in first if r["status"] == "done"}
    assert 2 <= len(done) < 5
    assert not [p for p in chunks.iterdir() if p.name.startswith(".")
                and p.name != MANIFEST_NAME]  # no temporaries
    # Another worker count: the plan is the manifest's, so the done chunks still count.
    result = video(pan[0], "-o", out, *FAST, "--ray", "--workers", "1", "--warmup", "4",
                   "--resume", env=cluster_env)
    kept = sum(r["frames"] for r in first if r["status"] == "done")
    assert f"wrote {40 - kept} frames" in result.stderr
    assert f"{kept} done before" in result.stderr
    assert not chunks.exists()  # removed once the video is in place
    assert out.read_bytes() == undisturbed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


@pytest.mark.slow
@pytest.mark.parametrize("flag", [["--workers", "2"], ["--gather"], ["--warmup", "3"],
                                  ["--chunk-frames", "5"]])
def test_cluster_options_need_ray(pan, tmp_path, flag):
    result = video(pan[0], "-o", tmp_path / "o", *flag, check=False)
    assert result.returncode == 2
    assert f"{flag[0]} needs --ray" in result.stderr


@pytest.mark.slow
def test_without_ray_the_flag_exits_2_with_the_install_hint(pan, tmp_path):
    code = ("import sys; sys.modules['ray'] = None; from stylize.cli.command_line import main; "
            f"sys.exit(main(['video', {str(pan[0])!r}, '-o', {str(tmp_path / 'o.mp4')!r}, "
            "'--ray']))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, cwd=ROOT)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "stylize: error: --ray needs Ray, an optional extra: pip install 'stylize[cluster]'"]
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.slow
def test_the_local_command_loads_no_ray(pan, tmp_path):
    code = ("import sys; from stylize.cli.command_line import main; "
            f"status = main(['video', {str(pan[0])!r}, '-o', {str(tmp_path / 'o')!r}, "
            f"'--frames', '2', '--quiet', *{FAST!r}]); "
            "print(status, any(m.split('.')[0] == 'ray' for m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, cwd=ROOT)
    assert result.stdout.split() == ["0", "False"], result.stderr
