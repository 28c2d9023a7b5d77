// OpenGL 2.1 fixed-function lighting (GL 2.1 spec §2.14.1), per pixel, local viewer,
// no two-sided lighting, no separate specular. The renderer prepends
// "#version 330 core" and "#define MAX_LIGHTS n".
//
// c = e_m + a_m*a_scene + sum_i att_i * spot_i * (a_m*a_i + (n.l)+ d_m*d_i + f_i (n.h)+^s s_m*s_i)
struct Light {
    vec4 position;  // eye space; w = 0: direction toward the light (unit), w = 1: point
    vec4 diffuse;   // rgb = colour * effective intensity
    vec4 specular;  // rgb = colour * effective intensity
    vec4 ambient;   // rgb = the light's ambient (not amplified)
    vec4 spot;      // xyz = spot axis (eye space, unit), w = cos(cutoff); w = -2: no spot
    vec4 atten;     // x, y, z = constant, linear, quadratic attenuation; w = spot exponent
};

layout(std140) uniform Lights {
    Light u_lights[MAX_LIGHTS];
};
uniform int u_num_lights;

uniform vec3 u_scene_ambient;   // GL_LIGHT_MODEL_AMBIENT
uniform vec3 u_mat_ambient;
uniform vec3 u_mat_diffuse;
uniform vec3 u_mat_specular;
uniform vec3 u_mat_emission;
uniform float u_mat_shininess;
uniform bool u_textured;
uniform sampler2D u_texture;
uniform bool u_clamp;           // LDR: clamp to [0, 1] before texturing, as GL does

in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;

out vec4 f_color;

// x^e for x >= 0 with 0^0 = 1 (GLSL's pow leaves it undefined).
float pow_00(float x, float e) {
    return e == 0.0 ? 1.0 : (x > 0.0 ? pow(x, e) : 0.0);
}

void main() {
    vec3 n = normalize(v_normal);
    vec3 to_eye = normalize(-v_position);
    vec3 c = u_mat_emission + u_mat_ambient * u_scene_ambient;
    for (int i = 0; i < u_num_lights; ++i) {
        vec4 lp = u_lights[i].position;
        vec3 l;
        float att = 1.0;
        if (lp.w == 0.0) {
            l = lp.xyz;
        } else {
            vec3 d = lp.xyz - v_position;
            float dist = length(d);
            l = dist > 0.0 ? d / dist : n;
            vec3 k = u_lights[i].atten.xyz;
            att = 1.0 / (k.x + dist * (k.y + dist * k.z));
        }
        vec4 sp = u_lights[i].spot;
        if (sp.w > -1.5) {
            float cs = dot(-l, sp.xyz);
            att *= cs >= sp.w ? pow_00(max(cs, 0.0), u_lights[i].atten.w) : 0.0;
        }
        if (att == 0.0) continue;
        float ndl = max(dot(n, l), 0.0);
        vec3 term = u_mat_ambient * u_lights[i].ambient.rgb;
        if (ndl > 0.0) {
            vec3 h = normalize(l + to_eye);
            term += ndl * u_mat_diffuse * u_lights[i].diffuse.rgb
                  + pow_00(max(dot(n, h), 0.0), u_mat_shininess)
                    * u_mat_specular * u_lights[i].specular.rgb;
        }
        c += att * term;
    }
    if (u_clamp) c = clamp(c, 0.0, 1.0);
    if (u_textured) c *= texture(u_texture, v_uv).rgb;
    f_color = vec4(c, 1.0);
}
