"""The settings of one run: sizes, sweep, scenes, variants and timing, their defaults (the
paper's sizes; :data:`QUICK_CONFIG` for the tests' quick run), their ranges, and the command
line that repeats a run."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..base.errors import StylizeError
from ..engine.model import MAX_GAUSSIANS
from .paper import PAPER_FIG5_SIZE, PAPER_TABLE1_SIZE
from .scenes import SWEEP_KERNELS, TABLE1_SCENES, VARIANT_NAMES

MIN_REPEATS = 5
"""The benchmark's rule: the median of at least five timed samples.

Example:

>>> from stylize.benchmark import MIN_REPEATS, bench_config
>>> bench_config(repeats=MIN_REPEATS - 1)
Traceback (most recent call last):
...
stylize.base.errors.StylizeError: --repeats: at least 5 draws are timed (got 4)
"""
DEFAULT_SAMPLE_MS = 25.0
"""A timed sample repeats a draw until it lasts this long (FrameTimer.measure).

Example:

>>> from stylize.benchmark import DEFAULT_SAMPLE_MS, QUICK_CONFIG, bench_config
>>> bench_config().sample_ms == DEFAULT_SAMPLE_MS, QUICK_CONFIG.sample_ms  # quick: one draw
(True, 0.0)
"""
TIMERS = ("auto", "query", "clock")
"""How draws are timed (``--timer``): GL timer queries (``query``), ``finish()`` and a wall
clock (``clock``), or ``auto``: queries on hardware, the clock on a software rasterizer,
whose timer queries miss its deferred rasterization.

Example:

>>> from stylize.benchmark import TIMERS, bench_config
>>> TIMERS, bench_config(timer="clock").timer
(('auto', 'query', 'clock'), 'clock')
"""


@dataclass(frozen=True)
class BenchConfig:
    """The settings of one ``stylize bench`` run, the paper's sizes by default (Fig. 5 at
    1920×1080, Table 1 at 2048²); :func:`bench_config` makes a validated one.

    Example:

    >>> from stylize.benchmark import BenchConfig
    >>> config = BenchConfig(sweep_kernels=(1, 8), scenes=("hive",))
    >>> config.sweep_size, config.scene_size, config.repeats
    ((1920, 1080), (2048, 2048), 5)
    >>> config.command_line()
    'stylize bench --size 1920x1080 --scene-size 2048x2048 --kernels 1,8 --scenes hive ...'
    """

    sweep_size: tuple[int, int] = PAPER_FIG5_SIZE
    scene_size: tuple[int, int] = PAPER_TABLE1_SIZE
    sweep_kernels: tuple[int, ...] = SWEEP_KERNELS
    scenes: tuple[str, ...] = TABLE1_SCENES
    variants: tuple[str, ...] = VARIANT_NAMES
    repeats: int = MIN_REPEATS
    warmup: int = 2
    timer: str = "auto"
    sample_ms: float = DEFAULT_SAMPLE_MS
    quick: bool = False

    def validate(self) -> None:
        if self.repeats < MIN_REPEATS:
            raise StylizeError(f"--repeats: at least {MIN_REPEATS} draws are timed "
                               f"(got {self.repeats})")
        if self.warmup < 1:
            raise StylizeError("--warmup: at least one warm-up draw (the first draw compiles)")
        if not 0 <= self.sample_ms <= 10_000:
            raise StylizeError(f"--sample-ms: {self.sample_ms:g} is out of range (0 to 10000)")
        if self.timer not in TIMERS:
            raise StylizeError(f"--timer: {self.timer!r} is not one of {', '.join(TIMERS)}")
        for n in self.sweep_kernels:
            if not 1 <= n <= MAX_GAUSSIANS:
                raise StylizeError(f"--kernels: {n} Gaussians per kernel is out of range "
                                   f"(1 to {MAX_GAUSSIANS})")
        for name in self.variants:
            if name not in VARIANT_NAMES:
                raise StylizeError(f"--variants: {name!r} is not one of "
                                   f"{', '.join(VARIANT_NAMES)}")
        if not self.scenes and not self.sweep_kernels:
            raise StylizeError("nothing to time: no sweep kernels and no scenes")

    def command_line(self) -> str:
        """The ``stylize bench`` command that repeats this run, every setting spelled out."""
        kernels = ",".join(map(str, self.sweep_kernels)) or "none"
        scenes = ",".join(self.scenes) or "none"
        return (f"stylize bench --size {self.sweep_size[0]}x{self.sweep_size[1]} "
                f"--scene-size {self.scene_size[0]}x{self.scene_size[1]} "
                f"--kernels {kernels} --scenes {scenes} --variants {','.join(self.variants)} "
                f"--repeats {self.repeats} --warmup {self.warmup} "
                f"--sample-ms {self.sample_ms:g} --timer {self.timer}")


QUICK_CONFIG = BenchConfig(sweep_size=(64, 36), scene_size=(64, 64), sweep_kernels=(1, 4, 11),
                           warmup=1, sample_ms=0.0, quick=True)
"""Every variant and scene, culling on and off, at sizes that run in about 5 s on llvmpipe.

Example:

>>> from stylize.benchmark import QUICK_CONFIG
>>> QUICK_CONFIG.sweep_size, QUICK_CONFIG.scene_size, QUICK_CONFIG.sweep_kernels
((64, 36), (64, 64), (1, 4, 11))
"""


def bench_config(quick: bool = False, **changes) -> BenchConfig:
    """The defaults (QUICK_CONFIG's when ``quick``) with ``changes`` (BenchConfig fields),
    validated.

    Example:

    >>> from stylize.benchmark import bench_config
    >>> bench_config(quick=True, scenes=("fiber",)).scenes
    ('fiber',)
    >>> bench_config(variants=("ours", "theirs"))
    Traceback (most recent call last):
    ...
    stylize.base.errors.StylizeError: --variants: 'theirs' is not one of pavie, ours, ...
    """
    config = dataclasses.replace(QUICK_CONFIG if quick else BenchConfig(), **changes)
    config.validate()
    return config
