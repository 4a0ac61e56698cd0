// Local spot noise, control maps: the lookups that let images aligned with the output vary the
// rotation, scale, density, rotation randomness, spot colour and jitter across it. Each is
// read with the nearest texel at an impulse's position (or the shading point, for the far
// field's local mean) and falls back to the preset's constants where its map is absent or
// LCSN_CONTROLS is 0 (lib/lcsn_config.glsl holds the flags and uniforms).

#include "lib/lcsn_config.glsl"

ivec2 lcsn_control_texel(sampler2D map, vec2 p)
{
    ivec2 size = textureSize(map, 0);
    vec2 uv = p * u_control_from_noise.xy + u_control_from_noise.zw;
    return clamp(ivec2(floor(uv * vec2(size))), ivec2(0), size - 1);
}

// (rotation offset, scale factor, density factor, rotation randomness) at noise position p.
vec4 lcsn_control_params(vec2 p)
{
    vec4 params = vec4(0.0, 1.0, 1.0, u_rotation_randomness);
#if LCSN_CONTROLS
    if ((u_control_flags & (LCSN_CONTROL_ROTATION | LCSN_CONTROL_SCALE | LCSN_CONTROL_DENSITY
                            | LCSN_CONTROL_RANDOMNESS)) != 0) {
        vec4 texel = texelFetch(t_control_params, lcsn_control_texel(t_control_params, p), 0);
        if ((u_control_flags & LCSN_CONTROL_ROTATION) != 0) params.x = texel.x;
        if ((u_control_flags & LCSN_CONTROL_SCALE) != 0) params.y = texel.y;
        if ((u_control_flags & LCSN_CONTROL_DENSITY) != 0) params.z = texel.z;
        if ((u_control_flags & LCSN_CONTROL_RANDOMNESS) != 0) params.w = texel.w;
    }
#endif
    return params;
}

// (spot colour factor, jitter) at noise position p.
vec4 lcsn_control_color(vec2 p)
{
    vec4 color = vec4(1.0, 1.0, 1.0, u_jitter);
#if LCSN_CONTROLS
    if ((u_control_flags & (LCSN_CONTROL_COLOR | LCSN_CONTROL_JITTER)) != 0) {
        vec4 texel = texelFetch(t_control_color, lcsn_control_texel(t_control_color, p), 0);
        if ((u_control_flags & LCSN_CONTROL_COLOR) != 0) color.rgb = texel.rgb;
        if ((u_control_flags & LCSN_CONTROL_JITTER) != 0) color.a = texel.a;
    }
#endif
    return color;
}
