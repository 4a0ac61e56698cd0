"""How a draw is timed, and the draws that are timed (texture.frag's layout, the floor).

A full-image draw into a framebuffer of the benchmark size, never a readback: GL timer
queries (``GL_TIME_ELAPSED``) on hardware; on software rasterizers the query does not cover
the deferred rasterization (llvmpipe: 12 ms reported for a 236 ms draw), so ``finish()`` and a
wall clock. Warm-up draws first (llvmpipe compiles a shader on its first draw), then the
median, minimum and maximum of at least five samples; a sample is the time per draw of as many
consecutive draws as last ``sample_ms`` together (one draw when it is 0).

Every GPU object comes from the :class:`~stylize.engine.renderer.Renderer` (its resource sets, timer
queries and programs); uniforms are set through :func:`~stylize.engine.resources.set_uniforms`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import moderngl

from ..base.errors import StylizeError
from ..engine import gl
from ..engine.model import MAX_GAUSSIANS
from ..engine.renderer import Renderer, bind_view
from ..engine.resources import set_uniforms
from .scenes import BenchScene


def choose_timer(renderer: Renderer, requested: str) -> tuple[str, str]:
    """("query" or "clock", why), for ``requested`` (one of :data:`~.config.TIMERS`) on
    ``renderer``'s device."""
    if requested == "clock":
        return "clock", "asked for"
    if requested == "auto" and gl.is_software(renderer.info["renderer"]):
        return "clock", ("software rasterizer: its GL_TIME_ELAPSED misses the deferred "
                         "rasterization")
    try:
        renderer.timer_query()
    except Exception as exc:  # moderngl raises plain Exception when the driver lacks queries
        if requested == "query":
            raise StylizeError(f"--timer query: this driver has no timer queries ({exc})") from None
        return "clock", "the driver has no timer queries"
    return "query", "GL_TIME_ELAPSED"


Draw = Callable[[], None]
"""One full-image draw, as FrameTimer times it."""


class FrameTimer:
    """A framebuffer of one benchmark size (the two rgba32f targets of texture.frag) and a
    timer query, made on ``renderer``'s context; times full-image draws into it. Release
    explicitly or use ``with``."""

    def __init__(self, renderer: Renderer, size: tuple[int, int], method: str):
        self.renderer = renderer
        self.method = method
        self._gpu = renderer.resources()
        self.framebuffer = self._gpu.framebuffer([self._gpu.texture(size) for _ in range(2)])
        self.query = renderer.timer_query() if method == "query" else None

    def __enter__(self) -> FrameTimer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        self._gpu.release()

    def _draw_ms(self, draw: Draw, count: int = 1) -> float:
        """Milliseconds per draw of ``count`` consecutive draws, timed together."""
        if self.query is not None:
            with self.query:
                for _ in range(count):
                    draw()
            return self.query.elapsed / 1e6 / count
        self.renderer.finish()
        start = time.perf_counter()
        for _ in range(count):
            draw()
        self.renderer.finish()
        return (time.perf_counter() - start) * 1e3 / count

    def measure(self, draws: list[Draw], warmup: int, repeats: int, sample_ms: float = 0.0,
                on_round: Callable[[], None] | None = None,
                ) -> tuple[list[list[float]], list[int]]:
        """``repeats`` samples of each of ``draws``, milliseconds per draw, after ``warmup``
        untimed draws; and the draws per sample of each.

        A sample times as many consecutive draws as last at least ``sample_ms`` together (from
        one more timed draw after the warm-up): a draw of a few milliseconds is otherwise lost
        in the wall clock's and the driver's per-call noise. Round-robin: each round samples
        every program once, so a burst of other work on the machine slows one sample of each
        row rather than every sample of one row, and the ratios between rows stay fair.
        """
        self.framebuffer.use()
        for draw in draws:
            for _ in range(warmup):
                draw()
        self.renderer.finish()
        counts = [1] * len(draws)
        if sample_ms > 0:
            counts = [max(1, math.ceil(sample_ms / max(self._draw_ms(draw), 1e-3)))
                      for draw in draws]
        samples: list[list[float]] = [[] for _ in draws]
        for _ in range(repeats):
            for draw, count, out in zip(draws, counts, samples, strict=True):
                out.append(self._draw_ms(draw, count))
            if on_round:
                on_round()
        return samples, counts


def fullscreen_draw(renderer: Renderer, program: moderngl.Program, **uniforms) -> Draw:
    """A full-image draw of ``program`` that sets ``uniforms`` first: programs are cached and
    shared, so two rows may draw one program with different values (the two floors)."""
    vao = renderer.fullscreen(program)

    def draw() -> None:
        set_uniforms(program, uniforms)
        vao.render(moderngl.TRIANGLES, vertices=3)

    return draw


def bind_scene_view(program: moderngl.Program, scene: BenchScene) -> None:
    """texture.frag's (and bench_floor.frag's) pixel layout for the whole image in one draw."""
    bind_view(program, scene.preset, scene.size, scene.uv)
    set_uniforms(program, {"u_tile_origin": (0.0, 0.0)})


FLOOR_STEP = (0.37, 0.21)
"""bench_floor.frag's u_floor_step: cells the point moves after each pass over the kernel."""


def floor_program(renderer: Renderer, scene: BenchScene, count: int) -> moderngl.Program:
    """bench_floor.frag bound to ``scene``'s kernel and view, evaluating ``count`` Gaussians."""
    program = renderer.program("fullscreen.vert", "bench_floor.frag",
                               {"LCSN_MAX_GAUSSIANS": MAX_GAUSSIANS})
    renderer.bind_noise(program, scene.preset)
    bind_scene_view(program, scene)
    set_uniforms(program, {"u_floor_count": count, "u_floor_step": FLOOR_STEP})
    return program
