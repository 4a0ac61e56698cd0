#version 430
// Live frames: one direction of a separable Gaussian blur (the tensor's integration and
// smoothing, the base colour's blur), radius 3σ: what is cut is under 0.3 % of the weight.

uniform sampler2D t_source;
uniform vec2 u_direction;  // (1, 0) or (0, 1), texels
uniform float u_sigma;     // texels, > 0

layout(location = 0) out vec4 out_value;

void main()
{
    ivec2 size = textureSize(t_source, 0);
    ivec2 here = ivec2(gl_FragCoord.xy);
    ivec2 step = ivec2(u_direction);
    int radius = int(ceil(3.0 * u_sigma));
    vec4 total = vec4(0.0);
    float weights = 0.0;
    for (int k = -radius; k <= radius; ++k) {
        float w = exp(-0.5 * float(k * k) / (u_sigma * u_sigma));
        total += w * texelFetch(t_source, clamp(here + k * step, ivec2(0), size - 1), 0);
        weights += w;
    }
    out_value = total / weights;
}
