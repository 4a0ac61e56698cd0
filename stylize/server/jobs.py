"""The work the render thread does for requests: functions of a :class:`Renderer`.

Each ``*_job`` returns a closure for :meth:`RenderWorker.run`; everything GL happens inside
it, on the render thread. Encoding (PNG, JPEG) happens afterwards, off that thread.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..base.errors import StylizeError
from ..texture.jobs import TextureJob


class PhotoUnavailable(StylizeError):
    """The photo feature (``stylize.photo.pipeline.stylize_photo``) is not installed (HTTP 503)."""


@dataclass
class Rendered:
    pixels: np.ndarray  # (H, W, 3) float32, linear RGB (or normals stored as data, see view)
    render_ms: float
    channels: tuple[np.ndarray, list[str]] | None = None  # every texture channel, for EXR


Checkpoint = Callable[[int, int], None]
"""A progress callback that raises to stop a job (:meth:`RenderWorker.checkpoint`)."""


def texture_job(job: TextureJob, channels: bool = False, checkpoint: Checkpoint | None = None
                ) -> Callable:
    """Render ``job``; with ``channels``, also keep the EXR channels of ``stylize texture``
    (R, G, B, height, dhdu, dhdv). ``checkpoint`` is called between tiles."""
    def run(renderer) -> Rendered:
        started = time.perf_counter()
        result = job.render(renderer, progress=checkpoint)
        return Rendered(job.view_pixels(result), (time.perf_counter() - started) * 1000.0,
                        result.channels() if channels else None)

    return run


def photo_stylizer() -> Callable:
    """``stylize.photo.stylize_photo``, or :class:`PhotoUnavailable` saying what is missing."""
    try:
        from ..photo import stylize_photo  # optional: the server runs without the photo feature
    except ImportError as exc:
        raise PhotoUnavailable(f"photo stylization is not available in this installation "
                               f"({exc})") from None
    return stylize_photo


def photo_mapping(value) -> dict[str, str] | None:
    """The ``mapping`` of a photo request: ``"rotation=B,density=G"`` text (as ``--map``) or
    an object ``{"rotation": "B"}``; None when absent."""
    if value is None or value == "" or value == {}:
        return None
    try:
        from ..photo.jobs import control_mapping  # optional, as photo_stylizer
    except ImportError as exc:
        raise PhotoUnavailable(f"control images need the photo feature ({exc})") from None
    return control_mapping(value).mapping


def takes_progress(stylize: Callable) -> bool:
    """Whether a stylizer accepts ``progress=`` (the real one does; stand-ins may not)."""
    try:
        parameters = inspect.signature(stylize).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == "progress" or p.kind is p.VAR_KEYWORD for p in parameters)


def photo_job(stylize: Callable, rgb: np.ndarray, preset, control=None, mapping=None,
              checkpoint: Checkpoint | None = None) -> Callable:
    """Stylize ``rgb``; ``checkpoint`` is called between the tiles of every layer."""
    extra = {"progress": checkpoint} if checkpoint is not None and takes_progress(stylize) else {}

    def run(renderer) -> Rendered:
        started = time.perf_counter()
        out = stylize(renderer, rgb, preset, control=control, mapping=mapping, **extra)
        out = np.asarray(out, dtype=np.float32)
        if out.shape != rgb.shape:
            raise RuntimeError(f"the photo stylizer returned shape {out.shape} for an input "
                               f"of shape {rgb.shape}")
        return Rendered(out, (time.perf_counter() - started) * 1000.0)

    return run
