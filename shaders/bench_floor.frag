#version 430
// The benchmarks' floor (stylize bench, BENCHMARKS.md): per pixel, u_floor_count evaluations of
// the kernel's Gaussians, λ exp(-½ eᵀ Σ⁻¹ e) accumulated into height and albedo exactly as
// lcsn_evaluate does for one Gaussian without filtering or slopes, but with no hashing, no cells,
// no impulses, no rotation and no culling: the cost of the arithmetic alone on this device.
// Pixel layout and outputs are those of texture.frag, so both draw into the same framebuffer.
#include "lib/gauss.glsl"

#ifndef LCSN_MAX_GAUSSIANS
#define LCSN_MAX_GAUSSIANS 16
#endif

// The kernel uniforms of lib/lcsn.glsl, set by Renderer.bind_noise (stylize.model.KernelPack).
uniform int u_gaussian_count;
uniform vec4 u_gauss_mean_amp[LCSN_MAX_GAUSSIANS]; // μ_j.xy, λ_j, reach
uniform vec4 u_gauss_inv[LCSN_MAX_GAUSSIANS];      // Σ_j⁻¹ (a, b, c), √|Σ_j|
uniform vec4 u_gauss_color[LCSN_MAX_GAUSSIANS];    // linear rgb of the Gaussian

uniform vec2 u_uv_origin;
uniform vec2 u_uv_per_pixel;
uniform vec2 u_tile_origin;
uniform float u_frequency;
uniform int u_floor_count;    // Gaussians evaluated per pixel
uniform vec2 u_floor_step;    // moves the point after each pass over the kernel, so no pass
                              // can be folded into another (an impulse's q changes likewise)

layout(location = 0) out vec4 out_albedo_height;
layout(location = 1) out vec4 out_slopes;

void main()
{
    vec2 pixel = u_tile_origin + gl_FragCoord.xy;
    // The point relative to its cell's centre, in [-½, ½)²: where a kernel has its Gaussians.
    vec2 q = fract((u_uv_origin + pixel * u_uv_per_pixel) * u_frequency) - 0.5;
    float height = 0.0;
    vec3 albedo = vec3(0.0);
    int j = 0;
    for (int i = 0; i < u_floor_count; ++i) {
        vec4 mean_amp = u_gauss_mean_amp[j];
        vec2 e = q - mean_amp.xy;
        float g = mean_amp.z * gauss_falloff(gauss_quadratic(u_gauss_inv[j].xyz, e));
        height += g;
        albedo += g * u_gauss_color[j].rgb;
        // Wrap with a compare, not i % count: integer division is scalarised on SIMD CPUs.
        if (++j == u_gaussian_count) {
            j = 0;
            q = fract(q + u_floor_step + 0.5) - 0.5;
        }
    }
    out_albedo_height = vec4(albedo, height);
    out_slopes = vec4(0.0, 0.0, float(u_floor_count), 1.0);
}
