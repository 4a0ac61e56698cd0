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

void main()
{
    vec2 p = gl_FragCoord.xy / u_frame_size.y * u_frequency;
    float sigma = 0.5 * u_frequency / u_frame_size.y;
    LcsnSample s = lcsn_evaluate(p, vec3(sigma * sigma, 0.0, sigma * sigma));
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
