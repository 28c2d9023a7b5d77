// One constant colour: the rasteriser's floor for the same geometry (benchmarks).
uniform vec3 u_color;
in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
out vec4 f_color;

void main() {
    f_color = vec4(u_color, 1.0);
}
