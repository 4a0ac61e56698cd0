"""``stylize photo --ray``: a photo batch spread over the workers of a Ray cluster.

Each worker is a Ray actor (:class:`PhotoWorker`, in a :mod:`.pool` pool) that owns one
:class:`~stylize.engine.renderer.Renderer` for its whole life (the GL context, the compiled
programs and the tone curves are made once) and stylizes each file with
:func:`~stylize.photo.jobs.stylize_photo_file`, as ``stylize photo`` does. The driver (this
process) plans the batch exactly as the local command does, hands the files out a few at a
time, and appends one line per finished file to a manifest in the output folder, so
``--resume`` skips what an earlier run with the same parameters finished.

Outputs are written atomically (a hidden temporary file, then a rename), by the workers
straight into the output folder (a filesystem every node shares), or with ``--gather`` by
the driver from the encoded bytes a worker returns. A worker that dies is restarted by Ray
and its unfinished files handed out again, each at most :data:`MAX_ATTEMPTS` times: a file
is either complete or absent, never written twice at once, and the manifest records it done
only once it is in place.

Ray is an optional extra (``pip install 'stylize[cluster]'``): only this package imports it,
and only ``--ray`` imports this package.

Example:

>>> from stylize.cli import main
>>> from stylize.cluster import photo
>>> photo.MAX_ATTEMPTS  # tries per file before the run reports it failed
3
>>> main(["photo", "samples/photos", "-o", "styled", "--ray", "--workers", "4",
...       "--resume"])  # not run: it starts a Ray cluster  # doctest: +SKIP
0
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import TYPE_CHECKING

from .. import __version__
from ..base.errors import StylizeError, cli_message
from .pool import (
    IN_FLIGHT,
    MANIFEST_NAME,
    MAX_ATTEMPTS,
    TEST_DELAY_VARIABLE,
    Manifest,
    RendererWorker,
    connect,
    import_ray,
    start_pool,
    stop_pool,
    worker_lost,
)

if TYPE_CHECKING:
    from ..engine.model import Preset
    from ..photo.jobs import Control, PhotoFile


# -- the manifest ----------------------------------------------------------------------------
def run_digest(preset: Preset, args: argparse.Namespace, control: Control | None) -> str:
    """What makes two runs' outputs the same: the resolved preset, the output options, the
    control image's bytes and mapping, and the program's version."""
    data = {"version": __version__, "preset": preset.to_dict(), "size": args.size,
            "bits": args.bits, "format": args.extension}
    if control is not None:
        data["control"] = hashlib.sha256(control.path.read_bytes()).hexdigest()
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


# -- the worker ------------------------------------------------------------------------------
class PhotoWorker(RendererWorker):
    """Photos, a batch of files at a time."""

    def __init__(self, index: int, preset: Preset, options: argparse.Namespace,
                 delay: float = 0.0):
        from ..photo.jobs import read_control

        started = time.perf_counter()
        # The control image is read here from its path, as the inputs are: constructor
        # arguments stay small, so Ray can restart the actor from them at any time.
        self.control = (read_control(options.control, options.mapping) if options.control
                        else None)
        super().__init__(index, preset, options, delay)
        self.start_seconds = time.perf_counter() - started

    def run(self, items: list[tuple[int, str, str]], gather: bool) -> list[dict]:
        """Stylize each (number, input, output); a bad input is reported, not raised.
        With ``gather`` the encoded file comes back as ``data`` instead of being written."""
        from ..photo.jobs import PhotoFile, stylize_photo_file

        results = []
        for number, source, target in items:
            if self.delay:
                time.sleep(self.delay)
            started = time.perf_counter()
            result = {"number": number, "status": "done", "error": None, "data": None}
            where = Path(self._scratch) / Path(target).name if gather else Path(target)
            try:
                stylize_photo_file(self.renderer, PhotoFile(Path(source), where), self.preset,
                                   size=self.options.size, bits=self.options.bits,
                                   control=self.control,
                                   memory=self.options.memory)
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
def _batches(numbers: list[int], workers: int) -> deque[list[int]]:
    """Batches of a few files: large enough that a task's overhead (a few milliseconds)
    is small against its work, small enough that every worker keeps busy to the end and a
    dead worker loses little."""
    size = max(1, min(8, len(numbers) // (workers * 4)))
    return deque(numbers[i : i + size] for i in range(0, len(numbers), size))


def remove_stray_temporaries(jobs: list[PhotoFile]) -> None:
    """Delete the hidden temporary files (:func:`stylize.io.files.reserve_temporary`'s names)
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
    from ..base.progress import Progress
    from ..io.files import write_bytes_atomic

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
                                 memory=getattr(args, "memory", None),
                                 control=os.path.abspath(args.control) if args.control else None,
                                 mapping=args.mapping)
    delay = float(os.environ.get(TEST_DELAY_VARIABLE) or 0)
    started = time.perf_counter()
    started_cluster = connect(ray, args.ray)
    pool = None
    failed = done = 0
    try:
        pool = start_pool(ray, args.workers, preset, options, delay, body=PhotoWorker)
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
                        lost = worker_lost(ray, pool, worker, exc, bar)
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
