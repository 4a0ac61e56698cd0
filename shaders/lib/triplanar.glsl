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

// Triplanar weights |n_k|^s for the unit object-space normal n, normalised to sum 1, as the
// filtered noise sees them: averaged over the pixel. Near its axis |n_k|^s = cos^s θ ≈
// exp(-s θ²/2), a Gaussian in the angle θ of variance 1/s; the normal's spread over the
// footprint, a Gaussian of variance v = σ² (|∂n/∂x|² + |∂n/∂y|²) (σ = ½ pixel, the
// footprint's), widens it to 1/s + v, so the averaged weight is that of the exponent
// s/(1 + s v). Where the normal barely turns within a pixel (s v ≪ 1) the weights are the
// point-sampled ones; where it turns fast (a curved surface far away) the blend is as wide as
// the pixel's average of the sharp one, which a point sample at the centre would alias.
// s = sharpness, 1 to 64; v = normal_variance, radians².
vec3 triplanar_weights(vec3 n, float sharpness, float normal_variance)
{
    float s = sharpness / (1.0 + sharpness * normal_variance);
    return triplanar_normalised(pow(abs(n), vec3(s)));
}

// Object-space mapping's weights: the projection along the normal's dominant axis alone, but
// within `band` (in |n_k| units) of a tie, where the dominant axis changes, a linear blend to
// the other (max(|n_k| - max|n| + band, 0)), so the switch is no seam. For the filtered noise
// the band is widened, in quadrature, by twice the normal's standard deviation over the
// footprint (as triplanar_weights, whose argument it takes).
vec3 triplanar_dominant_weights(vec3 n, float band, float normal_variance)
{
    vec3 a = abs(n);
    float b = sqrt(band * band + 4.0 * normal_variance);
    return triplanar_normalised(max(a - max(a.x, max(a.y, a.z)) + b, 0.0));
}
