// High-performance by-example noise: Heitz and Neyret 2018, "High-Performance By-Example Noise
// using a Histogram-Preserving Blending Operator". The tables (the Gaussianized exemplar with
// its mipmaps, the prefiltered inverse tables, the decorrelated colour space) are computed once
// on the CPU by stylize/engine/byexample.py, which also holds the float64 reference of these functions.
//
// Coordinates are exemplar units: the exemplar repeats once per unit.

#include "lib/gauss.glsl"
#include "lib/hash.glsl"

// Lattice vertices per exemplar width before the skew (Heitz and Neyret's patch size, about a
// third of the exemplar: stylize.byexample.GRID_SCALE).
#define BYEXAMPLE_GRID_SCALE 3.4641016151377546
// Mean of the Gaussianized histogram N(1/2, 1/36).
#define BYEXAMPLE_MEAN 0.5

// The triangle of the grid holding uv: barycentric `weights` of its three vertices `v0`, `v1`,
// `v2`. The plane is scaled and skewed (x' = x, y' = (2y - x)/sqrt(3)) onto a lattice whose unit
// rhombi are pairs of equilateral triangles; the lower one has vertices base, base + (1, 0),
// base + (0, 1), the upper one base + (1, 1), base + (1, 0), base + (0, 1).
void byexample_triangle(vec2 uv, out vec3 weights, out ivec2 v0, out ivec2 v1, out ivec2 v2)
{
    vec2 scaled = uv * BYEXAMPLE_GRID_SCALE;
    vec2 skewed = vec2(scaled.x, (2.0 * scaled.y - scaled.x) * 0.57735026918962576);
    vec2 base = floor(skewed);
    vec2 f = skewed - base;
    ivec2 corner = ivec2(base);
    bool lower = f.x + f.y < 1.0;
    weights = lower ? vec3(1.0 - f.x - f.y, f.x, f.y) : vec3(f.x + f.y - 1.0, 1.0 - f.y, 1.0 - f.x);
    v0 = corner + (lower ? ivec2(0) : ivec2(1));
    v1 = corner + ivec2(1, 0);
    v2 = corner + ivec2(0, 1);
}

// A grid vertex's random offset into the exemplar, in [0, 1)^2 (pcg3d of (x, y, seed)), rounded
// down to whole texels of a `size`-texel exemplar: a sample on a texel centre stays on one, so
// it reads the exemplar's own value (reads between texels narrow its histogram).
vec2 byexample_offset(ivec2 vertex, uint seed, float size)
{
    return floor(hash_unit3(hash_pcg3d(uvec3(uvec2(vertex), seed))).xy * size) / size;
}

// The variance-preserving blend of three Gaussianized samples (their Eq. 16): with independent
// inputs of histogram N(1/2, s^2), 1/2 + sum w_i (g_i - 1/2) / sqrt(sum w_i^2) has the same one.
vec3 byexample_blend(vec3 g0, vec3 g1, vec3 g2, vec3 w)
{
    vec3 centred = w.x * (g0 - BYEXAMPLE_MEAN) + w.y * (g1 - BYEXAMPLE_MEAN)
                   + w.z * (g2 - BYEXAMPLE_MEAN);
    return BYEXAMPLE_MEAN + centred * inversesqrt(dot(w, w));
}

// The mip level whose blur matches a Gaussian pixel filter of sigma = 1/2 pixel, for `texels`
// level-0 texels per pixel: 4^l = 1 + texels^2 (stylize.byexample.level_of_detail derives it).
float byexample_level(float texels)
{
    return 0.5 * log2(1.0 + texels * texels);
}

// Decorrelated channel values of the noise at exemplar position uv, read at mip level `level`
// (0: the exemplar itself, point sampled) with the inverse table of the same level: `gaussian`
// is the Gaussianized exemplar (mipmapped, repeating), `table` the prefiltered inverse tables
// (LUT entries across, one row per level, linear, clamped), `levels` the number of levels,
// `size` the exemplar's side in texels.
// textureLod, not textureGrad: the level must be the one the table's row is read at, and
// textureGrad leaves its choice (and anisotropy) to the driver.
vec3 byexample_decorrelated(sampler2D gaussian, sampler2D table, vec2 uv, float level,
                            float levels, float size, uint seed)
{
    vec3 w;
    ivec2 v0, v1, v2;
    byexample_triangle(uv, w, v0, v1, v2);
    vec3 g0 = textureLod(gaussian, uv + byexample_offset(v0, seed, size), level).rgb;
    vec3 g1 = textureLod(gaussian, uv + byexample_offset(v1, seed, size), level).rgb;
    vec3 g2 = textureLod(gaussian, uv + byexample_offset(v2, seed, size), level).rgb;
    vec3 g = byexample_blend(g0, g1, g2, w);
    float row = (clamp(level, 0.0, levels - 1.0) + 0.5) / levels;
    return vec3(texture(table, vec2(g.r, row)).r, texture(table, vec2(g.g, row)).g,
                texture(table, vec2(g.b, row)).b);
}

// Most samples along the major axis of an anisotropic footprint.
#define BYEXAMPLE_MAX_SAMPLES 8

// Decorrelated channel values of the noise filtered over a footprint whose major axis, along
// the unit vector `axis` (exemplar space), spans `major` level-0 texels a pixel and whose minor
// axis spans `minor` (sigma = 1/2 pixel each): the mip level matches the minor axis
// (byexample_level), and n equally weighted evaluations spaced along the major axis add the
// variance it still lacks, (major^2 - minor^2)/4 texel^2: n points s apart have variance
// s^2 (n^2 - 1)/12. Each evaluation goes through the inverse table, so the colours, not the
// Gaussianized values, are averaged (the table is not linear). n = major/minor (at least 1
// texel), at most BYEXAMPLE_MAX_SAMPLES (stylize.byexample.footprint_samples).
vec3 byexample_filtered_along(sampler2D gaussian, sampler2D table, vec2 uv, vec2 axis,
                              float major, float minor, float levels, float size, uint seed)
{
    float level = byexample_level(minor);
    int n = int(clamp(ceil(major / max(minor, 1.0)), 1.0, float(BYEXAMPLE_MAX_SAMPLES)));
    if (n == 1) {
        return byexample_decorrelated(gaussian, table, uv, level, levels, size, seed);
    }
    float spacing = sqrt(3.0 * (major * major - minor * minor) / float(n * n - 1)) / size;
    vec2 step = axis * spacing;
    vec3 sum = vec3(0.0);
    for (int k = 0; k < n; ++k) {
        sum += byexample_decorrelated(gaussian, table, uv + (float(k) - 0.5 * float(n - 1)) * step,
                                      level, levels, size, seed);
    }
    return sum / float(n);
}

// The same over an axis-aligned pixel footprint of `texels` level-0 texels a pixel along u and
// v (flat textures).
vec3 byexample_filtered(sampler2D gaussian, sampler2D table, vec2 uv, vec2 texels,
                        float levels, float size, uint seed)
{
    bool along_u = texels.x >= texels.y;
    return byexample_filtered_along(gaussian, table, uv, along_u ? vec2(1.0, 0.0) : vec2(0.0, 1.0),
                                    along_u ? texels.x : texels.y, along_u ? texels.y : texels.x,
                                    levels, size, seed);
}

// The largest major-to-minor ratio a general footprint is filtered at: beyond it the minor axis
// is widened to major / BYEXAMPLE_MAX_ANISOTROPY, trading blur across the footprint for
// samples that still cover it along, as hardware anisotropic filtering does past its limit
// (EXT_texture_filter_anisotropic: the level is log2(P_max / N), N = min(ceil(P_max / P_min),
// the maximum anisotropy)). Without it, at a grazing angle's footprints (tens to one near the
// horizon) the BYEXAMPLE_MAX_SAMPLES evaluations would be read at the level of the minor axis,
// far apart (gaps of many times their blur), and average to noise instead of the footprint's
// mean. 8, as many as the samples: on the grazing plane (benchmarks/composite_mesh_eval.py's)
// the cobblestones' moss alone was 0.0061 RMSE from the reference at 8, 0.0073 at 4, 0.0107
// at 2 and 0.0057 at 16 with 16 samples (twice the reads).
#ifndef BYEXAMPLE_MAX_ANISOTROPY
#define BYEXAMPLE_MAX_ANISOTROPY 8.0
#endif

// The same over a general footprint (a surface's at a pixel): `covariance` (xx, xy, yy) in
// level-0 texels^2, sigma = 1/2 pixel, so that a principal axis of variance v spans
// 2 sqrt(v) texels a pixel. The principal axes are the covariance's eigenvectors.
vec3 byexample_filtered_footprint(sampler2D gaussian, sampler2D table, vec2 uv, vec3 covariance,
                                  float levels, float size, uint seed)
{
    vec4 axes = gauss_major_axis(covariance);
    float major = 2.0 * sqrt(axes.z);
    float minor = max(2.0 * sqrt(axes.w), major / BYEXAMPLE_MAX_ANISOTROPY);
    return byexample_filtered_along(gaussian, table, uv, axes.xy, major, minor, levels, size,
                                    seed);
}
