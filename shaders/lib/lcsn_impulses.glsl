// Local spot noise, impulses: where each impulse of a cell lies and what it draws, from integer
// hashes of (cell, seed, k) so that the GPU and stylize/engine/reference.py agree bit for bit. Its
// position (jittered in its cell), the density test that keeps it (paper §3, δ(ξ < d)), its
// weight w, rotation φ and scale s; lib/lcsn.glsl walks them and lib/lcsn_spot.glsl evaluates
// the kernel each one carries.

#include "lib/hash.glsl"
#include "lib/lcsn_config.glsl"
#include "lib/lcsn_controls.glsl"

// Impulse k of a cell draws its uniform random numbers from two keys, (cell, seed + 2k) for its
// position (xy) and density test (z), and (cell, seed + 2k + 1) for its weight (x), rotation
// (y) and scale (z), each hashed with pcg3d. This is pcg3d's first step (its LCG) for the first
// key; the second key's is this plus LCSN_LCG_STEP, the next impulse's plus 2 LCSN_LCG_STEP:
// the same bits for three multiplies fewer per key. Negative cells wrap to large unsigned
// values, as uint32 does in numpy (stylize/engine/reference.py).
#define LCSN_LCG_STEP 1664525u
uvec3 lcsn_impulse_lcg(ivec2 cell, int k)
{
    return uvec3(uvec2(cell), u_seed_base + uint(2 * k)) * LCSN_LCG_STEP + 1013904223u;
}

// The position of an impulse of the cell whose lower corner is `corner`, from its first key's
// numbers r.xy: the cell centre moved by up to ± jitter/2 along each axis, so that impulses
// stay inside their cell for jitter <= 1.
vec2 lcsn_impulse_position(vec2 corner, float jitter, vec2 r)
{
    return corner + 0.5 + jitter * (r - 0.5);
}

// Even thinning's rank of a cell, (rank + ½)/TILE² in (0, 1): the void-and-cluster tile of
// stylize.thinning at (cell + offset) mod TILE (negative cells wrap as uint32, as in numpy).
// The rank is a whole number below 2^12 and TILE² a power of two, so the value is exact in
// float32 and float64 alike.
float lcsn_thinning_rank(ivec2 cell)
{
    uvec2 at = (uvec2(cell) + u_thinning_offset) & uint(LCSN_THINNING_TILE - 1);
    uint index = at.y * uint(LCSN_THINNING_TILE) + at.x;
    uint word = u_thinning_ranks[index >> 3u][(index >> 1u) & 3u];
    float rank = float((word >> ((index & 1u) * 16u)) & 0xFFFFu);
    return (rank + 0.5) * (1.0 / float(LCSN_THINNING_TILE * LCSN_THINNING_TILE));
}

// The density test (paper §3, δ(ξ < d)): whether impulse k of a cell, at `position`, whose
// first key drew ξ = `xi`, is kept. Even thinning replaces ξ by (k + rank)/K, with `rank` the
// cell's lcsn_thinning_rank (the caller reads it once per cell, and only when thinning is
// even), and compares K ξ = k + rank, exact in float32, with K d: a cell keeps ⌊K d⌋ impulses
// or one more, and the cells with one more are the lowest ranks, spread evenly at every d
// (docs/MATH.md). Selects, not a branch: random thinning stays the expression xi < d.
bool lcsn_impulse_kept(float rank, int k, vec2 position, float xi)
{
    float density = u_density * lcsn_control_params(position).z;
    bool even = u_thinning_even != 0;
    return (even ? float(k) + rank : xi) < (even ? density * float(u_impulses_per_cell) : density);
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
    impulse.position = lcsn_impulse_position(corner, lcsn_control_color(corner + 0.5).a, r0.xy);
    impulse.control = lcsn_control_params(impulse.position);
    impulse.random = hash_unit3(hash_pcg3d_from_lcg(lcg + uvec3(0u, 0u, LCSN_LCG_STEP)));
    impulse.scale = u_scale * impulse.control.y
                    * exp2(u_scale_randomness * (2.0 * impulse.random.z - 1.0));
    return impulse;
}

#if LCSN_ADVECTED
// The spot's own random colour factor exp(b N + t N_c), (b, t) = u_spot_variation: what the
// photo pipeline draws per control texel, drawn here per impulse from its second key's
// numbers (which no control map changes), so the factor stays with the spot wherever the
// motion takes it. Box-Muller on two pcg3d hashes: four independent normal deviates.
vec3 lcsn_impulse_tint(LcsnImpulse impulse)
{
    if (u_spot_variation == vec2(0.0)) {
        return vec3(1.0);
    }
    uvec3 key = floatBitsToUint(impulse.random) ^ uvec3(0x68E31DA4u, 0xB5297A4Du, 0x1B56C4E9u);
    vec3 a = hash_unit3(hash_pcg3d(key));
    vec3 b = hash_unit3(hash_pcg3d(key + uvec3(1u)));
    vec2 radius = sqrt(-2.0 * log(1.0 - a.xy));
    vec2 turn = 2.0 * LCSN_PI * b.xy;
    vec4 n = vec4(radius.x * cos(turn.x), radius.x * sin(turn.x),
                  radius.y * cos(turn.y), radius.y * sin(turn.y));
    return exp(u_spot_variation.x * n.x + u_spot_variation.y * n.yzw);
}
#endif

// The impulse's weight, w ~ U[min, max].
float lcsn_impulse_weight(LcsnImpulse impulse)
{
    return mix(u_weight_range.x, u_weight_range.y, impulse.random.x);
}

// The impulse's rotation φ, radians: the preset's and the control map's, mirrored in odd cells
// where asked (Fig. 6), plus randomness · π · U[-1, 1].
float lcsn_impulse_rotation(LcsnImpulse impulse)
{
    bool odd = ((impulse.cell.x + impulse.cell.y) & 1) != 0;
    float phi = u_rotation + impulse.control.x;
    if (u_rotation_mirror != 0 && odd) {
        phi = -phi;
    }
    phi += impulse.control.w * LCSN_PI * (2.0 * impulse.random.y - 1.0);
    return phi;
}
