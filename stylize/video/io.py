"""Reading and writing clips: video files through PyAV (FFmpeg), frame sequences (a folder or
a printf pattern such as ``shots/a.%04d.exr``) through OpenImageIO (:mod:`stylize.io.images`).

Frames travel as (H, W, 3) float32 linear RGB, row 0 at the top. Video files hold 8-bit
sRGB-encoded frames; an EXR sequence holds linear floats, a PNG sequence sRGB-encoded 8 or 16
bit integers, as ``stylize photo`` writes them.

Nothing partial is left behind: a video is written to a hidden temporary file beside the
output and renamed into place once whole; each frame of a sequence is written atomically
(:func:`stylize.io.images.write_image`), so an interrupted run leaves whole frames only, and a
rerun with ``resume`` skips those already there.

Example:

>>> import numpy as np
>>> from fractions import Fraction
>>> from stylize.video.io import FrameSource, VideoWriter, read_video_params
>>> with VideoWriter("clip.mp4", (16, 8), Fraction(24), params={"preset": "hive"}) as out:
...     for grey in (0.0, 0.5, 1.0):
...         out.write(np.full((8, 16, 3), grey, np.float32))
>>> clip = FrameSource("clip.mp4")
>>> clip.info.count, [frame.name for frame, _ in clip.frames()], read_video_params("clip.mp4")
(3, ['clip.00000', 'clip.00001', 'clip.00002'], {'preset': 'hive'})
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..base.errors import StylizeError
from ..io.files import reserve_temporary
from ..io.images import read_header, read_image, srgb_decode, srgb_encode, write_image

VIDEO_EXTENSIONS = (".mp4", ".mov", ".mkv", ".webm", ".m4v", ".avi")
"""Files read and written as videos; anything else is a frame or a folder of frames."""
FRAME_EXTENSIONS = (".exr", ".png", ".tif", ".tiff", ".jpg", ".jpeg")
"""Formats a frame sequence may be written in."""
DEFAULT_FPS = Fraction(24)
"""The rate of a frame sequence that gives none (``--fps`` sets it)."""
VIDEO_CODECS = {
    ".mp4": ("libx264", "h264", "mpeg4"), ".mov": ("libx264", "h264", "mpeg4"),
    ".m4v": ("libx264", "h264", "mpeg4"), ".mkv": ("libx264", "h264", "mpeg4", "libvpx-vp9"),
    ".avi": ("mpeg4",), ".webm": ("libvpx-vp9", "libvpx"),
}
"""Encoders by output extension, in order of preference: H.264 where the FFmpeg that PyAV
brings has one, else MPEG-4 Part 2; WebM takes VP9 (or VP8)."""
METADATA_KEY = "comment"
"""The container tag that carries the parameters (MP4, MOV and Matroska all keep it)."""
_PATTERN = re.compile(r"%(0?)(\d*)d")


def is_video_name(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in VIDEO_EXTENSIONS


def is_pattern(text: str) -> bool:
    """Whether ``text`` is a printf frame pattern (one ``%d`` or ``%04d``)."""
    return len(_PATTERN.findall(str(text))) == 1


def pattern_regex(pattern: str) -> re.Pattern:
    """A regular expression matching the file names of ``pattern``; group 1 the number."""
    name = Path(pattern).name
    match = _PATTERN.search(name)
    digits = match.group(2)
    number = rf"(\d{{{digits},}})" if match.group(1) and digits else r"(\d+)"
    return re.compile(re.escape(name[: match.start()]) + number
                      + re.escape(name[match.end():]) + "$")


def av_message(exc: Exception) -> str:
    """PyAV's error as one short line: FFmpeg's own words, without the file name it repeats."""
    text = getattr(exc, "strerror", None) or str(exc)
    return str(text).splitlines()[0] if str(text).strip() else type(exc).__name__


@dataclass
class Frame:
    index: int  # position in the clip, from 0
    number: int  # the frame's own number: its pattern number, or its index in a video
    name: str  # the stem an output frame is named after
    time: float  # seconds from the clip's start
    path: Path | None = None  # the file of a sequence frame


@dataclass
class ClipInfo:
    size: tuple[int, int]
    fps: Fraction
    frames: list[Frame] = field(default_factory=list)  # sequences: every frame, known upfront
    count: int | None = None  # how many frames a video says it has (None: unknown)
    audio: bool = False


class FrameSource:
    """The frames of a video file, a folder of frames or a printf pattern, decoded in order;
    ``start`` (seconds) and ``limit`` (frames) select a part. Sequence frames are checked
    from their headers before any is decoded (readable, one size), so a broken frame fails
    the run before any work; a frame that fails to decode later names its file."""

    def __init__(self, spec: str, fps: float | None = None, start: float = 0.0,
                 limit: int | None = None):
        self.spec = spec
        self.start = max(0.0, float(start or 0.0))
        self.limit = limit
        self.video = is_video_name(spec) and not is_pattern(spec)
        self._fps_override = Fraction(fps).limit_denominator(1001) if fps else None
        self.info = self._probe_video() if self.video else self._probe_sequence()

    # -- probing -----------------------------------------------------------------------------
    def _probe_video(self) -> ClipInfo:
        import av

        path = self.spec
        if not os.path.isfile(path):
            raise StylizeError(f"{path}: no such file")
        if os.path.getsize(path) == 0:
            raise StylizeError(f"{path}: the file is empty")
        try:
            with av.open(path) as container:
                if not container.streams.video:
                    raise StylizeError(f"{path}: the file holds no video stream")
                stream = container.streams.video[0]
                rate = stream.average_rate or stream.guessed_rate or DEFAULT_FPS
                width, height = stream.codec_context.width, stream.codec_context.height
                declared = stream.frames or None
                if declared is None and container.duration:
                    # Matroska and WebM give no frame count; their duration (microseconds)
                    # times the rate stands in for it, to a frame.
                    declared = max(1, round(container.duration / 1e6 * float(rate)) - 1)
                audio = bool(container.streams.audio)
        except av.error.FFmpegError as exc:
            raise StylizeError(f"{path}: not a readable video ({av_message(exc)})") from None
        if width <= 0 or height <= 0:
            raise StylizeError(f"{path}: the video has no pixels")
        fps = self._fps_override or Fraction(rate)
        count = declared
        if count is not None:
            first = int(np.ceil(self.start * float(fps) - 1e-9))
            count = max(0, count - first)
            if self.limit is not None:
                count = min(count, self.limit)
        return ClipInfo((width, height), fps, count=count, audio=audio)

    def _sequence_files(self) -> list[tuple[int, Path]]:
        spec = self.spec
        path = Path(spec)
        if is_pattern(spec):
            folder = path.parent if str(path.parent) else Path(".")
            if not folder.is_dir():
                raise StylizeError(f"{spec}: the folder {folder} does not exist")
            regex = pattern_regex(spec)
            found = []
            for entry in folder.iterdir():
                match = regex.match(entry.name)
                if match and entry.is_file():
                    found.append((int(match.group(1)), entry))
            if not found:
                raise StylizeError(f"{spec}: no frames match the pattern")
            return sorted(found)
        if path.is_dir():
            from ..photo.jobs import is_picture_name

            files = sorted(p for p in path.iterdir()
                           if p.is_file() and not p.name.startswith(".") and is_picture_name(p))
            if not files:
                raise StylizeError(f"{spec}: the folder holds no image files")
            return list(enumerate(files))
        if not path.exists():
            raise StylizeError(f"{spec}: no such file or folder")
        raise StylizeError(f"{spec}: not a video ({', '.join(VIDEO_EXTENSIONS)}), a folder of "
                           f"frames or a frame pattern (name.%04d.exr)")

    def _probe_sequence(self) -> ClipInfo:
        fps = self._fps_override or DEFAULT_FPS
        files = self._sequence_files()
        frames = []
        size = None
        for position, (number, path) in enumerate(files):
            time = position / float(fps)
            if time < self.start - 1e-9:
                continue
            if self.limit is not None and len(frames) >= self.limit:
                break
            spec = read_header(path)
            if size is None:
                size = (spec.width, spec.height)
            elif (spec.width, spec.height) != size:
                raise StylizeError(f"{path}: the frame is {spec.width}x{spec.height}, the "
                                   f"frames before it {size[0]}x{size[1]}")
            frames.append(Frame(len(frames), number, path.stem, time, path))
        if not frames:
            raise StylizeError(f"{self.spec}: no frames from {self.start:g} s on")
        return ClipInfo(size, fps, frames, count=len(frames))

    # -- decoding ----------------------------------------------------------------------------
    def frames(self) -> Iterator[tuple[Frame, Callable[[], np.ndarray]]]:
        """(frame, pixels) in order; ``pixels()`` gives its (H, W, 3) float32 linear RGB
        (a sequence frame is decoded only then, so a resumed run skips the decoding)."""
        if not self.video:
            for frame in self.info.frames:
                yield frame, lambda frame=frame: read_image(frame.path).rgb()
            return
        for frame, rgb in self._decode_video():
            yield frame, lambda rgb=rgb: rgb

    def _decode_video(self) -> Iterator[tuple[Frame, np.ndarray]]:
        import av

        path = self.spec
        stem = Path(path).stem
        produced = 0
        position = 0
        fps = float(self.info.fps)
        try:
            with av.open(path) as container:
                stream = container.streams.video[0]
                stream.thread_type = "AUTO"
                for decoded in container.decode(stream):
                    time = position / fps
                    position += 1
                    if time < self.start - 1e-9:
                        continue
                    if self.limit is not None and produced >= self.limit:
                        break
                    encoded = decoded.to_ndarray(format="rgb24")
                    rgb = srgb_decode(encoded.astype(np.float32) / 255.0)
                    yield Frame(produced, position - 1, f"{stem}.{position - 1:05d}", time), rgb
                    produced += 1
        except av.error.FFmpegError as exc:
            raise StylizeError(f"{path}: cannot decode frame {position} "
                               f"({av_message(exc)})") from None
        expected = self.info.count
        if expected is not None and produced < expected:
            raise StylizeError(f"{path}: the file is truncated or damaged: {produced} of "
                               f"{expected} frames decoded")
        if produced == 0:
            raise StylizeError(f"{path}: no frames from {self.start:g} s on")


def read_video_params(path: str | os.PathLike) -> dict:
    """The parameters stylize stored in a video it wrote."""
    import av

    with av.open(os.fspath(path)) as container:
        # Matroska writes its tag names in capitals.
        tags = {key.lower(): value for key, value in container.metadata.items()}
    text = tags.get(METADATA_KEY)
    if not text:
        raise StylizeError(f"{path}: no stylize parameters in the metadata")
    return json.loads(text)


class VideoWriter:
    """Encodes frames into ``path`` through a temporary file renamed by :meth:`close`;
    :meth:`abort` (or an exception in a ``with`` block) removes it. ``audio_from`` copies
    the first audio stream of that file, from ``start`` seconds on, for ``duration``."""

    def __init__(self, path: str | os.PathLike, size: tuple[int, int], fps: Fraction,
                 params: dict | None = None, audio_from: str | None = None,
                 start: float = 0.0):
        import av

        self.path = Path(path)
        self.size = size
        self.fps = Fraction(fps)
        self._audio_from = audio_from
        self._start = start
        self._count = 0
        folder = self.path.parent if str(self.path.parent) else Path(".")
        self._temp = reserve_temporary(folder, self.path.stem, self.path.suffix)
        try:
            self._container = av.open(os.fspath(self._temp), "w",
                                      format=_container_format(self.path))
            self.codec = _encoder(self.path.suffix.lower())
            self._stream = self._container.add_stream(self.codec, rate=self.fps)
            self._stream.width, self._stream.height = size
            self._stream.pix_fmt = "yuv420p"
            if self.codec == "libx264":
                self._stream.options = {"crf": "18", "preset": "medium"}
            elif self.codec.startswith("libvpx"):
                self._stream.options = {"crf": "24", "b": "0"}
            else:
                self._stream.bit_rate = 8 * size[0] * size[1] * int(np.ceil(float(self.fps)))
            if params is not None:
                self._container.metadata[METADATA_KEY] = json.dumps(params, sort_keys=True)
            self._audio = None
            self.audio_dropped: str | None = None
            if audio_from:
                self._audio = self._add_audio(audio_from)
        except Exception:
            self._remove()
            raise

    def _add_audio(self, source: str):
        import av

        self._audio_container = av.open(source)
        streams = self._audio_container.streams.audio
        if not streams:
            self._audio_container.close()
            return None
        try:
            return self._container.add_stream_from_template(streams[0])
        except (av.error.FFmpegError, ValueError):
            # A codec the output container cannot hold (AAC in WebM): copied packets cannot
            # go in, and re-encoding is not this writer's job. The caller says so.
            self.audio_dropped = streams[0].codec_context.name
            self._audio_container.close()
            return None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def write(self, rgb: np.ndarray) -> None:
        """One (H, W, 3) linear RGB frame of the writer's size."""
        import av

        encoded = np.round(srgb_encode(rgb) * 255.0).astype(np.uint8)
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(encoded), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self._count += 1

    def _copy_audio(self) -> None:
        """The input's audio packets over the frames written (they are not re-encoded)."""
        source = self._audio_container.streams.audio[0]
        base = source.time_base
        first = self._start
        last = self._start + self._count / float(self.fps)
        offset = None
        for packet in self._audio_container.demux(source):
            if packet.dts is None or packet.pts is None:
                continue
            seconds = float(packet.pts * base)
            if seconds < first - 1e-6 or seconds >= last:
                continue
            if offset is None:
                offset = packet.pts
            packet.pts -= offset
            packet.dts -= offset
            packet.stream = self._audio
            self._container.mux(packet)

    def close(self) -> Path:
        import av

        try:
            for packet in self._stream.encode():
                self._container.mux(packet)
            if self._audio is not None:
                self._copy_audio()
            self._container.close()
            if self._audio is not None:
                self._audio_container.close()
            os.replace(self._temp, self.path)
        except (av.error.FFmpegError, OSError) as exc:
            self._remove()
            raise StylizeError(f"{self.path}: cannot write ({av_message(exc)})") from None
        return self.path

    def _remove(self) -> None:
        try:
            self._temp.unlink()
        except OSError:
            pass

    def abort(self) -> None:
        try:
            self._container.close()
        except Exception:  # noqa: BLE001 - closing a half-written file may fail any way
            pass
        self._remove()


def _container_format(path: Path) -> str | None:
    return {".mkv": "matroska", ".webm": "webm", ".m4v": "mp4", ".mov": "mov",
            ".mp4": "mp4", ".avi": "avi"}.get(path.suffix.lower())


def _encoder(extension: str) -> str:
    """The first encoder of :data:`VIDEO_CODECS` this FFmpeg has."""
    import av

    for name in VIDEO_CODECS[extension]:
        try:
            av.codec.Codec(name, "w")
            return name
        except Exception:  # noqa: BLE001 - PyAV raises several types for a missing encoder
            continue
    raise StylizeError(f"no video encoder for {extension} in this FFmpeg "
                       f"(tried {', '.join(VIDEO_CODECS[extension])})")


def write_frame(path: Path, rgb: np.ndarray, params: dict, bits: int) -> Path:
    """One output frame, atomically (EXR linear float32, integer formats sRGB-encoded)."""
    return write_image(path, rgb, ["R", "G", "B"], params, bits=bits)
