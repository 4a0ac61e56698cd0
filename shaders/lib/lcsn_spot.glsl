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
    near.height += w * spot_height;
    near.albedo += w * spot_albedo * lcsn_control_color(impulse.position).rgb;
#if LCSN_SLOPES
    // ∇_p = R(φ) ∇_q / s (chain rule through q = R(-φ)(p - x_i)/s).
    near.slope += w * inv_s * vec2(cs.x * spot_gradient.x - cs.y * spot_gradient.y,
                                   cs.y * spot_gradient.x + cs.x * spot_gradient.y);
#endif
#if LCSN_MOMENTS
    // Spots assumed not to overlap: Cov_p = Σ_i w_i² R(φ_i) Cov_q R(φ_i)ᵀ / s_i².
    near.slope_covariance += (w * w * inv_s * inv_s) * gauss_rotate(spot_covariance, cs);
#endif
}
