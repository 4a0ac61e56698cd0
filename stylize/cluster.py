"""``stylize photo --ray``: a photo batch spread over the workers of a Ray cluster.

Each worker is a Ray actor that owns one :class:`~stylize.renderer.Renderer` for its whole
life (the GL context, the compiled programs and the tone curves are made once), on its own
GPU's EGL device where the cluster has GPUs, else on llvmpipe. The driver (this process)
plans the batch exactly as the local command does, hands the files out a few at a time, and
appends one line per finished file to a manifest in the output folder, so ``--resume``
skips what an earlier run with the same parameters finished.

Outputs are written atomically (a hidden temporary file, then a rename), by the workers
straight into the output folder (a filesystem every node shares), or with ``--gather`` by
the driver from the encoded bytes a worker returns. A worker that dies is restarted by Ray
and its unfinished files handed out again, each at most :data:`MAX_ATTEMPTS` times: a file
is either complete or absent, never written twice at once, and the manifest records it done
only once it is in place.

Ray is an optional extra (``pip install 'stylize[cluster]'``): only this module imports it,
and only ``--ray`` imports this module.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import re
import shutil
import socket
import sys
import tempfile
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from . import __version__
from .errors import StylizeError

if TYPE_CHECKING:
    from .commands.photo import Control
    from .core.photo import PhotoFile
    from .model import Preset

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
_START_TIMEOUT = 300.0


def import_ray():
    """The ``ray`` module, or the one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise StylizeError(INSTALL_HINT) from None
    return ray


# -- the manifest ----------------------------------------------------------------------------
def run_digest(preset: Preset, args: argparse.Namespace, control: Control | None) -> str:
    """What makes two runs' outputs the same: the resolved preset, the output options, the
    control image's bytes and mapping, and the program's version."""
    data = {"version": __version__, "preset": preset.to_dict(), "size": args.size,
            "bits": args.bits, "format": args.extension}
    if control is not None:
        data["control"] = hashlib.sha256(Path(args.control).read_bytes()).hexdigest()
        data["map"] = control.mapping.text
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def item_digest(base: str, job: PhotoFile) -> str:
    """``base`` (:func:`run_digest`) with this input (its name, size and modification time:
    a replaced photo is done again) and its output's name."""
    try:
        info = os.stat(job.source)
        stamp = f"{info.st_size}:{info.st_mtime_ns}"
    except OSError:
        stamp = "missing"
    text = f"{base}\0{os.path.abspath(job.source)}\0{stamp}\0{job.target.name}"
    return hashlib.sha256(text.encode()).hexdigest()[:32]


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

        from . import gl
        from .renderer import Renderer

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


class PhotoWorker(RendererWorker):
    """Photos, a batch of files at a time."""

    def __init__(self, index: int, preset: Preset, options: argparse.Namespace,
                 delay: float = 0.0):
        from .commands.photo import _control

        started = time.perf_counter()
        # The control image is read here from its path, as the inputs are: constructor
        # arguments stay small, so Ray can restart the actor from them at any time.
        self.control = _control(options)
        super().__init__(index, preset, options, delay)
        self.start_seconds = time.perf_counter() - started

    def run(self, items: list[tuple[int, str, str]], gather: bool) -> list[dict]:
        """Stylize each (number, input, output); a bad input is reported, not raised.
        With ``gather`` the encoded file comes back as ``data`` instead of being written."""
        from .commands._common import cli_message
        from .commands.photo import _stylize_one
        from .core.photo import PhotoFile

        results = []
        for number, source, target in items:
            if self.delay:
                time.sleep(self.delay)
            started = time.perf_counter()
            result = {"number": number, "status": "done", "error": None, "data": None}
            where = Path(self._scratch) / Path(target).name if gather else Path(target)
            try:
                _stylize_one(self.renderer, PhotoFile(Path(source), where), self.preset,
                             self.options, self.control, None)
                if gather:
                    result["data"] = where.read_bytes()
            except StylizeError as exc:
                result.update(status="failed", error=cli_message(exc))
            except Exception as exc:  # noqa: BLE001 - one odd file must not stop the batch
                result.update(status="failed", error=f"{source}: {type(exc).__name__}: {exc}")
            finally:
                if gather and where.exists():
                    where.unlink()
            result["seconds"] = round(time.perf_counter() - started, 4)
            results.append(result)
        return results


# -- the driver ------------------------------------------------------------------------------
@dataclass
class _Pool:
    actors: list
    info: list[dict]
    live: set[int]
    counts: Counter = field(default_factory=Counter)
    seconds: Counter = field(default_factory=Counter)
    deaths: Counter = field(default_factory=Counter)


def _connect(ray, spec: str) -> bool:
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


def _start_pool(ray, workers: int | None, preset, options, delay, body=None) -> _Pool:
    """``workers`` actors of ``body`` (an actor class taking (index, preset, options,
    delay) and answering ``describe``; default :class:`PhotoWorker`), all started."""
    resources = ray.cluster_resources()
    gpus = int(resources.get("GPU", 0))
    cpus = float(resources.get("CPU", 1))
    count = worker_count(ray, workers)
    # Every worker fits at once: llvmpipe wants two cores, a GPU worker one GPU (or its
    # share when more workers than GPUs were asked for) and a core to feed it.
    need_cpus = min(1.0 if gpus else 2.0, cpus / count)
    need_gpus = min(1.0, gpus / count) if gpus else 0
    options = argparse.Namespace(**vars(options), threads=max(1, int(need_cpus)))
    actor = ray.remote(body or PhotoWorker).options(
        num_cpus=need_cpus, num_gpus=need_gpus, max_restarts=MAX_RESTARTS,
        max_task_retries=0)  # the driver retries, a bounded number of times per file
    actors = [actor.remote(i, preset, options, delay) for i in range(count)]
    try:
        info = ray.get([a.describe.remote() for a in actors], timeout=_START_TIMEOUT)
    except ray.exceptions.GetTimeoutError:
        raise StylizeError(f"--workers {count}: the cluster did not start them within "
                           f"{_START_TIMEOUT:.0f} s ({cpus:g} CPUs, {gpus} GPUs)") from None
    except ray.exceptions.RayError as exc:
        raise StylizeError(f"--ray: a worker failed to start: {_first_line(exc)}") from None
    return _Pool(actors, info, set(range(count)))


def _first_line(exc: BaseException) -> str:
    lines = [line for line in str(exc).splitlines() if line.strip()]
    return lines[-1].strip() if lines else type(exc).__name__


def _batches(numbers: list[int], workers: int) -> deque[list[int]]:
    """Batches of a few files: large enough that a task's overhead (a few milliseconds)
    is small against its work, small enough that every worker keeps busy to the end and a
    dead worker loses little."""
    size = max(1, min(8, len(numbers) // (workers * 4)))
    return deque(numbers[i : i + size] for i in range(0, len(numbers), size))


def remove_stray_temporaries(jobs: list[PhotoFile]) -> None:
    """Delete the hidden temporary files (:func:`stylize.files.reserve_temporary`'s names)
    that a worker killed mid-write left beside an output. Call when no worker writes."""
    for folder, group in _by_folder(jobs).items():
        patterns = [re.compile(rf"^\.{re.escape(t.stem)}\.[0-9a-f]{{8}}{re.escape(t.suffix)}$")
                    for t in group]
        try:
            names = os.listdir(folder)
        except OSError:
            continue
        for name in names:
            if name.startswith(".") and any(p.match(name) for p in patterns):
                try:
                    os.unlink(folder / name)
                except OSError:
                    pass


def _by_folder(jobs) -> dict[Path, list[Path]]:
    folders: dict[Path, list[Path]] = {}
    for job in jobs:
        folders.setdefault(job.target.parent, []).append(job.target)
    return folders


def run_photo_cluster(args: argparse.Namespace, jobs: list[PhotoFile], batch: bool,
                      preset: Preset, control: Control | None) -> int:
    """Run the planned ``jobs`` on the cluster; the exit status (1 when any failed)."""
    from .commands._common import cli_message
    from .files import write_bytes_atomic
    from .progress import Progress

    ray = import_ray()
    folder = Path(args.output) if batch else jobs[0].target.parent
    manifest = Manifest(folder / MANIFEST_NAME)
    base = run_digest(preset, args, control)
    digests = [item_digest(base, job) for job in jobs]
    todo = list(range(len(jobs)))
    if args.resume:
        finished = manifest.finished()
        todo = [n for n in todo
                if finished.get((str(jobs[n].source), str(jobs[n].target))) != digests[n]
                or not jobs[n].target.is_file()]
    resumed = len(jobs) - len(todo)
    if not todo:
        if not args.quiet:
            print(f"stylize: all {len(jobs)} images are done already ({manifest.path})",
                  file=sys.stderr)
        return 0
    options = argparse.Namespace(size=args.size, bits=args.bits,
                                 control=os.path.abspath(args.control) if args.control else None,
                                 mapping=args.mapping)
    delay = float(os.environ.get(TEST_DELAY_VARIABLE) or 0)
    started = time.perf_counter()
    started_cluster = _connect(ray, args.ray)
    pool = None
    failed = done = 0
    try:
        pool = _start_pool(ray, args.workers, preset, options, delay)
        start_seconds = time.perf_counter() - started
        queue = _batches(todo, len(pool.actors))
        attempts: Counter = Counter()
        flight: dict = {}
        with Progress("photo", len(todo), quiet=args.quiet) as bar:
            def record(number: int, worker: int | None, status: str, seconds: float,
                       error: str | None) -> None:
                job = jobs[number]
                info = pool.info[worker] if worker is not None else {"pid": None, "host": None}
                manifest.append({
                    "input": str(job.source), "output": str(job.target),
                    "digest": digests[number], "status": status, "worker": worker,
                    "pid": info["pid"], "host": info["host"], "seconds": seconds,
                    "error": error, "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})

            while queue or flight:
                for worker in sorted(pool.live):
                    while queue and sum(w == worker for w, _ in flight.values()) < IN_FLIGHT:
                        numbers = queue.popleft()
                        items = [(n, str(jobs[n].source), str(jobs[n].target)) for n in numbers]
                        flight[pool.actors[worker].run.remote(items, args.gather)] = \
                            (worker, numbers)
                if not flight:
                    break  # every worker is gone: what is left fails below
                ready, _ = ray.wait(list(flight), num_returns=1, timeout=1.0)
                for ref in ready:
                    worker, numbers = flight.pop(ref)
                    try:
                        results = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        lost = _worker_lost(ray, pool, worker, exc, bar)
                        for n in numbers:
                            attempts[n] += 1
                            if attempts[n] >= MAX_ATTEMPTS or not pool.live:
                                failed += 1
                                error = (f"{jobs[n].source}: {lost}, {attempts[n]} times "
                                         f"while stylizing it")
                                bar.write(f"stylize: error: {error} (skipped)")
                                record(n, worker, "failed", 0.0, error)
                                bar.update(done + failed)
                            else:  # alone, so that one bad file cannot fail others
                                queue.appendleft([n])
                        continue
                    for result in results:
                        n = result["number"]
                        status, error = result["status"], result["error"]
                        if status == "done" and result["data"] is not None:
                            try:
                                write_bytes_atomic(jobs[n].target, result["data"])
                            except StylizeError as exc:
                                status, error = "failed", cli_message(exc)
                        if status == "done":
                            done += 1
                            pool.counts[worker] += 1
                            pool.seconds[worker] += result["seconds"]
                        else:
                            failed += 1
                            bar.write(f"stylize: error: {error} (skipped)")
                        record(n, worker, status, result["seconds"], error)
                        bar.update(done + failed)
            for numbers in queue:  # no worker left to do them
                for n in numbers:
                    failed += 1
                    error = f"{jobs[n].source}: no worker left to stylize it"
                    bar.write(f"stylize: error: {error} (skipped)")
                    record(n, None, "failed", 0.0, error)
    finally:
        manifest.close()
        stop_pool(ray, pool, started_cluster)
        remove_stray_temporaries(jobs)
    if not args.quiet:
        elapsed = time.perf_counter() - started
        summary = (f"wrote {done} of {len(jobs)} images to {args.output}"
                   + (f"; {resumed} done before" if resumed else "")
                   + (f"; {failed} failed" if failed else ""))
        print(summary, file=sys.stderr)
        per_worker = ", ".join(
            f"{i}: {pool.counts[i]}" + (f" ({pool.seconds[i] / pool.counts[i]:.2f} s each)"
                                        if pool.counts[i] else "")
            for i in range(len(pool.actors)))
        workers = f"{len(pool.actors)} worker{'s' if len(pool.actors) != 1 else ''}"
        print(f"stylize: {workers} ({pool.info[0]['renderer']}) in "
              f"{elapsed:.1f} s, {start_seconds:.1f} s of it starting; "
              f"{done / max(elapsed - start_seconds, 1e-9):.2f} images/s; "
              f"images per worker {per_worker}"
              + (f"; {sum(pool.deaths.values())} worker restarts"
                 if pool.deaths else ""), file=sys.stderr)
    return 1 if failed else 0


def stop_pool(ray, pool: _Pool | None, started_cluster: bool) -> None:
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


def _worker_lost(ray, pool: _Pool, worker: int, exc: BaseException, bar,
                 what: str = "images") -> str:
    """A batch came back as an error: note it, wait for Ray to restart the worker (its new
    process id goes into the manifest), drop it when it does not come back. Returns how
    the loss is worded."""
    pool.deaths[worker] += 1
    deadline = time.monotonic() + _START_TIMEOUT
    while True:
        try:
            pool.info[worker] = ray.get(pool.actors[worker].describe.remote(),
                                        timeout=max(deadline - time.monotonic(), 0.0))
            bar.write(f"stylize: warning: worker {worker} stopped ({_first_line(exc)}); "
                      f"restarted, its {what} are handed out again")
            break
        except ray.exceptions.ActorUnavailableError:
            # Ray is still bringing the actor back (a busy machine takes seconds): ask again.
            if time.monotonic() >= deadline:
                pool.live.discard(worker)
                bar.write(f"stylize: warning: worker {worker} did not come back within "
                          f"{_START_TIMEOUT:.0f} s ({_first_line(exc)})")
                break
            time.sleep(0.2)
        except ray.exceptions.RayError:
            pool.live.discard(worker)
            bar.write(f"stylize: warning: worker {worker} stopped for good "
                      f"({_first_line(exc)})")
            break
    return "its worker stopped"
