"""Tests for stylize.photo.analysis on synthetic images with known answers."""

import numpy as np
import pytest

from stylize.photo import analysis as A
from stylize.photo import cues as C

# Float32 bounds of the orientation range [-pi/2, pi/2).
HALF_PI32 = np.float32(np.pi / 2)

# Stripe period (pixels) used by the orientation tests.
PERIOD = 12.0

# Pixels of each image border excluded from "interior" checks: the Sobel / Gaussian
# footprint (3 sigma = 6 px) reflects at the border, and the edge-aware smoothing carries
# that disturbance a little further inwards.
MARGIN = 16


def orientation_error(a, b):
    """|a - b| for pi-periodic orientations, in radians, in [0, pi/2]."""
    return np.abs(np.mod(np.asarray(a, np.float64) - b + np.pi / 2, np.pi) - np.pi / 2)


def sobel_bias_deg(tangent_deg, period):
    """Direction error of the 3x3 Sobel gradient on a sampled plane wave, in degrees.

    For f = cos(kx x + ky y) the 1/8-scaled Sobel pair (central difference along one axis,
    [1, 2, 1] / 4 smoothing along the other) measures
        (sin kx (1 + cos ky) / 2, sin ky (1 + cos kx) / 2)   instead of   (kx, ky),
    so its direction is off by a known amount that depends on the stripe angle and period:
    0 at multiples of 45 deg, and at most 0.33 deg for a 12 px period. Gaussian integration
    and any smoothing of a UNIFORM orientation field do not change the direction, so this is
    the whole expected error for straight sinusoidal stripes away from the borders.
    """
    normal = np.deg2rad(tangent_deg) + np.pi / 2
    k = 2 * np.pi / period
    kx, ky = k * np.cos(normal), k * np.sin(normal)
    measured = np.arctan2(np.sin(ky) * (1 + np.cos(kx)), np.sin(kx) * (1 + np.cos(ky)))
    return np.rad2deg(orientation_error(measured, normal))


MAX_SOBEL_BIAS_DEG = max(sobel_bias_deg(t, PERIOD) for t in np.linspace(0.0, 180.0, 721))


def luminance_from_lightness(light):
    """Inverse of A.lightness on its cube-root branch (L*/100 > 0.08)."""
    return (((np.asarray(light, np.float64) + 0.16) / 1.16) ** 3).astype(np.float32)


def stripes(tangent_deg, shape=(128, 128), period=PERIOD):
    """Straight stripes running along ``tangent_deg`` (from +x toward +y, rows down).

    The intensity varies only across the stripes, along the normal (-sin t, cos t). The
    profile is sinusoidal in CIE lightness, the quantity the analysis differentiates, so
    there is a single spatial frequency and the Sobel bias above applies exactly.
    """
    t = np.deg2rad(tangent_deg)
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    across = -np.sin(t) * x + np.cos(t) * y
    return luminance_from_lightness(0.5 + 0.4 * np.cos(2 * np.pi * across / period))


def interior(a, margin=MARGIN):
    return a[margin:-margin, margin:-margin]


def check_map(m, shape):
    assert m.shape == shape
    assert m.dtype == np.float32
    assert m.flags.c_contiguous
    assert np.isfinite(m).all()


# --- luminance and structure tensor -------------------------------------------------------


def test_luminance_rec709_weights():
    rgb = np.zeros((2, 3, 3), np.float32)
    rgb[0, 0] = (1, 0, 0)
    rgb[0, 1] = (0, 1, 0)
    rgb[0, 2] = (0, 0, 1)
    rgb[1, :] = 1.0
    lum = A.luminance(rgb)
    check_map(lum, (2, 3))
    np.testing.assert_allclose(lum[0], [0.2126, 0.7152, 0.0722], rtol=1e-6)
    np.testing.assert_allclose(lum[1], 1.0, rtol=1e-6)


def test_luminance_rejects_wrong_shape():
    with pytest.raises(ValueError):
        A.luminance(np.zeros((4, 4), np.float32))


def test_structure_tensor_of_a_linear_ramp_is_exact():
    # Sobel / 8 is exact on linear functions, so <Ix^2> = a^2, <Iy^2> = b^2, <Ix Iy> = ab.
    a, b = 0.01, -0.003
    y, x = np.mgrid[0:64, 0:80].astype(np.float32)
    j11, j22, j12 = A.structure_tensor(a * x + b * y + 0.5, sigma=2.0)
    for j in (j11, j22, j12):
        check_map(j, (64, 80))
    np.testing.assert_allclose(interior(j11), a * a, rtol=1e-3)
    np.testing.assert_allclose(interior(j22), b * b, rtol=1e-3)
    np.testing.assert_allclose(interior(j12), a * b, rtol=1e-3)


# --- orientation --------------------------------------------------------------------------


@pytest.mark.parametrize("tangent_deg", [0.0, 10.0, 30.0, 60.0, 90.0, 135.0, 157.5])
def test_stripes_tangent_angle(tangent_deg):
    angle, coherence = A.orientation_field(stripes(tangent_deg))
    check_map(angle, (128, 128))
    check_map(coherence, (128, 128))
    assert angle.min() >= -HALF_PI32 and angle.max() < HALF_PI32
    # Tolerance: the predicted Sobel bias for this angle (see sobel_bias_deg; <= 0.33 deg)
    # plus 0.1 deg for the border disturbance that the smoothing carries past MARGIN
    # (measured <= 0.06 deg) and float32 round-off.
    tol = sobel_bias_deg(tangent_deg, PERIOD) + 0.1
    err = np.rad2deg(orientation_error(interior(angle), np.deg2rad(tangent_deg)))
    assert err.max() <= tol, (err.max(), tol)
    assert interior(coherence).min() > 0.99


def test_angle_sign_convention_rows_down():
    # A dark-to-bright step across columns is a vertical edge: tangent along y, i.e. +-pi/2
    # (returned as -pi/2). The same step across rows is a horizontal edge: tangent 0.
    step = np.zeros((64, 64), np.float32)
    step[:, 32:] = 1.0
    vertical, _ = A.orientation_field(step)
    horizontal, _ = A.orientation_field(np.ascontiguousarray(step.T))
    assert np.allclose(vertical[:, 28:36], -HALF_PI32, atol=1e-3)
    assert np.allclose(horizontal[28:36, :], 0.0, atol=1e-3)
    # A stripe pattern running down-right (toward +x and +y) has tangent +45 deg.
    down_right, _ = A.orientation_field(stripes(45.0))
    assert np.rad2deg(np.median(interior(down_right))) == pytest.approx(45.0, abs=0.1)


def rings(n=256, period=PERIOD):
    cx, cy = 127.3, 128.6  # off the pixel grid, so no symmetry of the sampling helps
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    r = np.hypot(x - cx, y - cy)
    tangent = np.arctan2(y - cy, x - cx) + np.pi / 2
    lum = luminance_from_lightness(0.5 + 0.4 * np.cos(2 * np.pi * r / period))
    # Away from the centre (rings of low curvature) and off the border.
    mask = (r > 2 * period) & (r < n / 2 - 8)
    return lum, tangent, mask


def test_rings_tangent_perpendicular_to_radius_unsmoothed():
    lum, tangent, mask = rings()
    angle, _ = A.orientation_field(lum, smoothing=0, flow=0, min_coherence=0)
    err = np.rad2deg(orientation_error(angle, tangent))[mask]
    # Gaussian integration of the tensor over a ring is symmetric about the radius through
    # the pixel, so the only bias is Sobel's (<= MAX_SOBEL_BIAS_DEG); 0.1 deg spare covers
    # the rings' residual curvature inside the 2 px integration window.
    assert np.median(err) <= MAX_SOBEL_BIAS_DEG + 0.1


def test_rings_tangent_perpendicular_to_radius_default():
    lum, tangent, mask = rings()
    angle, coherence = A.orientation_field(lum)
    err = np.rad2deg(orientation_error(angle, tangent))[mask]
    # The edge-aware smoothing filters rows and columns separately, which is not exactly
    # symmetric along curved rings (see _edge_aware_smooth); measured median 0.5 deg,
    # 95th percentile 3.6 deg. Allow twice that.
    assert np.median(err) <= 1.0
    assert np.percentile(err, 95) <= 7.0
    assert np.median(coherence[mask]) > 0.95


@pytest.mark.parametrize("value", [0.0, 0.3, 1.0])
def test_constant_image_has_zero_coherence_and_defined_angle(value):
    angle, coherence = A.orientation_field(np.full((40, 70), value, np.float32))
    check_map(angle, (40, 70))
    check_map(coherence, (40, 70))
    assert np.all(coherence == 0.0)
    assert np.all(angle == 0.0)


def test_noise_has_low_coherence():
    rng = np.random.default_rng(3)
    angle, coherence = A.orientation_field(rng.random((96, 96), dtype=np.float32))
    check_map(angle, (96, 96))
    assert 0.0 <= coherence.min() and coherence.max() <= 1.0
    assert np.median(coherence) < 0.3


def test_orientation_flows_into_flat_regions():
    # A bright disc on a noisy flat background: far from the disc the only structure is the
    # disc's outline, so the strokes there should still run roughly around it.
    n = 256
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    r = np.hypot(x - 127.5, y - 127.5)
    rng = np.random.default_rng(1)
    lum = (np.where(r < 50, 0.6, 0.1) + rng.normal(0.0, 0.002, (n, n))).astype(np.float32)
    tangent = np.arctan2(y - 127.5, x - 127.5) + np.pi / 2
    far = (r > 80) & (r < 120)
    filled, _ = A.orientation_field(lum)
    unfilled, _ = A.orientation_field(lum, flow=0, min_coherence=0)
    err_filled = np.rad2deg(np.median(orientation_error(filled, tangent)[far]))
    err_unfilled = np.rad2deg(np.median(orientation_error(unfilled, tangent)[far]))
    # Noise alone gives ~45 deg (uniform orientation errors); the fill gets close.
    assert err_filled < 10.0 < err_unfilled


def test_working_resolution_keeps_angle_and_size():
    # 256 px image analysed at 64 px: the 48 px period becomes 12 px, as in the other tests,
    # and the result is resized back (as a vector field) to the input size.
    lum = stripes(30.0, shape=(256, 200), period=4 * PERIOD)
    angle, coherence = A.orientation_field(lum, max_side=64)
    check_map(angle, (256, 200))
    check_map(coherence, (256, 200))
    err = np.rad2deg(orientation_error(interior(angle, 4 * MARGIN), np.deg2rad(30.0)))
    assert err.max() <= sobel_bias_deg(30.0, PERIOD) + 0.1


def test_nan_input_gives_finite_output():
    lum = stripes(30.0, shape=(64, 64))
    lum[10:20, 10:20] = np.nan
    lum[30, 30] = np.inf
    angle, coherence = A.orientation_field(lum)
    check_map(angle, (64, 64))
    check_map(coherence, (64, 64))


# --- detail scale -------------------------------------------------------------------------


def half_textured(kind, shape=(128, 256)):
    h, w = shape
    lum = np.full(shape, 0.2, np.float32)
    if kind == "checker":
        y, x = np.mgrid[0:h, 0 : w // 2]
        lum[:, : w // 2] = np.where((x // 4 + y // 4) % 2 == 0, 0.05, 0.6)
    else:
        lum[:, : w // 2] = np.random.default_rng(5).random((h, w // 2), dtype=np.float32)
    return lum


@pytest.mark.parametrize("kind", ["checker", "noise"])
def test_detail_scale_small_on_texture_large_on_flat(kind):
    small, large = 0.5, 2.0
    scale = C.detail_scale(half_textured(kind), small=small, large=large)
    check_map(scale, (128, 256))
    assert scale.min() >= small and scale.max() <= large
    span = large - small
    assert np.median(scale[:, 8:100]) < small + 0.1 * span
    assert np.median(scale[:, 156:248]) > large - 0.1 * span
    # Smooth: no jumps between neighbouring pixels, even at the texture boundary.
    assert np.abs(np.diff(scale, axis=1)).max() < 0.1 * span


def test_detail_scale_flat_image_is_large():
    scale = C.detail_scale(np.full((30, 50), 0.4, np.float32), small=0.25, large=3.0)
    check_map(scale, (30, 50))
    np.testing.assert_allclose(scale, 3.0)


# --- density maps -------------------------------------------------------------------------


def test_luminance_density_monotone_and_bounded():
    ramp = np.linspace(0.0, 1.0, 256, dtype=np.float32).reshape(1, -1)
    dense = C.luminance_density(ramp)
    check_map(dense, (1, 256))
    assert dense.min() >= 0.0 and dense.max() <= 1.0
    assert np.all(np.diff(dense[0]) < 0)
    assert dense[0, 0] == pytest.approx(1.0) and dense[0, -1] == pytest.approx(0.0, abs=1e-6)
    light = C.luminance_density(ramp, invert=False)
    assert np.all(np.diff(light[0]) > 0)
    # Perceptual: 18 % grey (L* = 50) gets mid density, not 1 - 0.18.
    mid = C.luminance_density(np.array([[0.184]], np.float32))
    assert mid[0, 0] == pytest.approx(0.5, abs=0.01)
    squared = C.luminance_density(ramp, gamma=2.0)
    np.testing.assert_allclose(squared, dense**2, atol=1e-6)


def test_luminance_density_clips_out_of_range():
    dense = C.luminance_density(np.array([[-0.5, 2.0, np.nan]], np.float32))
    check_map(dense, (1, 3))
    assert dense.min() >= 0.0 and dense.max() <= 1.0


@pytest.mark.parametrize("method", ["fine_grained", "spectral_residual"])
def test_saliency_density_range_and_shape(method):
    # A clean background: spectral residual rates fine noise as salient too.
    rgb = np.full((120, 160, 3), 0.18, np.float32)
    rgb[40:70, 60:100] = (0.8, 0.05, 0.05)
    sal = C.saliency_density(rgb, method=method)
    check_map(sal, (120, 160))
    assert sal.min() >= 0.0 and sal.max() <= 1.0
    assert sal.max() == pytest.approx(1.0, abs=1e-3)
    # The red patch (with its outline) stands out from the far background.
    assert sal[35:75, 55:105].mean() > sal[:, :30].mean()


@pytest.mark.parametrize("method", ["fine_grained", "spectral_residual"])
def test_saliency_density_constant_image_is_zero(method):
    sal = C.saliency_density(np.full((50, 60, 3), 0.5, np.float32), method=method)
    check_map(sal, (50, 60))
    assert np.all(sal == 0.0)


def test_saliency_density_large_input_uses_working_resolution():
    rgb = np.random.default_rng(2).random((300, 700, 3), dtype=np.float32)
    sal = C.saliency_density(rgb, max_side=128)
    check_map(sal, (300, 700))
    assert sal.min() >= 0.0 and sal.max() <= 1.0


# --- resizing -----------------------------------------------------------------------------


def test_resize_map_area_down_linear_up():
    checker = (np.indices((64, 64)).sum(axis=0) % 2).astype(np.float32)
    down = A.resize_map(checker, (16, 16))
    check_map(down, (16, 16))
    np.testing.assert_allclose(down, 0.5, atol=1e-6)  # area averaging: no aliasing
    ramp = np.linspace(0, 1, 8, dtype=np.float32).reshape(1, -1).repeat(4, axis=0)
    up = A.resize_map(ramp, (32, 16))
    check_map(up, (16, 32))
    assert np.all(np.diff(up[0]) >= 0) and up.min() >= 0.0 and up.max() <= 1.0
    multi = A.resize_map(np.zeros((10, 12, 3), np.float32), (6, 5))
    assert multi.shape == (5, 6, 3)
    single = A.resize_map(np.zeros((10, 12, 1), np.float32), (24, 20))
    assert single.shape == (20, 24, 1)


def test_resize_angle_no_wrap_artifacts_near_vertical():
    # 89 deg and -89 deg are 2 deg apart as orientations; interpolating the angle itself
    # would produce ~0 deg (horizontal) along their boundary.
    angle = np.full((64, 64), np.deg2rad(89.0), np.float32)
    angle[:, 30:] = np.deg2rad(-89.0)  # not on a 4 px block boundary, so blocks mix
    angle[::7, ::5] = np.deg2rad(-89.0)
    for size in [(16, 16), (13, 29), (200, 150)]:
        out = A.resize_angle(angle, size)
        check_map(out, (size[1], size[0]))
        assert out.min() >= -HALF_PI32 and out.max() < HALF_PI32
        err = np.rad2deg(orientation_error(out, np.pi / 2))
        assert err.max() <= 1.0 + 1e-3  # every value lies between the two inputs
    naive = A.resize_map(angle, (16, 16))
    assert np.rad2deg(np.abs(naive).min()) < 45.0  # the artefact resize_angle avoids


def test_resize_angle_constant_and_weights():
    angle = np.full((20, 30), np.deg2rad(-90.0), np.float32)
    out = A.resize_angle(angle, (60, 40))
    assert np.rad2deg(orientation_error(out, np.pi / 2)).max() < 1e-3
    # A zero-weight pixel does not pull its neighbours.
    mixed = np.zeros((4, 4), np.float32)
    mixed[0, 0] = np.deg2rad(60.0)
    weight = np.ones((4, 4), np.float32)
    weight[0, 0] = 0.0
    out = A.resize_angle(mixed, (2, 2), weight=weight)
    np.testing.assert_allclose(out, 0.0, atol=1e-6)
    zero = A.resize_angle(mixed, (2, 2), weight=np.zeros((4, 4), np.float32))
    np.testing.assert_allclose(zero, 0.0)
