"""The server's :class:`~stylize.engine.renderer.Renderer`: one that waits for the GPU without
holding Python's GIL, so the event loop keeps answering (``/healthz`` within a second)
while the render thread draws.

moderngl keeps the GIL through a read-back, which waits for the draw before it: a 1024²
tile of a photo layer takes a second or more on a CPU renderer, and every request of the
server would wait that long. Each full-screen draw here is followed by
:func:`stylize.engine.gl.unlocked_finish` (the GIL released while the GPU works), and the mesh pass
calls :meth:`ServerRenderer.wait_for_gpu` after each of its tiles.
"""

from __future__ import annotations

from ..engine import gl
from ..engine.renderer import Renderer


class _WaitingVertexArray:
    """A vertex array whose ``render`` waits for the draw, the GIL released."""

    def __init__(self, vao, wait):
        self._vao, self._wait = vao, wait

    def render(self, *args, **kwargs) -> None:
        self._vao.render(*args, **kwargs)
        self._wait()

    def __getattr__(self, name):
        return getattr(self._vao, name)


class ServerRenderer(Renderer):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.wait_for_gpu = gl.unlocked_finish(self.ctx)

    def fullscreen(self, program):
        return _WaitingVertexArray(super().fullscreen(program), self.wait_for_gpu)
