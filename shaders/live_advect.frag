#version 430
// Live frames with motion vectors: the noise coordinates of two phase-shifted layers (RG and
// BA, uv units: one frame height is 1) carried to this frame, X_t(x) = X_{t-1}(x + m(x)) with
// m the engine's motion vector (previous position minus current, pixels); a layer that
// live_renew.frag renews this frame starts again from the screen grid (Neyret 2003,
// "Advected textures"). With a depth buffer, X_{t-1} is read only from the texels around
// x + m that show this pixel's surface (their distance then within the tolerance of its own,
// and their motion vector then near its own); where some of them show another surface (a
// silhouette, or a disocclusion: this surface was hidden there), the map of the nearest texel
// of the surface is continued to x + m, and a pixel with no such texel near starts from the
// screen grid. The second target keeps this frame's distances and motion vectors for the
// next frame's test.
#include "lib/advect.glsl"
#include "lib/depth.glsl"

uniform sampler2D t_previous;  // the coordinates of the frame before (RGBA32F)
uniform sampler2D t_motion;    // RG: motion vectors, pixels, the frame's pixel axes
uniform sampler2D t_state;     // this frame's renewal state (live_renew.frag)
uniform sampler2D t_depth;     // the caller's depth buffer, when u_has_depth
uniform sampler2D t_previous_surface;  // the frame before's distance (x) and motion vector
                                       // (yz, pixels), when u_check_depth
uniform vec2 u_frame_size;     // W, H, pixels
uniform int u_start;           // 1: both layers start from the screen grid this frame
uniform int u_has_depth;       // 1: t_depth holds this frame's depth buffer
uniform int u_check_depth;     // 1: and t_previous_surface the frame before's
uniform vec2 u_depth_range;    // camera near, far (> 0): perspective depth; (0, 0): linear
uniform float u_depth_tolerance;  // relative distance change still taken as the same surface
uniform vec2 u_motion_tolerance;  // change of motion vector, pixels, still taken as the same
                                  // surface: x + y |m|
uniform int u_search;          // rings of texels around the four around x + m searched for
                               // the pixel's surface where none of the four shows it
uniform float u_step_limit;    // longest Jacobian column taken from the map, uv per pixel

layout(location = 0) out vec4 out_coords;
layout(location = 1) out vec4 out_surface;

vec4 previous_at(ivec2 texel)
{
    return texelFetch(t_previous, clamp(texel, ivec2(0), ivec2(u_frame_size) - 1), 0);
}

vec3 previous_surface_at(ivec2 texel)
{
    return texelFetch(t_previous_surface, clamp(texel, ivec2(0), ivec2(u_frame_size) - 1),
                      0).xyz;
}

bool inside_frame(ivec2 texel)
{
    return all(greaterThanEqual(texel, ivec2(0))) && all(lessThan(texel, ivec2(u_frame_size)));
}

// A point at distance `distance` (one frame apart, or a pixel apart in one frame) is on the
// surface of one at `reference`: it moves by a few percent of its distance a frame
// (DISOCCLUSION_DEPTH in stylize/live/postprocess.py).
bool near_distance(float distance, float reference)
{
    return abs(distance - reference) <= u_depth_tolerance * reference;
}

// ... and its motion vector `motion` is that of the point with `reference`: one point's motion
// changes from frame to frame by its acceleration on the screen, a surface's from pixel to
// pixel by its gradient, both a fraction of |m|. Where two surfaces touch (an object standing
// on the floor) their distances agree and only their motion tells them apart.
bool near_motion(vec2 motion, vec2 reference)
{
    return distance(motion, reference) <= u_motion_tolerance.x
                                          + u_motion_tolerance.y * length(reference);
}

// Texel `texel` of the frame before, inside it, shows the surface of the point with distance
// and motion vector `at` (near_distance and near_motion).
bool on_surface(ivec2 texel, vec3 at)
{
    vec3 s = previous_surface_at(texel);
    return inside_frame(texel) && near_distance(s.x, at.x) && near_motion(s.yz, at.yz);
}

// The frame before's map at texel c continued to `source` (pixels) along its surface: X(c) +
// J (source - c). With `measured`, J's columns are the differences with c's neighbours on the
// same surface (`at`: c's distance and motion vector in that frame), per layer the shorter
// side (advect_difference): exact for an affine map, as advect_extend is at the border. An
// axis with no such neighbour takes the other column turned by 90 degrees (J as a
// similarity: jy = (-jx.y, jx.x)); a texel alone on its surface, the screen grid's step.
// Without `measured`, J is the screen grid's step: for continuations over several pixels
// (a strip uncovered in one frame), where the next frame's measured J would include this
// frame's continuation and its error, multiplied by the distance continued; frame after frame
// that grows geometrically. The grid's J never amplifies an error; it misses the surface's
// own stretch since the layer was laid, which the renewal bounds (1.5x).
vec4 continued_from(ivec2 c, vec2 source, vec3 at, bool measured)
{
    vec4 here = previous_at(c);
    vec4 column[2];
    bool found[2] = bool[2](false, false);
    for (int axis = 0; axis < 2 && measured; ++axis) {
        ivec2 step = axis == 0 ? ivec2(1, 0) : ivec2(0, 1);
        bool before = on_surface(c - step, at);
        bool after = on_surface(c + step, at);
        vec4 p = previous_at(c - step);
        vec4 q = previous_at(c + step);
        column[axis] = vec4(advect_difference(p.xy, here.xy, q.xy, before, after),
                            advect_difference(p.zw, here.zw, q.zw, before, after));
        // A difference longer than u_step_limit straddles a jump of the map (where it was
        // laid afresh), as in live_post.frag: it is no derivative to continue along.
        found[axis] = (before || after) && dot(column[axis], column[axis])
                                           <= 2.0 * u_step_limit * u_step_limit;
    }
    float grid = 1.0 / u_frame_size.y;
    if (!found[0] && !found[1]) {
        column[0] = vec4(grid, 0.0, grid, 0.0);
        column[1] = vec4(0.0, grid, 0.0, grid);
    } else if (!found[0]) {
        column[0] = vec4(column[1].y, -column[1].x, column[1].w, -column[1].z);
    } else if (!found[1]) {
        column[1] = vec4(-column[0].y, column[0].x, -column[0].w, column[0].z);
    }
    vec2 offset = source - (vec2(c) + 0.5);
    return here + column[0] * offset.x + column[1] * offset.y;
}

// Takes `tap` into account for carried_from: the nearest to `source` of the texels on this
// pixel's surface by both tests (best_both, tap_both) and by distance alone (best_depth,
// tap_depth), squared distances; true when it passes both.
bool consider(ivec2 tap, vec2 source, float here, vec2 motion, inout float best_both,
              inout ivec2 tap_both, inout float best_depth, inout ivec2 tap_depth)
{
    vec3 s = previous_surface_at(tap);
    if (!inside_frame(tap) || !near_distance(s.x, here)) {
        return false;
    }
    vec2 gap = vec2(tap) + 0.5 - source;
    float d2 = dot(gap, gap);
    if (d2 < best_depth) {
        best_depth = d2;
        tap_depth = tap;
    }
    if (!near_motion(s.yz, motion)) {
        return false;
    }
    if (d2 < best_both) {
        best_both = d2;
        tap_both = tap;
    }
    return true;
}

// The coordinates carried from `source` in the frame before to a pixel at distance `here`
// with motion vector `motion`. A texel of the frame before shows this pixel's surface when
// its distance is near `here` and its motion vector near `motion`. With all four texels
// around `source` on the surface, `carried` (the bilinear lookup) stands. Otherwise the map
// of the nearest texel on it, among the four or, when none of them is, in the first ring of
// texels around them (up to u_search rings) that holds one, is continued to `source`
// (continued_from, with J measured from among the four, the screen grid's from farther);
// where no texel that near passes both tests (a point whose motion turned, such as a
// bounce), the nearest at the distance alone is taken. A bilinear lookup there would mix in
// the coordinates of what hid the surface or stood next to it, and the screen grid laid
// afresh is the same at a silhouette every frame: either way each frame hands the same
// coordinates on along the motion, the map grows flat along it, and its strokes are drawn as
// streaks. False when no texel at the distance is that near: the pixel starts from the
// screen grid.
bool carried_from(vec2 source, float here, vec2 motion, inout vec4 carried)
{
    ivec2 c = ivec2(floor(source - 0.5));
    float best_both = 3.0e38;
    float best_depth = 3.0e38;
    ivec2 tap_both = c;
    ivec2 tap_depth = c;
    int shown = 0;
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            shown += consider(c + ivec2(i, j), source, here, motion, best_both, tap_both,
                              best_depth, tap_depth) ? 1 : 0;
        }
    }
    if (shown == 4) {
        return true;
    }
    // Rings of texels around the four, nearest first, up to the first that holds the
    // surface by both tests.
    for (int r = 1; r <= u_search && best_both > 1.0e38; ++r) {
        for (int j = -r; j <= r + 1; ++j) {
            int stride = j == -r || j == r + 1 ? 1 : 2 * r + 1;
            for (int i = -r; i <= r + 1; i += stride) {
                consider(c + ivec2(i, j), source, here, motion, best_both, tap_both,
                         best_depth, tap_depth);
            }
        }
    }
    if (best_depth > 1.0e38) {
        return false;
    }
    ivec2 nearest = best_both < 1.0e38 ? tap_both : tap_depth;
    carried = continued_from(nearest, source, previous_surface_at(nearest), shown > 0);
    return true;
}

void main()
{
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec2 grid = gl_FragCoord.xy / u_frame_size.y;
    vec2 motion = texelFetch(t_motion, texel, 0).xy;
    vec2 source = gl_FragCoord.xy + motion;
    vec2 edge = clamp(source, vec2(0.5), u_frame_size - 0.5);
    // Bilinear between texel centres (the texture filters linearly and clamps).
    vec4 carried = texture(t_previous, edge / u_frame_size);
    if (edge != source) {
        ivec2 c = ivec2(edge);
        ivec2 back = ivec2(c.x == int(u_frame_size.x) - 1 ? -1 : 0,
                           c.y == int(u_frame_size.y) - 1 ? -1 : 0);
        vec4 origin = previous_at(c + back);
        vec4 step_x = previous_at(c + back + ivec2(1, 0)) - origin;
        vec4 step_y = previous_at(c + back + ivec2(0, 1)) - origin;
        vec2 beyond = source - edge;
        carried = vec4(advect_extend(carried.xy, step_x.xy, step_y.xy, beyond),
                       advect_extend(carried.zw, step_x.zw, step_y.zw, beyond));
    }
    float here = u_has_depth != 0
        ? depth_distance(texelFetch(t_depth, texel, 0).r, u_depth_range) : 0.0;
    // Content coming in over the border has no distance to compare: it is extended.
    bool fresh = u_check_depth != 0 && edge == source
                 && !carried_from(source, here, motion, carried);
    // A fade in its first frame (y = 0) has just renewed the layer not shown (1 - x).
    vec4 state = texelFetch(t_state, ivec2(0), 0);
    bool renewed = state.y == 0.0;
    bool reset0 = fresh || u_start != 0 || (renewed && state.x > 0.5);
    bool reset1 = fresh || u_start != 0 || (renewed && state.x < 0.5);
    out_coords = vec4(reset0 ? grid : carried.xy, reset1 ? grid : carried.zw);
    out_surface = vec4(here, motion, 0.0);
}
