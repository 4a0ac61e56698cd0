// 2x2 symmetric matrices packed as vec3(xx, xy, yy), and elliptical Gaussians built on them.
// Cavalier et al. 2019, Eq. 3: g(x) = λ exp(-½ (x-μ)ᵀ Σ⁻¹ (x-μ)).

float gauss_det(vec3 m)
{
    return m.x * m.z - m.y * m.y;
}

// Inverse of a symmetric 2x2 matrix; the caller guarantees det > 0 (a covariance).
vec3 gauss_inverse(vec3 m)
{
    return vec3(m.z, -m.y, m.x) / gauss_det(m);
}

// exp(-½ x), the falloff of a Gaussian at squared Mahalanobis distance x >= 0. Drivers compile
// exp(y) to exp2(y log2 e) (GPUs have only exp2 in hardware; Mesa lowers exp likewise), so
// folding -½ log2 e into one constant saves a multiply per Gaussian.
float gauss_falloff(float x)
{
    return exp2(-0.72134752044448170 * x);
}

// xᵀ M x for symmetric M.
float gauss_quadratic(vec3 m, vec2 x)
{
    return m.x * x.x * x.x + 2.0 * m.y * x.x * x.y + m.z * x.y * x.y;
}

// M x for symmetric M.
vec2 gauss_apply(vec3 m, vec2 x)
{
    return vec2(m.x * x.x + m.y * x.y, m.y * x.x + m.z * x.y);
}

// R M Rᵀ with R the rotation whose first column is cs = (cos φ, sin φ).
vec3 gauss_rotate(vec3 m, vec2 cs)
{
    float c = cs.x, s = cs.y;
    float xx = c * c * m.x - 2.0 * c * s * m.y + s * s * m.z;
    float xy = c * s * (m.x - m.z) + (c * c - s * s) * m.y;
    float yy = s * s * m.x + 2.0 * c * s * m.y + c * c * m.z;
    return vec3(xx, xy, yy);
}

// E|x|⁴ = (tr C)² + 2 tr C² of a zero-mean 2-D Gaussian x of covariance C.
float gauss_fourth_moment(vec3 c)
{
    float trace = c.x + c.z;
    return trace * trace + 2.0 * (c.x * c.x + 2.0 * c.y * c.y + c.z * c.z);
}

// Largest eigenvalue of a symmetric 2x2 matrix.
float gauss_max_eigenvalue(vec3 m)
{
    float half_trace = 0.5 * (m.x + m.z);
    float half_diff = 0.5 * (m.x - m.z);
    return half_trace + sqrt(half_diff * half_diff + m.y * m.y);
}

// The principal axes of a symmetric 2x2 matrix: (unit eigenvector of the larger eigenvalue,
// the larger eigenvalue, the smaller, floored at 0). The eigenvector comes from whichever row
// of (M - l I) is the larger (the other can vanish in float32); along x when M is (near)
// isotropic, where every direction is one.
vec4 gauss_major_axis(vec3 m)
{
    float half_trace = 0.5 * (m.x + m.z);
    float half_diff = 0.5 * (m.x - m.z);
    float radius = sqrt(half_diff * half_diff + m.y * m.y);
    float major = half_trace + radius;
    vec2 axis = m.x >= m.z ? vec2(major - m.z, m.y) : vec2(m.y, major - m.x);
    float axis_length = length(axis);
    axis = axis_length > 0.0 ? axis / axis_length : vec2(1.0, 0.0);
    return vec4(axis, major, max(half_trace - radius, 0.0));
}

// The covariance with every eigenvalue above `limit` lowered to `limit` (eigenvectors kept).
// Uses the spectral projector P1 = (M - l2 I)/(l1 - l2), so no eigenvector is normalised.
vec3 gauss_clamp_eigenvalues(vec3 m, float limit)
{
    float half_trace = 0.5 * (m.x + m.z);
    float half_diff = 0.5 * (m.x - m.z);
    float radius = sqrt(half_diff * half_diff + m.y * m.y);
    float l1 = half_trace + radius;
    float l2 = half_trace - radius;
    if (l1 <= limit) {
        return m;
    }
    if (l2 >= limit) {
        return vec3(limit, 0.0, limit);
    }
    vec3 projector = (m - vec3(l2, 0.0, l2)) / (l1 - l2);
    return m - (l1 - limit) * projector;
}
