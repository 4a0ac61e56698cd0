#version 430
// A flat composite texture (paper Fig. 10 a, c, d): the preset's spot noise is the mask, and
// layers (plain colours, by-example noises, other spot-noise presets rendered beforehand) are
// laid over one another where the mask's transfer functions say. Pixel layout as texture.frag.
//
// COMPOSITE_JOINT 1: each layer's weight is the expectation of its transfer function under the
// mask's distribution over the pixel footprint (mean and variance, lib/composite_mask.glsl),
// taken Gaussian, blended in the far field to its average over the plane;
// 0: the transfer function of the filtered (or, with LCSN_FILTER 0, point-sampled) mask.
#include "lib/lcsn.glsl"
#include "lib/byexample.glsl"
#include "lib/composite.glsl"
#ifndef COMPOSITE_JOINT
#define COMPOSITE_JOINT 1
#endif
#if COMPOSITE_JOINT
#include "lib/composite_mask.glsl"
#endif

uniform vec2 u_uv_origin;
uniform vec2 u_uv_per_pixel;
uniform vec2 u_tile_origin;   // pixel offset of this tile in the whole image
uniform float u_frequency;    // cells per unit of uv

layout(location = 0) out vec4 out_albedo_height; // linear rgb albedo, height
layout(location = 1) out vec4 out_slopes;        // dh/du, dh/dv, weight of layer 1, mask variance

void main()
{
    vec2 pixel = u_tile_origin + gl_FragCoord.xy;
    vec2 uv = u_uv_origin + pixel * u_uv_per_pixel;
    vec2 p = uv * u_frequency;
    vec2 footprint_sigma = 0.5 * u_uv_per_pixel * u_frequency;
    vec3 footprint = vec3(footprint_sigma.x * footprint_sigma.x, 0.0,
                          footprint_sigma.y * footprint_sigma.y);
    LcsnSample mask = lcsn_evaluate(p, footprint);
#if COMPOSITE_JOINT
    CompositeMask distribution = composite_mask(p, footprint);
    float mask_variance = composite_mask_footprint_variance(distribution);
    float coverage[COMPOSITE_MAX_LAYERS];
    composite_joint_coverage(distribution, coverage);
#else
    float mask_variance = 0.0;
#endif
    vec3 albedo = vec3(0.0);
    float relief = 0.0;
    vec2 relief_slope = vec2(0.0);
    float first_weight = 0.0;
    ivec2 texel = ivec2(pixel);
    for (int i = 0; i < COMPOSITE_MAX_LAYERS; ++i) {
        if (i >= u_layer_count) {
            break;
        }
        vec3 layer_albedo = u_layer_color[i];
        float layer_height = 0.0;
        vec2 layer_slope = vec2(0.0);
        if (u_layer_kind[i] == COMPOSITE_EXEMPLAR) {
#if LCSN_FILTER
            vec2 texels = abs(u_uv_per_pixel) * u_layer_tiles[i] * u_layer_size[i];
            vec3 y = byexample_filtered(t_layer_image[i], t_layer_table[i],
                                        uv * u_layer_tiles[i], texels, u_layer_levels[i],
                                        u_layer_size[i], u_layer_seed[i]);
#else
            vec3 y = byexample_decorrelated(t_layer_image[i], t_layer_table[i],
                                            uv * u_layer_tiles[i], 0.0, u_layer_levels[i],
                                            u_layer_size[i], u_layer_seed[i]);
#endif
            layer_albedo = composite_exemplar_albedo(i, y);
        } else if (u_layer_kind[i] == COMPOSITE_PRESET) {
            vec4 image = texelFetch(t_layer_image[i], texel, 0);
            layer_albedo = image.rgb;
            layer_height = u_layer_relief[i] * image.a;
            layer_slope = u_layer_relief[i] * texelFetch(t_layer_table[i], texel, 0).xy;
        }
#if COMPOSITE_JOINT
        // Each layer by the share of the pixel it shows (lib/composite_mask.glsl).
        if (i == 1) {
            first_weight = composite_joint_weight(i, distribution);
        }
        albedo += coverage[i] * layer_albedo;
        relief += coverage[i] * layer_height;
        relief_slope += coverage[i] * layer_slope;
#else
        float weight = i > 0 ? composite_transfer(u_layer_transfer[i], u_layer_edges[i],
                                                  mask.height) : 1.0;
        if (i == 1) {
            first_weight = weight;
        }
        // Over: each layer covers what lies under it by its weight (the base by 1).
        albedo = mix(albedo, layer_albedo, weight);
        relief = mix(relief, layer_height, weight);
        relief_slope = mix(relief_slope, layer_slope, weight);
#endif
    }
    out_albedo_height = vec4(albedo, mask.height + relief);
    // Slopes per unit of uv: dh/du = f dh/dp; the layers' own are per unit of uv already.
    out_slopes = vec4(mask.slope * u_frequency + relief_slope, first_weight, mask_variance);
}
