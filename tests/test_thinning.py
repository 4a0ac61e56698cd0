"""Even ("blue-noise") thinning of impulses, ``"thinning": "even"``: the GPU against the
float64 reference, how evenly the kept impulses are spaced, how many are kept, and the
default ``"random"`` left as it was."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from stylize import ControlMaps, load_preset
from stylize.base.errors import FieldError
from stylize.engine.model import preset_from_dict
from stylize.engine.reference import evaluate_texture, impulses
from stylize.engine.thinning import TILE, rank_tile

from .test_engine import REFERENCE_TOLERANCE, relative_error

DENSITIES = (0.15, 0.3, 0.5, 0.8)
JITTERS = (0.5, 0.7, 0.9)
"""Jitters stippling may use. Measured nearest-neighbour CV of even thinning over 128² cells
(3 seeds), densities 0.15/0.3/0.5/0.8: jitter 0.5: 0.15/0.25/0.20/0.16, 0.7: 0.17/0.28/0.25/
0.23, 0.9: 0.19/0.30/0.30/0.30; random thinning at 0.9: 0.44/0.38/0.34/0.31."""


def stipple(thinning: str, density: float, **values):
    data = load_preset("stipple").to_dict()
    data.update(thinning=thinning, density=density, **values)
    return preset_from_dict(data)


def nearest_neighbour_cv(points: np.ndarray, low: float, high: float) -> float:
    """std/mean of the nearest-neighbour distances of the points at least 5 cells inside the
    square [low, high]² where the impulses were drawn: their nearest neighbour is then inside
    it too (the largest distance seen in these tests is 4.7 cells, random thinning at 0.15)."""
    distances, _ = cKDTree(points).query(points, k=2)
    inside = np.all((points > low + 5.0) & (points < high - 5.0), axis=1)
    nearest = distances[inside, 1]
    return float(nearest.std() / nearest.mean())


# -- the GPU against the reference -------------------------------------------------------------

@pytest.mark.parametrize(("name", "density", "uv"), [
    # stipple's frequency is 300: 30x24 cells, and a window across cell 0 (negative cells
    # wrap as uint32 before indexing the tile).
    ("stipple", 0.3, (0.0, 0.0, 0.1, 0.08)),
    ("stipple", 0.55, (-0.05, -0.04, 0.05, 0.04)),
    # K = 10 impulses per cell: the rank is shared by a cell's impulses, k + rank < K d.
    ("sparkles", 0.4, (0.0, 0.0, 1.0, 1.0)),
])
def test_gpu_matches_float64_reference(renderer, name, density, uv):
    data = load_preset(name).to_dict()
    data.update(thinning="even", density=density)
    preset = preset_from_dict(data)
    size = (40, 32)
    gpu = renderer.render_texture(preset, size=size, uv=uv)
    ref = evaluate_texture(preset, size, uv=uv)
    for channel in ("height", "albedo", "dhdu", "dhdv"):
        assert relative_error(getattr(gpu, channel), ref[channel]) < REFERENCE_TOLERANCE
    # and the test is not vacuous: random thinning keeps other impulses.
    data.update(thinning="random")
    other = renderer.render_texture(preset_from_dict(data), size=size, uv=uv)
    assert relative_error(other.height, gpu.height) > 0.1


def test_gpu_matches_reference_with_a_density_map(renderer):
    # The rank meets the density read at each impulse: ordered dithering of the map.
    preset = stipple("even", 1.0)
    rng = np.random.default_rng(7)
    controls = ControlMaps(density=rng.uniform(0.0, 1.0, (6, 8)).astype(np.float32),
                           jitter=rng.uniform(0.4, 1.0, (6, 8)).astype(np.float32))
    size, uv = (40, 32), (0.02, 0.01, 0.12, 0.09)
    gpu = renderer.render_texture(preset, size=size, uv=uv, controls=controls)
    ref = evaluate_texture(preset, size, uv=uv, controls=controls)
    assert relative_error(gpu.height, ref["height"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.albedo, ref["albedo"]) < REFERENCE_TOLERANCE


# -- evenness ----------------------------------------------------------------------------------

@pytest.mark.parametrize("jitter", JITTERS)
@pytest.mark.parametrize("density", DENSITIES)
def test_even_thinning_spaces_the_kept_impulses_evenly(density, jitter):
    # 96² cells: 1400 to 7400 kept impulses, so each CV is known to about ±0.01; the bound is
    # 0.35 (the worst measured is 0.31, see JITTERS).
    cells = 96
    positions, kept = impulses(stipple("even", density, jitter=jitter), (0, 0),
                               (cells - 1, cells - 1))
    assert nearest_neighbour_cv(positions[kept], 0.0, cells) <= 0.35


def test_random_thinning_is_nearly_poisson_at_low_density():
    # The contrast: thinning a jittered grid at random tends to a Poisson process as the
    # density falls (nearest-neighbour CV √(4/π − 1) = 0.52); at 0.15 with jitter 0.9 it is
    # 0.44 (3 seeds), where even thinning gives 0.19.
    cells = 96
    cv = {}
    for thinning in ("random", "even"):
        positions, kept = impulses(stipple(thinning, 0.15, jitter=0.9), (0, 0),
                                   (cells - 1, cells - 1))
        cv[thinning] = nearest_neighbour_cv(positions[kept], 0.0, cells)
    assert cv["random"] > 0.40
    assert cv["even"] < 0.5 * cv["random"]


# -- how many are kept -------------------------------------------------------------------------

@pytest.mark.parametrize("impulses_per_cell", [1, 4])
@pytest.mark.parametrize("density", DENSITIES)
def test_kept_fraction_is_the_density(density, impulses_per_cell):
    k = impulses_per_cell
    first = (-23, 17)
    # Random: each of the M candidates is kept independently with probability d, so the kept
    # fraction is binomial, within 4 standard deviations √(d(1 − d)/M).
    last = (first[0] + 95, first[1] + 95)
    _, kept = impulses(stipple("random", density, impulses_per_cell=k), first, last)
    assert abs(kept.mean() - density) <= 4.0 * np.sqrt(density * (1 - density) / kept.size)
    # Even: any TILE x TILE block of cells reads every rank r once, and impulse k of a cell is
    # kept when k + (r + ½)/TILE² < K d. For k < ⌊K d⌋ that holds for every r, for k > ⌊K d⌋
    # for none, and for k = ⌊K d⌋ for the ranks below TILE² (K d − k) − ½: the block keeps
    # K d TILE² impulses to within ½, with no randomness at all.
    last = (first[0] + TILE - 1, first[1] + TILE - 1)
    _, kept = impulses(stipple("even", density, impulses_per_cell=k), first, last)
    assert abs(kept.sum() - density * k * TILE * TILE) <= 0.5


def test_the_rank_tile_is_a_permutation():
    ranks = rank_tile()
    assert ranks.shape == (TILE, TILE)
    assert np.array_equal(np.sort(ranks.ravel()), np.arange(TILE * TILE))


# -- the preset key ----------------------------------------------------------------------------

def test_thinning_is_validated_and_round_trips():
    data = load_preset("terrazzo").to_dict()
    data.pop("thinning")
    assert preset_from_dict(data).thinning == "random"
    even = stipple("even", 0.3)
    assert preset_from_dict(even.to_dict()) == even
    data["thinning"] = "blue"
    with pytest.raises(FieldError) as error:
        preset_from_dict(data)
    assert error.value.field == "thinning"


def test_random_thinning_is_the_default_bit_for_bit(renderer):
    # "random" is the engine as it was: ξ is the first key's third hash number. Giving it
    # explicitly changes no byte, and the reference's kept impulses are exactly ξ < d.
    data = load_preset("terrazzo").to_dict()
    data.pop("thinning")
    implicit = renderer.render_texture(preset_from_dict(data), size=(40, 40))
    data["thinning"] = "random"
    explicit = renderer.render_texture(preset_from_dict(data), size=(40, 40))
    assert implicit.height.tobytes() == explicit.height.tobytes()
    assert implicit.albedo.tobytes() == explicit.albedo.tobytes()

    from stylize.engine.kernel_pack import seed_base
    from stylize.engine.reference import hash_unit, pcg3d

    preset = stipple("random", 0.3)
    _, kept = impulses(preset, (0, 0), (31, 31))
    ys, xs = np.mgrid[0:32, 0:32]
    z = np.full(xs.size, seed_base(preset.seed), np.uint32)
    xi = hash_unit(pcg3d(xs.ravel().astype(np.uint32), ys.ravel().astype(np.uint32), z)[2])
    assert np.array_equal(kept, xi < 0.3)
