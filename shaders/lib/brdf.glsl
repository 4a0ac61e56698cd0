// Shading: Lambert diffuse on the bumped normal plus a Beckmann microfacet lobe written in
// slope space, so that a mean slope and a slope covariance go straight in (LEAN mapping,
// Olano & Baker 2010): a bump tilts the lobe's centre, the slope variance a pixel hides widens
// it. Every direction is a unit vector in the tangent frame of the *geometric* surface
// (z = interpolated normal); slopes are surface slopes α∇h in that frame (lib/tangent.glsl).

#include "lib/gauss.glsl"

#define BRDF_PI 3.14159265358979

// Beckmann distribution of microfacet normals h whose slopes -h.xy/h.z are Gaussian with mean
// `mean_slope` and covariance `covariance` (xx, xy, yy): D(h) = P22(x̃) / h_z⁴ (Walter et al.
// 2007, Eq. 25, in its anisotropic slope form). Isotropic roughness α is covariance α²/2 I.
float brdf_beckmann(vec3 h, vec2 mean_slope, vec3 covariance)
{
    if (h.z <= 0.0) {
        return 0.0;
    }
    vec2 x = -h.xy / h.z - mean_slope;
    float det = gauss_det(covariance);
    vec3 inverse = vec3(covariance.z, -covariance.y, covariance.x) / det;
    float cos2 = h.z * h.z;
    return exp(-0.5 * gauss_quadratic(inverse, x)) / (2.0 * BRDF_PI * sqrt(det) * cos2 * cos2);
}

// Smith Λ for Beckmann slopes of covariance `covariance`, seen from unit direction w:
// a = cot θ / (√2 σ_φ) with σ_φ² the slope variance along w's azimuth, and Walter et al.
// 2007's rational fit (Eq. 27; under 0.35% error). The lobe's mean tilt is not in Λ: the
// masking of the mean surface is kept in the diffuse term's cosine.
float brdf_smith_lambda(vec3 w, vec3 covariance)
{
    vec2 azimuth = w.xy;
    float spread = gauss_quadratic(covariance, azimuth); // σ_φ² |w.xy|²
    if (spread <= 0.0) {
        return 0.0;
    }
    float a = w.z / sqrt(2.0 * spread);
    if (a >= 1.6) {
        return 0.0;
    }
    return (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a);
}

// The share q of a footprint that carries its hidden slope covariance C in the two-part lobe
// (1 - q) N(m, B) + q N(m, B + C/q) of brdf_radiance: it keeps the covariance B + C, and its
// fourth moment G(C)/q (G = gauss_fourth_moment) is matched to G(C) plus the spots' excess
// (lib/lcsn_spot.glsl; stylize.mesh.moments.lobe_share), the fourth moment of a sum of
// independently placed spots (a shot noise's fourth cumulant adds over its spots). Dense,
// overlapping spots give q -> 1, one Gaussian; sparse steep spots on a flat ground q -> their
// coverage: a sharp peak of flat facets over a wide tail, where one Gaussian of the same
// variance is too dim at the peak. Both arguments in noise units.
float brdf_lobe_share(vec3 hidden, float excess)
{
    float g = gauss_fourth_moment(hidden);
    return g > 0.0 ? g / (g + max(excess, 0.0)) : 1.0;
}

// Schlick's approximation of the Fresnel reflectance for normal-incidence reflectance f0
// (rgb: a metal's reflectance is its base colour).
vec3 brdf_fresnel_schlick(float cos_theta, vec3 f0)
{
    float m = clamp(1.0 - cos_theta, 0.0, 1.0);
    float m2 = m * m;
    return f0 + (1.0 - f0) * (m2 * m2 * m);
}

// Outgoing radiance per unit light irradiance (at normal incidence) toward `view` for light
// from `light`: albedo/π · max(n·l, 0) on the bumped normal n, plus D G F / (4 v_z) for the
// microfacet lobe (f·l_z with f = DGF / (4 l_z v_z), height-correlated Smith G). D has the
// slope covariance `lobe` (base roughness plus what a pixel hides); G keeps the base
// material's `base` covariance: averaging point-sampled bumps (the reference) averages the
// lobe's centre, never its masking, so widening G too would darken filtered pixels. Zero when
// the light or the viewer is below the geometric surface.
vec3 brdf_radiance(vec3 albedo, vec3 view, vec3 light, vec2 mean_slope, vec3 hidden,
                   float share, vec3 base, vec3 f0)
{
    if (light.z <= 0.0 || view.z <= 0.0) {
        return vec3(0.0);
    }
    vec3 n = normalize(vec3(-mean_slope, 1.0));
    vec3 diffuse = albedo * (max(dot(n, light), 0.0) / BRDF_PI);
    vec3 h = normalize(view + light);
    float d = (1.0 - share) * brdf_beckmann(h, mean_slope, base)
              + share * brdf_beckmann(h, mean_slope, base + hidden / max(share, 1e-6));
    float g = 1.0 / (1.0 + brdf_smith_lambda(view, base) + brdf_smith_lambda(light, base));
    vec3 f = brdf_fresnel_schlick(dot(view, h), f0);
    return diffuse + f * (d * g / (4.0 * view.z));
}
