"""``stylize gallery OUT``: render every bundled preset into a folder, plus a contact sheet."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ...base.errors import StylizeError
from ...base.progress import Progress
from ...io.files import FileUse, make_folder
from ._common import add_overwrite_argument, check_writes

if TYPE_CHECKING:
    import numpy as np


def register(subparsers) -> None:
    p = subparsers.add_parser("gallery", help="render every bundled preset into a folder",
                              description="Writes OUT/NAME.png for every bundled texture "
                                          "preset, OUT/gallery.png (a labelled contact sheet), "
                                          "and OUT/photo/NAME.png: every photo preset on a "
                                          "bundled photograph.")
    p.add_argument("output", metavar="OUT", help="folder (made if missing)")
    p.add_argument("--size", type=int, default=512, help="side of each render (default 512)")
    p.add_argument("--photo", default="chelsea.jpg",
                   help="bundled sample photograph for the photo presets (default chelsea.jpg)")
    p.add_argument("--no-photos", action="store_true", help="texture presets only")
    add_overwrite_argument(p)
    p.set_defaults(run=run)


def texture_presets() -> list[str]:
    """Bundled presets meant for textures (photo presets carry a "photo" section)."""
    from ...engine.presets import bundled_preset_names, load_preset

    return [n for n in bundled_preset_names() if "photo" not in load_preset(n).extra]


def labelled(albedo: np.ndarray, label: str) -> np.ndarray:
    """The render with its name written along the bottom (drawn in sRGB, returned linear)."""
    import cv2
    import numpy as np

    from ...io.images import srgb_decode, srgb_encode

    image = np.ascontiguousarray((srgb_encode(albedo) * 255).astype(np.uint8))
    height = image.shape[0]
    scale = max(0.4, height / 512)
    cv2.rectangle(image, (0, height - int(28 * scale)), (image.shape[1], height), (0, 0, 0), -1)
    cv2.putText(image, label, (int(8 * scale), height - int(8 * scale)),
                cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, (255, 255, 255), 1, cv2.LINE_AA)
    return srgb_decode(image.astype(np.float32) / 255)


def contact_sheet(tiles: list[np.ndarray], columns: int = 4) -> np.ndarray:
    import numpy as np

    rows = []
    blank = np.zeros_like(tiles[0])
    for start in range(0, len(tiles), columns):
        row = tiles[start : start + columns]
        row += [blank] * (columns - len(row))
        rows.append(np.hstack(row))
    return np.vstack(rows)


def run(args) -> int:
    from ...engine.presets import load_preset
    from ...engine.renderer import Renderer
    from ...io.images import write_image
    from ...photo import photo_preset_names

    if not 16 <= args.size <= 4096:
        raise StylizeError(f"--size: {args.size} is out of range (16 to 4096)")
    photo = None if args.no_photos else bundled_photo(args.photo)
    out = make_folder(args.output)
    names = texture_presets()
    # The photograph is read once the texture presets are written, before the photo presets.
    reads = [FileUse(Path(photo), "the --photo photograph", 1)] if isinstance(photo, Path) else []
    writes = [FileUse(out / f"{name}.png", f"the render of {name}") for name in names]
    writes.append(FileUse(out / "gallery.png", "the contact sheet"))
    if photo is not None:
        writes += [FileUse(out / "photo" / f"{name}.png", f"the render of {name}", 1)
                   for name in photo_preset_names()]
    check_writes(args, reads, writes)
    tiles = []
    with Renderer() as renderer, Progress("gallery", len(names)) as bar:
        for index, name in enumerate(names, start=1):
            preset = load_preset(name)
            if "composite" in preset.extra:
                from ...engine.composite_render import render_composite

                result = render_composite(renderer, preset, (args.size, args.size))
            else:
                result = renderer.render_texture(preset, size=(args.size, args.size))
            params = preset.to_dict()
            params.update(size=[args.size, args.size], uv=[0.0, 0.0, 1.0, 1.0],
                          filter="analytic")
            write_image(out / f"{name}.png", result.albedo, params=params)
            tiles.append(labelled(result.albedo, name))
            bar.update(index)
    write_image(out / "gallery.png", contact_sheet(tiles))
    print(f"wrote {len(names)} presets and the contact sheet to {out}/ "
          f"(open {out / 'gallery.png'})", file=sys.stderr)
    if photo is not None:
        render_photo_presets(out / "photo", photo, args.size)
    return 0


def bundled_photo(name: str):
    """The photograph ``name`` among those the web app ships (a file of the package)."""
    from importlib import resources

    samples = resources.files("stylize.app") / "static" / "samples"
    source = samples / name
    if not source.is_file():
        available = sorted(p.name for p in samples.iterdir() if p.name.endswith(".jpg"))
        raise StylizeError(f"--photo: no bundled photograph {name!r} "
                           f"(bundled: {', '.join(available)})")
    return source


def render_photo_presets(out: Path, source, longest: int) -> None:
    """Every photo preset on one of the photographs the web app ships (so a wheel has it)."""
    from importlib import resources

    from ...engine.presets import load_preset
    from ...engine.renderer import Renderer
    from ...io.images import read_image, write_image
    from ...photo import photo_preset_names, stylize_photo

    with resources.as_file(source) as path:
        rgb = read_image(path).rgb()
    height, width = rgb.shape[:2]
    factor = min(1.0, longest / max(width, height))
    size = (max(1, round(width * factor)), max(1, round(height * factor)))
    make_folder(out)
    names = photo_preset_names()
    with Renderer() as renderer, Progress("photo presets", len(names)) as bar:
        for index, name in enumerate(names, start=1):
            preset = load_preset(name)
            result = stylize_photo(renderer, rgb, preset, size=size)
            write_image(out / f"{name}.png", result, params=preset.to_dict())
            bar.update(index)
    print(f"wrote {len(names)} photo presets on {source.name} to {out}/", file=sys.stderr)
