// Composite textures, the mask's distribution under the pixel footprint: the filtered first and
// second moments of a local spot noise's height, from which its mean and variance over the
// footprint follow (docs/MATH.md, "Composite textures"; stylize.composite.mask_moments is the
// float64 counterpart, checked by brute force in tests/test_composite_math.py).
//
// h = sum_a g_a over the Gaussians of every spot that reaches the point, so
// E_P[h^2] = sum_a sum_b E_P[g_a g_b], and each product of two Gaussians is a Gaussian (below),
// filtered by Eq. 6 like any other. Unlike the slope moments of the mesh pass, products of
// Gaussians of *different* spots are kept: a partition of texture space is made of spots that
// overlap.

#include "lib/gauss.glsl"
#include "lib/composite.glsl"
#include "lib/lcsn_config.glsl"
#include "lib/lcsn_controls.glsl"
#include "lib/lcsn_impulses.glsl"
#include "lib/lcsn_far_field.glsl"

// Gaussians (over all spots) that one pixel's moments gather; the rest are dropped. At the
// widest footprint the window evaluates (the far field's clamp) the bundled composites gather
// 36 (cobblestones) to 82 (leopard fur) on average, at most 99; dense presets such as sparkles
// would need more than 128.
#define COMPOSITE_MAX_TERMS 128

uniform float u_mask_variance; // Var[h] over the plane (stylize.composite.stationary_mask_variance)
// σ_c² of the mask's moments: footprints are evaluated exactly up to this variance, as the far
// field's u_footprint_limit does for the height (the same, or less where the noise's own reach
// would gather more Gaussians than COMPOSITE_MAX_TERMS: stylize.composite.mask_footprint_limit).
uniform float u_mask_footprint_limit;
// Per layer: how far the Gaussian model's weight at a footprint of u_mask_footprint_limit,
// averaged over the plane, overshoots the plane's true average E[T(h)]
// (stylize.engine.composite_render.joint_bias); 0 for the base.
uniform float u_layer_bias[COMPOSITE_MAX_LAYERS];

// One Gaussian of the mask in noise space.
struct CompositeTerm {
    vec2 offset;  // mean - p: small numbers, where mean and p would cancel in float32
    vec3 cov;     // (xx, xy, yy)
    vec3 inverse; // cov^-1
    float amplitude;
};

// E_P[g] for a Gaussian (amplitude, mean = p + offset, cov) at p under footprint Sigma_P
// (Eq. 6): lambda sqrt(|Sigma| / |Sigma + Sigma_P|) exp(-1/2 e^T (Sigma + Sigma_P)^-1 e),
// e = p - mean = -offset.
float composite_filtered(float amplitude, vec2 offset, vec3 cov, vec3 footprint)
{
    vec3 widened = cov + footprint;
    float det = gauss_det(widened);
    return amplitude * sqrt(gauss_det(cov) / det)
           * gauss_falloff(gauss_quadratic(gauss_inverse(widened), offset));
}

// E_P[g_a g_b]: g_a g_b = lambda_a lambda_b c exp(-1/2 (x - mu)^T S^-1 (x - mu)) with
// S^-1 = Sigma_a^-1 + Sigma_b^-1, mu = S (Sigma_a^-1 mu_a + Sigma_b^-1 mu_b) and
// c = exp(-1/2 delta^T (Sigma_a + Sigma_b)^-1 delta), delta = mu_a - mu_b. mu is computed as
// mu_b + S Sigma_a^-1 delta, relative to p: the same value without the products of large
// inverses with large coordinates, whose float32 rounding would move mu by ~1e-5 cell and
// the mask's variance, a small difference of large moments, by percents.
float composite_product_moment(CompositeTerm a, CompositeTerm b, vec3 footprint)
{
    vec2 delta = a.offset - b.offset;
    float c = gauss_falloff(gauss_quadratic(gauss_inverse(a.cov + b.cov), delta));
    vec3 product = gauss_inverse(a.inverse + b.inverse);
    vec2 offset = b.offset + gauss_apply(product, gauss_apply(a.inverse, delta));
    return composite_filtered(a.amplitude * b.amplitude * c, offset, product, footprint);
}

// (E_P[h], E_P[h^2]) of the spot noise at noise position p under the footprint `clamped`
// (noise units^2; the far field's clamped one), over the window lcsn_evaluate walks.
vec2 composite_window_moments(vec2 p, vec3 clamped)
{
    float reach = u_scale_max * u_kernel_reach;
    vec2 extent = vec2(reach) + LCSN_REACH_SIGMAS * sqrt(clamped.xz);
    ivec2 first = ivec2(floor(p - extent));
    ivec2 last = ivec2(floor(p + extent));
    int columns = last.x - first.x + 1;
    float footprint_reach = LCSN_REACH_SIGMAS * sqrt(gauss_max_eigenvalue(clamped));
    CompositeTerm terms[COMPOSITE_MAX_TERMS];
    int count = 0;
    int impulse_count = columns * (last.y - first.y + 1) * u_impulses_per_cell;
    for (int index = 0; index < impulse_count; ++index) {
        LcsnImpulse impulse = lcsn_window_impulse(index, first, columns);
        int k = index - int((float(index) + 0.5) / float(u_impulses_per_cell))
                        * u_impulses_per_cell;
        float xi = hash_unit3(hash_pcg3d_from_lcg(lcsn_impulse_lcg(impulse.cell, k))).z;
        float rank = u_thinning_even != 0 ? lcsn_thinning_rank(impulse.cell) : 0.0;
        vec2 d = p - impulse.position;
        float impulse_reach = impulse.scale * u_kernel_reach + footprint_reach;
        if (!lcsn_impulse_kept(rank, k, impulse.position, xi)
            || dot(d, d) > impulse_reach * impulse_reach) {
            continue;
        }
        float s = impulse.scale;
        float w = lcsn_impulse_weight(impulse);
        float phi = lcsn_impulse_rotation(impulse);
        vec2 cs = vec2(cos(phi), sin(phi));
        for (int j = 0; j < u_gaussian_count && count < COMPOSITE_MAX_TERMS; ++j) {
            vec4 mean_amp = u_gauss_mean_amp[j];
            CompositeTerm term;
            // Noise space: mu' = x + s R(phi) mu_j, Sigma' = s^2 R Sigma_j R^T.
            term.offset = s * vec2(cs.x * mean_amp.x - cs.y * mean_amp.y,
                                   cs.y * mean_amp.x + cs.x * mean_amp.y) - d;
            vec2 e = term.offset;
            float sigma2 = s * s * u_gauss_cov[j].w;
            // lcsn_add_spot's culling, in noise space: beyond 4.5 sigma of the filtered term.
            if (dot(e, e) > LCSN_REACH_SIGMAS * LCSN_REACH_SIGMAS * sigma2
                            + footprint_reach * footprint_reach) {
                continue;
            }
            term.cov = s * s * gauss_rotate(u_gauss_cov[j].xyz, cs);
            term.inverse = gauss_rotate(u_gauss_inv[j].xyz, cs) / (s * s);
            term.amplitude = w * mean_amp.z;
            terms[count++] = term;
        }
    }
    float first_moment = 0.0;
    float second_moment = 0.0;
    for (int a = 0; a < count; ++a) {
        first_moment += composite_filtered(terms[a].amplitude, terms[a].offset, terms[a].cov,
                                           clamped);
        second_moment += composite_product_moment(terms[a], terms[a], clamped);
        // Every pair of the gathered terms, with no cut of its own: the variance is then that
        // of the gathered terms' sum exactly, so the culled tails (each under 4e-5 of its
        // amplitude, nearly constant over a footprint) cancel out of it. A cut at products
        // below e^-10 would not: g_a(p) ~ 1 times a gathered term at its 4.5 sigma edge is
        // such a product, and dropping it moves E_P[h^2] by as much as E_P[h]^2 moves.
        for (int b = a + 1; b < count; ++b) {
            second_moment += 2.0 * composite_product_moment(terms[a], terms[b], clamped);
        }
    }
    return vec2(first_moment, second_moment);
}

// The mask's distribution under the footprint at p: mean and variance at the footprint
// evaluated exactly (clamped to u_mask_footprint_limit), and the far field's contrast factor c
// by which deviations from the plane's averages shrink for the true, wider footprint (1 when
// unclamped): the height's factor of lib/lcsn_far_field.glsl, the fourth root of the ratio of
// |clamped + K| to |footprint + K| for the isotropic kernel variance K, here at the mask's own
// limit. A filtered function of the noise, E_P[T(h)], is blended to its plane average with the
// same c as the height is (docs/MATH.md, "Composite textures").
struct CompositeMask {
    float mean;
    float variance;
    float contrast;
    float width; // the clamped footprint's σ over σ_c, 0 to 1 (largest eigenvalue)
};

CompositeMask composite_mask(vec2 p, vec3 footprint)
{
    LcsnFarField far_field = lcsn_far_field(p, footprint);
    vec3 clamped = gauss_clamp_eigenvalues(footprint, u_mask_footprint_limit);
    float contrast = sqrt(lcsn_far_field_slope_contrast(
        footprint, clamped, u_kernel_variance * far_field.scale * far_field.scale));
    float half_trace = 0.5 * (clamped.x + clamped.z);
    float half_diff = 0.5 * (clamped.x - clamped.z);
    float largest = half_trace + sqrt(half_diff * half_diff + clamped.y * clamped.y);
    float width = sqrt(clamp(largest / u_mask_footprint_limit, 0.0, 1.0));
    CompositeMask mask = CompositeMask(far_field.mean_height, u_mask_variance, contrast, width);
    if (mask.contrast < LCSN_FAR_FIELD_SKIP) {
        mask.contrast = 0.0;
        return mask;
    }
    vec2 moments = composite_window_moments(p, clamped);
    mask.mean = moments.x;
    mask.variance = max(moments.y - moments.x * moments.x, 0.0);
    return mask;
}

// The weight of a layer with transfer `kind`, `edges`, plane average `plane_weight` and bias
// `bias` under the mask's distribution: the Gaussian model's at the clamped footprint, less the
// bias in proportion to the footprint's width, then blended to the plane's average as the far
// field blends the height (c = 1, no blend, for footprints within its limit).
//
// Why the bias: filtering moves no mass, so over the plane the weights of any footprint average
// to E[T(h)]; a sparse mask under a footprint a few spots wide is skewed (mostly near 0, a few
// spots high), and a Gaussian of its mean and variance puts too much of it above a low edge:
// rust_metal's rust weight averaged 0.41 at the clamp against 0.31 over the plane. The bias is
// that overshoot, measured at the clamp; it vanishes for a point footprint (the Gaussian of a
// zero variance is exact), and grows about linearly in the footprint's width in between
// (measured on rust_metal's rust: 0.014, 0.046, 0.094 at 0.19, 0.38, 0.75 of σ_c).
float composite_joint_weight(int i, CompositeMask mask)
{
    float clamped = mask.contrast == 0.0 ? 0.0 : clamp(composite_expected_transfer(
        u_layer_transfer[i], u_layer_edges[i], mask.mean, mask.variance)
        - mask.width * u_layer_bias[i], 0.0, 1.0);
    return mix(u_layer_plane_weight[i], clamped, mask.contrast);
}

// The share of the pixel each layer shows under the joint filter, from the layers' expected
// weights p_i = E_P[T_i(h)]. Every T_i is a monotone function of the same mask h, so with
// U = F(h), the footprint's quantile of h, layer i covers the suffix U > 1 - p_i of [0, 1]
// (rising T_i) or the prefix U < p_i (falling: a threshold `below` or descending edges), and
// the stack shows at each U the topmost layer that covers it. Top down, what is covered so far
// is one prefix [0, P] and one suffix [1 - S, 1], so each layer's share is an interval's length
// and the shares sum to 1. Exact for thresholds (under any distribution of h) and for ramps that
// do not overlap; for two layers it is p_1, the weight itself. Mixing layer by layer with the
// p_i instead treats the weights as independent, which one mask makes them not (rust_metal's
// dark cores lie inside its rust: that mix showed metal through the cores).
void composite_joint_coverage(CompositeMask mask, out float coverage[COMPOSITE_MAX_LAYERS])
{
    float prefix = 0.0;
    float suffix = 0.0;
    for (int i = COMPOSITE_MAX_LAYERS - 1; i >= 1; --i) {
        coverage[i] = 0.0;
        if (i >= u_layer_count) {
            continue;
        }
        float p = composite_joint_weight(i, mask);
        if (u_layer_edges[i].y < u_layer_edges[i].x) {
            coverage[i] = max(min(p, 1.0 - suffix) - prefix, 0.0);
            prefix = max(prefix, p);
        } else {
            coverage[i] = max(1.0 - suffix - max(1.0 - p, prefix), 0.0);
            suffix = max(suffix, p);
        }
    }
    coverage[0] = max(1.0 - prefix - suffix, 0.0);
}

// The variance over the true footprint, for display and tests: of the plane's variance Var[h],
// the part the pixels show shrinks by c^2, so Var_P = c^2 Var_clamped + (1 - c^2) Var[h].
float composite_mask_footprint_variance(CompositeMask mask)
{
    float c2 = mask.contrast * mask.contrast;
    return c2 * mask.variance + (1.0 - c2) * u_mask_variance;
}
