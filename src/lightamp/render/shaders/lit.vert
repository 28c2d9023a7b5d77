#version 330 core
// Vertex stage shared by the lit and flat passes: everything out in eye (view) space.
// BATCHED: the per-draw matrices are instanced attributes (render/batch.py).
uniform mat4 u_projection;
#if BATCHED
in mat4 in_model_view;
in mat3 in_normal_matrix;
in float in_material;
flat out float v_material;      // the draw's Materials slot, for lit.frag
#define u_model_view in_model_view
#define u_normal_matrix in_normal_matrix
#else
uniform mat4 u_model_view;
uniform mat3 u_normal_matrix;   // inverse transpose of u_model_view's upper 3x3
#endif

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;

out vec3 v_position;  // eye space, metres
out vec3 v_normal;    // eye space, unit per vertex (renormalised per pixel)
out vec2 v_uv;
// The depth pre-pass and the lit pass must rasterise identical depths.
invariant gl_Position;

void main() {
    vec4 p = u_model_view * vec4(in_position, 1.0);
    v_position = p.xyz;
    v_normal = normalize(u_normal_matrix * in_normal);  // as GL_NORMALIZE
    v_uv = in_uv;
#if BATCHED
    v_material = in_material;
#endif
    gl_Position = u_projection * p;
}
