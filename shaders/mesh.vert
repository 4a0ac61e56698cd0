#version 430
// The mesh pass's vertex stage: u_world_from_model places one draw (a pyrender node's pose;
// the identity for `stylize mesh`, whose scene applies the poses on the CPU), then one matrix
// takes world space to clip space. For the supersampled reference, u_clip_from_world carries
// the sub-pixel jitter of each pass.
uniform mat4 u_clip_from_world;
uniform mat4 u_world_from_model;
uniform mat3 u_normal_from_model;  // inverse transpose of the pose's 3×3
uniform float u_handedness;        // sign of the pose's determinant: a mirror flips B = w N × T

in vec3 in_position;
in vec3 in_normal;
in vec4 in_tangent; // xyz unit ⟂ normal, w = ±1 handedness
in vec2 in_uv;

out vec3 v_position;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv;
out vec3 v_object_position; // model space: triplanar and object mapping (mesh.frag)
out vec3 v_object_normal;

void main()
{
    vec4 world = u_world_from_model * vec4(in_position, 1.0);
    v_position = world.xyz;
    v_normal = u_normal_from_model * in_normal;
    // Tangents are surface directions: they move with the pose itself, not its inverse.
    v_tangent = vec4(mat3(u_world_from_model) * in_tangent.xyz, in_tangent.w * u_handedness);
    v_uv = in_uv;
    v_object_position = in_position;
    v_object_normal = in_normal;
    gl_Position = u_clip_from_world * world;
}
