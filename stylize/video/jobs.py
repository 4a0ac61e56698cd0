"""Video jobs (``stylize video``): where a clip's result goes, how its frames are named, and
the metadata every output carries. Plain Python; the decoding, the encoding and the
stylization are in :mod:`stylize.video`.

Example:

>>> from fractions import Fraction
>>> from stylize import load_preset
>>> from stylize.video.jobs import even_size, plan_video_output, video_params
>>> even_size((321, 240)), plan_video_output("clip.mp4", ".mov", None, None).kind
((320, 240), 'video')
>>> video_params(load_preset("hive"), (320, 240), Fraction(24), "auto", "in.mov")["photo"]
{...'source': {'input': 'in.mov', 'video': {'flow': 'auto', 'fps': '24', 'start': 0.0}}...}
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from ..base.errors import FieldError, StylizeError
from ..engine.model import Preset
from ..io.files import make_folder
from ..photo.jobs import photo_params
from .io import FRAME_EXTENSIONS, VIDEO_EXTENSIONS, is_pattern, is_video_name

FLOW_MODES = ("auto", "none")
"""``auto``: strokes follow the optical flow (:mod:`stylize.video.coherent`); ``none``: every
frame stylized as a photo, the strokes fixed to the screen."""


@dataclass(frozen=True)
class VideoOutput:
    """Where a clip's frames go: a video file, a printf pattern, or a folder (``kind``)."""

    kind: str  # "video", "pattern" or "folder"
    path: Path
    extension: str  # of the frames in a folder or pattern, or of the video
    bits: int = 8

    def frame_path(self, name: str, number: int) -> Path:
        """The file of one frame (a sequence output): the pattern filled with the frame's
        number, or the input frame's stem in the folder."""
        if self.kind == "pattern":
            return Path(os.fspath(self.path) % number)
        return self.path / f"{name}{self.extension}"


def plan_video_output(output: str, source_extension: str | None, requested_format: str | None,
                      bits: int | None) -> VideoOutput:
    """The output of ``stylize video`` by its form, checked before any work: the folder of a
    file or pattern must exist and be writable; a folder is made if missing."""
    path = Path(output)
    if requested_format:
        ext = "." + requested_format.lower().lstrip(".")
        if ext not in FRAME_EXTENSIONS:
            raise FieldError("format", f"{requested_format} is not a frame format (use "
                                       f"{', '.join(e[1:] for e in FRAME_EXTENSIONS)})",
                             "request")
    if is_pattern(output) or is_video_name(output):
        kind = "pattern" if is_pattern(output) else "video"
        ext = path.suffix.lower()
        if kind == "pattern" and ext not in FRAME_EXTENSIONS:
            raise StylizeError(f"{output}: unsupported frame format {ext or '(none)'} (use "
                               f"{', '.join(FRAME_EXTENSIONS)})")
        if requested_format and kind == "video":
            raise FieldError("format", "applies to frame folders; the video's format is its "
                                       "extension", "request")
        if kind == "video" and bits not in (None, 8):
            raise FieldError("bits", "videos are written with 8 bits", "request")
        folder = path.parent if str(path.parent) else Path(".")
        if kind == "pattern":
            make_folder(folder)
        elif not folder.is_dir():
            raise StylizeError(f"{output}: the folder {folder} does not exist")
        if not os.access(folder, os.W_OK):
            raise StylizeError(f"{output}: the folder {folder} is not writable")
        if path.is_dir():
            raise StylizeError(f"{output}: is a folder")
        return VideoOutput(kind, path, ext, bits or 8)
    if path.suffix.lower() in FRAME_EXTENSIONS and not path.is_dir():
        raise StylizeError(f"{output}: a single image cannot hold a clip; name a video "
                           f"({', '.join(VIDEO_EXTENSIONS)}), a folder or a pattern "
                           f"(name.%04d{path.suffix})")
    if path.exists() and not path.is_dir():
        raise StylizeError(f"{output}: is a file, not a folder or a video "
                           f"({', '.join(VIDEO_EXTENSIONS)})")
    ext = ".png"
    if requested_format:
        ext = "." + requested_format.lower().lstrip(".")
    elif source_extension and source_extension.lower() in FRAME_EXTENSIONS:
        ext = source_extension.lower()
    make_folder(path)
    return VideoOutput("folder", path, ext, bits or 8)


def even_size(size: tuple[int, int]) -> tuple[int, int]:
    """The size a video is encoded at: 4:2:0 chroma needs even sides, so an odd one loses
    its last pixel."""
    return max(2, size[0] - size[0] % 2), max(2, size[1] - size[1] % 2)


def video_params(preset: Preset, size: tuple[int, int], fps: Fraction, flow: str,
                 source: str, start: float = 0.0, frame: int | None = None) -> dict:
    """The metadata of a stylized clip or frame: a photo's
    (:func:`stylize.photo.jobs.photo_params`), its ``photo.source`` record also holding
    ``video``: the flow mode, the rate, the start and the frame's number. Inside
    ``photo.source``, which presets accept and ignore, so that ``stylize info`` of an
    output is a preset that ``stylize video`` and ``stylize photo`` take back."""
    params = photo_params(preset, size, source)
    record = {"flow": flow, "fps": str(Fraction(fps)), "start": start}
    if frame is not None:
        record["frame"] = frame
    params["photo"]["source"]["video"] = record
    return params

