#version 330 core
// Gaussian glow, additive, brightness scaled by effective / base of its light.
uniform vec3 u_color;
uniform float u_ratio;
in vec2 v_corner;
out vec4 f_color;

void main() {
    float r2 = dot(v_corner, v_corner);
    float g = exp(-5.0 * r2) * step(r2, 1.0);
    f_color = vec4(u_color * u_ratio * g, 1.0);
}
