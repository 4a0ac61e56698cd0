"""Uploaded clips of the Video tab (:mod:`.video`): the checks a file passes before it is
kept (a known container, a stream PyAV opens, frames within the server's limits, every one
decodable), what a kept clip holds, and the decoding of its frames for previews and renders.
"""

from __future__ import annotations

import contextlib
import hashlib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..base.errors import StylizeError
from .imaging import UploadTooLarge, display_name
from .jobs import PhotoUnavailable

VIDEO_FORMATS = "MP4, MOV, WebM or Matroska"


class VideoUnavailable(PhotoUnavailable):
    """PyAV or the video modules are missing (HTTP 503, as the photo feature they need)."""


def video_modules():
    """(io, pipeline) of :mod:`stylize.video`, or :class:`VideoUnavailable`."""
    try:  # PyAV and OpenCV's flow are part of the photo extra: the server runs without them
        import av  # noqa: F401

        from ..video import io, pipeline
    except ImportError as exc:
        raise VideoUnavailable(f"video is not available in this installation ({exc})") from None
    return io, pipeline


def video_suffix(data: bytes) -> str | None:
    """The suffix of the container ``data`` starts like: ISO base media (MP4, MOV: a box
    whose type is at bytes 4..8) or EBML (Matroska, WebM); None for anything else."""
    if data[4:8] in (b"ftyp", b"moov", b"mdat", b"wide", b"free", b"skip"):
        return ".mp4"
    if data[:4] == b"\x1a\x45\xdf\xa3":
        return ".mkv"
    return None


@dataclass(frozen=True)
class Clip:
    """An uploaded clip, checked: where it is kept and what it holds."""

    id: str  # the content digest
    name: str  # as sent, for messages and file names (never a path)
    path: Path
    size: tuple[int, int]
    fps: Fraction
    frames: int  # decoded, not declared
    audio: bool
    nbytes: int

    def summary(self) -> dict:
        return {"video": self.id, "name": self.name, "width": self.size[0],
                "height": self.size[1], "fps": float(self.fps), "frames": self.frames,
                "duration": round(self.frames / float(self.fps), 3), "audio": self.audio,
                "bytes": self.nbytes}


def remove_quietly(path: Path) -> None:
    """Delete ``path`` if it is there; a file already gone (or one that cannot go) is no
    error in a clean-up."""
    with contextlib.suppress(OSError):
        path.unlink()


def check_clip(data: bytes, filename: str | None, folder: Path, max_frame_pixels: int,
               max_frames: int) -> Clip:
    """Keep ``data`` as a file in ``folder`` once it proves to be a clip within the limits
    (any thread; FFmpeg does the work): a known container, a video stream PyAV opens, frames
    within ``max_frame_pixels``, at most ``max_frames`` of them, every one decodable. Errors
    name the upload (400; 413 for the limits); nothing is left on failure."""
    import av

    io, _ = video_modules()
    name = display_name(filename)
    if not data:
        raise StylizeError(f"{name}: the file is empty")
    suffix = video_suffix(data)
    if suffix is None:
        raise StylizeError(f"{name}: not a video this server reads ({VIDEO_FORMATS})")
    digest = hashlib.sha256(data).hexdigest()
    path = folder / f"{digest}{suffix}"
    partial = folder / f"{digest}.part{suffix}"
    partial.write_bytes(data)
    try:
        try:
            info = io.FrameSource(str(partial)).info
        except StylizeError as exc:
            raise StylizeError(str(exc).replace(str(partial), name)) from None
        width, height = info.size
        if width * height > max_frame_pixels:
            raise UploadTooLarge(f"{name}: frames of {width}x{height} are over this server's "
                                 f"limit of {max_frame_pixels} pixels a frame")
        seconds = f" ({max_frames / float(info.fps):.0f} s at its rate)"
        if info.count is not None and info.count > max_frames:
            raise UploadTooLarge(f"{name}: {info.count} frames are over this server's limit "
                                 f"of {max_frames} frames{seconds}")
        count = 0
        try:
            with av.open(str(partial)) as container:
                for _ in container.decode(video=0):
                    count += 1
                    if count > max_frames:
                        raise UploadTooLarge(f"{name}: more than {max_frames} frames, this "
                                             f"server's limit{seconds}")
        except av.error.FFmpegError as exc:
            raise StylizeError(f"{name}: cannot decode frame {count} "
                               f"({io.av_message(exc)})") from None
        if count == 0:
            raise StylizeError(f"{name}: the video has no frames")
        if info.count is not None and count < info.count:
            raise StylizeError(f"{name}: the file is truncated or damaged: {count} of "
                               f"{info.count} frames decoded")
        partial.replace(path)
    except BaseException:
        remove_quietly(partial)
        raise
    return Clip(digest, name, path, (width, height), Fraction(info.fps), count, info.audio,
                len(data))


def fitted_size(size: tuple[int, int], side: int) -> tuple[int, int]:
    """``size`` scaled so that its long side is ``side`` (never up), both sides even: the
    4:2:0 chroma of an MP4 needs even sides (as :func:`stylize.video.jobs.even_size`)."""
    from ..video.jobs import even_size

    width, height = size
    k = min(1.0, side / max(width, height))
    return even_size((max(2, round(width * k)), max(2, round(height * k))))


def decode_frames(io, clip: Clip, first: int, count: int,
                  size: tuple[int, int]) -> list[np.ndarray]:
    """``count`` frames from index ``first``, linear RGB at ``size`` (any thread)."""
    import cv2

    source = io.FrameSource(str(clip.path), start=first / float(clip.fps), limit=count)
    frames = []
    for _, pixels in source.frames():
        rgb = pixels()
        if (rgb.shape[1], rgb.shape[0]) != size:
            rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
        frames.append(rgb)
    if not frames:
        raise StylizeError(f"{clip.name}: no frames from frame {first} on")
    return frames


__all__ = ["VIDEO_FORMATS", "Clip", "VideoUnavailable", "check_clip", "decode_frames",
           "fitted_size", "remove_quietly", "video_modules", "video_suffix"]
