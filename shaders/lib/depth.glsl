// Depth buffers read as distances.

// The distance along the view axis of depth-buffer value d in [0, 1] from a perspective
// camera whose clip planes are range = (near, far), 0 < near < far; range.y = 0 marks a
// depth that is already linear (any units), returned as it is.
float depth_distance(float d, vec2 range)
{
    if (range.y <= 0.0) {
        return d;
    }
    return range.x * range.y / (range.y - d * (range.y - range.x));
}
