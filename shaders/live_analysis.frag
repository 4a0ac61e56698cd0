#version 430
// Live frames, pass 1 of stylize.live.FramePostProcessor: per control texel, the structure
// tensor's products (3x3 Sobel of CIE lightness, scaled 1/8 to units per control texel, as
// analysis.structure_tensor), the frame's colour and lightness, and the shape cues of the
// optional normal and depth buffers. Control texels cover the frame exactly; t_frame is read
// through a bilinear sampler, so a control texel of 2x2 frame pixels averages them.
#include "lib/photo.glsl"
#include "lib/depth.glsl"

uniform sampler2D t_frame;   // the caller's colour texture
uniform sampler2D t_normal;  // view-space normals (x right, y up), when u_has_normal
uniform sampler2D t_depth;   // depth buffer values in [0, 1], when u_has_depth
uniform int u_srgb_input;    // 1: t_frame holds sRGB-encoded values
uniform int u_normal_encoded;  // 1: normals stored as 0.5 + 0.5 n (8-bit textures)
uniform int u_has_normal;
uniform int u_has_depth;
uniform float u_rows_down;   // +1: frame rows go down the picture (row 0 on top), -1: up
uniform vec2 u_depth_range;  // camera near, far (> 0): linearize; (0, 0): depth is linear
uniform vec2 u_control_size; // control texels

layout(location = 0) out vec4 out_tensor; // Ix², Iy², Ix Iy, 0
layout(location = 1) out vec4 out_color;  // linear rgb, L*/100
layout(location = 2) out vec4 out_shape;  // tangent doubled-angle vector · |n_xy|², depth 0..1, 0

vec3 frame_color(vec2 uv)
{
    vec3 rgb = texture(t_frame, uv).rgb;
    return u_srgb_input != 0 ? photo_srgb_decode(rgb) : max(rgb, vec3(0.0));
}

float frame_lightness(vec2 uv)
{
    return photo_lightness(photo_luminance(frame_color(uv)));
}

void main()
{
    vec2 texel = 1.0 / u_control_size;
    vec2 uv = gl_FragCoord.xy * texel;
    float l[9];
    for (int j = 0; j < 3; ++j) {
        for (int i = 0; i < 3; ++i) {
            l[3 * j + i] = frame_lightness(uv + vec2(i - 1, j - 1) * texel);
        }
    }
    float ix = ((l[2] + 2.0 * l[5] + l[8]) - (l[0] + 2.0 * l[3] + l[6])) / 8.0;
    float iy = ((l[6] + 2.0 * l[7] + l[8]) - (l[0] + 2.0 * l[1] + l[2])) / 8.0;
    out_tensor = vec4(ix * ix, iy * iy, ix * iy, 0.0);
    out_color = vec4(frame_color(uv), l[4]);

    vec2 tangent = vec2(0.0);
    if (u_has_normal != 0) {
        vec3 n = texture(t_normal, uv).xyz;
        n = u_normal_encoded != 0 ? 2.0 * n - 1.0 : n;
        // Frame axes: x right, y along the rows; view-space y is up.
        vec2 projected = vec2(n.x, -u_rows_down * n.y);
        // The tangent is perpendicular to the projected normal: doubled angle + π, weighted
        // by |n_xy|² (no direction where the surface faces the camera).
        tangent = -vec2(projected.x * projected.x - projected.y * projected.y,
                        2.0 * projected.x * projected.y);
    }
    float depth = 0.0;
    if (u_has_depth != 0) {
        float d = texture(t_depth, uv).r;
        if (u_depth_range.y > 0.0) {
            float near = u_depth_range.x, far = u_depth_range.y;
            depth = clamp((depth_distance(d, u_depth_range) - near) / (far - near), 0.0, 1.0);
        } else {
            depth = clamp(d, 0.0, 1.0);
        }
    }
    out_shape = vec4(tangent, depth, 0.0);
}
