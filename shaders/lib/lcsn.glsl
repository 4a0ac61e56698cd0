// Local spot noise: Cavalier, Gilet, Ghazanfarpour 2019, "Local Spot Noise for Procedural
// Surface Details Synthesis", Eq. 4, with the analytic footprint filter of Eqs. 5-6, the
// slopes of Eqs. 7-8 and a far field the paper leaves open (see ../shared/MATH.md).
//
// Everything is in *noise space*: one grid cell is one unit. A kernel is a sum of N elliptical
// Gaussians given in kernel units; impulse i rotates the whole kernel by φ_i and scales it by
// s_i, so in noise space μ'_j = s R(φ) μ_j and Σ'_j = s² R(φ) Σ_j R(φ)ᵀ. Rather than building
// Σ'_j per impulse, the shading point is moved into the kernel frame once per impulse
// (q = R(-φ)(p - x_i)/s, footprint likewise) and every Gaussian is evaluated there.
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

#include "lib/hash.glsl"
#include "lib/gauss.glsl"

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
#if (LCSN_MAX_GAUSSIANS & (LCSN_MAX_GAUSSIANS - 1)) != 0
#error "LCSN_MAX_GAUSSIANS must be a power of two (the Gaussian loop masks its index with it)"
#endif
#if LCSN_MOMENTS && !LCSN_SLOPES
#error "LCSN_MOMENTS needs LCSN_SLOPES"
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

#define LCSN_CONTROL_ROTATION 1
#define LCSN_CONTROL_SCALE 2
#define LCSN_CONTROL_DENSITY 4
#define LCSN_CONTROL_RANDOMNESS 8
#define LCSN_CONTROL_COLOR 16
#define LCSN_CONTROL_JITTER 32

// The kernel, packed on the CPU by stylize.model.KernelPack.
uniform int u_gaussian_count;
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
uniform float u_scale;               // s0
uniform float u_scale_randomness;    // s = s0 · 2^(randomness · U[-1, 1])
uniform vec3 u_background;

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
uniform int u_control_flags;
uniform sampler2D t_control_params;  // rotation (added, rad), scale (x), density (x), randomness
uniform sampler2D t_control_color;   // spot colour (x, linear rgb), jitter
uniform vec4 u_control_from_noise;   // control uv = p * xy + zw
#if LCSN_MOMENTS
// Far-field slope variance per axis per unit impulse intensity, E[w²] Σ_j ½ tr ∫∇g_j∇g_jᵀ
// (stylize.mesh.moments.stationary_slope_variance_unit; set by the caller, not bind_noise).
uniform float u_slope_moment_unit;
#endif

struct LcsnSample {
    float height;
    vec3 albedo;
    vec2 slope;      // ∂h/∂p in noise space
    float evaluated; // Gaussians evaluated (LCSN_COUNT), else 0
#if LCSN_MOMENTS
    vec3 slope_covariance; // Cov over the footprint of ∂h/∂p (xx, xy, yy), noise space
#endif
};

#if LCSN_MOMENTS
// Cov_P[∇g] = E_P[∇g∇gᵀ] - ∇(g⊛k_P)∇(g⊛k_P)ᵀ for one Gaussian (λ, Σ) at offset e from its
// mean, footprint Σ_P: the slope variance filtering hides. stylize/mesh/moments.py derives
// E_P[∇g∇gᵀ] = ¼λ²√(|S|/|W|) exp(-½eᵀW⁻¹e)(S⁻¹Σ_P W⁻¹ + W⁻¹eeᵀW⁻¹), S = Σ/2, W = S + Σ_P,
// and tests/test_mesh_moments.py checks it by quadrature. `mean_gradient` is the filtered
// gradient already computed. Float32: the rank-one parts cancel to ~1e-7 of g²|Σ⁻¹e|².
vec3 lcsn_slope_covariance(vec2 e, float amplitude, vec3 cov, vec3 inverse_cov,
                           float sqrt_det_cov, vec3 footprint, vec2 mean_gradient)
{
    vec3 widened = 0.5 * cov + footprint;
    float det = gauss_det(widened);
    vec3 widened_inverse = vec3(widened.z, -widened.y, widened.x) / det;
    vec2 we = gauss_apply(widened_inverse, e);
    // ¼ λ² √|Σ/2| / √|W|, with √|Σ/2| = ½ √|Σ|.
    float scale = 0.125 * amplitude * amplitude * sqrt_det_cov * inversesqrt(det)
                  * gauss_falloff(dot(e, we));
    // S⁻¹ - W⁻¹ = S⁻¹ Σ_P W⁻¹ (S⁻¹ = 2Σ⁻¹): this product form does not cancel for small Σ_P.
    mat2 hidden = 2.0 * mat2(inverse_cov.x, inverse_cov.y, inverse_cov.y, inverse_cov.z)
                  * mat2(footprint.x, footprint.y, footprint.y, footprint.z)
                  * mat2(widened_inverse.x, widened_inverse.y, widened_inverse.y,
                         widened_inverse.z);
    vec3 second = scale * (vec3(hidden[0][0], 0.5 * (hidden[0][1] + hidden[1][0]), hidden[1][1])
                           + vec3(we.x * we.x, we.x * we.y, we.y * we.y));
    return second - vec3(mean_gradient.x * mean_gradient.x, mean_gradient.x * mean_gradient.y,
                         mean_gradient.y * mean_gradient.y);
}
#endif

ivec2 lcsn_control_texel(sampler2D map, vec2 p)
{
    ivec2 size = textureSize(map, 0);
    vec2 uv = p * u_control_from_noise.xy + u_control_from_noise.zw;
    return clamp(ivec2(floor(uv * vec2(size))), ivec2(0), size - 1);
}

// (rotation offset, scale factor, density factor, rotation randomness) at noise position p.
vec4 lcsn_control_params(vec2 p)
{
    vec4 params = vec4(0.0, 1.0, 1.0, u_rotation_randomness);
#if LCSN_CONTROLS
    if ((u_control_flags & (LCSN_CONTROL_ROTATION | LCSN_CONTROL_SCALE | LCSN_CONTROL_DENSITY
                            | LCSN_CONTROL_RANDOMNESS)) != 0) {
        vec4 texel = texelFetch(t_control_params, lcsn_control_texel(t_control_params, p), 0);
        if ((u_control_flags & LCSN_CONTROL_ROTATION) != 0) params.x = texel.x;
        if ((u_control_flags & LCSN_CONTROL_SCALE) != 0) params.y = texel.y;
        if ((u_control_flags & LCSN_CONTROL_DENSITY) != 0) params.z = texel.z;
        if ((u_control_flags & LCSN_CONTROL_RANDOMNESS) != 0) params.w = texel.w;
    }
#endif
    return params;
}

// (spot colour factor, jitter) at noise position p.
vec4 lcsn_control_color(vec2 p)
{
    vec4 color = vec4(1.0, 1.0, 1.0, u_jitter);
#if LCSN_CONTROLS
    if ((u_control_flags & (LCSN_CONTROL_COLOR | LCSN_CONTROL_JITTER)) != 0) {
        vec4 texel = texelFetch(t_control_color, lcsn_control_texel(t_control_color, p), 0);
        if ((u_control_flags & LCSN_CONTROL_COLOR) != 0) color.rgb = texel.rgb;
        if ((u_control_flags & LCSN_CONTROL_JITTER) != 0) color.a = texel.a;
    }
#endif
    return color;
}

// Impulse k of a cell draws its uniform random numbers from two keys, (cell, seed + 2k) for its
// position (xy) and density test (z), and (cell, seed + 2k + 1) for its weight (x), rotation
// (y) and scale (z), each hashed with pcg3d. This is pcg3d's first step (its LCG) for the first
// key; the second key's is this plus LCSN_LCG_STEP, the next impulse's plus 2 LCSN_LCG_STEP:
// the same bits for three multiplies fewer per key. Negative cells wrap to large unsigned
// values, as uint32 does in numpy (stylize/reference.py).
#define LCSN_LCG_STEP 1664525u
uvec3 lcsn_impulse_lcg(ivec2 cell, int k)
{
    return uvec3(uvec2(cell), u_seed_base + uint(2 * k)) * LCSN_LCG_STEP + 1013904223u;
}

// One impulse of a window, with what its evaluation needs.
struct LcsnImpulse {
    ivec2 cell;
    vec2 position; // noise space
    vec4 control;  // lcsn_control_params at the position
    vec3 random;   // the second key's numbers: weight, rotation, scale
    float scale;   // s
};

// Impulse `index` of the window whose first cell is `first` and which is `columns` cells wide,
// index = (row · columns + column) · n + k. Decoded in floats, not with integer division
// (which SIMD CPUs scalarise): (index + ½)/n lies ½/n from the nearest integer, far beyond
// float32's error (compilers may multiply by 1/n), so the floor is exact for index < 2^22.
LcsnImpulse lcsn_window_impulse(int index, ivec2 first, int columns)
{
    LcsnImpulse impulse;
    int cell_index = int((float(index) + 0.5) / float(u_impulses_per_cell));
    int k = index - cell_index * u_impulses_per_cell;
    int row = int((float(cell_index) + 0.5) / float(columns));
    impulse.cell = first + ivec2(cell_index - row * columns, row);
    vec2 corner = vec2(impulse.cell);
    uvec3 lcg = lcsn_impulse_lcg(impulse.cell, k);
    vec3 r0 = hash_unit3(hash_pcg3d_from_lcg(lcg));
    impulse.position = corner + 0.5 + lcsn_control_color(corner + 0.5).a * (r0.xy - 0.5);
    impulse.control = lcsn_control_params(impulse.position);
    impulse.random = hash_unit3(hash_pcg3d_from_lcg(lcg + uvec3(0u, 0u, LCSN_LCG_STEP)));
    impulse.scale = u_scale * impulse.control.y
                    * exp2(u_scale_randomness * (2.0 * impulse.random.z - 1.0));
    return impulse;
}

// Clears the lowest set bit of a 128-bit mask (x holds bits 0-31) and returns its index;
// the mask must not be 0.
int lcsn_take_lowest_bit(inout uvec4 mask)
{
    int word = mask.x != 0u ? 0 : (mask.y != 0u ? 1 : (mask.z != 0u ? 2 : 3));
    uint bits = mask[word];
    mask[word] = bits & (bits - 1u);
    return 32 * word + findLSB(bits);
}

// Noise value, albedo and slope at noise position p, for a pixel footprint of covariance
// `footprint` (noise units², Σ_P = σ² J Jᵀ with σ = 0.5 pixel; ignored when LCSN_FILTER is 0).
LcsnSample lcsn_evaluate(vec2 p, vec3 footprint)
{
#if LCSN_MOMENTS
    LcsnSample result = LcsnSample(0.0, vec3(0.0), vec2(0.0), 0.0, vec3(0.0));
#else
    LcsnSample result = LcsnSample(0.0, vec3(0.0), vec2(0.0), 0.0);
#endif

    // Far field (MATH.md): footprints wider than the window can cover are evaluated at the
    // clamped size σ_c², then the deviation from the analytic local mean is scaled by the
    // ratio of standard deviations the wider footprint would leave, computed for an
    // isotropic kernel of the same variance. Mean exact; contrast -> 0 as the footprint grows.
#if LCSN_FILTER
    vec3 clamped = gauss_clamp_eigenvalues(footprint, u_footprint_limit);
#else
    vec3 clamped = vec3(0.0);
#endif
    vec4 local = lcsn_control_params(p);
    vec4 local_color = lcsn_control_color(p);
    float local_scale = u_scale * local.y;
    float kernel_variance = u_kernel_variance * local_scale * local_scale;
    float height_contrast = 1.0;
    float slope_contrast = 1.0;
#if LCSN_FILTER
    if (clamped != footprint) {
        vec3 wide = footprint + vec3(kernel_variance, 0.0, kernel_variance);
        vec3 narrow = clamped + vec3(kernel_variance, 0.0, kernel_variance);
        float ratio = gauss_det(narrow) / gauss_det(wide);
        slope_contrast = sqrt(ratio);
        height_contrast = sqrt(slope_contrast);
    }
#endif
    float intensity = float(u_impulses_per_cell) * u_density * local.z;
    float mean_amount = intensity * u_mean_weight * u_scale_square_factor
                        * local_scale * local_scale;
    float mean_height = mean_amount * u_mean_height_unit;
    vec3 mean_albedo = u_background + mean_amount * u_mean_albedo_unit * local_color.rgb;
    if (height_contrast < LCSN_FAR_FIELD_SKIP) {
        result.height = mean_height;
        result.albedo = mean_albedo;
#if LCSN_MOMENTS
        // All the slope is hidden: the stationary variance, isotropic (Campbell's theorem).
        result.slope_covariance = vec3(1.0, 0.0, 1.0) * (intensity * u_slope_moment_unit);
#endif
        return result;
    }

    // The window: every cell whose impulses can reach p. Impulses stay inside their cell
    // (jitter <= 1), and a filtered Gaussian reaches at most s(|μ| + 4.5σ) + 4.5 sqrt(Σ_P,xx)
    // along x (sqrt(a² + b²) <= a + b), likewise along y.
    float reach = u_scale_max * u_kernel_reach;
    vec2 extent = vec2(reach) + LCSN_REACH_SIGMAS * sqrt(clamped.xz);
    ivec2 first = ivec2(floor(p - extent));
    ivec2 last = ivec2(floor(p + extent));
    float footprint_max = gauss_max_eigenvalue(clamped);
    float footprint_reach = LCSN_REACH_SIGMAS * sqrt(footprint_max);
    // The farthest any filtered spot reaches, for the culling tests below.
    float widest_reach = reach + footprint_reach;

    float height = 0.0;
    vec3 albedo = vec3(0.0);
    vec2 slope = vec2(0.0);
    float evaluated = 0.0;
#if LCSN_MOMENTS
    vec3 slope_covariance = vec3(0.0);
#endif

    // The walk over the window's impulses, in the order of stylize/reference.py (cells row by
    // row, impulses k = 0..n-1 in each), 128 at a time. A first loop tests each impulse (one
    // hash, a distance, the density test) and marks those that may contribute in a 128-bit
    // mask; where scales vary, a second one drops the marked impulses that their own scale
    // keeps out of reach; a last one evaluates the rest, lowest bit first. Why three loops: a
    // SIMD rasterizer (llvmpipe) runs every branch under a lane mask, taken or not, and leaves
    // a loop only when all its lanes have, so an impulse rejected inside the evaluating loop
    // would cost a whole evaluation, and breaking out of the tests at each find would let
    // neighbouring pixels, whose finds differ, drift apart. On GPUs too the costly loop runs
    // only for the impulses that matter (BENCHMARKS.md). Same impulses, same order, same
    // expressions: the output is bit-identical to nested loops over cells and impulses.
    int columns = last.x - first.x + 1;
    int impulse_count = columns * (last.y - first.y + 1) * u_impulses_per_cell;
#if LCSN_CONTROLS
    bool scales_vary = u_scale_randomness > 0.0 || (u_control_flags & LCSN_CONTROL_SCALE) != 0;
#else
    bool scales_vary = u_scale_randomness > 0.0;
#endif
    float widest_reach2 = widest_reach * widest_reach;
    ivec2 walk_cell = first;
    int walk_k = 0;
    int walk_index = 0;
    float walk_jitter = lcsn_control_color(vec2(walk_cell) + 0.5).a;
    for (int chunk = 0; chunk < impulse_count; chunk += 128) {
        uvec4 marked = uvec4(0u);
        int chunk_end = min(chunk + 128, impulse_count);
        while (walk_index < chunk_end) {
            // The rest of walk_cell's impulses, or as many as this chunk still holds.
            vec2 corner = vec2(walk_cell);
            int k_end = min(u_impulses_per_cell, walk_k + chunk_end - walk_index);
            bool cell_in_reach = true;
#if LCSN_CULLING
            // A whole cell out of reach: its impulses stay inside it (jitter <= 1).
            vec2 outside = max(max(corner - p, p - corner - 1.0), 0.0);
            cell_in_reach = dot(outside, outside) <= widest_reach2;
#endif
            if (!cell_in_reach) {
                k_end = u_impulses_per_cell;
            } else {
                uvec3 lcg = lcsn_impulse_lcg(walk_cell, walk_k);
                for (int k = walk_k; k < k_end; ++k) {
                    vec3 r0 = hash_unit3(hash_pcg3d_from_lcg(lcg));
                    lcg.z += 2u * LCSN_LCG_STEP;
                    vec2 impulse = corner + 0.5 + walk_jitter * (r0.xy - 0.5);
                    bool candidate = true;
#if LCSN_CULLING
                    // With the largest scale any impulse can have: most impulses of the
                    // window end here, before the control lookups, the second hash and sin/cos.
                    vec2 d = p - impulse;
                    candidate = dot(d, d) <= widest_reach2;
#endif
                    // The density test (paper §3, δ(ξ < d)).
                    if (candidate && r0.z < u_density * lcsn_control_params(impulse).z) {
                        int bit = walk_index - chunk + k - walk_k;
                        marked[bit >> 5] |= 1u << uint(bit & 31);
                    }
                }
            }
            walk_index += k_end - walk_k;
            walk_k = k_end;
            if (walk_k == u_impulses_per_cell) {
                walk_k = 0;
                if (++walk_cell.x > last.x) {
                    walk_cell.x = first.x;
                    ++walk_cell.y;
                }
                walk_jitter = lcsn_control_color(vec2(walk_cell) + 0.5).a;
            }
        }

#if LCSN_CULLING
        // The walk tested every impulse with the largest scale any can have. Where scales
        // vary, each marked impulse is tested again with its own before the costly loop below:
        // one hash more each, and about half of Sparkles' marked impulses dropped.
        if (scales_vary) {
            uvec4 unchecked = marked;
            while (any(notEqual(unchecked, uvec4(0u)))) {
                int bit = lcsn_take_lowest_bit(unchecked);
                LcsnImpulse impulse = lcsn_window_impulse(chunk + bit, first, columns);
                vec2 d = p - impulse.position;
                float impulse_reach = impulse.scale * u_kernel_reach + footprint_reach;
                if (dot(d, d) > impulse_reach * impulse_reach) {
                    marked[bit >> 5] &= ~(1u << uint(bit & 31));
                }
            }
        }
#endif
        while (any(notEqual(marked, uvec4(0u)))) {
            LcsnImpulse impulse = lcsn_window_impulse(chunk + lcsn_take_lowest_bit(marked),
                                                      first, columns);
            vec2 d = p - impulse.position;
            vec4 control = impulse.control;
            vec3 r1 = impulse.random;
            float s = impulse.scale;
            bool odd = ((impulse.cell.x + impulse.cell.y) & 1) != 0;
#if LCSN_CULLING
            // Where scales do not vary the pass above did not run, and the walk's test was
            // this one up to rounding: it is repeated here, as the same expression as above,
            // so that the output never depends on which pass ran.
            float impulse_reach = s * u_kernel_reach + footprint_reach;
            if (dot(d, d) > impulse_reach * impulse_reach) {
                continue;
            }
#endif
            float w = mix(u_weight_range.x, u_weight_range.y, r1.x);
            float phi = u_rotation + control.x;
            if (u_rotation_mirror != 0 && odd) {
                phi = -phi;
            }
            phi += control.w * LCSN_PI * (2.0 * r1.y - 1.0);
            vec2 cs = vec2(cos(phi), sin(phi));
            float inv_s = 1.0 / s;
            // Kernel frame: q = R(-φ) d / s, footprint R(-φ) Σ_P R(-φ)ᵀ / s².
            vec2 q = vec2(cs.x * d.x + cs.y * d.y, -cs.y * d.x + cs.x * d.y) * inv_s;
#if LCSN_FILTER
            vec3 footprint_q = gauss_rotate(clamped, vec2(cs.x, -cs.y)) * (inv_s * inv_s);
            float footprint_q_max = footprint_max * inv_s * inv_s;
#else
            float footprint_q_max = 0.0;
#endif
            float spot_height = 0.0;
            vec3 spot_albedo = vec3(0.0);
            vec2 spot_gradient = vec2(0.0);
#if LCSN_MOMENTS
            vec3 spot_covariance = vec3(0.0);
#endif
            for (int loop_j = 0; loop_j < u_gaussian_count; ++loop_j) {
                // Masking the index hides the arrays' length from Mesa's loop analysis, which
                // otherwise unrolls this loop LCSN_MAX_GAUSSIANS times and has llvmpipe run every
                // unrolled copy under a lane mask whatever the kernel's size (3 to 5 times
                // slower; measured in BENCHMARKS.md). Same values.
                int j = loop_j & (LCSN_MAX_GAUSSIANS - 1);
                vec4 mean_amp = u_gauss_mean_amp[j];
                vec2 e = q - mean_amp.xy;
#if LCSN_CULLING
                float gauss_reach2 = LCSN_REACH_SIGMAS * LCSN_REACH_SIGMAS
                                     * (u_gauss_cov[j].w + footprint_q_max);
                if (dot(e, e) > gauss_reach2) {
                    continue;
                }
#endif
#if LCSN_COUNT
                evaluated += 1.0;
#endif
#if LCSN_PAVIE
                vec3 homogeneous = vec3(q, 1.0);
                vec3 vq = u_pavie_inverse[j] * homogeneous;
                float g = mean_amp.z * gauss_falloff(dot(homogeneous, vq));
#if LCSN_SLOPES
                vec2 gradient = -g * vq.xy;
#endif
#elif LCSN_FILTER
                // Eq. 6 in the form of MATH.md: λ sqrt(|Σ|/|Σ+Σ_P|) exp(-½ eᵀ(Σ+Σ_P)⁻¹e),
                // and its exact derivative (not the paper's printed §6 formula).
                vec3 widened = u_gauss_cov[j].xyz + footprint_q;
                float det = gauss_det(widened);
                vec3 inverse = vec3(widened.z, -widened.y, widened.x) / det;
                float g = mean_amp.z * u_gauss_inv[j].w * inversesqrt(det)
                          * gauss_falloff(gauss_quadratic(inverse, e));
#if LCSN_SLOPES
                vec2 gradient = -g * gauss_apply(inverse, e);
#endif
#if LCSN_MOMENTS
                spot_covariance += lcsn_slope_covariance(
                    e, mean_amp.z, u_gauss_cov[j].xyz, u_gauss_inv[j].xyz, u_gauss_inv[j].w,
                    footprint_q, gradient);
#endif
#else
                vec3 inverse = u_gauss_inv[j].xyz;
                float g = mean_amp.z * gauss_falloff(gauss_quadratic(inverse, e));
#if LCSN_SLOPES
                vec2 gradient = -g * gauss_apply(inverse, e);
#endif
#endif
                spot_height += g;
                spot_albedo += g * u_gauss_color[j].rgb;
#if LCSN_SLOPES
                spot_gradient += gradient;
#endif
            }
            height += w * spot_height;
            albedo += w * spot_albedo * lcsn_control_color(impulse.position).rgb;
#if LCSN_SLOPES
            // ∇_p = R(φ) ∇_q / s (chain rule through q = R(-φ)(p - x_i)/s).
            slope += w * inv_s * vec2(cs.x * spot_gradient.x - cs.y * spot_gradient.y,
                                      cs.y * spot_gradient.x + cs.x * spot_gradient.y);
#endif
#if LCSN_MOMENTS
            // Spots assumed not to overlap: Cov_p = Σ_i w_i² R(φ_i) Cov_q R(φ_i)ᵀ / s_i².
            slope_covariance += (w * w * inv_s * inv_s) * gauss_rotate(spot_covariance, cs);
#endif
        }
    }

    result.height = mean_height + height_contrast * (height - mean_height);
    result.albedo = mean_albedo + height_contrast * (u_background + albedo - mean_albedo);
    result.slope = slope_contrast * slope;
    result.evaluated = evaluated;
#if LCSN_MOMENTS
    // The far field scales the mean slope m by c; the second moment it came from stays, so
    // (1 - c²) m mᵀ of it becomes hidden variance (exactly 0 when unclamped, c = 1).
    float hidden = 1.0 - slope_contrast * slope_contrast;
    result.slope_covariance = slope_covariance
                              + hidden * vec3(slope.x * slope.x, slope.x * slope.y,
                                              slope.y * slope.y);
#endif
    return result;
}
