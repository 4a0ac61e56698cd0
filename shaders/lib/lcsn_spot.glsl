// Local spot noise, one spot: the kernel an impulse carries, evaluated at the shading point and
// added to the window's sum (paper Eq. 4's term w_i k(R(-φ_i)(p - x_i)/s_i)), point sampled,
// filtered by the pixel footprint (Eqs. 5-6) or in Pavie et al.'s form, with its slope
// (Eqs. 7-8) and, under LCSN_MOMENTS, the slope covariance the footprint hides.
//
// A kernel is a sum of N elliptical Gaussians given in kernel units; impulse i rotates the whole
// kernel by φ_i and scales it by s_i, so in noise space μ'_j = s R(φ) μ_j and
// Σ'_j = s² R(φ) Σ_j R(φ)ᵀ. Rather than building Σ'_j per impulse, the shading point is moved
// into the kernel frame once per impulse (q = R(-φ)(p - x_i)/s, footprint likewise) and every
// Gaussian is evaluated there.

#include "lib/gauss.glsl"
#include "lib/lcsn_config.glsl"
#include "lib/lcsn_controls.glsl"
#include "lib/lcsn_impulses.glsl"

#if LCSN_MOMENTS
// Per pair a < b of the kernel's Gaussians, at a·LCSN_MAX_GAUSSIANS + b: (S, c), (μ_ab, 0, 0).
uniform vec4 u_pair_product[LCSN_MAX_GAUSSIANS * LCSN_MAX_GAUSSIANS];
uniform vec4 u_pair_mean[LCSN_MAX_GAUSSIANS * LCSN_MAX_GAUSSIANS];

// E_P[∇g∇gᵀ] for one Gaussian (λ, Σ) at offset e from its mean, footprint Σ_P.
// stylize/mesh/moments.py derives E_P[∇g∇gᵀ] = ¼λ²√(|S|/|W|) exp(-½eᵀW⁻¹e)(S⁻¹Σ_P W⁻¹ +
// W⁻¹eeᵀW⁻¹), S = Σ/2, W = S + Σ_P, and tests/test_mesh_moments.py checks it by quadrature.
// The spot's filtered gradient is subtracted once, from the sum over its Gaussians and their
// cross terms (lcsn_add_spot). Float32: the rank-one parts cancel to ~1e-7 of g²|Σ⁻¹e|².
vec3 lcsn_slope_second_moment(vec2 e, float amplitude, vec3 cov, vec3 inverse_cov,
                              float sqrt_det_cov, vec3 footprint)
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
    return scale * (vec3(hidden[0][0], 0.5 * (hidden[0][1] + hidden[1][0]), hidden[1][1])
                    + vec3(we.x * we.x, we.x * we.y, we.y * we.y));
}

// E_P[|∇g|⁴] for one Gaussian (λ, Σ) at offset e from its mean, footprint Σ_P:
// moments.slope_fourth_moment, checked by quadrature there. g⁴ is a Gaussian of covariance
// S = Σ/4; its product with the footprint is λ⁴√(|S|/|W|) exp(-½eᵀW⁻¹e) (W = S + Σ_P) times
// N(m, C) with m = S W⁻¹ e, C = S W⁻¹ Σ_P, under which Q = eᵀΣ⁻²e has E[Q²] = (tr AC + mᵀAm)²
// + 2 tr(ACAC) + 4 mᵀACAm, A = Σ⁻². It sizes the share of the footprint a spot's slopes fill
// (lcsn_add_spot), not a shaded value, so float32's ~1e-6 relative error is of no concern.
float lcsn_slope_fourth_moment(vec2 e, float amplitude, vec3 cov, vec3 inverse_cov,
                               float sqrt_det_cov, vec3 footprint)
{
    vec3 quarter = 0.25 * cov;
    vec3 widened = quarter + footprint;
    float det = gauss_det(widened);
    vec3 widened_inverse = vec3(widened.z, -widened.y, widened.x) / det;
    mat2 gain = mat2(quarter.x, quarter.y, quarter.y, quarter.z)
                * mat2(widened_inverse.x, widened_inverse.y, widened_inverse.y,
                       widened_inverse.z);
    vec2 m = gain * e;
    mat2 posterior = gain * mat2(footprint.x, footprint.y, footprint.y, footprint.z);
    posterior = 0.5 * (posterior + transpose(posterior));
    mat2 inverse = mat2(inverse_cov.x, inverse_cov.y, inverse_cov.y, inverse_cov.z);
    mat2 a = inverse * inverse;
    mat2 ac = a * posterior;
    vec2 am = a * m;
    float expected = ac[0][0] + ac[1][1] + dot(m, am);
    mat2 acac = ac * ac;
    float variance = 2.0 * (acac[0][0] + acac[1][1]) + 4.0 * dot(am, posterior * am);
    float square = amplitude * amplitude;
    // λ⁴ √|Σ/4| / √|W|, with √|Σ/4| = ¼ √|Σ|.
    return 0.25 * square * square * sqrt_det_cov * inversesqrt(det)
           * gauss_falloff(dot(e, gauss_apply(widened_inverse, e)))
           * (expected * expected + variance);
}

// E_P[∇g_a∇g_bᵀ + ∇g_b∇g_aᵀ] (xx, xy, yy) from the product g_a g_b = peak ·
// exp(-½(y - μ_ab)ᵀS⁻¹(y - μ_ab)) (`product` = S, `peak` = λ_aλ_b c): with W = S + Σ_P and
// d = x - μ_ab (x the shading point) the footprint's posterior has covariance C = S W⁻¹ Σ_P and
// mean m = μ_ab + S W⁻¹ d, and E_P[∇g_a∇g_bᵀ] = peak √(|S|/|W|) exp(-½dᵀW⁻¹d)
// A(C + (m - μ_a)(m - μ_b)ᵀ)B, A and B the inverse covariances. `from_a` = μ_ab - μ_a and
// `from_b` = μ_ab - μ_b, so that m - μ_a = from_a + S W⁻¹ d needs no absolute positions.
// Shared by the Gaussians of one kernel (lcsn_slope_cross_moment) and of two spots
// (lib/lcsn_pairs.glsl).
vec3 lcsn_product_slope_moment(vec3 product, float peak, vec2 d, vec3 inverse_a, vec3 inverse_b,
                               vec2 from_a, vec2 from_b, vec3 footprint)
{
    vec3 widened = product + footprint;
    float det = gauss_det(widened);
    vec3 widened_inverse = vec3(widened.z, -widened.y, widened.x) / det;
    float scale = peak * sqrt(gauss_det(product) / det)
                  * gauss_falloff(gauss_quadratic(widened_inverse, d));
    mat2 gain = mat2(product.x, product.y, product.y, product.z)
                * mat2(widened_inverse.x, widened_inverse.y, widened_inverse.y,
                       widened_inverse.z);
    mat2 posterior = gain * mat2(footprint.x, footprint.y, footprint.y, footprint.z);
    vec2 shift = gain * d; // m - μ_ab
    mat2 ma = mat2(inverse_a.x, inverse_a.y, inverse_a.y, inverse_a.z);
    mat2 mb = mat2(inverse_b.x, inverse_b.y, inverse_b.y, inverse_b.z);
    mat2 inner = ma * (0.5 * (posterior + transpose(posterior))) * mb
                 + outerProduct(ma * (from_a + shift), mb * (from_b + shift));
    return scale * vec3(2.0 * inner[0][0], inner[0][1] + inner[1][0], 2.0 * inner[1][1]);
}

// E_P[∇g_a∇g_bᵀ + ∇g_b∇g_aᵀ] for Gaussians a < b of the kernel at kernel-frame point q,
// footprint Σ_P (kernel frame): moments.slope_cross_moment, checked by quadrature there.
// g_a g_b = λ_aλ_b c exp(-½(y - μ_ab)ᵀS⁻¹(y - μ_ab)) with S⁻¹ = A + B (A = Σ_a⁻¹, B = Σ_b⁻¹),
// μ_ab = S(Aμ_a + Bμ_b), c = exp(-½δᵀ(Σ_a + Σ_b)⁻¹δ), δ = μ_a - μ_b (per kernel, uploaded by
// stylize/mesh/shading.py from moments.kernel_pair_constants); with W = S + Σ_P and
// d = q - μ_ab the footprint's posterior has covariance C = S W⁻¹ Σ_P and mean
// m = μ_ab + S W⁻¹ d, and E_P[∇g_a∇g_bᵀ] = λ_aλ_b c √(|S|/|W|) exp(-½dᵀW⁻¹d)
// A(C + (m - μ_a)(m - μ_b)ᵀ)B. Without these a ring (a difference of Gaussians) hides
// several times the slope variance it has.
vec3 lcsn_slope_cross_moment(vec2 q, int a, int b, vec3 footprint)
{
    int pair = a * LCSN_MAX_GAUSSIANS + b;
    vec4 product = u_pair_product[pair];
    if (product.w == 0.0) {
        return vec3(0.0); // the two Gaussians do not overlap
    }
    vec2 product_mean = u_pair_mean[pair].xy;
    return lcsn_product_slope_moment(
        product.xyz, u_gauss_mean_amp[a].z * u_gauss_mean_amp[b].z * product.w,
        q - product_mean, u_gauss_inv[a].xyz, u_gauss_inv[b].xyz,
        product_mean - u_gauss_mean_amp[a].xy, product_mean - u_gauss_mean_amp[b].xy,
        footprint);
}
#endif
#if LCSN_SPOT_PAIRS
#include "lib/lcsn_pairs.glsl"
#endif

// Adds the spot of `impulse`, at offset d = p - x_i from the shading point p, to `near`, the
// window's sum (height, albedo without the background, slope, Gaussians evaluated and, under
// LCSN_MOMENTS, slope covariance). `clamped` is the footprint (noise units², unused when
// LCSN_FILTER is 0) and `footprint_max` its largest eigenvalue.
void lcsn_add_spot(inout LcsnSample near, LcsnImpulse impulse, vec2 d, vec3 clamped,
                   float footprint_max)
{
    float s = impulse.scale;
    float w = lcsn_impulse_weight(impulse);
    float phi = lcsn_impulse_rotation(impulse);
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
    vec3 spot_second = vec3(0.0);
    float spot_fourth = 0.0; // Σ_j E_P|∇g_j|⁴ (the Gaussians' cross terms left out)
    uint reached = 0u; // the Gaussians evaluated: the pairs whose cross terms can matter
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
        near.evaluated += 1.0;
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
        spot_second += lcsn_slope_second_moment(
            e, mean_amp.z, u_gauss_cov[j].xyz, u_gauss_inv[j].xyz, u_gauss_inv[j].w,
            footprint_q);
#if LCSN_LOBE_SHARE
        spot_fourth += lcsn_slope_fourth_moment(
            e, mean_amp.z, u_gauss_cov[j].xyz, u_gauss_inv[j].xyz, u_gauss_inv[j].w,
            footprint_q);
#endif
        reached |= 1u << uint(j);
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
    near.height += w * spot_height;
#if LCSN_ADVECTED
    near.albedo += w * spot_albedo * lcsn_control_color(impulse.position).rgb
                   * lcsn_impulse_tint(impulse);
#else
    near.albedo += w * spot_albedo * lcsn_control_color(impulse.position).rgb;
#endif
#if LCSN_SLOPES
    // ∇_p = R(φ) ∇_q / s (chain rule through q = R(-φ)(p - x_i)/s).
    near.slope += w * inv_s * vec2(cs.x * spot_gradient.x - cs.y * spot_gradient.y,
                                   cs.y * spot_gradient.x + cs.x * spot_gradient.y);
#endif
#if LCSN_MOMENTS
    // The cross terms of every pair of this spot's Gaussians that both reach p (a Gaussian
    // culled above contributes under e^-10 of its peak to any product with it), then the
    // spot's own filtered gradient: Cov_q = Σ_jk E_P[∇g_j∇g_kᵀ] - ∇k̄ ∇k̄ᵀ.
    // Its Gaussians' own slope energy, before the cross terms: the share below measures where
    // the kernel has slope at all, which a signed kernel's cancelling cross terms would hide.
    vec3 own_second = spot_second;
    uint pending = reached;
    while (pending != 0u) {
        int a = findLSB(pending);
        pending &= pending - 1u;
        uint others = pending;
        while (others != 0u) {
            int b = findLSB(others);
            others &= others - 1u;
            spot_second += lcsn_slope_cross_moment(q, a, b, footprint_q);
        }
    }
    vec3 spot_covariance = spot_second
                           - vec3(spot_gradient.x * spot_gradient.x,
                                  spot_gradient.x * spot_gradient.y,
                                  spot_gradient.y * spot_gradient.y);
    // Each spot's own: Cov_p = Σ_i w_i² R(φ_i) Cov_q R(φ_i)ᵀ / s_i², exact where spots do not
    // overlap; LCSN_SPOT_PAIRS adds what overlapping ones share (lib/lcsn_pairs.glsl).
    float spot_weight = w * w * inv_s * inv_s;
    near.slope_covariance += spot_weight * gauss_rotate(spot_covariance, cs);
#if LCSN_SPOT_PAIRS
    vec2 spot_slope = w * inv_s * vec2(cs.x * spot_gradient.x - cs.y * spot_gradient.y,
                                       cs.y * spot_gradient.x + cs.x * spot_gradient.y);
    lcsn_pair_own_mean += vec3(spot_slope.x * spot_slope.x, spot_slope.x * spot_slope.y,
                               spot_slope.y * spot_slope.y);
    // This spot's Gaussians in noise space: mean - p = s R(φ)(μ_j - q), Σ' = s² R Σ_j Rᵀ.
    uint gathering = reached;
    while (gathering != 0u && lcsn_pair_count < LCSN_PAIR_TERMS) {
        int j = findLSB(gathering);
        gathering &= gathering - 1u;
        vec2 e = u_gauss_mean_amp[j].xy - q;
        LcsnPairTerm term;
        term.offset = s * vec2(cs.x * e.x - cs.y * e.y, cs.y * e.x + cs.x * e.y);
        term.cov = (s * s) * gauss_rotate(u_gauss_cov[j].xyz, cs);
        term.inverse = gauss_rotate(u_gauss_inv[j].xyz, cs) * (inv_s * inv_s);
        term.amplitude = w * u_gauss_mean_amp[j].z;
        term.sigma2 = s * s * u_gauss_cov[j].w;
        term.spot = lcsn_pair_spots;
        lcsn_pair_terms[lcsn_pair_count++] = term;
    }
    ++lcsn_pair_spots;
#endif
#if LCSN_LOBE_SHARE
    // How far the spot's slopes are from one Gaussian (moments.spot_slope_excess): they fill
    // a share a = G(M)/E_P|∇k|⁴ of the footprint (M = E_P[∇k∇kᵀ], both per Gaussian; a point
    // footprint gives 1), and as a Gaussian of covariance C/a there and flat elsewhere their
    // fourth moment is G(C)/a: G(C)(1/a - 1) more than one Gaussian's (brdf_lobe_share).
    if (spot_fourth > 0.0) {
        float share = clamp(gauss_fourth_moment(own_second) / spot_fourth, 1e-6, 1.0);
        near.slope_excess += spot_weight * spot_weight * gauss_fourth_moment(spot_covariance)
                             * (1.0 / share - 1.0);
    }
#endif
#endif
}
