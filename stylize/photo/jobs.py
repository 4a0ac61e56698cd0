"""Photo jobs: photographs stylized with a photo preset (``stylize photo``, the app's Photo
tab): the preset, where each input's result goes, the output size, control-image mappings
and the metadata an output stores; and :func:`stylize_photo_file`, one photo file read,
stylized and written, as the command line and each cluster worker run it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import OpenImageIO as oiio

from ..base.errors import FieldError, StylizeError
from ..base.fields import requested
from ..engine.model import Preset, parse_size
from ..engine.presets import Override, photo_preset_names, resolve_preset
from ..io.files import make_folder
from ..io.images import WRITE_FORMATS
from ..texture.jobs import DEFAULT_TEXTURE_PRESET
from .maps import check_mapping, parse_mapping
from .style import photo_style, photo_uv

if TYPE_CHECKING:
    from ..engine.renderer import Renderer

DEFAULT_PHOTO_PRESET = "painterly"
FIG7_MAPPING = "rotation=B,density=G,randomness=A"
"""The paper's Fig. 7: green drives the spreading, blue the rotation, alpha its randomness."""

# Readers OpenImageIO has that are not picture files.
_NOT_PICTURES = {"null", "term", "zfile"}


def default_photo_preset() -> str:
    """:data:`DEFAULT_PHOTO_PRESET` when it ships, else the first photo preset, else the
    default texture preset."""
    names = photo_preset_names()
    if DEFAULT_PHOTO_PRESET in names:
        return DEFAULT_PHOTO_PRESET
    return names[0] if names else DEFAULT_TEXTURE_PRESET


def photo_preset(source, overrides: list[Override] = (), *, seed: int | None = None,
                 files: bool = True) -> Preset:
    """A validated preset for photographs; a bad ``photo`` section fails here, before any
    file is read."""
    preset = resolve_preset(source if source is not None else default_photo_preset(),
                            overrides, seed=seed, files=files)
    photo_style(preset)
    return preset


# -- control images --------------------------------------------------------------------------
@dataclass(frozen=True)
class ControlMapping:
    """What the channels of the user's control image drive, and its text form."""

    mapping: dict[str, str]

    @property
    def text(self) -> str:
        return ",".join(f"{name}={channel}" for name, channel in self.mapping.items())


def control_mapping(value, channels: int | None = None) -> ControlMapping:
    """A mapping from ``"rotation=B,density=G"`` text or ``{"rotation": "B"}``; None or empty
    is the paper's Fig. 7, without its optional alpha channel when the control image
    (``channels``) has none."""
    if value is None or value == "" or value == {}:
        mapping = parse_mapping(FIG7_MAPPING)
        if channels is not None and channels not in (2, 4):
            mapping.pop("randomness")
        return ControlMapping(mapping)
    if isinstance(value, str):
        return ControlMapping(requested("mapping", parse_mapping, value))
    if isinstance(value, dict) and all(isinstance(v, str) for v in value.values()):
        mapping = {str(k): v.strip().upper() for k, v in value.items()}
        requested("mapping", check_mapping, mapping)
        return ControlMapping(mapping)
    raise FieldError("mapping", 'expected "PARAM=CHANNEL,..." text or an object of channels',
                     "request")


# -- outputs ---------------------------------------------------------------------------------
def output_size(photo_size: tuple[int, int], value, where: str) -> tuple[int, int]:
    """``None``: the photo's size; ``N``: longer side N; ``WxH``: that, same aspect ratio
    (``where`` names the photo in the error)."""
    width, height = photo_size
    if not value:
        return width, height
    if "x" not in str(value).lower():
        factor = requested("size", parse_size, value)[0] / max(width, height)
        return max(1, round(width * factor)), max(1, round(height * factor))
    size = requested("size", parse_size, value)
    # Rounding moves either side by under a pixel: accept WxH when one side implies the other
    # to within a pixel.
    if (abs(size[0] * height / width - size[1]) > 1.0
            and abs(size[1] * width / height - size[0]) > 1.0):
        raise FieldError("size", f"{value}: {where} is {width}x{height}; keep its aspect "
                                 f"ratio or give only the longer side ({max(size)})",
                         "request")
    return size


def photo_params(preset: Preset, size: tuple[int, int], source: str | None = None,
                 control: str | None = None, mapping: ControlMapping | None = None) -> dict:
    """The metadata of a stylized photo: the preset, the render settings, and the names of
    the input and control image (``photo.source``)."""
    params = preset.to_dict()
    params.update(size=list(size), uv=list(photo_uv(*size)), filter=preset.filter or "analytic")
    if source is not None:
        record = {"input": source}
        if control:
            record.update(control=control, map=mapping.text if mapping else None)
        params.setdefault("photo", {})["source"] = record
    return params


@dataclass(frozen=True)
class PhotoFile:
    """One input photograph and where its result goes."""

    source: Path
    target: Path


def is_picture_name(path: Path) -> bool:
    """Whether OpenImageIO reads files named like ``path`` as pictures."""
    extensions = set()
    for entry in oiio.get_string_attribute("extension_list").split(";"):
        reader, _, names = entry.partition(":")
        if reader not in _NOT_PICTURES:
            extensions.update(names.split(","))
    return path.suffix.lower().lstrip(".") in extensions


def _sources(inputs: list[str]) -> tuple[list[Path], bool]:
    """Input files (folders expanded to their picture files) and whether this is a batch."""
    files: list[Path] = []
    batch = len(inputs) > 1
    for name in inputs:
        path = Path(name)
        if path.is_dir():
            batch = True
            found = sorted(p for p in path.iterdir()
                           if p.is_file() and not p.name.startswith(".") and is_picture_name(p))
            if not found:
                raise StylizeError(f"{name}: the folder holds no image files")
            files.extend(found)
        else:
            files.append(path)
    return files, batch


def _extension(source: Path, requested_format: str | None) -> str:
    if requested_format:
        ext = "." + requested_format.lower().lstrip(".")
        if ext not in WRITE_FORMATS:
            raise FieldError("format", f"{requested_format} is not writable (use "
                                       f"{', '.join(sorted(WRITE_FORMATS))})", "request")
        return ext
    ext = source.suffix.lower()
    return ext if ext in WRITE_FORMATS else ".png"


def plan_photo_files(inputs: list[str], output: str, extension: str | None,
                     check_output) -> tuple[list[PhotoFile], bool]:
    """Where each input's result goes, and whether this is a batch (several inputs or a
    folder: OUTPUT is then a folder, made if missing, each result named after its input).
    Fails before any work when OUTPUT cannot take them; ``check_output(path)`` checks a
    single output file."""
    sources, batch = _sources(inputs)
    if not batch:
        if extension:
            raise FieldError("format", "applies to folders; name the OUTPUT file instead",
                             "request")
        return [PhotoFile(sources[0], check_output(output))], False
    folder = Path(output)
    if folder.exists() and not folder.is_dir():
        raise StylizeError(f"{output}: several inputs need a folder as OUTPUT, and this is "
                           f"a file")
    make_folder(folder)
    files: list[PhotoFile] = []
    taken: set[str] = set()
    for source in sources:
        ext = _extension(source, extension)
        name = f"{source.stem}{ext}"
        if name in taken:  # a.png and a.jpg in one batch: keep both
            name = f"{source.stem}_{source.suffix.lstrip('.').lower()}{ext}"
        taken.add(name)
        files.append(PhotoFile(source, folder / name))
    return files, True


# -- one photo file, read, stylized and written ----------------------------------------------
@dataclass
class Control:
    """The user's control image (values as stored), what its channels drive, and its file."""

    pixels: object
    mapping: ControlMapping
    path: Path


def read_image_quietly(path, raw: bool = False):
    """:func:`~stylize.io.images.read_image`, the native decoders' own complaints about a
    damaged file dropped (see :func:`~stylize.io.stderr.native_stderr_dropped`): for a
    process that owns its stderr, the command line or a cluster worker."""
    from ..io.images import read_image
    from ..io.stderr import native_stderr_dropped

    with native_stderr_dropped():
        return read_image(path, raw=raw)


def read_control(path, mapping: str | None) -> Control:
    """The control image at ``path`` and what ``mapping`` (``PARAM=CHANNEL,...``; None:
    :data:`FIG7_MAPPING`) makes its channels drive."""
    pixels = read_image_quietly(path, raw=True).pixels
    return Control(pixels, control_mapping(mapping, pixels.shape[2]), Path(path))


def _bits(source: Path, requested_bits: int | None) -> int:
    if requested_bits:
        return requested_bits
    from ..io.images import read_header

    return 16 if read_header(source).format.basetype == oiio.UINT16 else 8


# -- memory ----------------------------------------------------------------------------------
MEMORY_FIXED = 400 * 2**20
"""Bytes a photo job needs whatever its size: Python, numpy, OpenCV, OpenImageIO, the GL
driver (about 190 MiB for a 16-pixel photo), the working image's analysis (1024 pixels long
at most) and a band of each stage (about 1 Mpx)."""

MEMORY_PER_OUTPUT_PIXEL = 100
MEMORY_PER_INPUT_PIXEL = 12
"""Peak bytes per pixel of the output and of the input (its float32 RGB): the full-size
arrays the pipeline holds at once (the input, the toned photo, the target tone, the canvas
and the temporaries of the stages that work on the whole image). Fitted above the peaks that
``benchmarks/photo_memory.py`` measured (docs/photos.md, "Memory and time": 668 MiB at 3 Mpx
and 1536 MiB at 12 Mpx for painterly, the hungriest preset), so the estimate errs high."""


def photo_memory(photo_size: tuple[int, int], size: tuple[int, int]) -> int:
    """Estimated peak bytes of one photo job from ``photo_size`` to ``size`` (both (W, H))."""
    return (MEMORY_FIXED + MEMORY_PER_OUTPUT_PIXEL * size[0] * size[1]
            + MEMORY_PER_INPUT_PIXEL * photo_size[0] * photo_size[1])


def _mib(count: int) -> str:
    return f"{count / 2**30:.1f} GiB" if count >= 2**30 else f"{count / 2**20:.0f} MiB"


def check_memory(source, photo_size: tuple[int, int], size: tuple[int, int],
                 memory: int | None) -> None:
    """A StylizeError naming ``source`` and the option to raise when the job's estimated
    peak (:func:`photo_memory`) is over the ``memory`` budget (bytes; None: no budget)."""
    if memory is None:
        return
    need = photo_memory(photo_size, size)
    if need > memory:
        raise StylizeError(
            f"{source}: stylizing {photo_size[0]}x{photo_size[1]} into {size[0]}x{size[1]} "
            f"needs about {_mib(need)}, over the memory budget of {_mib(memory)} (raise "
            f"--memory, or ask for a smaller --size)")


def stylize_photo_file(renderer: Renderer, job: PhotoFile, preset: Preset, *,
                       size=None, bits: int | None = None, control: Control | None = None,
                       progress=None, memory: int | None = None) -> str:
    """Stylize ``job.source`` into ``job.target`` with its parameters, and return the size
    written (``"WxH"``). ``size`` is the requested output size (see :func:`output_size`;
    None: the photo's), ``bits`` the file's bits per channel (None: 16 for a 16-bit input,
    else 8), ``memory`` a budget in bytes checked from the header, before any pixel is
    decoded (:func:`check_memory`; None: none). Reads as :func:`read_image_quietly` does."""
    from ..io.images import read_header, write_image
    from .pipeline import stylize_photo

    if memory is not None:
        spec = read_header(job.source)
        # EXIF orientations 5 to 8 turn the picture a quarter: its width is the header's height.
        turned = int(spec.getattribute("Orientation") or 1) >= 5
        photo_size = (spec.height, spec.width) if turned else (spec.width, spec.height)
        check_memory(job.source, photo_size, output_size(photo_size, size, str(job.source)),
                     memory)
    rgb = read_image_quietly(job.source).rgb()
    size = output_size((rgb.shape[1], rgb.shape[0]), size, str(job.source))
    result = stylize_photo(renderer, rgb, preset,
                           control=control.pixels if control else None,
                           mapping=control.mapping.mapping if control else None,
                           size=size, progress=progress)
    params = photo_params(preset, size, job.source.name,
                          control.path.name if control else None,
                          control.mapping if control else None)
    write_image(job.target, result, ["R", "G", "B"], params, bits=_bits(job.source, bits))
    return f"{size[0]}x{size[1]}"
