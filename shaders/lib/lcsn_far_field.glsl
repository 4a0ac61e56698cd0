// Local spot noise, far field: what becomes of footprints wider than the window of impulses
// can cover, a part the paper leaves open (docs/MATH.md, "Far field"). lcsn_evaluate (lib/lcsn.glsl)
// asks lcsn_far_field first, returns lcsn_far_field_mean where the contrast left is negligible,
// and otherwise blends the window's sum with lcsn_far_field_blend.

#include "lib/gauss.glsl"
#include "lib/lcsn_config.glsl"
#include "lib/lcsn_controls.glsl"

// The far field at one shading point.
struct LcsnFarField {
    vec3 clamped;          // the footprint evaluated exactly (noise units², eigenvalues <= σ_c²)
    float height_contrast; // the factor on the height's and albedo's deviation from the mean
    float slope_contrast;  // the factor on the slope
    float mean_height;     // the analytic local mean height
    vec3 mean_albedo;      // and albedo, background included
    float intensity;       // impulses per unit area (noise units⁻²) at the point
    float scale;           // the impulses' local scale s0 (before their random factor)
};

// The factor on the slope's deviation that the footprint leaves when only `clamped` (its
// eigenvalues limited) is evaluated exactly: the ratio of the standard deviations the two leave
// of an isotropic kernel of variance `kernel_variance`, sqrt(|clamped + K| / |footprint + K|);
// its square root is the height's factor (docs/MATH.md, "Far field"). 1 when unclamped.
float lcsn_far_field_slope_contrast(vec3 footprint, vec3 clamped, float kernel_variance)
{
    if (clamped == footprint) {
        return 1.0;
    }
    vec3 wide = footprint + vec3(kernel_variance, 0.0, kernel_variance);
    vec3 narrow = clamped + vec3(kernel_variance, 0.0, kernel_variance);
    return sqrt(gauss_det(narrow) / gauss_det(wide));
}

// The far field at noise position p for a pixel footprint of covariance `footprint` (noise
// units², ignored when LCSN_FILTER is 0). Footprints wider than the window can cover are
// evaluated at the clamped size σ_c², then the deviation from the analytic local mean is scaled
// by the ratio of standard deviations the wider footprint would leave, computed for an
// isotropic kernel of the same variance. Mean exact; contrast -> 0 as the footprint grows.
LcsnFarField lcsn_far_field(vec2 p, vec3 footprint)
{
    LcsnFarField far_field;
#if LCSN_FILTER
    far_field.clamped = gauss_clamp_eigenvalues(footprint, u_footprint_limit);
#else
    far_field.clamped = vec3(0.0);
#endif
    vec4 local = lcsn_control_params(p);
    vec4 local_color = lcsn_control_color(p);
    float local_scale = u_scale * local.y;
    float kernel_variance = u_kernel_variance * local_scale * local_scale;
    far_field.height_contrast = 1.0;
    far_field.slope_contrast = 1.0;
#if LCSN_FILTER
    far_field.slope_contrast = lcsn_far_field_slope_contrast(footprint, far_field.clamped,
                                                             kernel_variance);
    far_field.height_contrast = sqrt(far_field.slope_contrast);
#endif
    far_field.intensity = float(u_impulses_per_cell) * u_density * local.z;
    far_field.scale = local_scale;
    float mean_amount = far_field.intensity * u_mean_weight * u_scale_square_factor
                        * local_scale * local_scale;
    far_field.mean_height = mean_amount * u_mean_height_unit;
#if LCSN_ADVECTED
    // Spots' colour factors (lcsn_impulse_tint) are lognormal: E[exp(b N + t N_c)] for
    // independent standard normals is exp((b² + t²) / 2).
    float tint_mean = exp(0.5 * dot(u_spot_variation, u_spot_variation));
    far_field.mean_albedo = u_background
                            + mean_amount * u_mean_albedo_unit * local_color.rgb * tint_mean;
#else
    far_field.mean_albedo = u_background + mean_amount * u_mean_albedo_unit * local_color.rgb;
#endif
    return far_field;
}

// The sample when the contrast left is below LCSN_FAR_FIELD_SKIP: the local mean, no slope.
LcsnSample lcsn_far_field_mean(LcsnFarField far_field)
{
#if LCSN_MOMENTS
    LcsnSample result = LcsnSample(0.0, vec3(0.0), vec2(0.0), 0.0, vec3(0.0), 0.0);
#else
    LcsnSample result = LcsnSample(0.0, vec3(0.0), vec2(0.0), 0.0);
#endif
    result.height = far_field.mean_height;
    result.albedo = far_field.mean_albedo;
#if LCSN_MOMENTS
    // All the slope is hidden: the stationary variance, isotropic (Campbell's theorem).
    result.slope_covariance = vec3(1.0, 0.0, 1.0) * (far_field.intensity * u_slope_moment_unit);
    // And their excess fourth moment: smaller spots fill less for the same count (∝ 1/s²).
    result.slope_excess = far_field.intensity * u_slope_excess_unit
                          / (far_field.scale * far_field.scale);
#endif
    return result;
}

// The sample from `near`, the window's sum over its impulses evaluated with the clamped
// footprint (albedo without the background): its deviations from the local mean scaled by the
// far field's contrast factors.
LcsnSample lcsn_far_field_blend(LcsnFarField far_field, LcsnSample near)
{
    LcsnSample result = near;
    result.height = far_field.mean_height
                    + far_field.height_contrast * (near.height - far_field.mean_height);
    result.albedo = far_field.mean_albedo
                    + far_field.height_contrast
                      * (u_background + near.albedo - far_field.mean_albedo);
    result.slope = far_field.slope_contrast * near.slope;
#if LCSN_MOMENTS
    // The far field scales the mean slope m by c; the second moment it came from stays, so
    // (1 - c²) m mᵀ of it becomes hidden variance (exactly 0 when unclamped, c = 1).
    float hidden = 1.0 - far_field.slope_contrast * far_field.slope_contrast;
    result.slope_covariance = near.slope_covariance
                              + hidden * vec3(near.slope.x * near.slope.x,
                                              near.slope.x * near.slope.y,
                                              near.slope.y * near.slope.y);
#endif
    return result;
}
