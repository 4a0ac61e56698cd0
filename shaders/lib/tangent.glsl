// Tangent frames for normal perturbation: the (T, B, N) frame in which paper Eq. 9 reads
// n = normalize(-∂h/∂x, -∂h/∂y, 1). Vertex tangents carry handedness in w (±1), as glTF's do;
// stylize/mesh/geometry.py builds them from the UVs (Lengyel's accumulation).

struct TangentFrame {
    vec3 t; // unit, along ∂P/∂u in the tangent plane
    vec3 b; // unit, along ∂P/∂v in the tangent plane (w · N × T)
    vec3 n; // unit surface normal
};

// A unit vector perpendicular to unit n (for a tangent that vanished under interpolation).
vec3 tangent_any_perpendicular(vec3 n)
{
    vec3 axis = abs(n.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
    return normalize(cross(n, axis));
}

// Orthonormal frame from an interpolated vertex normal and tangent (Gram-Schmidt): the
// interpolants are no longer unit or orthogonal inside a triangle.
TangentFrame tangent_frame(vec3 normal, vec4 tangent)
{
    vec3 n = normalize(normal);
    vec3 t = tangent.xyz - n * dot(n, tangent.xyz);
    float length_t = length(t);
    t = length_t > 1e-8 ? t / length_t : tangent_any_perpendicular(n);
    vec3 b = (tangent.w < 0.0 ? -1.0 : 1.0) * cross(n, t);
    return TangentFrame(t, b, n);
}

vec3 tangent_to_world(TangentFrame frame, vec3 v)
{
    return v.x * frame.t + v.y * frame.b + v.z * frame.n;
}

// The frame turned onto a normal map's tangent-space normal m (glTF's normalTexture, m = 2 ×
// texel − 1, +y along B): N' = normalize(m.x T + m.y B + m.z N), then T and B made
// orthonormal to it again (Gram-Schmidt, T first), so that the noise's bump (Eq. 9) perturbs
// the mapped surface. m = (0, 0, 1) gives the frame back.
TangentFrame tangent_frame_mapped(TangentFrame frame, vec3 m)
{
    vec3 n = normalize(tangent_to_world(frame, m));
    vec3 t = frame.t - n * dot(n, frame.t);
    float length_t = length(t);
    t = length_t > 1e-8 ? t / length_t : tangent_any_perpendicular(n);
    vec3 b = frame.b - n * dot(n, frame.b) - t * dot(t, frame.b);
    float length_b = length(b);
    b = length_b > 1e-8 ? b / length_b : cross(n, t);
    return TangentFrame(t, b, n);
}

vec3 tangent_from_world(TangentFrame frame, vec3 v)
{
    return vec3(dot(v, frame.t), dot(v, frame.b), dot(v, frame.n));
}

// Paper Eq. 9 for a surface slope s = α ∇h (height per unit of u and v, times the bump α):
// the tangent-space normal normalize(-s, 1).
vec3 tangent_bumped_normal(vec2 slope)
{
    return normalize(vec3(-slope, 1.0));
}
