"""Reading a mesh file (or a built-in shape) into a trimesh scene, with the checks that make
every failure a :class:`~stylize.mesh.errors.MeshError` naming the file, and pyrender,
imported the one way the package imports it.
"""

from __future__ import annotations

import codecs
import io
import os
from pathlib import Path

import numpy as np

from .errors import MeshError
from .geometry import BUILTIN_SHAPES, builtin
from .gltf import is_gltf, with_placeholder_materials

MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply", ".stl", ".off")


def import_pyrender():
    """pyrender, imported with an EGL PyOpenGL platform (it never creates a context here)."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pyrender

    return pyrender


def loader_reason(exc: Exception) -> str:
    """One line for a loader's exception; bare messages (a KeyError's 'y') get the type."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return text if " " in text else f"{type(exc).__name__}: {text}".rstrip(": ")


def load_trimesh_scene(spec: str):
    """A trimesh.Scene for a built-in name or a mesh file; MeshError names the problem."""
    import trimesh

    if spec in BUILTIN_SHAPES:
        positions, normals, uvs, faces = builtin(spec)
        mesh = trimesh.Trimesh(positions, faces, vertex_normals=normals, process=False,
                               visual=trimesh.visual.TextureVisuals(uv=uvs))
        return trimesh.Scene(mesh)
    path = Path(spec)
    if not path.exists():
        raise MeshError(f"{spec}: no such file, and not a built-in mesh "
                        f"({', '.join(BUILTIN_SHAPES)})")
    if not path.is_file():
        raise MeshError(f"{spec}: is not a file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"{spec}: unsupported mesh format {path.suffix or '(none)'} "
                        f"(use {', '.join(MESH_SUFFIXES)})")
    if path.stat().st_size == 0:
        raise MeshError(f"{spec}: the file is empty")
    _check_text(path, spec)
    source, options = str(path), {}
    if is_gltf(spec):

        patched = with_placeholder_materials(path.read_bytes(), spec)
        if patched is not None:
            # A .gltf's buffers and images are found beside the file, as trimesh finds them.
            source = io.BytesIO(patched)
            options = {"file_type": path.suffix.lower()[1:],
                       "resolver": trimesh.resolvers.FilePathResolver(str(path))}
    try:
        loaded = trimesh.load(source, force="scene", process=False, **options)
    except ImportError as exc:  # an optional module of trimesh's, not a fault of the file
        raise MeshError(f"{spec}: reading it needs the Python module "
                        f"{exc.name or loader_reason(exc)!r}, which is not installed") from None
    except Exception as exc:  # trimesh raises anything from ValueError to struct.error
        raise MeshError(f"{spec}: cannot load the mesh ({loader_reason(exc)})") from None
    # Point clouds and line paths have nothing to shade (and pyrender rejects them here).
    others = [name for name, geometry in loaded.geometry.items()
              if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0]
    if len(others) == len(loaded.geometry):
        raise MeshError(f"{spec}: the mesh has no triangles (not a mesh file, or one of "
                        f"points or lines only)")
    for name in others:
        loaded.delete_geometry(name)
    # Checked before anything computes with them: NaN and inf make NumPy warn on stderr.
    if not all(np.all(np.isfinite(g.vertices)) for g in loaded.geometry.values()):
        raise MeshError(f"{spec}: the mesh has vertices that are not finite numbers")
    return loaded


_TEXT_SUFFIXES = (".obj", ".off", ".gltf")
"""Mesh formats that are text (STL is text too when it is not binary)."""


def _check_text(path: Path, spec: str) -> None:
    """Refuse a text mesh format that is not UTF-8 text: trimesh would guess the encoding
    with an optional module, whose absence would pass for a bad file, and a guess on
    bytes that are not text gives no mesh anyway."""
    suffix = path.suffix.lower()
    if suffix not in _TEXT_SUFFIXES and not (suffix == ".stl" and not _binary_stl(path)):
        return
    decoder = codecs.getincrementaldecoder("utf-8")()
    offset = 0
    with open(path, "rb") as file:
        while chunk := file.read(1 << 20):
            try:
                text = decoder.decode(chunk)
            except UnicodeDecodeError as exc:
                offset += exc.start
                break
            if "\0" in text:
                offset += text.index("\0")
                break
            offset += len(chunk)
        else:
            try:
                decoder.decode(b"", final=True)
                return
            except UnicodeDecodeError:
                pass
    raise MeshError(f"{spec}: not a mesh file ({suffix} is a text format, and this file is "
                    f"not UTF-8 text at byte {offset})")


def _binary_stl(path: Path) -> bool:
    """Whether the file has a binary STL's size: an 80-byte header, a triangle count, and
    50 bytes per triangle."""
    with open(path, "rb") as file:
        head = file.read(84)
    return len(head) == 84 and path.stat().st_size == 84 + 50 * int.from_bytes(head[80:],
                                                                               "little")
