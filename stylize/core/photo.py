"""Photo jobs: photographs stylized with a photo preset (``stylize photo``, the app's Photo
tab): the preset, where each input's result goes, the output size, control-image mappings
and the metadata an output stores.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import OpenImageIO as oiio

from ..errors import FieldError, StylizeError
from ..files import make_folder
from ..images import WRITE_FORMATS
from ..model import Preset, parse_size
from ..photo.maps import check_mapping, parse_mapping
from ..photo.style import photo_style, photo_uv
from ..presets import Override, photo_preset_names, resolve_preset
from .fields import requested
from .texture import DEFAULT_TEXTURE_PRESET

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
