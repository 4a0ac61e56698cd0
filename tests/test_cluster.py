"""``stylize photo --ray``: a batch on a Ray cluster of this machine (two CPUs, llvmpipe)
gives the local batch's bytes, reports a bad file as the local batch does, survives a killed
worker, resumes an interrupted run from its manifest, and without Ray exits 2 with the hint.

One Ray cluster serves the module: the commands (subprocesses) join it through RAY_ADDRESS,
which ``--ray auto`` reads, instead of each starting and stopping one of their own."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stylize.cluster.pool import MANIFEST_NAME, TEST_DELAY_VARIABLE
from tests.test_photo_cli import FAST, photo

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def cluster_env():
    ray = pytest.importorskip("ray")
    import logging

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING,
             log_to_driver=False, object_store_memory=256 * 2**20)
    env = dict(os.environ, RAY_ADDRESS=ray.get_runtime_context().gcs_address)
    env.pop(TEST_DELAY_VARIABLE, None)
    yield env
    ray.shutdown()


def command(*args, env=None) -> list[str]:
    return [sys.executable, "-m", "stylize", "photo", *map(str, args)]


def stylize(*args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run(command(*args), capture_output=True, text=True, env=env,
                          timeout=180, cwd=ROOT)


def photos(folder: Path, count: int) -> Path:
    folder.mkdir()
    for index in range(count):
        photo(folder / f"p{index:02d}.png", seed=index)
    return folder


def manifest(folder: Path) -> list[dict]:
    """The manifest's records. A running driver may be in the middle of appending one: only
    lines it has ended (with their newline) are read, the last piece is a line to come."""
    path = folder / MANIFEST_NAME
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().split("\n")[:-1]]


def visible(folder: Path) -> dict[str, bytes]:
    """Every file in ``folder`` but the manifest, hidden ones (temporaries) included."""
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.name != MANIFEST_NAME}


def wait_for_done(out: Path, count: int, process: subprocess.Popen) -> list[dict]:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        done = [r for r in manifest(out) if r["status"] == "done"]
        if len(done) >= count:
            return done
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError("the run did not get going")


def test_batch_matches_the_local_one_and_reports_the_bad_file(tmp_path, cluster_env):
    inputs = photos(tmp_path / "in", 5)
    (inputs / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\nthis is not a PNG")
    local = stylize(inputs, "-o", tmp_path / "local", *FAST)
    assert local.returncode == 1, local.stderr
    for extra in ([], ["--gather"]):
        out = tmp_path / f"ray{len(extra)}"
        result = stylize(inputs, "-o", out, *FAST, "--ray", "auto", "--workers", "2", *extra,
                         env=cluster_env)
        assert result.returncode == 1, result.stderr
        assert visible(out) == visible(tmp_path / "local")
        bad = [line for line in result.stderr.splitlines() if "broken.png" in line]
        assert bad == [line for line in local.stderr.splitlines() if "broken.png" in line]
        assert "wrote 5 of 6" in result.stderr and "2 workers" in result.stderr
        records = {Path(r["input"]).name: r for r in manifest(out)}
        assert set(records) == {f"p{i:02d}.png" for i in range(5)} | {"broken.png"}
        assert records["broken.png"]["status"] == "failed"
        assert "not a readable image" in records["broken.png"]["error"]
        assert all(r["status"] == "done" and r["error"] is None and r["seconds"] > 0
                   for name, r in records.items() if name != "broken.png")
        assert {r["worker"] for r in records.values()} <= {0, 1}


@pytest.fixture(scope="module")
def ten(tmp_path_factory) -> tuple[Path, dict[str, bytes]]:
    """(folder of ten photos, their local run's files): the photos of the slow runs and what
    every run over them must write."""
    folder = tmp_path_factory.mktemp("ten")
    inputs = photos(folder / "in", 10)
    local = stylize(inputs, "-o", folder / "local", *FAST)
    assert local.returncode == 0, local.stderr
    return inputs, visible(folder / "local")


def start_slow_run(inputs, tmp_path, cluster_env):
    """(output folder, process) of a background `--ray` run over ``inputs`` (ten photos) on
    two workers, each photo delayed 0.4 s so that a test can act in the middle of it."""
    out = tmp_path / "out"
    env = dict(cluster_env, **{TEST_DELAY_VARIABLE: "0.4"})
    process = subprocess.Popen(command(inputs, "-o", out, *FAST, "--ray", "--workers", "2"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=env, cwd=ROOT)
    return out, process


def test_a_killed_worker_is_restarted_and_nothing_is_lost(ten, tmp_path, cluster_env):
    out, process = start_slow_run(ten[0], tmp_path, cluster_env)
    try:
        victim = wait_for_done(out, 2, process)[0]["pid"]
        os.kill(victim, signal.SIGKILL)
        _, stderr = process.communicate(timeout=180)
    finally:
        process.kill()
    assert process.returncode == 0, stderr
    assert "restarted" in stderr and "wrote 10 of 10" in stderr
    assert visible(out) == ten[1]  # each once, whole, no temporaries
    done = [Path(r["output"]).name for r in manifest(out) if r["status"] == "done"]
    assert sorted(done) == sorted(visible(out))  # recorded done exactly once each
    assert all(r["status"] == "done" for r in manifest(out))
    killed = next(r["worker"] for r in manifest(out) if r["pid"] == victim)
    assert {r["pid"] for r in manifest(out) if r["worker"] == killed} - {victim}  # restarted


def test_resume_finishes_only_what_an_interrupted_run_left(ten, tmp_path, cluster_env):
    inputs, local = ten
    out, process = start_slow_run(inputs, tmp_path, cluster_env)
    try:
        wait_for_done(out, 3, process)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 128 + signal.SIGINT, stderr
    assert "interrupted" in stderr
    first = manifest(out)  # every line whole JSON
    done = {Path(r["output"]).name for r in first if r["status"] == "done"}
    assert 3 <= len(done) < 10
    assert not [name for name in visible(out) if name.startswith(".")]  # no temporaries
    result = stylize(inputs, "-o", out, *FAST, "--ray", "--workers", "2", "--resume",
                     env=cluster_env)
    assert result.returncode == 0, result.stderr
    assert f"wrote {10 - len(done)} of 10" in result.stderr
    assert f"{len(done)} done before" in result.stderr
    again = manifest(out)[len(first):]
    assert {Path(r["output"]).name for r in again}.isdisjoint(done)
    assert len(again) == 10 - len(done)
    assert visible(out) == local
    # Other parameters are another job: nothing counts as done for them.
    other = stylize(inputs, "-o", out, *FAST, "--seed", "7", "--ray", "--resume",
                    "--quiet", env=cluster_env)
    assert other.returncode == 0, other.stderr
    assert len(manifest(out)) == len(first) + len(again) + 10


@pytest.mark.slow
def test_without_ray_the_flag_exits_2_with_the_install_hint(tmp_path):
    source = photo(tmp_path / "in.png")
    code = ("import sys; sys.modules['ray'] = None; from stylize.cli.command_line import main; "
            f"sys.exit(main(['photo', {str(source)!r}, '-o', {str(tmp_path / 'o.png')!r}, "
            "'--ray']))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, cwd=ROOT)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "stylize: error: --ray needs Ray, an optional extra: pip install 'stylize[cluster]'"]
    assert not (tmp_path / "o.png").exists()


@pytest.mark.slow
@pytest.mark.parametrize("flag", [["--workers", "2"], ["--gather"], ["--resume"]])
def test_cluster_options_need_ray(tmp_path, flag):
    result = stylize(photo(tmp_path / "in.png"), "-o", tmp_path / "o.png", *flag)
    assert result.returncode == 2
    assert f"{flag[0]} needs --ray" in result.stderr


def test_the_egl_device_of_a_gpu_is_found_by_its_pci_address(monkeypatch):
    from stylize.engine import gl

    devices = [{"index": 0, "software": False, "drm": "/dev/dri/card1", "cuda": 1},
               {"index": 1, "software": False, "drm": "/dev/dri/card0", "cuda": 0},
               {"index": 2, "software": True, "drm": None, "cuda": None}]
    buses = {"/dev/dri/card0": "0000:1b:00.0", "/dev/dri/card1": "0000:3d:00.0"}
    monkeypatch.setattr(gl, "egl_devices", lambda: devices)
    monkeypatch.setattr(gl, "_drm_bus_id", buses.get)
    monkeypatch.setattr(gl, "_nvidia_bus_ids", lambda: ["0000:1b:00.0", "0000:3d:00.0"])
    assert [gl.egl_device_for_gpu(g) for g in ("0", 1)] == [1, 0]
    # Without nvidia-smi: NVIDIA's CUDA ordinal when it is NVML's order, else by position.
    monkeypatch.setattr(gl, "_nvidia_bus_ids", lambda: [])
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES", raising=False)
    monkeypatch.setenv("CUDA_DEVICE_ORDER", "PCI_BUS_ID")
    assert gl.egl_device_for_gpu(0) == 1
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "0")
    assert gl.egl_device_for_gpu(0) == 0
    monkeypatch.setattr(gl, "egl_devices", lambda: devices[2:])
    assert gl.egl_device_for_gpu(0) is None  # llvmpipe only: the default device


@pytest.mark.slow
def test_the_local_command_loads_no_ray(tmp_path):
    source = photo(tmp_path / "in.png")
    code = ("import sys; from stylize.cli.command_line import main; "
            f"status = main(['photo', {str(source)!r}, '-o', {str(tmp_path / 'o.png')!r}, "
            f"*{FAST!r}]); print(status, any(m.split('.')[0] == 'ray' for m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, cwd=ROOT)
    assert result.stdout.split() == ["0", "False"], result.stderr
