// Pixel footprints in texture space: Σ_P = σ² J Jᵀ (paper Eq. 5) with the *exact* Jacobian
// J = ∂uv/∂(x, y) at the pixel centre.
//
// Why not J = (dFdx(uv), dFdy(uv)): drivers may evaluate those as one forward difference per
// 2×2 quad (llvmpipe does). Near a horizon the texture compression changes by tens of percent
// from one pixel row to the next, so a difference over a pixel mis-sizes the footprint and
// gives both rows of a quad the same one. What differences do get exactly right, inside one
// triangle: chords. dFdx(P) and dFdy(P) are chords of the triangle's plane, and uv is affine
// on that plane, so dFdx(uv), dFdy(uv) are the exact images of those chords. The exact
// derivative of the surface point along the pixel's ray, ∂P/∂x, comes from the camera, and
// is written in the chord basis to read off ∂uv/∂x.

// ∂P/∂s for the ray through the pixel that hits `position`, moving the pixel along the image
// plane vector `ray_step` (world units per pixel at unit distance along `forward`), for a
// surface of unit normal n: with d = (P - eye)/((P - eye)·forward), P = eye + t d and
// (P - P₀)·n = 0, ∂P/∂s = t (∂d/∂s - d (∂d/∂s·n)/(d·n)), t = (P - eye)·forward.
vec3 footprint_surface_step(vec3 position, vec3 eye, vec3 forward, vec3 ray_step, vec3 n)
{
    vec3 view = position - eye;
    float depth = dot(view, forward);
    vec3 d = view / depth;
    return depth * (ray_step - d * (dot(ray_step, n) / dot(d, n)));
}

// The uv change for a surface step `step` in the plane spanned by the chords (cx, cy), whose
// uv images are (ux, uy): solve step = a cx + b cy by the Gram matrix, return a ux + b uy.
// `ok` is false when the chords are (near) parallel (a triangle seen edge-on).
vec2 footprint_uv_step(vec3 step, vec3 cx, vec3 cy, vec2 ux, vec2 uy, out bool ok)
{
    float xx = dot(cx, cx);
    float xy = dot(cx, cy);
    float yy = dot(cy, cy);
    float det = xx * yy - xy * xy;
    ok = det > 1e-10 * xx * yy;
    vec2 rhs = vec2(dot(cx, step), dot(cy, step));
    vec2 ab = vec2(yy * rhs.x - xy * rhs.y, xx * rhs.y - xy * rhs.x) / det;
    return ab.x * ux + ab.y * uy;
}

// Σ = σ² J Jᵀ packed (xx, xy, yy) for J = (jx jy) (columns) and σ = 0.5 pixel.
vec3 footprint_covariance(vec2 jx, vec2 jy)
{
    return 0.25 * vec3(jx.x * jx.x + jy.x * jy.x, jx.x * jx.y + jy.x * jy.y,
                       jx.y * jx.y + jy.y * jy.y);
}

// footprint_surface_step for parallel rays (an orthographic camera): P = origin + t forward
// with the origin moving by `ray_step` (world units per pixel), so
// ∂P/∂s = ray_step - forward (ray_step·n)/(forward·n).
vec3 footprint_surface_step_parallel(vec3 forward, vec3 ray_step, vec3 n)
{
    return ray_step - forward * (dot(ray_step, n) / dot(forward, n));
}
