"""What the paper states about its own timings (Cavalier et al. 2019, §7 "Results"), and
nothing else: the targets, the tables and the plot compare this run with these numbers.

* **Table 1** ("Performance of 2D LCSN evaluations in Fig 6 for 2048*2048 textures"): for
  each scene its Gaussians per cell and its time on a GTX 1080Ti and on a GTX 2080.
* **Fig. 5** ("Measures were done on 1920*1080 textures on a GTX 2080"): the paper gives
  this figure only as a plot. Its text states the image size, the GPU, the five curves and
  the axes (0 to 100 Gaussians / pixel, 0 to 3.0 ms), but no data point, so none is kept
  here and the plot draws the paper's Table 1 beside this run instead.
"""

from __future__ import annotations

PAPER_FIG5_SIZE = (1920, 1080)
"""Fig. 5's image size (its caption)."""
PAPER_TABLE1_SIZE = (2048, 2048)
"""Table 1's texture size (its caption)."""

PAPER_TABLE1_GAUSSIANS_PER_CELL = {"hive": 5, "fiber": 20, "sparkles": 40}
"""Table 1's "Gauss/cell" column."""
PAPER_TABLE1_MS = {"hive": 3.3, "fiber": 10.7, "sparkles": 19.4}
"""Table 1, GTX 2080, 2048×2048, milliseconds: the GPU the targets compare with."""
PAPER_TABLE1_MS_BY_GPU = {
    "GTX 2080": PAPER_TABLE1_MS,
    "GTX 1080Ti": {"hive": 5.1, "fiber": 15.7, "sparkles": 28.8},
}
"""Both columns of Table 1, milliseconds."""
