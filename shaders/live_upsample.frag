#version 430
// Live frames with moving strokes: a control map resampled to a finer grid, bilinearly, so
// that the advected noise (live_post.frag, LCSN_ADVECTED) reads it with its nearest texel.
// An impulse then reads the map's bilinear interpolant at the nearest fine texel centre: its
// value changes in steps of the interpolant over one fine texel as it moves, instead of a
// whole control texel's jump, and one texel fetch per impulse replaces four. The rotation
// (x, when u_angle), an angle modulo π that must not be averaged across its wrap, keeps the
// nearest coarse texel, which is the one the coarse map's nearest lookup gives.

uniform sampler2D t_source;  // the control map, filtered linearly, clamped at the edges
uniform vec2 u_target_size;  // the fine grid, texels
uniform int u_angle;         // 1: x is an angle

layout(location = 0) out vec4 out_value;

void main()
{
    vec2 uv = gl_FragCoord.xy / u_target_size;
    out_value = texture(t_source, uv);
    if (u_angle != 0) {
        ivec2 size = textureSize(t_source, 0);
        out_value.x = texelFetch(t_source, clamp(ivec2(floor(uv * vec2(size))), ivec2(0),
                                                 size - 1), 0).x;
    }
}
