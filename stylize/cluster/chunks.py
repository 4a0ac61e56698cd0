"""How ``stylize video --ray`` (:mod:`.video`) cuts a clip: chunks of frames that cost the
same to stylize once their tracking and warm-up are counted, the plan a resumed run reuses,
and what identifies a run's chunks (the digest of its parameters and inputs). Plain Python:
Ray is not imported here.

Example:

>>> from stylize.cluster.chunks import TRACKING_COST, WARMUP, plan_chunks
>>> plan_chunks(240, 3, WARMUP, TRACKING_COST)  # later chunks track further: shorter
[(0, 112), (112, 183), (183, None)]
>>> plan_chunks(240, 3, WARMUP, TRACKING_COST, longest=100)  # --chunk-frames 100
[(0, 100), (100, 200), (200, None)]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

from .. import __version__

if TYPE_CHECKING:
    from ..engine.model import Preset
    from ..video.io import FrameSource
    from ..video.jobs import VideoOutput

WARMUP = 24
"""Frames stylized and discarded before a chunk's first (module docstring, "Warm-up")."""
TRACKING_COST = 0.2
"""Time to follow a frame without rendering it (decode, two DIS flows, the advection), as
a fraction of stylizing it, with the stipple preset on llvmpipe: 0.17-0.18 at 160x120
(12 ms against 68 ms on an idle machine), 0.27 at 320x240 (benchmarks/cluster_eval.py);
less for heavier presets. Used only to balance the chunks."""
CHUNK_FOLDER = ".{name}.stylize-chunks"
"""Beside a video output: the chunks' frames and the manifest until the video is encoded."""
CHUNK_FRAME = "{index:06d}.png"
"""A chunk frame of a video output, by its index in the clip: 8-bit sRGB, exactly the values
the encoder is given (8-bit sRGB decoded to float32 and encoded back is the identity)."""


def plan_chunks(count: int | None, workers: int, warmup: int, tracking: float,
                longest: int | None = None) -> list[tuple[int, int | None]]:
    """[first, end) frame ranges covering ``count`` frames, the last one open (``end`` None,
    to the clip's end: a video's frame count is its container's estimate).

    By default one chunk per worker, sized so that each costs the same: chunk k pays
    ``tracking`` x (its first frame - ``warmup``) + ``warmup`` + its own frames, so later
    chunks are shorter. ``longest`` instead cuts chunks of that many frames (less lost
    with a worker, finer resumes; the latest are handed out first)."""
    if count is None or count <= 1:
        return [(0, None)]
    if longest:
        firsts = list(range(0, count, longest))
    else:
        def firsts_at(cost: float) -> list[int]:
            """Chunk starts when every chunk costs ``cost`` stylized frames."""
            out, first = [], 0
            while first < count:
                out.append(first)
                overhead = tracking * max(0, first - warmup) + warmup if first else 0.0
                first += max(1, int(cost - overhead))
            return out

        low, high = count / max(1, workers), float(count)  # `high`: one chunk, cost count
        while high - low > 0.25:  # the least cost that needs no more chunks than workers
            middle = 0.5 * (low + high)
            if len(firsts_at(middle)) > workers:
                low = middle
            else:
                high = middle
        firsts = firsts_at(high)
    return [(first, following) for first, following in zip(firsts, firsts[1:], strict=False)
            ] + [(firsts[-1], None)]


def previous_plan(path: Path, digest: str) -> list[tuple[int, int | None]] | None:
    """The chunk plan the last run with these parameters wrote into its manifest, so that
    a resumed run cuts the clip the same way whatever its worker count."""
    plan = None
    try:
        lines = path.read_text("utf-8", errors="replace").splitlines()
    except OSError:
        return None
    for line in lines:
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict) and record.get("plan") and record.get("digest") == digest:
            plan = [(int(first), None if end is None else int(end))
                    for first, end in record["plan"]]
    return plan


def clip_digest(preset: Preset, args: argparse.Namespace, size, fps, output: VideoOutput,
                source: FrameSource, warmup: int) -> str:
    """What makes two runs' chunks the same: the resolved preset, the clip's frames (their
    names, sizes and modification times), the selection, the output and the program."""
    if source.video:
        files = [Path(args.input)]
    else:
        files = [frame.path for frame in source.info.frames]
    stamps = []
    for path in files:
        try:
            info = os.stat(path)
            stamps.append(f"{os.path.abspath(path)}:{info.st_size}:{info.st_mtime_ns}")
        except OSError:
            stamps.append(f"{path}:missing")
    data = {"version": __version__, "preset": preset.to_dict(), "size": list(size),
            "fps": str(fps), "flow": args.flow, "start": source.start, "frames": args.frames,
            "output": [output.kind, os.fspath(output.path), output.extension, output.bits],
            "warmup": warmup,
            "inputs": hashlib.sha256("\n".join(stamps).encode()).hexdigest()}
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def chunk_key(output: VideoOutput, first: int, end: int | None) -> str:
    """The manifest's key of the chunk [first, end) of ``output``."""
    return f"{os.fspath(output.path)} frames {first}-{'' if end is None else end}"
