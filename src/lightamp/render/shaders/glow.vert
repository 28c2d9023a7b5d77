#version 330 core
// A camera-facing quad at the lamp: in_corner in [-1, 1]^2, u_center in eye space.
uniform vec3 u_center;
uniform float u_size;     // half-width, metres
uniform mat4 u_projection;
in vec2 in_corner;
out vec2 v_corner;

void main() {
    v_corner = in_corner;
    // Pull the sprite slightly toward the eye so the lamp's own housing does not hide it.
    vec3 c = u_center + normalize(-u_center) * u_size * 0.5;
    gl_Position = u_projection * vec4(c + vec3(in_corner * u_size, 0.0), 1.0);
}
