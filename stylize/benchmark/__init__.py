"""Benchmarks that reproduce the paper's performance figures (Cavalier et al. 2019, §7).

* **Fig. 5**: time against Gaussians per pixel at 1920×1080 for Pavie et al.'s homogeneous
  parameterization and the paper's covariance one, with and without the analytic filter and
  the partial derivatives (slopes). The sweep's presets are built in :mod:`.scenes`
  (:func:`sweep_preset`).
* **Table 1**: the bundled presets ``hive``, ``fiber`` and ``sparkles`` at 2048² (paper: 3.3,
  10.7 and 19.4 ms on a GTX 2080; :mod:`.paper` keeps what the paper states).
* **floor**: ``shaders/bench_floor.frag`` evaluates as many Gaussians per pixel with no hash and no
  cell logic; every row's ``ratio_to_floor`` is its time over ``floor_ms``, the floor's time
  for the row's ``gaussians_per_pixel`` (filtered windows are a little wider, so the filtered
  variants' floor evaluates a few more).

Definitions (also in BENCHMARKS.md):

* ``gaussians_per_pixel``: the mean over the image of the Gaussians ``lcsn_evaluate`` evaluates
  per pixel with culling off (``LCSN_COUNT``), i.e. window cells × kept impulses × Gaussians
  per kernel: the nominal count of the paper's 3×3-cell evaluation. The sweep's kernels make the
  window exactly 3×3 cells and keep every impulse, so there it is 9 × N for N Gaussians.
* ``evaluated_per_pixel``: the same mean for the row's own settings (with culling, what was
  really evaluated); for the floor, its loop count.

Timing (:mod:`.timing`): a full-image draw into a framebuffer of the benchmark size, never a
readback; GL timer queries on hardware, ``finish()`` and a wall clock on software rasterizers;
the median of at least five samples after warm-up draws.

The modules, one job each:

* :mod:`.paper`: the paper's stated numbers (Table 1; Fig. 5's size and GPU).
* :mod:`.scenes`: the variants, the sweep's presets and the scenes of a run.
* :mod:`.config`: a run's settings, defaults, ranges and the command line that repeats it.
* :mod:`.timing`: the timer, the timed draws and the floor program (the GPU side).
* :mod:`.runner`: :func:`run_bench`, one run into a JSON-ready report, and the culling
  agreement.
* :mod:`.report`: the performance targets and the Markdown tables.
* :mod:`.plot`: the Fig. 5 plot, drawn with matplotlib (the ``bench`` extra).

Only the renderer touches the GPU: :mod:`.timing` and :mod:`.runner` draw through its
programs, resource sets and timer queries; the scene descriptions, targets, tables and the
plot are plain Python and numpy.
"""

from .config import (
    DEFAULT_SAMPLE_MS,
    MIN_REPEATS,
    QUICK_CONFIG,
    TIMERS,
    BenchConfig,
    bench_config,
)
from .plot import check_plot_request, plot_from_report, write_plot
from .report import format_report, report_json
from .runner import run_bench
from .scenes import VARIANT_NAMES, sweep_preset

# What the command line and a script need: a run's settings and its defaults, the run, its
# report and plot, and the sweep's presets. The scenes' tables, the timer, the floor program
# and the paper's numbers stay in their modules (the tests read them there).
__all__ = [
    "DEFAULT_SAMPLE_MS", "MIN_REPEATS", "QUICK_CONFIG", "TIMERS", "VARIANT_NAMES",
    "BenchConfig", "bench_config", "check_plot_request", "format_report", "plot_from_report",
    "report_json", "run_bench", "sweep_preset", "write_plot",
]
