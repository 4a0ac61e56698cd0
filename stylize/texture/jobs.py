"""Texture jobs: a preset rendered flat over a uv window (``stylize texture``, the app's
Texture tab, gallery and thumbnails).

Size, uv window and filter come from the caller, else from the preset's own ``size``,
``uv`` and ``filter`` keys, else from the defaults here: one place for every entry point.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass

import numpy as np

from ..base.errors import FieldError
from ..base.fields import requested, requested_choice
from ..base.limits import MAX_PIXELS
from ..engine.model import FILTERS, PARAMETERIZATIONS, Preset, parse_filter, parse_size, parse_uv
from ..io.images import ImageWriter, normals_as_data

DEFAULT_TEXTURE_PRESET = "hive"
"""The preset of a server request that names none (and the photo job's last resort when
no photo preset ships).

Example:

>>> from stylize.engine.presets import resolve_preset
>>> from stylize.texture import DEFAULT_TEXTURE_PRESET
>>> DEFAULT_TEXTURE_PRESET, resolve_preset(DEFAULT_TEXTURE_PRESET).frequency
('hive', 12.0)
"""
DEFAULT_SIZE = (1024, 1024)
"""Output size of ``stylize texture`` when neither the caller nor the preset gives one."""
PREVIEW_SIZE = (512, 512)
"""The app's Texture preview size when the request and the preset give none.

Example:

>>> from stylize import load_preset
>>> from stylize.texture import PREVIEW_SIZE, texture_job
>>> PREVIEW_SIZE, texture_job(load_preset("hive"), default_size=PREVIEW_SIZE).size
((512, 512), (512, 512))
"""
DEFAULT_UV = (0.0, 0.0, 1.0, 1.0)
TEXTURE_CHANNELS = ("R", "G", "B", "height", "dhdu", "dhdv")
"""The channels of an .exr texture, in the order of ``TextureResult.channels``."""
BAND_PIXELS = 1024 * 1024
"""Most pixels :meth:`TextureJob.write` renders and converts at once (one renderer tile's
worth): its peak memory is a fixed number of bytes per band pixel, whatever the output size.
Outputs of at most this many pixels are written in one band, as one image."""
VIEWS = ("albedo", "lit", "normals")
"""What a texture job shows: the albedo, the albedo lit through the bump normals (paper
Eq. 9) by a light from the upper left, or the tangent-space normals stored as data."""

# Light for the "lit" view, in tangent space (x = +u, y = +v = down the image, z = out of the
# surface): from the upper left and 45 degrees up, the usual convention for reading relief.
_LIGHT = np.array([-0.5, -0.5, 0.70710678], dtype=np.float32)
_AMBIENT = 0.3


@dataclass(frozen=True)
class TextureJob:
    """One flat render of ``preset``: validated, with every default resolved.

    Example:

    >>> from stylize import load_preset
    >>> from stylize.io.images import read_image
    >>> from stylize.texture import TextureJob
    >>> job = TextureJob(load_preset("hive"), (16, 8), (0, 0, 1, 0.5), "none", view="lit")
    >>> job.view_pixels(job.render(renderer)).shape  # what `stylize texture` writes
    (8, 16, 3)
    >>> job.write(renderer, "hive.exr")  # the float channels, and params() in the metadata
    >>> read_image("hive.exr").channel_names  # OpenEXR stores the channels by name
    ['R', 'G', 'B', 'dhdu', 'dhdv', 'height']
    """

    preset: Preset
    size: tuple[int, int]
    uv: tuple[float, float, float, float]
    filter: str
    view: str = "albedo"
    parameterization: str = "covariance"

    def params(self) -> dict:
        """The preset JSON plus the render settings: what an output's metadata stores, and
        a preset that repeats the render."""
        data = self.preset.to_dict()
        data.update(size=list(self.size), uv=list(self.uv), filter=self.filter)
        return data

    def render(self, renderer, progress: Callable[[int, int], None] | None = None):
        """The :class:`~stylize.engine.renderer.TextureResult` of this job."""
        if "composite" in self.preset.extra:
            from ..engine.composite_render import render_composite

            return render_composite(renderer, self.preset, self.size, self.uv,
                                    filter=self.filter, progress=progress)
        return renderer.render_texture(self.preset, size=self.size, uv=self.uv,
                                       filter=self.filter,
                                       parameterization=self.parameterization,
                                       progress=progress)

    def write(self, renderer, path, normal_path=None, bits: int = 8,
              progress: Callable[[int, int], None] | None = None,
              band_rows: int | None = None) -> None:
        """Render this job into ``path`` and, given ``normal_path``, its normal map: what
        ``stylize texture`` writes. An .exr gets the float32 channels of
        :meth:`~stylize.engine.renderer.TextureResult.channels`, other formats the sRGB albedo; an
        .exr normal map the normals X, Y, Z, other formats 0.5 + 0.5 n as data.

        Rows are rendered, converted and written ``band_rows`` at a time (default
        :func:`default_band_rows`), each file opened once and renamed into place when
        complete, so memory is one band's (at most about 110 bytes a band pixel, with a normal
        map), not the image's. The files equal those of one whole-image write.
        """
        rows = band_rows or default_band_rows(self.size)
        params = self.params()
        exr = str(path).lower().endswith(".exr")
        normal_exr = str(normal_path).lower().endswith(".exr")
        writers: list[ImageWriter] = []
        try:
            writers.append(ImageWriter(path, self.size, 6 if exr else 3,
                                       list(TEXTURE_CHANNELS) if exr else ["R", "G", "B"],
                                       params, bits=bits))
            if normal_path is not None:
                writers.append(ImageWriter(normal_path, self.size, 3,
                                           ["X", "Y", "Z"] if normal_exr else ["R", "G", "B"],
                                           params, bits=bits))
            if "composite" in self.preset.extra:
                from ..engine.composite_render import render_composite_bands

                bands = render_composite_bands(renderer, self.preset, self.size, self.uv,
                                               band_rows=rows, filter=self.filter,
                                               progress=progress)
            else:
                bands = renderer.render_texture_bands(
                    self.preset, self.size, self.uv, band_rows=rows, filter=self.filter,
                    parameterization=self.parameterization, progress=progress)
            with closing(bands):
                for _, band in bands:
                    self._write_band(band, writers, exr, normal_exr)
                    del band  # not held while the next band renders
            # The main output goes into place first, as when each file was written whole.
            for writer in writers:
                writer.close()
        finally:
            for writer in writers:
                writer.abort()  # removes what a failure left; nothing once renamed

    def _write_band(self, band, writers, exr: bool, normal_exr: bool) -> None:
        # A function of its own, so the band's conversions are freed on return.
        writers[0].write(band.channels()[0] if exr else band.albedo)
        if len(writers) > 1:
            normals = band.normals(self.preset.bump)
            writers[1].write(normals if normal_exr else normals_as_data(normals))

    def view_pixels(self, result) -> np.ndarray:
        """(H, W, 3) linear RGB that shows :attr:`view` of ``result``."""
        if self.view == "albedo":
            return result.albedo
        normals = result.normals(self.preset.bump)
        if self.view == "normals":
            return normals_as_data(normals)
        # Lambert with ambient, scaled so a flat surface (n = z) shows the albedo unchanged.
        shade = _AMBIENT + (1.0 - _AMBIENT) * np.clip(normals @ _LIGHT, 0.0, None)
        flat = _AMBIENT + (1.0 - _AMBIENT) * _LIGHT[2]
        return (result.albedo * (shade / flat)[..., None]).astype(np.float32)


def default_band_rows(size: tuple[int, int], pixels: int = BAND_PIXELS) -> int:
    """Rows per band of :meth:`TextureJob.write` at ``size``: as many whole rows as fit in
    ``pixels`` (at least one), all of them when the image fits."""
    width, height = size
    return max(1, min(height, pixels // width))


def texture_job(
    preset: Preset,
    *,
    size=None,
    uv=None,
    filter: str | None = None,
    view: str | None = None,
    parameterization: str | None = None,
    default_size: tuple[int, int] = DEFAULT_SIZE,
    max_pixels: int = MAX_PIXELS,
) -> TextureJob:
    """A :class:`TextureJob`; ``size`` (N, ``"WxH"`` or [W, H]), ``uv`` (``"U0,V0,U1,V1"``
    or four numbers) and ``filter`` default to the preset's own, then to the defaults here.
    ``max_pixels`` is the caller's limit on the area (a server's is below the engine's).

    Example:

    >>> from stylize import load_preset
    >>> from stylize.texture import texture_job
    >>> job = texture_job(load_preset("hive"), size="16x8", uv="0,0,2,1")
    >>> job.size, job.uv, job.filter, job.params()["size"]
    ((16, 8), (0.0, 0.0, 2.0, 1.0), 'analytic', [16, 8])
    >>> texture_job(load_preset("hive"), size="16x8", max_pixels=64)
    Traceback (most recent call last):
    ...
    stylize.base.errors.FieldError: size: 16x8 is over the limit of 64 pixels
    """
    size = requested("size", parse_size, size) if size is not None else (
        preset.size or tuple(default_size))
    if size[0] * size[1] > max_pixels:
        raise FieldError("size", f"{size[0]}x{size[1]} is over the limit of {max_pixels} "
                                 f"pixels", "request")
    uv = requested("uv", parse_uv, uv) if uv is not None else (preset.uv or DEFAULT_UV)
    filter = requested("filter", parse_filter, filter) if filter is not None else (
        preset.filter or FILTERS[0])
    view = requested_choice("view", view, VIEWS) if view is not None else "albedo"
    parameterization = (requested_choice("parameterization", parameterization,
                                         PARAMETERIZATIONS)
                        if parameterization is not None else PARAMETERIZATIONS[0])
    if "composite" in preset.extra and parameterization != PARAMETERIZATIONS[0]:
        raise FieldError("parameterization", f"a composite renders with "
                                             f"{PARAMETERIZATIONS[0]} only", "request")
    return TextureJob(preset, size, uv, filter, view, parameterization)
