#version 430
// The mesh pass's vertex stage: positions are already in world space (stylize.mesh.scene
// applies the node poses on the CPU), so one matrix takes them to clip space. For the
// supersampled reference, u_clip_from_world carries the sub-pixel jitter of each pass.
uniform mat4 u_clip_from_world;

in vec3 in_position;
in vec3 in_normal;
in vec4 in_tangent; // xyz unit ⟂ normal, w = ±1 handedness
in vec2 in_uv;

out vec3 v_position;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv;

void main()
{
    v_position = in_position;
    v_normal = in_normal;
    v_tangent = in_tangent;
    v_uv = in_uv;
    gl_Position = u_clip_from_world * vec4(in_position, 1.0);
}
