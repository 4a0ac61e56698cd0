"""GPU objects made through a :class:`~stylize.engine.renderer.Renderer` and released together.

Every texture, framebuffer, buffer, vertex array and sampler of the project is made by the
factory methods of a :class:`GpuResources`, which remembers it. A set is either the
renderer's own (programs' vertex arrays, neutral control maps), a long-lived set that a pass
asks for once (``renderer.resources()``: the mesh pass's geometry and bakes, the live
post-processor's targets, a server cache), or a scope for one draw::

    with renderer.resources() as scratch:
        fbo = scratch.framebuffer([scratch.texture((64, 64))])
        ...
    # fbo and its texture are released here

Releasing a set releases what it made, newest first and framebuffers before their
attachments, never leaving a released framebuffer bound (see :meth:`Renderer.unbind`). A set
still alive when its renderer is released goes with it, so nothing outlives the context.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol

import moderngl
import numpy as np


class ResourceOwner(Protocol):
    """What a set needs of the :class:`~stylize.engine.renderer.Renderer` that makes it (the
    renderer imports this module, so the set names what it uses rather than the class)."""

    ctx: moderngl.Context

    def unbind(self) -> None:
        """Bind a framebuffer of the renderer's own, so that none about to be released is."""

    def _forget(self, resources: GpuResources) -> None:
        """Drop a released set from those the renderer releases with itself."""


class GpuResources:
    """The GPU objects one owner made on ``renderer``'s context. Render thread only."""

    def __init__(self, renderer: ResourceOwner):
        self._renderer = renderer
        self._objects: list = []
        self._released = False

    @property
    def released(self) -> bool:
        return self._released

    # -- factories --------------------------------------------------------------------------
    def _keep(self, obj):
        if self._released:
            raise RuntimeError("this set of GPU resources was released")
        self._objects.append(obj)
        return obj

    def texture(
        self,
        size: tuple[int, int],
        components: int = 4,
        data: bytes | np.ndarray | None = None,
        *,
        dtype: str = "f4",
        filter: int | None = None,
        clamp: bool = False,
    ) -> moderngl.Texture:
        """A 2-D texture; ``filter`` sets min and mag filters (None: moderngl's linear),
        ``clamp`` clamps both axes at the edge instead of repeating."""
        if isinstance(data, np.ndarray):
            data = np.ascontiguousarray(data).tobytes()
        texture = self._renderer.ctx.texture(tuple(size), components, data, dtype=dtype)
        if filter is not None:
            texture.filter = (filter, filter)
        if clamp:
            texture.repeat_x = texture.repeat_y = False
        return self._keep(texture)

    def depth_texture(self, size: tuple[int, int], data: bytes | None = None
                      ) -> moderngl.Texture:
        return self._keep(self._renderer.ctx.depth_texture(tuple(size), data))

    def renderbuffer(self, size: tuple[int, int], components: int = 4
                     ) -> moderngl.Renderbuffer:
        return self._keep(self._renderer.ctx.renderbuffer(tuple(size), components))

    def depth_renderbuffer(self, size: tuple[int, int]) -> moderngl.Renderbuffer:
        return self._keep(self._renderer.ctx.depth_renderbuffer(tuple(size)))

    def framebuffer(self, color_attachments: Sequence = (), depth_attachment=None
                    ) -> moderngl.Framebuffer:
        return self._keep(self._renderer.ctx.framebuffer(
            color_attachments=list(color_attachments), depth_attachment=depth_attachment))

    def buffer(self, data: bytes | np.ndarray) -> moderngl.Buffer:
        if isinstance(data, np.ndarray):
            data = np.ascontiguousarray(data).tobytes()
        return self._keep(self._renderer.ctx.buffer(data))

    def vertex_array(self, program: moderngl.Program, content: Iterable = (),
                     index_buffer: moderngl.Buffer | None = None,
                     index_element_size: int = 4) -> moderngl.VertexArray:
        return self._keep(self._renderer.ctx.vertex_array(
            program, list(content), index_buffer=index_buffer,
            index_element_size=index_element_size))

    def sampler(self, **settings) -> moderngl.Sampler:
        return self._keep(self._renderer.ctx.sampler(**settings))

    def state_scope(self, framebuffer: moderngl.Framebuffer | None = None,
                    enable_only: int | None = None) -> moderngl.Scope:
        """A moderngl scope: binds ``framebuffer`` and sets the enable flags on entry,
        restores the flags on exit."""
        return self._keep(self._renderer.ctx.scope(framebuffer=framebuffer,
                                                   enable_only=enable_only))

    def made(self, obj) -> bool:
        """Whether ``obj`` is one of this set's live objects."""
        return any(o is obj for o in self._objects)

    def nbytes(self) -> int:
        """About how much memory the set's textures, renderbuffers and buffers hold (mip
        chains not counted): what a cache of such sets weighs against its budget."""
        total = 0
        for obj in self._objects:
            if isinstance(obj, moderngl.Buffer):
                total += obj.size
            elif isinstance(obj, moderngl.Texture | moderngl.Renderbuffer):
                item = int(str(getattr(obj, "dtype", "f4"))[1:] or 4)
                total += obj.width * obj.height * obj.components * item
        return total

    # -- release ----------------------------------------------------------------------------
    def release_object(self, obj) -> None:
        """Release one object this set made (a framebuffer unbound first)."""
        self._objects.remove(obj)
        self._release([obj])

    def release(self) -> None:
        """Release every object of the set; idempotent."""
        if self._released:
            return
        self._released = True
        objects, self._objects = self._objects, []
        self._release(objects)
        self._renderer._forget(self)

    def _release(self, objects: list) -> None:
        framebuffers = [o for o in objects if isinstance(o, moderngl.Framebuffer)]
        if framebuffers:
            self._renderer.unbind()
        # Newest first, framebuffers and vertex arrays before the textures and buffers they use.
        for obj in reversed(objects):
            if isinstance(obj, moderngl.Framebuffer | moderngl.VertexArray):
                obj.release()
        for obj in reversed(objects):
            if not isinstance(obj, moderngl.Framebuffer | moderngl.VertexArray):
                obj.release()

    def __enter__(self) -> GpuResources:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def set_uniforms(program: moderngl.Program, values: dict) -> None:
    """Set the uniforms of ``values`` that ``program`` kept: the GLSL compiler drops the
    uniforms a compile mode does not use, so one dictionary serves every variant.

    A value is a number or a tuple (``.value``), bytes (written as they are), or a numpy
    array, written as float32: transposed for a matrix uniform (numpy matrices are
    row-major, GLSL's column-major), as it is for a uniform array.
    """
    for name, value in values.items():
        if name not in program:
            continue
        uniform = program[name]
        if isinstance(value, bytes):
            uniform.write(value)
        elif isinstance(value, np.ndarray):
            if uniform.matrix:
                value = value.T
            uniform.write(np.ascontiguousarray(value, dtype=np.float32).tobytes())
        else:
            uniform.value = value
