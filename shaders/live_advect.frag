#version 430
// Live frames with motion vectors: the noise coordinates of two phase-shifted layers (RG and
// BA, uv units: one frame height is 1) carried to this frame, X_t(x) = X_{t-1}(x + m(x)) with
// m the engine's motion vector (previous position minus current, pixels); a layer whose
// phase wraps starts again from the screen grid (Neyret 2003, "Advected textures").
#include "lib/advect.glsl"

uniform sampler2D t_previous;  // the coordinates of the frame before (RGBA32F)
uniform sampler2D t_motion;    // RG: motion vectors, pixels, the frame's pixel axes
uniform vec2 u_frame_size;     // W, H, pixels
uniform ivec2 u_reset;         // 1: that layer starts again from the screen grid this frame

layout(location = 0) out vec4 out_coords;

vec4 previous_at(ivec2 texel)
{
    return texelFetch(t_previous, clamp(texel, ivec2(0), ivec2(u_frame_size) - 1), 0);
}

void main()
{
    vec2 grid = gl_FragCoord.xy / u_frame_size.y;
    vec2 source = gl_FragCoord.xy + texelFetch(t_motion, ivec2(gl_FragCoord.xy), 0).xy;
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
    out_coords = vec4(u_reset.x != 0 ? grid : carried.xy, u_reset.y != 0 ? grid : carried.zw);
}
