"""Meshes and scenes (trimesh loading, pyrender scene description) and the ModernGL shading
pass of ``stylize mesh`` and ``stylize compare``.

- :mod:`.geometry`: built-in shapes with UVs, tangent frames, the box-projection UV fallback;
- :mod:`.scene`: loading files and built-ins into a pyrender scene with a camera and a light;
- :mod:`.camera`: the camera and light specs and their poses (plain numpy);
- :mod:`.loading`: mesh files and built-ins read into trimesh, every failure a
  :class:`~.errors.MeshError` (:mod:`.errors`);
- :mod:`.gltf`: a glTF file's own cameras and lights, read; :mod:`.file_view` makes them
  pyrender objects;
- :mod:`.shading`: :class:`~.shading.MeshRenderer`, the filter modes and the reference;
  what one draw sets is :mod:`.draw_values`, what a render returns :mod:`.results`;
- :mod:`.offscreen`: :class:`~.offscreen.SpotNoiseRenderer`, a drop-in for pyrender's
  ``OffscreenRenderer`` (``stylize.mesh.SpotNoiseRenderer``);
- :mod:`.moments`: closed forms of the slope variance a pixel footprint hides;
  :mod:`.plane_slopes`: their far field's limit, measured on the plane;
- :mod:`.settings`: a preset's ``mesh`` section plus the caller's values, the shading
  constants and :class:`~.settings.Shading` (plain values, no GPU);
- :mod:`.comparison`: every mode against the reference, metrics and the figure.

Importing this package imports neither pyrender nor trimesh nor moderngl; :mod:`.loading` does,
when used, and ``SpotNoiseRenderer`` loads :mod:`.offscreen` on first access.
"""


def __getattr__(name: str):
    if name == "SpotNoiseRenderer":
        from .offscreen import SpotNoiseRenderer

        return SpotNoiseRenderer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["SpotNoiseRenderer"]
