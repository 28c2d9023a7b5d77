#version 330 core
// A view's display image into its target's viewport (texel for texel, from u_origin):
// tone mapping of the linear HDR colour, y = T(exposure * x), then clamp to [0, 1]; or,
// for LDR (and flat) images, the colour copied as it is (operator 2).
//   Reinhard:    T(x) = x / (1 + x), per channel.
//   ACES fitted: T(x) = M_out * RRTODT(M_in * x) (Stephen Hill's fit of the ACES RRT+ODT),
//                RRTODT(v) = (v (v + 0.0245786) - 0.000090537) / (v (0.983729 v + 0.4329510) + 0.238081)
uniform sampler2D u_hdr;
uniform float u_exposure;
uniform int u_operator;  // 0 = ACES fitted, 1 = Reinhard, 2 = copy
uniform ivec2 u_origin;  // the viewport's lower-left corner in the target
in vec2 v_uv;
out vec4 f_color;

const mat3 ACES_IN = transpose(mat3(
    0.59719, 0.35458, 0.04823,
    0.07600, 0.90834, 0.01566,
    0.02840, 0.13383, 0.83777));
const mat3 ACES_OUT = transpose(mat3(
     1.60475, -0.53108, -0.07367,
    -0.10208,  1.10813, -0.00605,
    -0.00327, -0.07276,  1.07602));

vec3 rrt_odt(vec3 v) {
    vec3 a = v * (v + 0.0245786) - 0.000090537;
    vec3 b = v * (0.983729 * v + 0.4329510) + 0.238081;
    return a / b;
}

void main() {
    vec3 c = texelFetch(u_hdr, ivec2(gl_FragCoord.xy) - u_origin, 0).rgb;
    if (u_operator == 2) {
        f_color = vec4(c, 1.0);
        return;
    }
    vec3 x = u_exposure * c;
    vec3 y = u_operator == 0 ? ACES_OUT * rrt_odt(ACES_IN * x) : x / (1.0 + x);
    f_color = vec4(clamp(y, 0.0, 1.0), 1.0);
}
