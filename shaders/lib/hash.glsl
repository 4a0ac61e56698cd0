// Integer hashing for per-cell random numbers.
//
// pcg3d from Jarzynski & Olano, "Hash Functions for GPU Rendering", JCGT 9(3), 2020: three
// rounds of an LCG step plus cross-lane mixing. Integer-only, so every driver (and the float64
// numpy reference in stylize/engine/reference.py) produces the same bits; fract(sin(x)) does not.

// pcg3d after its first step, the LCG v * 1664525 + 1013904223: a caller hashing a run of keys
// that differ in one lane (impulses k = 0, 1, ... of a cell) steps that lane by 1664525 times
// the key's increment instead of redoing the multiplies.
uvec3 hash_pcg3d_from_lcg(uvec3 v)
{
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    return v;
}

uvec3 hash_pcg3d(uvec3 v)
{
    return hash_pcg3d_from_lcg(v * 1664525u + 1013904223u);
}

// Top 24 bits as floats in [0, 1): exact in float32, so GPU and reference agree bit for bit.
vec3 hash_unit3(uvec3 h)
{
    return vec3(h >> 8u) * (1.0 / 16777216.0);
}
