#version 330 core
// A visible beam: a unit cone (apex at the origin, opening along -Z to z = -1, radius 1
// there) placed by u_model_view = view * T(apex) * R(axis) * S(radius, radius, length).
uniform mat4 u_model_view;
uniform mat4 u_projection;
uniform mat3 u_normal_matrix;

in vec3 in_position;
in vec3 in_normal;

out vec3 v_position;  // eye space
out vec3 v_normal;    // eye space
out float v_along;    // 0 at the lamp, 1 at the far end

void main() {
    vec4 p = u_model_view * vec4(in_position, 1.0);
    v_position = p.xyz;
    v_normal = u_normal_matrix * in_normal;
    v_along = -in_position.z;
    gl_Position = u_projection * p;
}
