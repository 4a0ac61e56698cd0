// Triplanar and object-space mapping (`stylize mesh --mapping triplanar|object`): the 2D noise
// laid on a surface by three planar projections of object space, blended by the normal, for
// meshes whose UVs are bad (seams, charts of different scales) or missing.
//
// Projection k looks along object axis k and keeps the plane of the other two, in a fixed
// order: k = 0 keeps (y, z), k = 1 keeps (z, x), k = 2 keeps (x, y). Each has its own noise
// coordinates, footprint and slopes; docs/MATH.md, "Triplanar and object-space mapping", says
// how they are filtered and combined.

// The two object-space components that projection k keeps.
vec2 triplanar_project(vec3 v, int k)
{
    return k == 0 ? v.yz : (k == 1 ? v.zx : v.xy);
}

// A vector of projection k's plane back in object space (0 along axis k).
vec3 triplanar_embed(vec2 v, int k)
{
    return k == 0 ? vec3(0.0, v.x, v.y) : (k == 1 ? vec3(v.y, 0.0, v.x) : vec3(v.x, v.y, 0.0));
}

// E C Eᵀ for a 2D covariance c = (xx, xy, yy) of projection k's plane and E its embedding.
mat3 triplanar_embed_covariance(vec3 c, int k)
{
    vec3 a = triplanar_embed(vec2(1.0, 0.0), k);
    vec3 b = triplanar_embed(vec2(0.0, 1.0), k);
    return c.x * outerProduct(a, a) + c.y * (outerProduct(a, b) + outerProduct(b, a))
        + c.z * outerProduct(b, b);
}

// (tᵀCt, tᵀCb, bᵀCb): the covariance of (t·g, b·g) for a vector g of covariance C.
vec3 triplanar_frame_covariance(mat3 c, vec3 t, vec3 b)
{
    return vec3(dot(t, c * t), dot(t, c * b), dot(b, c * b));
}

// Weights under which a share is dropped (and the rest renormalised): a blend jump of at most
// 1/512 of the signal, below half an 8-bit code, for one noise evaluation saved.
const float TRIPLANAR_CULL = 1.0 / 512.0;

vec3 triplanar_normalised(vec3 w)
{
    w = w / max(w.x + w.y + w.z, 1e-30);
    w = mix(w, vec3(0.0), lessThan(w, vec3(TRIPLANAR_CULL)));
    return w / max(w.x + w.y + w.z, 1e-30);
}

// Triplanar weights |n_k|^s for the unit object-space normal n, normalised to sum 1.
// A weight moves from 0 to 1 as the normal turns by about 1/s radians (d|n_k|^s/dθ ~ s), so a
// pixel over which the normal turns by `spread` radians would see it jump by ~s·spread: the
// exponent is softened to s/(1 + 2 s spread), which keeps that below 1/2 a pixel and every
// blend transition at least about two pixels wide (it does not alias). s = sharpness, 1 to 64.
vec3 triplanar_weights(vec3 n, float sharpness, float spread)
{
    float s = sharpness / (1.0 + 2.0 * sharpness * spread);
    return triplanar_normalised(pow(abs(n), vec3(s)));
}

// Object-space mapping's weights: the projection along the normal's dominant axis alone, but
// within `band` (in |n_k| units) of a tie, where the dominant axis changes, a linear blend to
// the other (max(|n_k| - max|n| + band, 0)), so the switch is no seam. The band is widened to
// twice the normal's turn across the pixel, as for triplanar_weights.
vec3 triplanar_dominant_weights(vec3 n, float band, float spread)
{
    vec3 a = abs(n);
    float b = max(band, 2.0 * spread);
    return triplanar_normalised(max(a - max(a.x, max(a.y, a.z)) + b, 0.0));
}
