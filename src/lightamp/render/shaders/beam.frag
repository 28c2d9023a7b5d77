#version 330 core
// Additive beam colour. |n.v| is large where the view ray crosses the cone through its
// middle (near the axis) and falls to 0 at the silhouette; (1 - along)^2 fades the beam
// with length. Brightness scales with u_ratio = effective / base of the beam's light.
uniform vec3 u_color;     // light colour * beam strength
uniform float u_ratio;    // effective / base
in vec3 v_position;
in vec3 v_normal;
in float v_along;
out vec4 f_color;

void main() {
    float facing = abs(dot(normalize(v_normal), normalize(-v_position)));
    float fade = (1.0 - clamp(v_along, 0.0, 1.0));
    float b = u_ratio * facing * facing * fade * fade;
    f_color = vec4(u_color * b, 1.0);
}
