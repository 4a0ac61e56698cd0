#version 430
// Live frames with motion vectors: the noise coordinates of two phase-shifted layers (RG and
// BA, uv units: one frame height is 1) carried to this frame, X_t(x) = X_{t-1}(x + m(x)) with
// m the engine's motion vector (previous position minus current, pixels); a layer that
// live_renew.frag renews this frame starts again from the screen grid (Neyret 2003,
// "Advected textures"). With a depth buffer, a pixel whose surface was hidden in the frame
// before (a disocclusion: what was seen at x + m then lies at another distance) starts from
// the screen grid too, instead of inheriting the coordinates of what hid it; the second
// target keeps this frame's distances for the next frame's test.
#include "lib/advect.glsl"
#include "lib/depth.glsl"

uniform sampler2D t_previous;  // the coordinates of the frame before (RGBA32F)
uniform sampler2D t_motion;    // RG: motion vectors, pixels, the frame's pixel axes
uniform sampler2D t_state;     // this frame's renewal state (live_renew.frag)
uniform sampler2D t_depth;     // the caller's depth buffer, when u_has_depth
uniform sampler2D t_previous_distance;  // the frame before's distances, when u_check_depth
uniform vec2 u_frame_size;     // W, H, pixels
uniform int u_start;           // 1: both layers start from the screen grid this frame
uniform int u_has_depth;       // 1: t_depth holds this frame's depth buffer
uniform int u_check_depth;     // 1: and t_previous_distance the frame before's
uniform vec2 u_depth_range;    // camera near, far (> 0): perspective depth; (0, 0): linear
uniform float u_depth_tolerance;  // relative distance change still taken as the same surface

layout(location = 0) out vec4 out_coords;
layout(location = 1) out vec4 out_distance;

vec4 previous_at(ivec2 texel)
{
    return texelFetch(t_previous, clamp(texel, ivec2(0), ivec2(u_frame_size) - 1), 0);
}

float previous_distance_at(ivec2 texel)
{
    return texelFetch(t_previous_distance, clamp(texel, ivec2(0), ivec2(u_frame_size) - 1),
                      0).r;
}

// The surface at `source` in the frame before is not this pixel's: no one of the four texels
// around it was within the tolerance of this pixel's distance `here` (all four, so that
// a pixel next to a silhouette, whose bilinear taps straddle it, is still tracked).
bool disoccluded(vec2 source, float here)
{
    ivec2 c = ivec2(floor(source - 0.5));
    float nearest = 3.0e38;
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            nearest = min(nearest, abs(previous_distance_at(c + ivec2(i, j)) - here));
        }
    }
    return nearest > u_depth_tolerance * here;
}

void main()
{
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec2 grid = gl_FragCoord.xy / u_frame_size.y;
    vec2 source = gl_FragCoord.xy + texelFetch(t_motion, texel, 0).xy;
    vec2 edge = clamp(source, vec2(0.5), u_frame_size - 0.5);
    // Bilinear between texel centres (the texture filters linearly and clamps).
    vec4 carried = texture(t_previous, edge / u_frame_size);
    if (edge != source) {
        ivec2 c = ivec2(edge);
        ivec2 back = ivec2(c.x == int(u_frame_size.x) - 1 ? -1 : 0,
                           c.y == int(u_frame_size.y) - 1 ? -1 : 0);
        vec4 origin = previous_at(c + back);
        vec4 step_x = previous_at(c + back + ivec2(1, 0)) - origin;
        vec4 step_y = previous_at(c + back + ivec2(0, 1)) - origin;
        vec2 beyond = source - edge;
        carried = vec4(advect_extend(carried.xy, step_x.xy, step_y.xy, beyond),
                       advect_extend(carried.zw, step_x.zw, step_y.zw, beyond));
    }
    float here = u_has_depth != 0
        ? depth_distance(texelFetch(t_depth, texel, 0).r, u_depth_range) : 0.0;
    // Content coming in over the border has no distance to compare: it is extended.
    bool fresh = u_check_depth != 0 && edge == source && disoccluded(source, here);
    // A fade in its first frame (y = 0) has just renewed the layer not shown (1 - x).
    vec4 state = texelFetch(t_state, ivec2(0), 0);
    bool renewed = state.y == 0.0;
    bool reset0 = fresh || u_start != 0 || (renewed && state.x > 0.5);
    bool reset1 = fresh || u_start != 0 || (renewed && state.x < 0.5);
    out_coords = vec4(reset0 ? grid : carried.xy, reset1 ? grid : carried.zw);
    out_distance = vec4(here, 0.0, 0.0, 0.0);
}
