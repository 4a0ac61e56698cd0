"""The Ray side of ``--ray``, shared by photo batches (:mod:`.photo`) and clips
(:mod:`.video`): joining or starting the cluster, a pool of worker actors that each own one
:class:`~stylize.engine.renderer.Renderer` for their life (on their own GPU's EGL device where
the cluster has GPUs, else on llvmpipe), restarting lost workers, and the manifest of what a
run finished, which ``--resume`` reads.

Ray is an optional extra (``pip install 'stylize[cluster]'``): only this package imports it,
and only ``--ray`` imports this package.

Example:

>>> from pathlib import Path
>>> from stylize.cluster.pool import MANIFEST_NAME, Manifest, connect, import_ray
>>> manifest = Manifest(Path(MANIFEST_NAME))  # what --resume reads in the output folder
>>> manifest.append({"input": "a.jpg", "output": "out/a.png", "status": "done", "digest": "1f"})
>>> manifest.close()
>>> manifest.finished()
{('a.jpg', 'out/a.png'): '1f'}
>>> connect(import_ray(), "auto")  # not run: starts a Ray cluster, seconds  # doctest: +SKIP
True
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import socket
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from ..base.errors import StylizeError

if TYPE_CHECKING:
    from ..engine.model import Preset

INSTALL_HINT = "--ray needs Ray, an optional extra: pip install 'stylize[cluster]'"
MANIFEST_NAME = ".stylize-manifest.jsonl"
MAX_ATTEMPTS = 3
"""Times one file is handed to a worker whose death loses it before it counts as failed: a
file that crashes its decoder must not take down worker after worker for ever."""
MAX_RESTARTS = 4
"""Restarts Ray grants each worker; a worker past them is dropped from the pool."""
IN_FLIGHT = 2
"""Batches queued per worker: the next one is waiting when a worker finishes, so the
round trip to the driver overlaps work."""
TEST_DELAY_VARIABLE = "STYLIZE_TEST_ITEM_DELAY"
"""Test-only: seconds each worker sleeps before each file, so a test can kill a worker
while a run is surely in the middle (read by the driver, passed to the workers)."""
START_TIMEOUT = 300.0
"""Seconds a worker has to start, or to come back after Ray restarts it."""


def import_ray():
    """The ``ray`` module, or the one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise StylizeError(INSTALL_HINT) from None
    return ray


# -- the manifest ----------------------------------------------------------------------------
class Manifest:
    """JSON lines, one per file a run finished or gave up on, appended as the run goes.

    Only the driver writes it, a whole line per write, flushed: a run stopped anywhere
    leaves complete lines, each saying what is true on disk (``done`` only once the output
    is in place). A later line for the same output supersedes an earlier one."""

    def __init__(self, path: Path):
        self.path = path
        self._file = None

    def finished(self) -> dict[tuple[str, str], str]:
        """(input, output) -> parameters digest of each output recorded ``done`` last."""
        return {key: record.get("digest") for key, record in self.done_records().items()}

    def done_records(self) -> dict[tuple[str, str], dict]:
        """(input, output) -> the whole record of each output recorded ``done`` last."""
        done: dict[tuple[str, str], dict] = {}
        try:
            lines = self.path.read_text("utf-8", errors="replace").splitlines()
        except FileNotFoundError:
            return done
        except OSError as exc:
            raise StylizeError(f"{self.path}: cannot read ({exc.strerror or exc})") from None
        for line in lines:
            try:
                record = json.loads(line)
                key = (record["input"], record["output"])
            except (ValueError, KeyError, TypeError):
                continue  # not ours, or a line cut short by a crash of an older version
            if record.get("status") == "done":
                done[key] = record
            else:
                done.pop(key, None)
        return done

    def append(self, record: dict) -> None:
        if self._file is None:
            try:
                self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115
            except OSError as exc:
                raise StylizeError(f"{self.path}: cannot write "
                                   f"({exc.strerror or exc})") from None
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


# -- the worker ------------------------------------------------------------------------------
class RendererWorker:
    """What every Ray actor body shares (wrapped by ``ray.remote`` at run time, so that
    importing this module needs no Ray): one renderer for its life, on the GPU Ray assigned
    it or on llvmpipe, a scratch folder for gathered outputs, and :meth:`describe`."""

    def __init__(self, index: int, preset: Preset, options: argparse.Namespace,
                 delay: float = 0.0):
        import ray

        from ..engine import gl
        from ..engine.renderer import Renderer

        started = time.perf_counter()
        self.index = index
        self.preset, self.options, self.delay = preset, options, delay
        self.gpus = [str(g) for g in ray.get_gpu_ids()]
        if not self.gpus and getattr(options, "threads", None):
            # llvmpipe starts a rendering thread per core; workers sharing a machine would
            # oversubscribe it, so each keeps to the cores Ray reserved for it.
            os.environ.setdefault("LP_NUM_THREADS", str(options.threads))
        # EGL ignores CUDA_VISIBLE_DEVICES: open the device of the GPU Ray assigned.
        device = gl.egl_device_for_gpu(self.gpus[0]) if self.gpus else None
        self.renderer = Renderer(device=device)
        self.device = device
        self._scratch = tempfile.mkdtemp(prefix="stylize-gather-")
        self.start_seconds = time.perf_counter() - started

    def describe(self) -> dict:
        return {"index": self.index, "pid": os.getpid(), "host": socket.gethostname(),
                "gpus": self.gpus, "device": self.device,
                "renderer": self.renderer.info["renderer"],
                "start_seconds": self.start_seconds}

    def __del__(self):
        shutil.rmtree(getattr(self, "_scratch", ""), ignore_errors=True)


# -- the driver ------------------------------------------------------------------------------
@dataclass
class Pool:
    """A run's worker actors, what each said of itself (``describe``), which are still in
    the pool, and per worker the items it finished, their seconds and its restarts."""

    actors: list
    info: list[dict]
    live: set[int]
    counts: Counter = field(default_factory=Counter)
    seconds: Counter = field(default_factory=Counter)
    deaths: Counter = field(default_factory=Counter)


def connect(ray, spec: str) -> bool:
    """Join the cluster ``spec`` names (``auto``: RAY_ADDRESS's, else a new local one).
    True when this process started the cluster (and so shuts it down)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no prompt, no report home
    quiet = {"logging_level": logging.WARNING, "log_to_driver": False,
             "ignore_reinit_error": True}
    address = os.environ.get("RAY_ADDRESS") if spec == "auto" else spec
    try:
        if address:
            ray.init(address=address, **quiet)
            return False
        # A cluster of this machine only: its cores, a small object store (results pass
        # through it only with --gather, a file at a time), no dashboard.
        ray.init(num_cpus=os.cpu_count() or 1, object_store_memory=512 * 2**20,
                 include_dashboard=False, **quiet)
        return True
    except ConnectionError as exc:
        raise StylizeError(f"--ray {spec}: cannot join the cluster "
                           f"({str(exc).strip().splitlines()[0] if str(exc) else exc})") \
            from None


def worker_count(ray, workers: int | None) -> int:
    """``--workers``, else one per GPU of the cluster, else one per two of its cores."""
    resources = ray.cluster_resources()
    gpus = int(resources.get("GPU", 0))
    return workers or (gpus if gpus else max(1, int(resources.get("CPU", 1)) // 2))


def start_pool(ray, workers: int | None, preset, options, delay, body) -> Pool:
    """``workers`` actors of ``body`` (an actor class taking (index, preset, options,
    delay) and answering ``describe``; such as :class:`~.photo.PhotoWorker`), all started."""
    resources = ray.cluster_resources()
    gpus = int(resources.get("GPU", 0))
    cpus = float(resources.get("CPU", 1))
    count = worker_count(ray, workers)
    # Every worker fits at once: llvmpipe wants two cores, a GPU worker one GPU (or its
    # share when more workers than GPUs were asked for) and a core to feed it.
    need_cpus = min(1.0 if gpus else 2.0, cpus / count)
    need_gpus = min(1.0, gpus / count) if gpus else 0
    options = argparse.Namespace(**vars(options), threads=max(1, int(need_cpus)))
    actor = ray.remote(body).options(
        num_cpus=need_cpus, num_gpus=need_gpus, max_restarts=MAX_RESTARTS,
        max_task_retries=0)  # the driver retries, a bounded number of times per file
    actors = [actor.remote(i, preset, options, delay) for i in range(count)]
    try:
        info = ray.get([a.describe.remote() for a in actors], timeout=START_TIMEOUT)
    except ray.exceptions.GetTimeoutError:
        raise StylizeError(f"--workers {count}: the cluster did not start them within "
                           f"{START_TIMEOUT:.0f} s ({cpus:g} CPUs, {gpus} GPUs)") from None
    except ray.exceptions.RayError as exc:
        raise StylizeError(f"--ray: a worker failed to start: {first_line(exc)}") from None
    return Pool(actors, info, set(range(count)))


def first_line(exc: BaseException) -> str:
    """The last non-blank line of an error's message (a Ray error's own, under its
    traceback), else its type's name."""
    lines = [line for line in str(exc).splitlines() if line.strip()]
    return lines[-1].strip() if lines else type(exc).__name__


def stop_pool(ray, pool: Pool | None, started_cluster: bool) -> None:
    """End a run's actors, so that no worker writes after it (each one killed for good, one
    already gone let be), and the cluster too when this run started it."""
    if pool is not None:
        for handle in pool.actors:
            try:
                ray.kill(handle, no_restart=True)
            except Exception:  # noqa: BLE001 - gone already
                pass
    if started_cluster:
        ray.shutdown()


def worker_lost(ray, pool: Pool, worker: int, exc: BaseException, bar,
                 what: str = "images") -> str:
    """A batch came back as an error: note it, wait for Ray to restart the worker (its new
    process id goes into the manifest), drop it when it does not come back. Returns how
    the loss is worded."""
    pool.deaths[worker] += 1
    deadline = time.monotonic() + START_TIMEOUT
    while True:
        try:
            pool.info[worker] = ray.get(pool.actors[worker].describe.remote(),
                                        timeout=max(deadline - time.monotonic(), 0.0))
            bar.write(f"stylize: warning: worker {worker} stopped ({first_line(exc)}); "
                      f"restarted, its {what} are handed out again")
            break
        except ray.exceptions.ActorUnavailableError:
            # Ray is still bringing the actor back (a busy machine takes seconds): ask again.
            if time.monotonic() >= deadline:
                pool.live.discard(worker)
                bar.write(f"stylize: warning: worker {worker} did not come back within "
                          f"{START_TIMEOUT:.0f} s ({first_line(exc)})")
                break
            time.sleep(0.2)
        except ray.exceptions.RayError:
            pool.live.discard(worker)
            bar.write(f"stylize: warning: worker {worker} stopped for good "
                      f"({first_line(exc)})")
            break
    return "its worker stopped"
