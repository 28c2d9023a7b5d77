#version 330 core
// G-buffer pass of deferred lighting: only what gbuffer.frag stores. The position is not
// a varying: lit.frag rebuilds it from the linear eye depth and the pixel's ray.
// TEXTURED: this material has a texture. BATCHED: the per-draw values are instanced
// attributes (render/batch.py: one multi-draw, each command's baseInstance its row).
uniform mat4 u_projection;
#if BATCHED
in mat4 in_model_view;
in mat3 in_normal_matrix;
in float in_material;
flat out float v_material;
#define u_model_view in_model_view
#define u_normal_matrix in_normal_matrix
#else
uniform mat4 u_model_view;
uniform mat3 u_normal_matrix;   // inverse transpose of u_model_view's upper 3x3
#endif

in vec3 in_position;
in vec3 in_normal;
out float v_depth;    // linear eye depth, -z (metres)
out vec3 v_normal;    // eye space, unit per vertex (as GL_NORMALIZE)
#if TEXTURED
in vec2 in_uv;
out vec2 v_uv;
#endif
// The same clip position as lit.vert's (the depth buffer is shared with the beams).
invariant gl_Position;

void main() {
    vec4 p = u_model_view * vec4(in_position, 1.0);
    v_depth = -p.z;
    v_normal = normalize(u_normal_matrix * in_normal);
#if BATCHED
    v_material = in_material;
#endif
#if TEXTURED
    v_uv = in_uv;
#endif
    gl_Position = u_projection * p;
}
