// Integer hashing for per-cell random numbers.
//
// pcg3d from Jarzynski & Olano, "Hash Functions for GPU Rendering", JCGT 9(3), 2020: three
// rounds of an LCG step plus cross-lane mixing. Integer-only, so every driver (and the float64
// numpy reference in stylize/reference.py) produces the same bits; fract(sin(x)) does not.

uvec3 hash_pcg3d(uvec3 v)
{
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    return v;
}

// Top 24 bits as floats in [0, 1): exact in float32, so GPU and reference agree bit for bit.
vec3 hash_unit3(uvec3 h)
{
    return vec3(h >> 8u) * (1.0 / 16777216.0);
}
