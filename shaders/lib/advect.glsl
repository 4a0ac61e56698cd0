// Advected noise coordinates (video): a per-pixel map from the screen to noise space, moved
// along the optical flow from frame to frame and renewed in turn (Neyret 2003, "Advected
// textures"). Its Jacobian comes from differences between neighbouring pixels; where fresh
// coordinates meet advected ones (a disocclusion) the map jumps, so each axis takes the
// one-sided difference of smaller length: the side that does not straddle the jump.

// ∂X/∂s along one screen axis from the coordinates one pixel before, at and after the pixel;
// has_before / has_after are false at the image border, where only the other side exists.
vec2 advect_difference(vec2 before, vec2 here, vec2 after, bool has_before, bool has_after)
{
    vec2 back = here - before;
    vec2 ahead = after - here;
    if (!has_before) {
        return ahead;
    }
    if (!has_after) {
        return back;
    }
    return dot(back, back) <= dot(ahead, ahead) ? back : ahead;
}

// A Jacobian column: `difference`, or `screen_step` (the screen grid's, the map of a layer just
// renewed) where the difference is longer than `limit`: that happens only across a jump of
// the map (fresh coordinates on both sides of the pixel, or on its only side at the border),
// never by motion, since a layer is renewed long before it stretches that far.
vec2 advect_column(vec2 difference, vec2 screen_step, float limit)
{
    return dot(difference, difference) <= limit * limit ? difference : screen_step;
}

// The angle by which J = (jx jy) (columns) turns directions: that of the rotation in its
// polar decomposition, atan2(J21 - J12, J11 + J22); exact for a similarity (pans, zooms,
// rotations), the best rotation in the least-squares sense otherwise.
float advect_turn(vec2 jx, vec2 jy)
{
    return atan(jx.y - jy.x, jx.x + jy.y);
}

// The control-map lookup of lcsn_control_texel for noise that pixel `pixel` (centre, in
// pixels) samples at p with Jacobian J = (jx jy) (noise units per pixel), maps covering a
// frame of `size` pixels: control uv = M q + offset for a noise point q near p, the pixel
// x0 + J⁻¹ (q - p) over the size. A degenerate J (a map squeezed flat) reads the pixel's own
// texel for every q.
void advect_control_map(vec2 pixel, vec2 p, vec2 jx, vec2 jy, vec2 size, out mat2 matrix,
                        out vec2 offset)
{
    float det = jx.x * jy.y - jy.x * jx.y;
    mat2 inverse = abs(det) > 1e-20 ? mat2(jy.y, -jx.y, -jy.x, jx.x) / det : mat2(0.0);
    mat2 to_uv = mat2(1.0 / size.x, 0.0, 0.0, 1.0 / size.y);
    matrix = to_uv * inverse;
    offset = to_uv * (pixel - inverse * p);
}

// A coordinate map carried beyond the frame's border: its value `at_edge` at the nearest
// texel c plus J(c) (s - c), `beyond` = s - c in pixels and J's columns `step_x`, `step_y`
// (map units per pixel). Exact for affine maps, so content that comes into view continues
// the pattern instead of smearing the edge.
vec2 advect_extend(vec2 at_edge, vec2 step_x, vec2 step_y, vec2 beyond)
{
    return at_edge + step_x * beyond.x + step_y * beyond.y;
}

// How far a map has stretched or shrunk against the screen grid: max |log σᵢ| over the
// singular values σᵢ of J / screen_step, J = (jx jy) its Jacobian (map units per pixel) and
// screen_step the screen grid's uv per pixel (stylize.video.coherent.stretch). 0 for the
// grid, a pan or a turn; log 1.5 for a map zoomed or squeezed by 1.5x along some direction.
float advect_stretch(vec2 jx, vec2 jy, float screen_step)
{
    vec2 a = jx / screen_step;
    vec2 b = jy / screen_step;
    float frobenius = dot(a, a) + dot(b, b);
    float det = abs(a.x * b.y - b.x * a.y);
    float root = sqrt(max(frobenius * frobenius - 4.0 * det * det, 0.0));
    float big = sqrt(max(0.5 * (frobenius + root), 1e-12));
    float small = sqrt(max(0.5 * (frobenius - root), 1e-12));
    return max(abs(log(big)), abs(log(small)));
}

// The two layers' blend weights from a renewal state (live_renew.frag: x the layer shown, 0
// or 1; y frames into a fade, -1 when none): the layer fading in weighs
// smoothstep((y + ½) / fade_frames), which never reaches 0 or 1 during the fade and has no
// kink at either end, the one shown the rest; outside a fade the one shown weighs 1.
vec2 advect_fade_weights(vec4 state, float fade_frames)
{
    float s = 0.0;
    if (state.y >= 0.0) {
        s = (state.y + 0.5) / fade_frames;
        s = s * s * (3.0 - 2.0 * s);
    }
    return state.x < 0.5 ? vec2(1.0 - s, s) : vec2(s, 1.0 - s);
}
