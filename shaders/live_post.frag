#version 430
// Live frames, per layer: the filtered noise over the frame, laid on the canvas. The frame
// (W, H) covers uv = (0, 0, W/H, 1) as a photo does (stylize.photo.photo_uv), so noise space
// is p = gl_FragCoord.xy / H · frequency, the pixel Jacobian is diag(f/H) and the footprint
// Σ_P = (σ f/H)² I with σ = 0.5 pixel (Eq. 5). Control maps come from live_controls.frag.
#include "lib/lcsn.glsl"
#include "lib/photo.glsl"

uniform vec2 u_frame_size;     // W, H, pixels
uniform float u_frequency;     // grid cells per frame height
uniform sampler2D t_canvas;    // the canvas so far, when u_first_layer == 0
uniform sampler2D t_base;      // blurred frame colour (rgb), for the first layer's canvas
uniform int u_first_layer;
uniform vec3 u_paper;
uniform float u_base_photo;
uniform float u_opacity;
uniform float u_impasto;
uniform int u_multiply;
uniform float u_rows_down;     // +1: rows go down the picture, -1: up (impasto light)
uniform int u_srgb_output;     // 1: write sRGB-encoded values (last layer only)

layout(location = 0) out vec4 out_color;

#if LCSN_ADVECTED
// Strokes that move with the scene (stylize.live, motion_texture or uv_texture): the noise of
// each pixel is at coordinates read from t_coords, two layers (RG, BA) blended, each filtered
// with the footprint of its map's Jacobian (texture.frag's advected variant does the same
// for video files).
#include "lib/advect.glsl"
#include "lib/footprint.glsl"
uniform sampler2D t_coords;     // RG, BA: the layers' coordinates, uv (frame heights) or the
                                // surface's own uv
uniform sampler2D t_state;      // renewal state (live_renew.frag): weights, generations in
                                // texel 0, the fade's length in texel 1's y
uniform vec2 u_generation_step; // noise-space shift between generations, cells
uniform float u_screen_step;    // uv per pixel of the screen grid, 1 / H
uniform float u_step_limit;     // longest Jacobian column taken from the map, uv per pixel

vec2 layer_coords(ivec2 texel, int layer)
{
    vec4 value = texelFetch(t_coords, clamp(texel, ivec2(0), ivec2(u_frame_size) - 1), 0);
    return layer == 0 ? value.xy : value.zw;
}

// One layer's sample; its analytic local mean too when `blending` (only a fade needs it).
LcsnSample layer_sample(int layer, bool blending, out LcsnFarField local)
{
    ivec2 texel = ivec2(gl_FragCoord.xy);
    ivec2 size = ivec2(u_frame_size);
    vec2 here = layer_coords(texel, layer);
    vec2 jx = u_frequency * advect_column(advect_difference(
        layer_coords(texel - ivec2(1, 0), layer), here, layer_coords(texel + ivec2(1, 0), layer),
        texel.x > 0, texel.x < size.x - 1), vec2(u_screen_step, 0.0), u_step_limit);
    vec2 jy = u_frequency * advect_column(advect_difference(
        layer_coords(texel - ivec2(0, 1), layer), here, layer_coords(texel + ivec2(0, 1), layer),
        texel.y > 0, texel.y < size.y - 1), vec2(0.0, u_screen_step), u_step_limit);
    vec4 state = texelFetch(t_state, ivec2(0), 0);
    vec2 p = here * u_frequency + (layer == 0 ? state.z : state.w) * u_generation_step;
    vec3 footprint = footprint_covariance(jx, jy);
    advect_control_map(gl_FragCoord.xy, p, jx, jy, u_frame_size, lcsn_control_matrix,
                       lcsn_control_offset);
    lcsn_control_turn = advect_turn(jx, jy);
    if (blending) {
        local = lcsn_far_field(p, footprint);
    }
    return lcsn_evaluate(p, footprint);
}

// The two layers mixed about their analytic local means, deviations scaled by
// 1 / sqrt(Σ w²): mean and variance of one layer kept (stylize.video.coherent.blend).
LcsnSample blended_sample()
{
    vec2 w = advect_fade_weights(texelFetch(t_state, ivec2(0), 0),
                                 texelFetch(t_state, ivec2(1, 0), 0).y);
    LcsnFarField local0;
    LcsnFarField local1;
    if (w.y <= 0.0) {
        return layer_sample(0, false, local0);
    }
    if (w.x <= 0.0) {
        return layer_sample(1, false, local1);
    }
    LcsnSample a = layer_sample(0, true, local0);
    LcsnSample b = layer_sample(1, true, local1);
    float gain = inversesqrt(dot(w, w));
    float mean_height = w.x * local0.mean_height + w.y * local1.mean_height;
    vec3 mean_albedo = w.x * local0.mean_albedo + w.y * local1.mean_albedo;
    LcsnSample s = a;
    s.height = mean_height + gain * (w.x * (a.height - local0.mean_height)
                                     + w.y * (b.height - local1.mean_height));
    s.albedo = mean_albedo + gain * (w.x * (a.albedo - local0.mean_albedo)
                                     + w.y * (b.albedo - local1.mean_albedo));
    s.slope = gain * (w.x * a.slope + w.y * b.slope);
    return s;
}
#endif

void main()
{
#if LCSN_ADVECTED
    LcsnSample s = blended_sample();
#else
    vec2 p = gl_FragCoord.xy / u_frame_size.y * u_frequency;
    float sigma = 0.5 * u_frequency / u_frame_size.y;
    LcsnSample s = lcsn_evaluate(p, vec3(sigma * sigma, 0.0, sigma * sigma));
#endif
    vec3 canvas;
    if (u_first_layer != 0) {
        vec2 uv = gl_FragCoord.xy / u_frame_size;
        canvas = mix(u_paper, texture(t_base, uv).rgb, u_base_photo);
    } else {
        canvas = texelFetch(t_canvas, ivec2(gl_FragCoord.xy), 0).rgb;
    }
    float shading = u_impasto > 0.0 ? photo_shading(s.slope, u_impasto, u_rows_down) : 1.0;
    vec3 color = photo_composite(canvas, s.albedo, s.height, u_background, u_opacity, shading,
                                 u_multiply);
    out_color = vec4(u_srgb_output != 0 ? photo_srgb_encode(color) : color, 1.0);
}
