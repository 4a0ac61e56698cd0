#version 430
// A flat texture render: pixel (c, r) of the output is centred at
// uv = u_uv_origin + (c + 0.5, r + 0.5) * u_uv_per_pixel (row 0 first in the file), and noise
// space is uv * u_frequency. The Jacobian of noise space per pixel is diagonal and constant,
// so the footprint is Σ_P = σ² J Jᵀ = diag((σ Δp_x)², (σ Δp_y)²) with σ = 0.5 pixel (Eq. 5).
#include "lib/lcsn.glsl"

uniform vec2 u_uv_origin;
uniform vec2 u_uv_per_pixel;
uniform vec2 u_tile_origin;   // pixel offset of this tile in the whole image
uniform float u_frequency;    // cells per unit of uv

layout(location = 0) out vec4 out_albedo_height; // linear rgb albedo, height
layout(location = 1) out vec4 out_slopes;        // ∂h/∂u, ∂h/∂v, Gaussians evaluated, 1

void main()
{
    vec2 pixel = u_tile_origin + gl_FragCoord.xy;
    vec2 p = (u_uv_origin + pixel * u_uv_per_pixel) * u_frequency;
    vec2 footprint_sigma = 0.5 * u_uv_per_pixel * u_frequency;
    vec3 footprint = vec3(footprint_sigma.x * footprint_sigma.x, 0.0,
                          footprint_sigma.y * footprint_sigma.y);
    LcsnSample s = lcsn_evaluate(p, footprint);
    out_albedo_height = vec4(s.albedo, s.height);
    // Slopes per unit of uv: ∂h/∂u = f ∂h/∂p.
    out_slopes = vec4(s.slope * u_frequency, s.evaluated, 1.0);
}
