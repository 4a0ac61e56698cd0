// Photo stylization on the GPU: tone, structure and compositing for live frames. The same
// arithmetic as stylize/photo/analysis.py (tone, orientation) and stylize/photo/compose.py
// (compositing); tests/test_photo_live.py holds the compositing of the two together.

#include "lib/hash.glsl"

#define PHOTO_PI 3.14159265358979

// Three independent standard normal deviates for an integer key (Box-Muller on pcg3d hashes;
// 1 - u is in (0, 1], so the logarithm is finite).
vec3 photo_normal3(uvec3 key)
{
    vec3 a = hash_unit3(hash_pcg3d(key));
    vec3 b = hash_unit3(hash_pcg3d(key + uvec3(0u, 0u, 0x9E3779B9u)));
    return sqrt(-2.0 * log(1.0 - a)) * cos(2.0 * PHOTO_PI * b);
}

// Rec. ITU-R BT.709 luma weights; on linear RGB they give relative luminance Y.
float photo_luminance(vec3 rgb)
{
    return dot(rgb, vec3(0.2126, 0.7152, 0.0722));
}

// CIE 1976 lightness L*/100 of luminance Y (white Y = 1), in [0, 1]; cube-root law with the
// linear segment near black (CIE 15:2004), as analysis.lightness.
float photo_lightness(float y)
{
    y = clamp(y, 0.0, 1.0);
    float light = y <= 0.008856451679 ? y * (841.0 / 108.0) + 4.0 / 29.0 : pow(y, 1.0 / 3.0);
    return clamp(1.16 * light - 0.16, 0.0, 1.0);
}

// IEC 61966-2-1 transfer functions, for frames stored sRGB-encoded (8-bit framebuffers).
vec3 photo_srgb_decode(vec3 encoded)
{
    vec3 x = clamp(encoded, 0.0, 1.0);
    return mix(pow((x + 0.055) / 1.055, vec3(2.4)), x / 12.92, lessThanEqual(x, vec3(0.04045)));
}

vec3 photo_srgb_encode(vec3 linear)
{
    vec3 x = clamp(linear, 0.0, 1.0);
    return mix(1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, 12.92 * x,
               lessThanEqual(x, vec3(0.0031308)));
}

// Edge-tangent orientation of a structure tensor (j11, j22, j12) = <Ix²>, <Iy²>, <Ix Iy>: the
// tangent's doubled-angle vector is (j22 - j11, -2 j12) (analysis.orientation_field, step 2).
vec2 photo_tangent_vector(vec3 tensor)
{
    return vec2(tensor.y - tensor.x, -2.0 * tensor.z);
}

// Half the angle of a doubled-angle vector, in [-π/2, π/2]; 0 (horizontal) for a zero vector.
float photo_half_angle(vec2 doubled)
{
    if (doubled.x == 0.0 && doubled.y == 0.0) {
        return 0.0;
    }
    return 0.5 * atan(doubled.y, doubled.x);
}

// (λ1 - λ2) / (λ1 + λ2) of a structure tensor, in [0, 1]; 0 where it is (near) zero.
float photo_coherence(vec3 tensor)
{
    float trace = tensor.x + tensor.y;
    return trace > 1e-10 ? clamp(length(photo_tangent_vector(tensor)) / trace, 0.0, 1.0) : 0.0;
}

// Impasto: n·L / L_z for n = normalize(-α ∂h/∂p, 1) (paper Eq. 9), slope per grid cell,
// light from the upper left of the picture, 35° above it (compose.LIGHT). `down` is +1 when
// rows go down the picture (photos), -1 when they go up (GL framebuffers shown as they are).
float photo_shading(vec2 slope, float strength, float down)
{
    vec3 light = vec3(-1.0, -down, 2.0) / sqrt(6.0);
    vec3 n = vec3(-strength * slope, 1.0);
    return max(dot(n, light) * inversesqrt(dot(n, n)) / light.z, 0.0);
}

// One layer laid on the canvas (compose.composite_layer): stroke colour = the spots' coverage-
// weighted mean colour (albedo - background) / height, coverage α = 1 - exp(-opacity height),
// then "over" (multiply == 0) or "multiply".
vec3 photo_composite(vec3 canvas, vec3 albedo, float height, vec3 background, float opacity,
                     float shading, int multiply)
{
    float h = max(height, 0.0);
    vec3 color = (albedo - background) / max(h, 1e-6) * shading;
    float alpha = 1.0 - exp(-opacity * h);
    return multiply != 0 ? canvas * (1.0 - alpha + color * alpha)
                         : canvas * (1.0 - alpha) + color * alpha;
}
