// Local spot noise, control maps: the lookups that let images aligned with the output vary the
// rotation, scale, density, rotation randomness, spot colour and jitter across it. Each is
// read with the nearest texel at an impulse's position (or the shading point, for the far
// field's local mean) and falls back to the preset's constants where its map is absent or
// LCSN_CONTROLS is 0 (lib/lcsn_config.glsl holds the flags and uniforms).

#include "lib/lcsn_config.glsl"

#if LCSN_ADVECTED
// Set once per pixel by the entry point, before lcsn_evaluate: control uv = M p + offset, the
// pixel's local inverse of its advected coordinates (the maps are in screen space, the noise
// is not), and the angle by which screen directions turn into noise directions there (added
// to the rotation map, which is measured on the screen).
mat2 lcsn_control_matrix = mat2(1.0);
vec2 lcsn_control_offset = vec2(0.0);
float lcsn_control_turn = 0.0;
#endif

ivec2 lcsn_control_texel(sampler2D map, vec2 p)
{
    ivec2 size = textureSize(map, 0);
#if LCSN_ADVECTED
    vec2 uv = lcsn_control_matrix * p + lcsn_control_offset;
#else
    vec2 uv = p * u_control_from_noise.xy + u_control_from_noise.zw;
#endif
    return clamp(ivec2(floor(uv * vec2(size))), ivec2(0), size - 1);
}

#if LCSN_ADVECTED
// Advected noise moves across the maps by fractions of a texel from frame to frame: the maps
// are read through the texture unit's filter, bilinear where the caller binds them filtering
// linearly, clamped at the edges (video frames), or the nearest texel of maps it resampled
// bilinearly to the frame's resolution (live frames, live_upsample.frag: one fetch). Either
// way a spot's density and colour change by a fraction instead of jumping at texel edges;
// each impulse still reads one value, so every spot stays whole. The rotation, an angle
// modulo π that must not be averaged across its wrap, keeps the nearest texel.
vec4 lcsn_control_filtered(sampler2D map, vec2 p, bool angle)
{
    vec2 uv = lcsn_control_matrix * p + lcsn_control_offset;
    vec4 value = texture(map, uv);
    if (angle) {
        value.x = texelFetch(map, lcsn_control_texel(map, p), 0).x;
    }
    return value;
}
#endif

// (rotation offset, scale factor, density factor, rotation randomness) at noise position p.
vec4 lcsn_control_params(vec2 p)
{
    vec4 params = vec4(0.0, 1.0, 1.0, u_rotation_randomness);
#if LCSN_CONTROLS
    if ((u_control_flags & (LCSN_CONTROL_ROTATION | LCSN_CONTROL_SCALE | LCSN_CONTROL_DENSITY
                            | LCSN_CONTROL_RANDOMNESS)) != 0) {
#if LCSN_ADVECTED
        vec4 texel = lcsn_control_filtered(t_control_params, p,
                                           (u_control_flags & LCSN_CONTROL_ROTATION) != 0);
#else
        vec4 texel = texelFetch(t_control_params, lcsn_control_texel(t_control_params, p), 0);
#endif
#if LCSN_ADVECTED
        if ((u_control_flags & LCSN_CONTROL_ROTATION) != 0) params.x = texel.x + lcsn_control_turn;
#else
        if ((u_control_flags & LCSN_CONTROL_ROTATION) != 0) params.x = texel.x;
#endif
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
#if LCSN_ADVECTED
        vec4 texel = lcsn_control_filtered(t_control_color, p, false);
#else
        vec4 texel = texelFetch(t_control_color, lcsn_control_texel(t_control_color, p), 0);
#endif
        if ((u_control_flags & LCSN_CONTROL_COLOR) != 0) color.rgb = texel.rgb;
        if ((u_control_flags & LCSN_CONTROL_JITTER) != 0) color.a = texel.a;
    }
#endif
    return color;
}
