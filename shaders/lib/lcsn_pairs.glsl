// Local spot noise, the slope covariance between spots (LCSN_SPOT_PAIRS): the cross terms of
// every pair of Gaussians of two different spots that overlap inside the window, which a sum
// of each spot's own covariance leaves out. Where spots overlap their flanks are correlated:
// on a jittered grid of touching spots (hive, weave, cobblestones) the footprint's slope
// covariance is 1.2 to 1.5 times that sum; on sparse spots it changes little.
//
// The exact covariance over the footprint P of ∇h = Σ_a ∇g_a (a over the Gaussians of every
// spot in reach, noise space) is
//   Cov_P = Σ_i Cov_i + Σ_{a, b in different spots} E_P[∇g_a∇g_bᵀ] - (S Sᵀ - Σ_i S_i S_iᵀ),
// with Cov_i and S_i = E_P[∇k_i] spot i's own (lcsn_add_spot) and S = Σ_i S_i. The last part
// holds every pair of spots, overlapping or not, and costs nothing per pair; the middle one is
// gathered here. stylize.mesh.moments.noise_slope_covariance is its float64 counterpart.
// lib/lcsn_spot.glsl includes this file after lcsn_product_slope_moment, which it uses.

#include "lib/gauss.glsl"

#ifndef LCSN_PAIR_TERMS
// Gaussians one pixel gathers for the pairs; the rest keep their own covariance only. Enough
// for every bundled preset up to a footprint of about a cell (hive gathers ~25 there, painterly
// ~60); wider footprints hold more spots than this but each pair's share of the covariance
// shrinks as the footprint widens.
#define LCSN_PAIR_TERMS 64
#endif

// One Gaussian of one spot in noise space, relative to the shading point p.
struct LcsnPairTerm {
    vec2 offset;     // mean - p
    vec3 cov;        // (xx, xy, yy)
    vec3 inverse;    // cov⁻¹
    float amplitude; // w λ
    float sigma2;    // the largest eigenvalue of cov
    int spot;        // which spot of the window it belongs to
};

LcsnPairTerm lcsn_pair_terms[LCSN_PAIR_TERMS];
int lcsn_pair_count;
int lcsn_pair_spots;
vec3 lcsn_pair_own_mean; // Σ_i S_i S_iᵀ (xx, xy, yy)

void lcsn_pairs_begin()
{
    lcsn_pair_count = 0;
    lcsn_pair_spots = 0;
    lcsn_pair_own_mean = vec3(0.0);
}

// E_P[∇g_a∇g_bᵀ] + E_P[∇g_b∇g_aᵀ] (xx, xy, yy) for two Gaussians of different spots under
// the footprint Σ_P: the product form of lcsn_product_slope_moment, with nothing precomputed:
// S = (A + B)⁻¹ (A = Σ_a⁻¹, B = Σ_b⁻¹), peak λ_aλ_b c with c = exp(-½δᵀ(Σ_a + Σ_b)⁻¹δ),
// δ = μ_a - μ_b, and μ_ab = μ_b + S A δ, all relative to p as composite_product_moment keeps
// them, so no large coordinates meet in float32.
vec3 lcsn_pair_moment(LcsnPairTerm a, LcsnPairTerm b, vec3 footprint)
{
    vec2 delta = a.offset - b.offset;
    float c = gauss_falloff(gauss_quadratic(gauss_inverse(a.cov + b.cov), delta));
    vec3 product = gauss_inverse(a.inverse + b.inverse);
    vec2 product_offset = b.offset + gauss_apply(product, gauss_apply(a.inverse, delta));
    return lcsn_product_slope_moment(product, a.amplitude * b.amplitude * c, -product_offset,
                                     a.inverse, b.inverse, product_offset - a.offset,
                                     product_offset - b.offset, footprint);
}

// What the window's sum of spot covariances lacks, to be added to it before the far field's
// blend: the gathered pairs' cross moments minus the mean part S Sᵀ - Σ_i S_i S_iᵀ
// (`slope` = S, the window's filtered slope).
vec3 lcsn_pairs_covariance(vec2 slope, vec3 footprint)
{
    vec3 covariance = lcsn_pair_own_mean - vec3(slope.x * slope.x, slope.x * slope.y,
                                                slope.y * slope.y);
    for (int a = 0; a < lcsn_pair_count; ++a) {
        LcsnPairTerm first = lcsn_pair_terms[a];
        for (int b = a + 1; b < lcsn_pair_count; ++b) {
            LcsnPairTerm second = lcsn_pair_terms[b];
            vec2 delta = first.offset - second.offset;
            // δᵀ(Σ_a + Σ_b)⁻¹δ >= |δ|²/(σ_a² + σ_b²): past 20 the product's peak is under
            // e⁻¹⁰ of λ_aλ_b, as lcsn_add_spot culls a Gaussian (same spot: counted there).
            if (second.spot == first.spot
                || dot(delta, delta) > 20.0 * (first.sigma2 + second.sigma2)) {
                continue;
            }
            covariance += lcsn_pair_moment(first, second, footprint);
        }
    }
    return covariance;
}
