// Composite textures: the layers' uniforms (stylize.composite_render.layer_uniforms binds them,
// for the flat pass, shaders/composite.frag, and the mesh pass, shaders/mesh.frag), transfer
// functions of the mask (a spot-noise height) and their expectations under a Gaussian
// distribution of the mask over the pixel footprint, after Heitz et al. 2013, "Filtering Color
// Mapped Textures and Surfaces". stylize/engine/composite.py holds the float64 counterparts
// (expected_transfer) and docs/MATH.md, "Composite textures", the derivations.

#define COMPOSITE_THRESHOLD 0
#define COMPOSITE_SMOOTHSTEP 1

#define COMPOSITE_MAX_LAYERS 4
#define COMPOSITE_COLOR 0
#define COMPOSITE_EXEMPLAR 1
#define COMPOSITE_PRESET 2

uniform int u_layer_count;
uniform int u_layer_kind[COMPOSITE_MAX_LAYERS];
uniform vec3 u_layer_color[COMPOSITE_MAX_LAYERS];   // the colour, or an exemplar's tint
uniform vec3 u_layer_mean[COMPOSITE_MAX_LAYERS];    // exemplar: mean linear rgb
uniform mat3 u_layer_basis[COMPOSITE_MAX_LAYERS];   // exemplar: rgb = mean + basis y
uniform float u_layer_tiles[COMPOSITE_MAX_LAYERS];  // exemplar repetitions per unit of uv
uniform float u_layer_size[COMPOSITE_MAX_LAYERS];   // exemplar side, texels
uniform float u_layer_levels[COMPOSITE_MAX_LAYERS]; // exemplar mip levels
uniform uint u_layer_seed[COMPOSITE_MAX_LAYERS];
uniform int u_layer_transfer[COMPOSITE_MAX_LAYERS]; // COMPOSITE_THRESHOLD or _SMOOTHSTEP
uniform vec2 u_layer_edges[COMPOSITE_MAX_LAYERS];
uniform float u_layer_relief[COMPOSITE_MAX_LAYERS]; // preset layers: height added
uniform float u_layer_plane_weight[COMPOSITE_MAX_LAYERS]; // E[T(h)] over the plane
// Exemplar: the Gaussianized exemplar and its inverse tables; preset (flat pass only): the
// layer's render at this image's pixels, (albedo, height) and (dh/du, dh/dv).
uniform sampler2D t_layer_image[COMPOSITE_MAX_LAYERS];
uniform sampler2D t_layer_table[COMPOSITE_MAX_LAYERS];

// Linear rgb of exemplar layer i from its decorrelated channel values y (byexample.glsl).
vec3 composite_exemplar_albedo(int i, vec3 y)
{
    return u_layer_color[i] * (u_layer_mean[i] + u_layer_basis[i] * y);
}

// Above this sigma/(e1 - e0) the smoothstep expectation is a quadrature: the closed form's terms
// grow as m^3 for |m| up to 1 + 6 tau and cancel in float32 (stylize.composite).
#define COMPOSITE_QUADRATURE_TAU 0.5
#define COMPOSITE_INV_SQRT_2PI 0.39894228040143268

// Standard normal density and CDF. The CDF is Abramowitz and Stegun 7.1.26 for erf (absolute
// error under 1.5e-7, as small as float32 resolves near 1), any z.
float composite_normal_pdf(float z)
{
    return COMPOSITE_INV_SQRT_2PI * exp(-0.5 * z * z);
}

float composite_normal_cdf(float z)
{
    float x = abs(z) * 0.70710678118654752;
    float t = 1.0 / (1.0 + 0.3275911 * x);
    float poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741
                 + t * (-1.453152027 + t * 1.061405429))));
    float erf_x = 1.0 - poly * exp(-x * x);
    return 0.5 + 0.5 * sign(z) * erf_x;
}

// smoothstep between e0 < e1 or, for e1 < e0, the descending ramp 1 - smoothstep(e1, e0, h)
// (GLSL's smoothstep is undefined for e0 >= e1).
float composite_smoothstep(vec2 edges, float h)
{
    float y = clamp((h - edges.x) / (edges.y - edges.x), 0.0, 1.0);
    return y * y * (3.0 - 2.0 * y);
}

// T(h) point sampled: a threshold at edges.x (above it; edges.y < edges.x: below it), or a
// smoothstep between edges.x and edges.y.
float composite_transfer(int kind, vec2 edges, float h)
{
    if (kind == COMPOSITE_THRESHOLD) {
        bool above = h > edges.x;
        return (edges.y < edges.x) != above ? 1.0 : 0.0;
    }
    return composite_smoothstep(edges, h);
}

// E[smoothstep] of y ~ N(m, tau^2) on the unit ramp y in [0, 1], tau > 0: 1 - Phi(z1) plus
// sum_k c_k M_k, the truncated moments M_k = int_{z0}^{z1} z^k phi(z) dz of z = (y - m)/tau,
// z0 = -m/tau, z1 = (1 - m)/tau, with c_k the coefficients of 3y^2 - 2y^3 in z; for large tau,
// int_0^1 6y(1 - y) P(Y > y) dy by 8-point Gauss-Legendre (the integrand is then smooth).
float composite_expected_unit_smoothstep(float m, float tau)
{
    if (tau > COMPOSITE_QUADRATURE_TAU) {
        const float nodes[4] = float[4](0.18343464249564980, 0.52553240991632899,
                                        0.79666647741362674, 0.96028985649753623);
        const float weights[4] = float[4](0.36268378337836198, 0.31370664587788727,
                                          0.22238103445337447, 0.10122853629037626);
        float sum = 0.0;
        for (int i = 0; i < 4; ++i) {
            for (int side = -1; side <= 1; side += 2) {
                float y = 0.5 * (1.0 + float(side) * nodes[i]);
                sum += weights[i] * 6.0 * y * (1.0 - y)
                       * (1.0 - composite_normal_cdf((y - m) / tau));
            }
        }
        return 0.5 * sum;
    }
    float z0 = -m / tau;
    float z1 = (1.0 - m) / tau;
    float p0 = composite_normal_pdf(z0);
    float p1 = composite_normal_pdf(z1);
    float phi1 = composite_normal_cdf(z1);
    float m0 = phi1 - composite_normal_cdf(z0);
    float m1 = p0 - p1;
    float m2 = m0 + z0 * p0 - z1 * p1;
    float m3 = 2.0 * m1 + z0 * z0 * p0 - z1 * z1 * p1;
    float c0 = m * m * (3.0 - 2.0 * m);
    float c1 = 6.0 * m * tau * (1.0 - m);
    float c2 = 3.0 * tau * tau * (1.0 - 2.0 * m);
    float c3 = -2.0 * tau * tau * tau;
    return clamp(1.0 - phi1 + c0 * m0 + c1 * m1 + c2 * m2 + c3 * m3, 0.0, 1.0);
}

// E[T(X)] for X ~ N(mean, variance): Phi((mean - t)/sigma) for a threshold (its complement
// below), the expectation above for a smoothstep; T(mean) where the variance vanishes.
float composite_expected_transfer(int kind, vec2 edges, float mean, float variance)
{
    float sigma = sqrt(max(variance, 0.0));
    if (kind == COMPOSITE_THRESHOLD) {
        if (sigma <= 0.0) {
            return composite_transfer(kind, edges, mean);
        }
        float above = composite_normal_cdf((mean - edges.x) / sigma);
        return edges.y < edges.x ? 1.0 - above : above;
    }
    bool descending = edges.y < edges.x;
    float low = min(edges.x, edges.y);
    float width = abs(edges.y - edges.x);
    float tau = sigma / width;
    if (tau <= 1e-6) {
        return composite_smoothstep(edges, mean);
    }
    float rising = composite_expected_unit_smoothstep((mean - low) / width, tau);
    return descending ? 1.0 - rising : rising;
}
