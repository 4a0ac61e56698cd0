"""The one place that turns render options (filter, parameterization, culling, counting,
slopes, control maps) into the ``LCSN_*`` compile options of ``lib/lcsn.glsl``. Plain Python:
every pass picks its program variant with it, through the renderer's program cache.
"""

from __future__ import annotations

from ..base.errors import StylizeError
from .model import FILTERS, MAX_GAUSSIANS, PARAMETERIZATIONS


def noise_defines(
    filter: str = "analytic",
    parameterization: str = "covariance",
    culling: bool = True,
    count: bool = False,
    slopes: bool = True,
    controls: bool = True,
) -> dict[str, int]:
    """The ``#define``s of ``lib/lcsn.glsl`` for a filter mode and parameterization;
    ``slopes=False`` skips the slope arithmetic (the paper's Fig. 5 "without partials"),
    ``controls=False`` compiles the control-map lookups out (for draws that bind no map)."""
    if filter not in FILTERS:
        raise StylizeError(f"filter: {filter!r} is not one of {', '.join(FILTERS)}")
    if parameterization not in PARAMETERIZATIONS:
        raise StylizeError(f"parameterization: {parameterization!r} is not one of "
                           f"{', '.join(PARAMETERIZATIONS)}")
    if parameterization == "pavie" and filter != "none":
        raise StylizeError("the pavie parameterization is the unfiltered baseline: "
                           "use filter 'none'")
    return {
        "LCSN_MAX_GAUSSIANS": MAX_GAUSSIANS,
        "LCSN_FILTER": int(filter == "analytic"),
        "LCSN_PAVIE": int(parameterization == "pavie"),
        "LCSN_CULLING": int(culling),
        "LCSN_COUNT": int(count),
        "LCSN_SLOPES": int(slopes),
        "LCSN_CONTROLS": int(controls),
    }
