#version 430
// Live frames with motion vectors: the renewal state of the two advected layers, two texels.
// Texel 0: x, the layer shown (0 or 1); y, frames into a fade, -1 when none; z, w, each
// layer's generation, 0..15, which picks its noise offset. Texel 1: x, frames since the last
// renewal (the age of the layer shown, or of the one fading in); y, the frames of the current
// or last fade. The layer shown is renewed when it has stretched by more than
// u_renew_stretch over more than u_renew_share of the frame, the video path's test
// (stylize.video.coherent: the 90th percentile of max |log σ|), counted on a grid of
// u_samples pixels of its coordinates: the other layer restarts from the screen grid
// (live_advect.frag) and fades in, and the two swap roles. A still or rigidly moving scene
// never stretches, so it never fades (Neyret 2003, "Advected textures", renews on a fixed
// period instead).
//
// A fade lasts half the life of the layer it replaces, between u_fade_frames.x and .y frames:
// where the motion stretches a layer within fewer frames than the longest fade, a fade of
// that length would outlast the layer (the one fading in would have stretched as far as the
// one it replaces before it is shown alone, and two layers would be drawn all the time).
// Slow motion keeps the longest fade.
#include "lib/advect.glsl"

uniform sampler2D t_state;      // the state of the frame before (RGBA32F, 2 x 1 texels)
uniform sampler2D t_coords;     // the layers' coordinates of the frame before (RG, BA)
uniform vec2 u_frame_size;      // W, H, pixels
uniform ivec2 u_samples;        // sample grid, pixels along x and y
uniform float u_screen_step;    // uv per pixel of the screen grid, 1 / H
uniform float u_step_limit;     // longest Jacobian column taken from the map, uv per pixel
uniform float u_renew_stretch;  // max |log σ| beyond which a pixel counts as stretched
uniform float u_renew_share;    // share of stretched pixels that renews the layer, 0..1
uniform vec2 u_fade_frames;     // shortest and longest fade, frames, 1 <= x <= y
uniform int u_start;            // 1: the coordinates start from the screen grid this frame

layout(location = 0) out vec4 out_state;

vec2 coords_at(ivec2 texel, int layer)
{
    vec4 value = texelFetch(t_coords, clamp(texel, ivec2(0), ivec2(u_frame_size) - 1), 0);
    return layer == 0 ? value.xy : value.zw;
}

float stretch_at(ivec2 texel, int layer)
{
    ivec2 size = ivec2(u_frame_size);
    vec2 here = coords_at(texel, layer);
    vec2 jx = advect_column(advect_difference(
        coords_at(texel - ivec2(1, 0), layer), here, coords_at(texel + ivec2(1, 0), layer),
        texel.x > 0, texel.x < size.x - 1), vec2(u_screen_step, 0.0), u_step_limit);
    vec2 jy = advect_column(advect_difference(
        coords_at(texel - ivec2(0, 1), layer), here, coords_at(texel + ivec2(0, 1), layer),
        texel.y > 0, texel.y < size.y - 1), vec2(0.0, u_screen_step), u_step_limit);
    return advect_stretch(jx, jy, u_screen_step);
}

// Both texels' fragments compute the same state; each writes its own half.
void main()
{
    bool timing = int(gl_FragCoord.x) == 1;
    if (u_start != 0) {
        out_state = timing ? vec4(0.0, u_fade_frames.y, 0.0, 0.0) : vec4(0.0, -1.0, 0.0, 1.0);
        return;
    }
    vec4 state = texelFetch(t_state, ivec2(0), 0);
    vec4 clock = texelFetch(t_state, ivec2(1, 0), 0);
    clock.x += 1.0;
    if (state.y >= 0.0) {
        state.y += 1.0;
        if (state.y >= clock.y) {
            state.x = 1.0 - state.x;
            state.y = -1.0;
        }
        out_state = timing ? clock : state;
        return;
    }
    int shown = state.x < 0.5 ? 0 : 1;
    int stretched = 0;
    for (int j = 0; j < u_samples.y; ++j) {
        for (int i = 0; i < u_samples.x; ++i) {
            ivec2 texel = ivec2((vec2(i, j) + 0.5) * u_frame_size / vec2(u_samples));
            stretched += stretch_at(texel, shown) > u_renew_stretch ? 1 : 0;
        }
    }
    if (float(stretched) > u_renew_share * float(u_samples.x * u_samples.y)) {
        state.y = 0.0;
        float next = mod((shown == 0 ? state.z : state.w) + 1.0, 16.0);
        if (shown == 0) {
            state.w = next;
        } else {
            state.z = next;
        }
        clock.y = clamp(floor(0.5 * clock.x + 0.5), u_fade_frames.x, u_fade_frames.y);
        clock.x = 0.0;
    }
    out_state = timing ? clock : state;
}
