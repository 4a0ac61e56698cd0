#version 430
// The mesh pass's fragment stage (`stylize mesh`): spot noise at the UV, filtered by the
// pixel footprint, shaded through a tangent frame.
//
// Per fragment: p = uv · frequency (noise space); the Jacobian J of p per pixel has columns
// ∂p/∂x, ∂p/∂y, so the footprint is Σ_P = σ² J Jᵀ with σ = 0.5 pixel (paper Eq. 5, the same
// Gaussian pixel filter as the supersampled reference), J the exact Jacobian at the pixel
// centre from the camera's rays (lib/footprint.glsl says why not dFdx). lcsn_evaluate gives the filtered
// albedo and slope ∂h/∂p; the surface slope is α f ∂h/∂p = α ∂h/∂(u, v), the bumped normal
// paper Eq. 9 in the (T, B, N) frame. With LCSN_MOMENTS the slope covariance the footprint
// hides widens the specular lobe (lib/brdf.glsl); MESH_BAKED replaces the noise by a baked,
// mip-mapped albedo and normal map sampled by the hardware (the `mipmap` mode).
#include "lib/lcsn.glsl"
#include "lib/tangent.glsl"
#include "lib/brdf.glsl"
#include "lib/footprint.glsl"

#ifndef MESH_BAKED
#define MESH_BAKED 0
#endif

in vec3 v_position;
in vec3 v_normal;
in vec4 v_tangent;
in vec2 v_uv;

uniform float u_uv_scale;          // uv = mesh uv · scale
uniform float u_frequency;         // cells per unit of uv
uniform float u_bump;              // α of Eq. 9
uniform vec3 u_eye;                // world position of the camera
uniform vec3 u_forward;            // world, unit, the camera's viewing axis
uniform vec3 u_ray_step_x;         // world image-plane step per pixel at unit distance, +x
uniform vec3 u_ray_step_y;         // same, +y (gl_FragCoord.y, upward)
uniform vec3 u_light_direction;    // world, unit, toward the light
uniform vec3 u_light_irradiance;   // rgb at normal incidence
uniform vec3 u_ambient;            // rgb radiance per unit albedo
uniform float u_roughness;         // Beckmann α of the base material
uniform float u_specular;          // Fresnel reflectance at normal incidence
uniform int u_slope_variance;      // 1: add the hidden slope covariance to the lobe
#if MESH_BAKED
uniform sampler2D t_albedo;        // linear rgb, mip-mapped, anisotropic
uniform sampler2D t_normal;        // tangent-space normal normalize(-α∇h, 1), same sampler
uniform vec4 u_texture_from_uv;    // st = uv · xy + zw (the bake's uv window to [0, 1]²)
#endif

layout(location = 0) out vec4 out_lit;              // linear rgb radiance, coverage 1
layout(location = 1) out vec4 out_albedo;           // linear rgb, 1
layout(location = 2) out vec4 out_normal;           // world-space shading normal, 1
layout(location = 3) out vec4 out_surface;          // uv, surface slope α ∂h/∂u, α ∂h/∂v
layout(location = 4) out vec4 out_slope_covariance; // its hidden covariance (uu, uv, vv), 1

void main()
{
    vec2 uv = v_uv * u_uv_scale;
    vec3 albedo;
    vec2 slope;
    vec3 hidden = vec3(0.0);
#if MESH_BAKED
    vec2 st = uv * u_texture_from_uv.xy + u_texture_from_uv.zw;
    albedo = texture(t_albedo, st).rgb;
    // The mip chain averages unit normals into shorter ones; what the hardware returns is
    // read back as a slope (the direction), as a normal-mapped material would use it.
    vec3 mapped = texture(t_normal, st).xyz;
    slope = -mapped.xy / max(mapped.z, 1e-4);
#else
    vec2 p = uv * u_frequency;
    vec3 chord_x = dFdx(v_position);
    vec3 chord_y = dFdy(v_position);
    vec2 uv_chord_x = dFdx(p);
    vec2 uv_chord_y = dFdy(p);
    vec3 plane = cross(chord_x, chord_y);
    vec2 dpdx = uv_chord_x;
    vec2 dpdy = uv_chord_y;
    if (dot(plane, plane) > 0.0) {
        plane = normalize(plane);
        bool ok_x;
        bool ok_y;
        vec2 exact_x = footprint_uv_step(
            footprint_surface_step(v_position, u_eye, u_forward, u_ray_step_x, plane),
            chord_x, chord_y, uv_chord_x, uv_chord_y, ok_x);
        vec2 exact_y = footprint_uv_step(
            footprint_surface_step(v_position, u_eye, u_forward, u_ray_step_y, plane),
            chord_x, chord_y, uv_chord_x, uv_chord_y, ok_y);
        if (ok_x && ok_y) {
            dpdx = exact_x;
            dpdy = exact_y;
        }
    }
    vec3 footprint = footprint_covariance(dpdx, dpdy);
    LcsnSample s = lcsn_evaluate(p, footprint);
    albedo = s.albedo;
    float to_surface = u_bump * u_frequency;
    slope = to_surface * s.slope;
#if LCSN_MOMENTS
    hidden = (to_surface * to_surface) * s.slope_covariance;
#endif
#endif

    TangentFrame frame = tangent_frame(v_normal, v_tangent);
    if (!gl_FrontFacing) {
        frame.n = -frame.n; // two-sided: the back of a sheet is lit as its own surface
    }
    vec3 normal = tangent_to_world(frame, tangent_bumped_normal(slope));
    vec3 view = tangent_from_world(frame, normalize(u_eye - v_position));
    vec3 light = tangent_from_world(frame, u_light_direction);
    float base = 0.5 * u_roughness * u_roughness;
    // Clamp to positive semi-definite: float32 cancellation can leave tiny negative variances.
    vec3 extra = u_slope_variance != 0 ? hidden : vec3(0.0);
    extra.xz = max(extra.xz, 0.0);
    extra.y = clamp(extra.y, -sqrt(extra.x * extra.z), sqrt(extra.x * extra.z));
    vec3 base_covariance = vec3(base, 0.0, base);
    vec3 lit = u_light_irradiance * brdf_radiance(albedo, view, light, slope,
                                                  base_covariance + extra, base_covariance,
                                                  u_specular)
               + u_ambient * albedo;

    out_lit = vec4(lit, 1.0);
    out_albedo = vec4(albedo, 1.0);
    out_normal = vec4(normal, 1.0);
    out_surface = vec4(uv, slope);
    out_slope_covariance = vec4(hidden, 1.0);
}
