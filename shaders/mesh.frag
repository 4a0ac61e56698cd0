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
//
// MESH_COMPOSITE evaluates a composite texture at the pixel as shaders/composite.frag does for
// flat textures: the noise is the mask (its slopes, with their hidden covariance, shade the
// normals), and its layers (colours, by-example noises; u_layer_count 0: none, the noise's
// albedo) are laid over one another by weights from the mask. With LCSN_FILTER each exemplar
// is filtered over the footprint's principal axes (byexample_filtered_footprint), and with
// COMPOSITE_JOINT 1 each weight is the expectation of its transfer function under the mask's
// distribution over this pixel's footprint (lib/composite_mask.glsl); COMPOSITE_JOINT 0: the
// transfer function of the filtered mask (the paper's per-layer filter) or, with LCSN_FILTER
// 0, of the point-sampled mask, every exemplar point sampled too. Composites with a spot-noise
// preset layer are shaded from their bake instead (stylize.mesh.shading).
//
// MESH_MAPPING 1 (triplanar) or 2 (object) lays the noise by projections of object space
// instead of the UVs (lib/triplanar.glsl): each projection filtered by its own exact Jacobian,
// their slopes combined as the gradient of the blended height (docs/MATH.md).
//
// Lights are a short list (MESH_MAX_LIGHTS) in pyrender's units, all through the same BRDF:
// directional lights give their irradiance at normal incidence (lux), point and spot lights
// their intensity (candela) over the squared distance, spots times pyrender's smooth cone
// falloff, and a light with a range fades to zero there as glTF's KHR_lights_punctual says.
#include "lib/lcsn.glsl"
#include "lib/tangent.glsl"
#include "lib/brdf.glsl"
#include "lib/footprint.glsl"
#include "lib/photo.glsl"
#include "lib/triplanar.glsl"

#ifndef MESH_BAKED
#define MESH_BAKED 0
#endif
#ifndef MESH_MAX_LIGHTS
#define MESH_MAX_LIGHTS 16
#endif
#ifndef MESH_COMPOSITE
#define MESH_COMPOSITE 0
#endif
#ifndef MESH_MAPPING
#define MESH_MAPPING 0 // 0: the UVs, 1: triplanar, 2: object space (the dominant projection)
#endif
#if MESH_COMPOSITE
#include "lib/byexample.glsl"
#include "lib/composite.glsl"
#ifndef COMPOSITE_JOINT
#define COMPOSITE_JOINT LCSN_FILTER
#endif
#if COMPOSITE_JOINT
#include "lib/composite_mask.glsl"
#endif
#endif

in vec3 v_position;
in vec3 v_normal;
in vec4 v_tangent;
in vec2 v_uv;
in vec3 v_object_position;
in vec3 v_object_normal;

uniform float u_uv_scale;          // uv = mesh uv · scale
uniform float u_frequency;         // cells per unit of uv
uniform float u_bump;              // α of Eq. 9
uniform vec3 u_eye;                // world position of the camera
uniform vec3 u_forward;            // world, unit, the camera's viewing axis
uniform vec3 u_ray_step_x;         // world image-plane step per pixel at unit distance, +x
uniform vec3 u_ray_step_y;         // same, +y (gl_FragCoord.y, upward)
uniform int u_orthographic;        // 1: parallel rays along u_forward, steps in world units
uniform int u_light_count;
uniform vec4 u_light_position[MESH_MAX_LIGHTS]; // w = 0: xyz toward the light (unit); 1: point
uniform vec3 u_light_color[MESH_MAX_LIGHTS];    // rgb irradiance (w = 0) or intensity (w = 1)
uniform vec3 u_light_axis[MESH_MAX_LIGHTS];     // spot: unit direction it shines along
uniform vec3 u_light_cone[MESH_MAX_LIGHTS];     // spot scale, offset (0, 1: none); range (0: ∞)
uniform vec3 u_ambient;            // rgb radiance per unit albedo
uniform vec3 u_albedo_tint;        // the material's base colour factor times the noise albedo
uniform int u_base_texture;        // 1: the albedo is also tinted by t_base_color at the mesh uv
uniform sampler2D t_base_color;    // the material's base colour texture, sRGB-encoded
uniform vec3 u_emissive;           // glTF's emissive factor, linear rgb radiance
uniform int u_emissive_texture;    // 1: times t_emissive (sRGB-encoded) at the mesh uv
uniform sampler2D t_emissive;
uniform int u_occlusion_texture;   // 1: t_occlusion's red channel scales the ambient term
uniform sampler2D t_occlusion;
uniform int u_normal_texture;      // 1: t_normal_map (linear, 2 texel - 1) turns the frame
uniform sampler2D t_normal_map;
uniform float u_roughness;         // Beckmann α of the base material
uniform float u_specular;          // Fresnel reflectance at normal incidence (a dielectric's)
uniform float u_metallic;          // glTF's metallic factor: 1 reflects the albedo, no diffuse
uniform int u_slope_variance;      // 1: add the hidden slope covariance to the lobe
uniform int u_two_part_lobe;      // 1: the hidden covariance in a two-part lobe (lib/brdf.glsl)
uniform mat3 u_normal_from_model;  // inverse transpose of the pose's 3×3 (mesh.vert's)
uniform float u_object_scale;      // noise coordinates q per object-space unit (MESH_MAPPING)
uniform float u_triplanar_sharpness; // exponent of the triplanar weights, 1 to 64
#if MESH_BAKED
uniform sampler2D t_albedo;        // linear rgb, mip-mapped, anisotropic
uniform sampler2D t_normal;        // tangent-space normal normalize(-α∇h, 1), same sampler
uniform vec4 u_texture_from_uv;    // st = uv · xy + zw (the bake's uv window to [0, 1]²)
#endif

#if MESH_COMPOSITE
// The composite's linear albedo at uv (p = uv · frequency) for the footprint Σ_P (noise
// units², σ = ½ pixel) and the mask's height there (filtered or point sampled, as LCSN_FILTER).
vec3 mesh_composite_albedo(vec2 uv, vec2 p, vec3 footprint, float mask_height)
{
#if COMPOSITE_JOINT
    CompositeMask distribution = composite_mask(p, footprint);
    float coverage[COMPOSITE_MAX_LAYERS];
    composite_joint_coverage(distribution, coverage);
#endif
    vec3 albedo = vec3(0.0);
    for (int i = 0; i < COMPOSITE_MAX_LAYERS; ++i) {
        if (i >= u_layer_count) {
            break;
        }
        vec3 layer_albedo = u_layer_color[i];
        if (u_layer_kind[i] == COMPOSITE_EXEMPLAR) {
            vec2 at = uv * u_layer_tiles[i];
#if LCSN_FILTER
            // The footprint in the exemplar's level-0 texels: texel = p · tiles · size / f.
            float texels_per_unit = u_layer_tiles[i] * u_layer_size[i] / u_frequency;
            vec3 y = byexample_filtered_footprint(
                t_layer_image[i], t_layer_table[i], at,
                footprint * (texels_per_unit * texels_per_unit), u_layer_levels[i],
                u_layer_size[i], u_layer_seed[i]);
#else
            vec3 y = byexample_decorrelated(t_layer_image[i], t_layer_table[i], at, 0.0,
                                            u_layer_levels[i], u_layer_size[i],
                                            u_layer_seed[i]);
#endif
            layer_albedo = composite_exemplar_albedo(i, y);
        }
#if COMPOSITE_JOINT
        // Each layer by the share of the pixel it shows (lib/composite_mask.glsl).
        albedo += coverage[i] * layer_albedo;
#else
        float weight = i > 0 ? composite_transfer(u_layer_transfer[i], u_layer_edges[i],
                                                  mask_height) : 1.0;
        // Over: each layer covers what lies under it by its weight (the base by 1).
        albedo = mix(albedo, layer_albedo, weight);
#endif
    }
    return albedo;
}
#endif

#if MESH_MAPPING && !MESH_BAKED
// Object mapping's band: blend within 0.1 of a tie between |n| components (about ±4° of the
// 45° line between two faces of a box).
const float MESH_OBJECT_BAND = 0.1;
// Each projection's noise is shifted by its own offset (cells): where two projections see the
// same coordinates (an edge of a box along a diagonal plane) they stay independent.
const vec2 MESH_PROJECTION_OFFSET[3] = vec2[3](vec2(0.0), vec2(37.31, 11.83),
                                                vec2(-19.67, 53.91));

struct MeshObjectNoise {
    vec3 albedo;
    vec3 gradient;   // Σ w_k E_k ∂h_k/∂p (object space, per unit of noise coordinates)
    mat3 covariance; // Σ w_k² E_k Cov_k E_kᵀ (the projections' noises are independent)
    float share;     // Σ w_k q_k (the two-part lobe's share)
};

// The blended noise at noise coordinates q (object space times u_object_scale), for q's exact
// steps per pixel (step_x, step_y), with the projections' weights.
MeshObjectNoise mesh_object_noise(vec3 q, vec3 step_x, vec3 step_y, vec3 weights)
{
    MeshObjectNoise result = MeshObjectNoise(vec3(0.0), vec3(0.0), mat3(0.0), 0.0);
    for (int k = 0; k < 3; ++k) {
        float w = weights[k];
        if (w <= 0.0) {
            continue;
        }
        // Projection k's Jacobian: its 2D coordinates' derivatives along the pixel's x and y.
        vec3 footprint = footprint_covariance(triplanar_project(step_x, k) * u_frequency,
                                              triplanar_project(step_y, k) * u_frequency);
        LcsnSample s = lcsn_evaluate(triplanar_project(q, k) * u_frequency
                                     + MESH_PROJECTION_OFFSET[k], footprint);
        result.albedo += w * s.albedo;
        result.gradient += w * triplanar_embed(s.slope, k);
        float share = 1.0;
#if LCSN_MOMENTS
        result.covariance += (w * w) * triplanar_embed_covariance(s.slope_covariance, k);
        if (u_two_part_lobe != 0) {
            share = brdf_lobe_share(s.slope_covariance, s.slope_excess);
        }
#endif
        result.share += w * share;
    }
    return result;
}
#endif

layout(location = 0) out vec4 out_lit;              // linear rgb radiance, coverage 1
layout(location = 1) out vec4 out_albedo;           // linear rgb, eye depth along u_forward
layout(location = 2) out vec4 out_normal;           // world-space shading normal, 1
layout(location = 3) out vec4 out_surface;          // uv, surface slope α ∂h/∂u, α ∂h/∂v
layout(location = 4) out vec4 out_slope_covariance; // its hidden covariance (uu, uv, vv), the
                                                    // two-part lobe's share (1: one lobe)

void main()
{
    vec2 uv = v_uv * u_uv_scale;
    vec3 albedo;
    vec2 slope;
    vec3 hidden = vec3(0.0);
    float share = 1.0;
#if MESH_BAKED
    vec2 st = uv * u_texture_from_uv.xy + u_texture_from_uv.zw;
    albedo = texture(t_albedo, st).rgb;
    // The mip chain averages unit normals into shorter ones; what the hardware returns is
    // read back as a slope (the direction), as a normal-mapped material would use it.
    vec3 mapped = texture(t_normal, st).xyz;
    slope = -mapped.xy / max(mapped.z, 1e-4);
#else
    vec3 chord_x = dFdx(v_position);
    vec3 chord_y = dFdy(v_position);
    vec3 plane = cross(chord_x, chord_y);
    // The surface point's exact steps per pixel along x and y (lib/footprint.glsl), where the
    // triangle is not seen edge-on.
    bool exact = dot(plane, plane) > 0.0;
    vec3 step_x = chord_x;
    vec3 step_y = chord_y;
    if (exact) {
        plane = normalize(plane);
        step_x = u_orthographic != 0
            ? footprint_surface_step_parallel(u_forward, u_ray_step_x, plane)
            : footprint_surface_step(v_position, u_eye, u_forward, u_ray_step_x, plane);
        step_y = u_orthographic != 0
            ? footprint_surface_step_parallel(u_forward, u_ray_step_y, plane)
            : footprint_surface_step(v_position, u_eye, u_forward, u_ray_step_y, plane);
    }
#if MESH_MAPPING == 0
    vec2 p = uv * u_frequency;
    vec2 uv_chord_x = dFdx(p);
    vec2 uv_chord_y = dFdy(p);
    vec2 dpdx = uv_chord_x;
    vec2 dpdy = uv_chord_y;
    if (exact) {
        bool ok_x;
        bool ok_y;
        vec2 exact_x = footprint_uv_step(step_x, chord_x, chord_y, uv_chord_x, uv_chord_y, ok_x);
        vec2 exact_y = footprint_uv_step(step_y, chord_x, chord_y, uv_chord_x, uv_chord_y, ok_y);
        if (ok_x && ok_y) {
            dpdx = exact_x;
            dpdy = exact_y;
        }
    }
    vec3 footprint = footprint_covariance(dpdx, dpdy);
    LcsnSample s = lcsn_evaluate(p, footprint);
    albedo = s.albedo;
#if MESH_COMPOSITE
    if (u_layer_count > 0) {
        albedo = mesh_composite_albedo(uv, p, footprint, s.height);
    }
#endif
    float to_surface = u_bump * u_frequency;
    slope = to_surface * s.slope;
#if LCSN_MOMENTS
    hidden = (to_surface * to_surface) * s.slope_covariance;
    if (u_two_part_lobe != 0) {
        share = brdf_lobe_share(s.slope_covariance, s.slope_excess);
    }
#endif
#else
    // q is affine in position everywhere (not only on the triangle, as uv is), so its exact
    // steps are the surface steps taken to object space: the pose's inverse 3×3 is the
    // transpose of u_normal_from_model. A triangle seen (near) edge-on keeps the chords.
    mat3 model_from_world = transpose(u_normal_from_model);
    float xx = dot(chord_x, chord_x);
    float xy = dot(chord_x, chord_y);
    float yy = dot(chord_y, chord_y);
    if (!(xx * yy - xy * xy > 1e-10 * xx * yy)) {
        step_x = chord_x;
        step_y = chord_y;
    }
    vec3 n_object = normalize(v_object_normal);
    // The normal's variance over the footprint (σ = ½ pixel) widens the blend of the filtered
    // noise only: point samples (and the reference, their average) see the blend as it is.
    vec3 turn_x = dFdx(n_object);
    vec3 turn_y = dFdy(n_object);
    float normal_variance = LCSN_FILTER != 0
        ? 0.25 * (dot(turn_x, turn_x) + dot(turn_y, turn_y)) : 0.0;
#if MESH_MAPPING == 1
    vec3 weights = triplanar_weights(n_object, u_triplanar_sharpness, normal_variance);
#else
    vec3 weights = triplanar_dominant_weights(n_object, MESH_OBJECT_BAND, normal_variance);
#endif
    MeshObjectNoise noise = mesh_object_noise(
        v_object_position * u_object_scale, model_from_world * step_x * u_object_scale,
        model_from_world * step_y * u_object_scale, weights);
    albedo = noise.albedo;
#endif
#endif

    albedo *= u_albedo_tint;
    if (u_base_texture != 0) {
        // glTF's base colour texture, at the mesh's own uv (not scaled: it belongs to the mesh).
        albedo *= photo_srgb_decode(texture(t_base_color, v_uv).rgb);
    }

    TangentFrame frame = tangent_frame(v_normal, v_tangent);
    if (!gl_FrontFacing) {
        frame.n = -frame.n; // two-sided: the back of a sheet is lit as its own surface
    }
    if (u_normal_texture != 0) {
        frame = tangent_frame_mapped(frame, texture(t_normal_map, v_uv).xyz * 2.0 - 1.0);
    }
#if MESH_MAPPING && !MESH_BAKED
    // The blended height's gradient on the surface (the surface gradient, docs/MATH.md): in
    // world space the object-space gradient g is G g (G = u_normal_from_model), and its
    // components on the frame's tangents, t·G g = (Gᵀt)·g, are the slopes of Eq. 9.
    vec3 along_t = model_from_world * frame.t;
    vec3 along_b = model_from_world * frame.b;
    float to_surface = u_bump * u_frequency;
    slope = to_surface * vec2(dot(along_t, noise.gradient), dot(along_b, noise.gradient));
#if LCSN_MOMENTS
    hidden = (to_surface * to_surface)
        * triplanar_frame_covariance(noise.covariance, along_t, along_b);
    share = noise.share;
#endif
#endif
    vec3 normal = tangent_to_world(frame, tangent_bumped_normal(slope));
    // An orthographic camera's rays are parallel: every fragment is seen along -u_forward.
    vec3 toward_eye = u_orthographic != 0 ? -u_forward : normalize(u_eye - v_position);
    vec3 view = tangent_from_world(frame, toward_eye);
    float base = 0.5 * u_roughness * u_roughness;
    // Clamp to positive semi-definite: float32 cancellation can leave tiny negative variances.
    vec3 extra = u_slope_variance != 0 ? hidden : vec3(0.0);
    extra.xz = max(extra.xz, 0.0);
    extra.y = clamp(extra.y, -sqrt(extra.x * extra.z), sqrt(extra.x * extra.z));
    vec3 base_covariance = vec3(base, 0.0, base);
    // glTF's occlusion darkens the indirect (here: ambient) light only; emission adds.
    float occlusion = u_occlusion_texture != 0 ? texture(t_occlusion, v_uv).r : 1.0;
    vec3 emitted = u_emissive * (u_emissive_texture != 0
                                 ? photo_srgb_decode(texture(t_emissive, v_uv).rgb) : vec3(1.0));
    vec3 lit = u_ambient * albedo * occlusion + emitted;
    // glTF's metallic-roughness model: metals trade their diffuse term for coloured Fresnel.
    vec3 diffuse_albedo = albedo * (1.0 - u_metallic);
    vec3 f0 = mix(vec3(u_specular), albedo, u_metallic);
    for (int i = 0; i < min(u_light_count, MESH_MAX_LIGHTS); ++i) {
        vec3 toward = u_light_position[i].xyz;
        vec3 irradiance = u_light_color[i];
        if (u_light_position[i].w != 0.0) {
            vec3 offset = u_light_position[i].xyz - v_position;
            float distance2 = max(dot(offset, offset), 1e-12);
            toward = offset * inversesqrt(distance2);
            float cone = clamp(dot(u_light_axis[i], -toward) * u_light_cone[i].x
                               + u_light_cone[i].y, 0.0, 1.0);
            float range = u_light_cone[i].z;
            float window = 1.0;
            if (range > 0.0) {
                float r2 = distance2 / (range * range);
                window = clamp(1.0 - r2 * r2, 0.0, 1.0);
                window *= window;
            }
            irradiance *= cone * cone * window / distance2;
        }
        lit += irradiance * brdf_radiance(diffuse_albedo, view, tangent_from_world(frame, toward),
                                          slope, extra, share, base_covariance, f0);
    }

    out_lit = vec4(lit, 1.0);
    // Depth rides in the albedo's spare alpha: pyrender's convention, the eye-space distance
    // along the viewing axis (a 24-bit depth buffer read back would quantise it).
    out_albedo = vec4(albedo, dot(v_position - u_eye, u_forward));
    out_normal = vec4(normal, 1.0);
    out_surface = vec4(uv, slope);
    out_slope_covariance = vec4(hidden, share);
}
