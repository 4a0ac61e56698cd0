// Local spot noise, its contract with the CPU: the compile options and their defaults, the
// constants every part of the engine shares, the uniforms stylize.renderer (bind_noise) and
// stylize.live set by name, and LcsnSample, what lcsn_evaluate (lib/lcsn.glsl) returns.
// Everything is in *noise space* (one grid cell is one unit) unless a comment says otherwise;
// kernel units are noise units before an impulse's scale s.
//
// Options (set with #define before inclusion; the loader injects them after #version):
//   LCSN_FILTER   1: convolve every Gaussian with the pixel footprint (default), 0: point sample
//   LCSN_PAVIE    1: Pavie et al. 2016's homogeneous 3x3 form (paper §3), unfiltered baseline
//   LCSN_CULLING  1: skip impulses and Gaussians whose support cannot reach the point
//   LCSN_COUNT    1: count the Gaussians actually evaluated (benchmarks)
//   LCSN_CONTROLS 1: read the control maps (default), 0: constants only, no texture lookups
//   LCSN_SLOPES   1: also accumulate the slopes of Eqs. 7-8 (default), 0: height and albedo
//                 only, slope stays 0 (the paper's Fig. 5 variants "without partials")
//   LCSN_MOMENTS  1: also the slope covariance the footprint hides (LcsnSample.slope_covariance)
//                 for filtered normal shading (default 0); needs LCSN_SLOPES, and is 0
//                 unless LCSN_FILTER (a point footprint hides nothing)
//   LCSN_LOBE_SHARE 1: with LCSN_MOMENTS, also the fourth moments behind the two-part lobe's
//                 share (LcsnSample.slope_excess; default 1, 0 for one Gaussian lobe)
//   LCSN_SPOT_PAIRS 1: with LCSN_MOMENTS, also the slope cross terms between overlapping spots
//                 (lib/lcsn_pairs.glsl; default 0: each spot's own covariance only)
//   LCSN_ADVECTED 1: noise sampled at coordinates carried along a video's motion: the entry
//                 point sets, per pixel, the affine map from noise space to control uv and
//                 the turn added to the rotation map (lcsn_control_matrix, _offset, _turn in
//                 lib/lcsn_controls.glsl), and the maps are read bilinearly (default 0:
//                 u_control_from_noise for every pixel, nearest texels)

#ifndef LCSN_MAX_GAUSSIANS
#define LCSN_MAX_GAUSSIANS 16
#endif
#ifndef LCSN_FILTER
#define LCSN_FILTER 1
#endif
#ifndef LCSN_PAVIE
#define LCSN_PAVIE 0
#endif
#ifndef LCSN_CULLING
#define LCSN_CULLING 1
#endif
#ifndef LCSN_COUNT
#define LCSN_COUNT 0
#endif
#ifndef LCSN_SLOPES
#define LCSN_SLOPES 1
#endif
#ifndef LCSN_MOMENTS
#define LCSN_MOMENTS 0
#endif
#ifndef LCSN_CONTROLS
#define LCSN_CONTROLS 1
#endif
#ifndef LCSN_ADVECTED
#define LCSN_ADVECTED 0
#endif
#ifndef LCSN_SPOT_PAIRS
#define LCSN_SPOT_PAIRS 0
#endif
#ifndef LCSN_LOBE_SHARE
#define LCSN_LOBE_SHARE LCSN_MOMENTS
#endif
#if (LCSN_MAX_GAUSSIANS & (LCSN_MAX_GAUSSIANS - 1)) != 0
#error "LCSN_MAX_GAUSSIANS must be a power of two (the Gaussian loop masks its index with it)"
#endif
#if LCSN_MOMENTS && !LCSN_SLOPES
#error "LCSN_MOMENTS needs LCSN_SLOPES"
#endif
#if (LCSN_SPOT_PAIRS || LCSN_LOBE_SHARE) && !LCSN_MOMENTS
#error "LCSN_SPOT_PAIRS and LCSN_LOBE_SHARE need LCSN_MOMENTS"
#endif

// A Gaussian's support ends at 4.5 standard deviations: what is cut is below
// exp(-10.125) = 4.0e-5 of its amplitude and its slope below 4.5 exp(-10.125) / exp(-½)
// = 3.0e-4 of its steepest slope, so windows and culling change no visible value (at 4σ the
// slope would keep 2.2e-3).
#define LCSN_REACH_SIGMAS 4.5
// Below this far-field contrast factor the pixel is the local mean to 1e-3 of the noise's
// standard deviation, and nothing is evaluated.
#define LCSN_FAR_FIELD_SKIP 1e-3
#define LCSN_PI 3.14159265358979

// Side of the blue-noise rank tile of even thinning, cells (stylize.thinning.TILE).
#define LCSN_THINNING_TILE 64

// Bits of u_control_flags: which control maps are bound (lib/lcsn_controls.glsl).
#define LCSN_CONTROL_ROTATION 1
#define LCSN_CONTROL_SCALE 2
#define LCSN_CONTROL_DENSITY 4
#define LCSN_CONTROL_RANDOMNESS 8
#define LCSN_CONTROL_COLOR 16
#define LCSN_CONTROL_JITTER 32

// The kernel, packed on the CPU by stylize.model.KernelPack.
uniform int u_gaussian_count;                      // N, at most LCSN_MAX_GAUSSIANS
uniform vec4 u_gauss_mean_amp[LCSN_MAX_GAUSSIANS]; // μ_j.xy, λ_j, |μ_j| + 4.5σmax_j (kernel units)
uniform vec4 u_gauss_cov[LCSN_MAX_GAUSSIANS];      // Σ_j (xx, xy, yy), σmax_j²
uniform vec4 u_gauss_inv[LCSN_MAX_GAUSSIANS];      // Σ_j⁻¹ (a, b, c), √|Σ_j|
uniform vec4 u_gauss_color[LCSN_MAX_GAUSSIANS];    // linear rgb of the Gaussian, unused
#if LCSN_PAVIE
uniform mat3 u_pavie_inverse[LCSN_MAX_GAUSSIANS];  // V_j⁻¹ = (M R S)^-T (M R S)^-1, paper Eq. 2
#endif

// The impulse distribution.
uniform int u_impulses_per_cell;
uniform uint u_seed_base;
uniform float u_density;             // keep probability, 0..1
uniform float u_jitter;              // 0: cell centre, 1: uniform in the cell
uniform vec2 u_weight_range;         // w ~ U[min, max]
uniform float u_rotation;            // φ0, radians
uniform int u_rotation_mirror;       // 1: φ -> -φ in odd cells (cell.x + cell.y odd), Fig. 6
uniform float u_rotation_randomness; // φ += randomness · π · U[-1, 1]
uniform int u_thinning_even;         // 1: the density test ranks cells by u_thinning_ranks
uniform uvec2 u_thinning_offset;     // where cell (0, 0) reads it, 0..LCSN_THINNING_TILE-1
uniform float u_scale;               // s0
uniform float u_scale_randomness;    // s = s0 · 2^(randomness · U[-1, 1])
uniform vec3 u_background;           // linear rgb albedo where no spot lies

// Derived on the CPU (stylize.model.KernelPack) for windows and the far field.
uniform float u_kernel_reach;        // max_j (|μ_j| + 4.5σmax_j), kernel units
uniform float u_scale_max;           // largest s any impulse can have
uniform float u_footprint_limit;     // σ_c²: footprints are evaluated exactly up to this variance
uniform float u_kernel_variance;     // effective isotropic kernel variance, kernel units
uniform float u_mean_height_unit;    // Σ_j λ_j 2π √|Σ_j|
uniform vec3 u_mean_albedo_unit;     // Σ_j c_j λ_j 2π √|Σ_j|
uniform float u_mean_weight;         // E[w]
uniform float u_scale_square_factor; // E[s²] / s0²

// Control maps: images aligned with the output, sampled (nearest texel) at impulse positions.
uniform int u_control_flags;         // LCSN_CONTROL_* bits of the maps present
uniform sampler2D t_control_params;  // rotation (added, rad), scale (x), density (x), randomness
uniform sampler2D t_control_color;   // spot colour (x, linear rgb), jitter
uniform vec4 u_control_from_noise;   // control uv = p * xy + zw
#if LCSN_ADVECTED
uniform vec2 u_spot_variation;       // std of ln of a spot's colour factor: shared, per channel
#endif
#if LCSN_MOMENTS
// Far-field slope variance per axis per unit impulse intensity, E[w²] Σ_j ½ tr ∫∇g_j∇g_jᵀ
// (stylize.mesh.moments.stationary_slope_variance_unit; set by the caller, not bind_noise).
uniform float u_slope_moment_unit;
// Far-field Σ_i G(C_i)(1/a_i - 1) (LcsnSample.slope_excess) per unit impulse intensity at scale 1
// (stylize.mesh.moments.stationary_slope_excess_unit; set by the caller).
uniform float u_slope_excess_unit;
// Measured over modelled excess (stylize.mesh.moments.MeasuredSlopes.excess_scale): the window's
// sum of independently placed spots' excesses is scaled by it, so that it tends to the noise's
// own fourth moment far away, whatever the arrangement of the impulses.
uniform float u_slope_excess_scale;
#endif

// Even thinning's void-and-cluster ranks 0..TILE²-1 (stylize.thinning), row by row, two 16-bit
// ranks per uint (low half first): a uniform block, not a texture, because a texel fetch in
// the impulse walk slowed llvmpipe down even where the uniform branch skipped it (stipple
// renders about 10 % slower with random thinning; this block a few %).
layout(std140) uniform LcsnThinningRanks {
    uvec4 u_thinning_ranks[LCSN_THINNING_TILE * LCSN_THINNING_TILE / 8];
};

struct LcsnSample {
    float height;
    vec3 albedo;
    vec2 slope;      // ∂h/∂p in noise space
    float evaluated; // Gaussians evaluated (LCSN_COUNT), else 0
#if LCSN_MOMENTS
    vec3 slope_covariance; // Cov over the footprint of ∂h/∂p (xx, xy, yy), noise space
    float slope_excess;    // Σ_i G(C_i)(1/a_i - 1): the slopes' fourth moment beyond a Gaussian's
#endif
};
