#version 430
// Live frames, per layer: the control maps the noise reads at its impulses (t_control_params,
// t_control_color of lib/lcsn.glsl), from the analysed frame: the GPU counterpart of
// stylize.photo.maps.layer_controls. Sources: 0 = none, and per map
//   rotation   1 structure (normals where the surface is seen at a slant)
//   scale      1 detail, 2 depth (near = scale_range.y, far = scale_range.x)
//   density    1 darkness, 2 lightness, 3 detail
//   randomness 1 coherence
//   color      1 photo
#include "lib/photo.glsl"

uniform sampler2D t_tensor;  // blurred Ix², Iy², Ix Iy
uniform sampler2D t_color;   // linear rgb, L*/100
uniform sampler2D t_shape;   // blurred tangent vector from normals, depth 0..1

uniform int u_rotation_source;
uniform int u_scale_source;
uniform int u_density_source;
uniform int u_randomness_source;
uniform int u_color_source;
uniform vec2 u_scale_range;       // (detailed / far, flat / near)
uniform float u_density_gamma;
uniform vec2 u_density_range;
uniform vec2 u_randomness_range;  // (coherent, isotropic)
uniform float u_saturation;
uniform float u_color_variation;  // std of ln brightness, shared by the channels
uniform float u_tint_variation;   // std of ln factor per channel
uniform float u_detail_reference; // RMS lightness gradient per control texel read as detail 1
uniform float u_jitter;
uniform uint u_seed;
// The preset's calibrated drive (stylize.photo.tone.ToneCurve.drive) at display tones k/16,
// k = 0..16: the tone the layers are driven with to reproduce tone t. u_calibrated == 0
// leaves the frame's tone as it is.
#define LIVE_DRIVE_STEPS 16
uniform int u_calibrated;
uniform float u_drive[LIVE_DRIVE_STEPS + 1];

layout(location = 0) out vec4 out_params; // rotation (rad), scale, density, randomness
layout(location = 1) out vec4 out_color;  // spot colour (linear rgb), jitter

// The drive tone for display tone t in [0, 1], piecewise linear in the table.
float live_drive(float t)
{
    float x = clamp(t, 0.0, 1.0) * float(LIVE_DRIVE_STEPS);
    int i = min(int(x), LIVE_DRIVE_STEPS - 1);
    return mix(u_drive[i], u_drive[i + 1], x - float(i));
}

void main()
{
    ivec2 here = ivec2(gl_FragCoord.xy);
    vec3 tensor = texelFetch(t_tensor, here, 0).xyz;
    vec4 color = texelFetch(t_color, here, 0);
    vec4 shape = texelFetch(t_shape, here, 0);
    float detail = clamp(sqrt(max(tensor.x + tensor.y, 0.0)) / u_detail_reference, 0.0, 1.0);
    // Tone and colour the layers read: the frame's, or with its tone replaced by the drive
    // tone at constant chromaticity (stylize.photo.tone.with_tone).
    float light = color.a;
    vec3 rgb = color.rgb;
    if (u_calibrated != 0) {
        float y = photo_luminance(color.rgb);
        float drive_y = photo_srgb_decode(vec3(live_drive(photo_srgb_encode(vec3(y)).x))).x;
        light = photo_lightness(drive_y);
        rgb = y < 1e-4 ? vec3(drive_y) : min(color.rgb * (drive_y / y), vec3(1.0));
    }

    float rotation = 0.0;
    if (u_rotation_source == 1) {
        vec2 image = photo_tangent_vector(tensor);
        float image_length = length(image);
        vec2 direction = image_length > 0.0 ? image / image_length : vec2(0.0);
        // Normals' tangent weighs |n_xy|² (its length); the image's structure the rest.
        vec2 normal = shape.xy;
        rotation = photo_half_angle(direction * (1.0 - min(length(normal), 1.0)) + normal);
    }
    float scale = 1.0;
    if (u_scale_source == 1) {
        scale = u_scale_range.y * pow(u_scale_range.x / u_scale_range.y, detail);
    } else if (u_scale_source == 2) {
        scale = u_scale_range.y * pow(u_scale_range.x / u_scale_range.y, shape.z);
    }
    float density = 1.0;
    if (u_density_source != 0) {
        float source = u_density_source == 1 ? 1.0 - light
                     : u_density_source == 2 ? light : detail;
        density = mix(u_density_range.x, u_density_range.y, pow(source, u_density_gamma));
    }
    float randomness = 0.0;
    if (u_randomness_source == 1) {
        randomness = mix(u_randomness_range.x, u_randomness_range.y,
                         1.0 - photo_coherence(tensor));
    }
    vec3 spot = vec3(1.0);
    if (u_color_source == 1) {
        float y = photo_luminance(rgb);
        spot = max(vec3(y) + u_saturation * (rgb - vec3(y)), vec3(0.0));
        // One independent factor per texel is one per spot: each impulse reads one texel.
        vec3 deviates = photo_normal3(uvec3(uvec2(here), u_seed));
        spot *= exp(u_color_variation * deviates.x + u_tint_variation
                    * photo_normal3(uvec3(uvec2(here), u_seed + 1u)));
    }
    out_params = vec4(rotation, scale, density, randomness);
    out_color = vec4(spot, u_jitter);
}
