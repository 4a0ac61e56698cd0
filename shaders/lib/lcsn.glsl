// Local spot noise: Cavalier, Gilet, Ghazanfarpour 2019, "Local Spot Noise for Procedural
// Surface Details Synthesis", Eq. 4, with the analytic footprint filter of Eqs. 5-6, the
// slopes of Eqs. 7-8 and a far field the paper leaves open (see docs/MATH.md).
//
// Everything is in *noise space*: one grid cell is one unit. This file holds the entry point,
// lcsn_evaluate, and its walk over the impulses that can reach the shading point; the engine's
// other parts live beside it and come with it:
//   lib/lcsn_config.glsl     compile options (LCSN_*) and defaults, uniforms, LcsnSample
//   lib/lcsn_controls.glsl   control-map lookups
//   lib/lcsn_impulses.glsl   per-cell impulses: hashing, position, density test, w, φ, s
//   lib/lcsn_spot.glsl       one impulse's kernel, filtered, with slopes and hidden variance
//   lib/lcsn_far_field.glsl  footprints wider than the window: clamping and the local mean

#include "lib/lcsn_config.glsl"
#include "lib/lcsn_controls.glsl"
#include "lib/lcsn_impulses.glsl"
#include "lib/lcsn_spot.glsl"
#include "lib/lcsn_far_field.glsl"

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
    LcsnFarField far_field = lcsn_far_field(p, footprint);
    if (far_field.height_contrast < LCSN_FAR_FIELD_SKIP) {
        return lcsn_far_field_mean(far_field);
    }
    vec3 clamped = far_field.clamped;
#if LCSN_SPOT_PAIRS
    lcsn_pairs_begin();
#endif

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

    // The window's sum over its impulses, before the far field's blend.
#if LCSN_MOMENTS
    LcsnSample near = LcsnSample(0.0, vec3(0.0), vec2(0.0), 0.0, vec3(0.0), 0.0);
#else
    LcsnSample near = LcsnSample(0.0, vec3(0.0), vec2(0.0), 0.0);
#endif

    // The walk over the window's impulses, in the order of stylize/engine/reference.py (cells row by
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
                // Even thinning's rank: one lookup per cell in reach, which the uniform branch
                // skips where thinning is random.
                float walk_rank = 0.0;
                if (u_thinning_even != 0) {
                    walk_rank = lcsn_thinning_rank(walk_cell);
                }
                for (int k = walk_k; k < k_end; ++k) {
                    vec3 r0 = hash_unit3(hash_pcg3d_from_lcg(lcg));
                    lcg.z += 2u * LCSN_LCG_STEP;
                    vec2 impulse = lcsn_impulse_position(corner, walk_jitter, r0.xy);
                    bool candidate = true;
#if LCSN_CULLING
                    // With the largest scale any impulse can have: most impulses of the
                    // window end here, before the control lookups, the second hash and sin/cos.
                    vec2 d = p - impulse;
                    candidate = dot(d, d) <= widest_reach2;
#endif
                    if (candidate && lcsn_impulse_kept(walk_rank, k, impulse, r0.z)) {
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
#if LCSN_CULLING
            // Where scales do not vary the pass above did not run, and the walk's test was
            // this one up to rounding: it is repeated here, as the same expression as above,
            // so that the output never depends on which pass ran.
            float impulse_reach = impulse.scale * u_kernel_reach + footprint_reach;
            if (dot(d, d) > impulse_reach * impulse_reach) {
                continue;
            }
#endif
            lcsn_add_spot(near, impulse, d, clamped, footprint_max);
        }
    }

#if LCSN_SPOT_PAIRS
    near.slope_covariance += lcsn_pairs_covariance(near.slope, clamped);
#endif
#if LCSN_LOBE_SHARE
    // The excesses add as for independently placed spots: exact for the few spots a narrow
    // footprint holds, whatever their arrangement; a wide one samples the arrangement itself,
    // whose measured limit the scale gives. Between the two, by the footprint's expected
    // impulse count n (its effective area 4π√|Σ_P| times the intensity): n / (1 + n).
    float footprint_spots = far_field.intensity * 4.0 * LCSN_PI * sqrt(max(gauss_det(footprint),
                                                                           0.0));
    near.slope_excess *= mix(1.0, u_slope_excess_scale,
                             footprint_spots / (1.0 + footprint_spots));
#endif
    return lcsn_far_field_blend(far_field, near);
}
