// OpenGL 2.1 fixed-function lighting (GL 2.1 spec §2.14.1), per pixel, local viewer,
// no two-sided lighting, no separate specular. The renderer prepends "#version 330 core"
// and these defines (the program is rebuilt only when one of them changes):
//   MAX_LIGHTS       slots in the Lights block
//   NUM_DIRECTIONAL  lights [0, NUM_DIRECTIONAL) are directional, evaluated at every pixel
//   TILE_SIZE        screen tile edge, pixels (window coordinates, origin bottom left)
//   TILES_X          tiles across the image
//   NUM_TILES        tiles in the image
//   LIST_VEC4S       uvec4 slots in the Tiles block
//   LIGHT_AMBIENT    0 when every positional light's ambient colour is 0 (the term is then 0)
//   SPECULAR         0 when the material's specular colour is 0 (the term is then 0)
//   TEXTURED         1 when the material has a texture (GL_MODULATE)
//   DEFERRED         1: a full-screen pass; depth, normal, material slot and texture
//                    colour of each pixel's nearest surface come from the G-buffer
//                    (shaders/gbuffer.frag), materials from the Materials block
//   MAX_MATERIALS    slots in the Materials block (DEFERRED or BATCHED)
//   BATCHED          1 (forward only): one multi-draw of many meshes (render/batch.py);
//                    each pixel's material comes from the Materials block, at the
//                    draw's slot (lit.vert passes it on)
//   POSITIONAL       0: no positional light reaches these pixels (DEFERRED draws tiles
//                    with empty lists with this variant, so they skip the list loop)
//
// c = e_m + a_m*a_scene + sum_i att_i * spot_i * (a_m*a_i + (n.l)+ d_m*d_i + f_i (n.h)+^s s_m*s_i)
//
// Positional lights come from this pixel's tile list (the Tiles block, built on the CPU by
// render/tiling.py or on the GPU by light_lists.comp): word t (tile t = tile_y * TILES_X + tile_x) is count | first << 16,
// word NUM_TILES + t the tile's offset (float bits), and 16-bit halves first .. first +
// count - 1 are the lights' indices in the Lights block. The lights left out of a tile
// could add between 0 and twice its offset there, so adding the offset keeps every pixel
// within the renderer's cull_error of evaluating them all. A uniform block, not a
// texture: on llvmpipe a per-lane block load is much cheaper than a texelFetch.
// struct Light, generated from the light kinds' field lists (render/lightpack.py): eye-space
// position and direction, diffuse = colour * effective, ambient, attenuation, cos_cutoff,
// exponent, and the flags positional and spot; a field a kind lacks is 0.
#include "light_struct"
layout(std140) uniform Lights {
    Light u_lights[MAX_LIGHTS];
};
layout(std140) uniform Tiles {
    uvec4 u_tile_words[LIST_VEC4S];
};

uniform bool u_clamp;           // LDR: clamp to [0, 1] before texturing, as GL does
#if DEFERRED || BATCHED
struct Material {
    vec4 base;      // rgb = e_m + a_m * a_scene
    vec4 ambient;
    vec4 diffuse;
    vec4 specular;  // w = shininess
};
layout(std140) uniform Materials {
    Material u_materials[MAX_MATERIALS];
};
#endif
#if DEFERRED
uniform sampler2D u_g_surface;  // x: eye depth -z, yz: octahedral normal, w: material slot
                                 // (read only where drawn: the quads are depth-tested)
uniform sampler2D u_g_texel;     // rgb: the material texture's colour (TEXTURED)
// The pixel's ray: eye-space x/-z = u_ray.x * gl_FragCoord.x + u_ray.y, y/-z likewise
// with u_ray.zw (from this eye's perspective projection and the viewport).
uniform vec4 u_ray;
// This pixel's surface, read from the G-buffer at the start of main.
vec3 v_position;
vec3 u_base_color, u_mat_ambient, u_mat_diffuse, u_mat_specular;
float u_mat_shininess;
#else
#if BATCHED
flat in float v_material;       // this draw's slot in the Materials block
vec3 u_base_color, u_mat_ambient, u_mat_diffuse, u_mat_specular;
float u_mat_shininess;
#else
uniform vec3 u_base_color;      // e_m + a_m * a_scene (GL_LIGHT_MODEL_AMBIENT)
uniform vec3 u_mat_ambient;
uniform vec3 u_mat_diffuse;
uniform vec3 u_mat_specular;
uniform float u_mat_shininess;
#endif
uniform sampler2D u_texture;

in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
#endif

out vec4 f_color;

vec3 n;       // unit normal, eye space
vec3 to_eye;  // unit vector to the eye (local viewer)

uint tile_word(int i) {
    return u_tile_words[i >> 2][i & 3];
}

// (n.l)+ d_m d_i + f (n.h)+^s s_m s_i for light i and the unit vector l to it (the
// ambient term a_m a_i is added by the caller).
vec3 bracket(Light L, vec3 l) {
    float ndl = dot(n, l);
#if SPECULAR
    float ndh = max(dot(n, normalize(l + to_eye)), 0.0);
    // f * (n.h)+^s with 0^0 = 1 (GLSL's pow leaves it undefined)
    float spec = ndl > 0.0 ? (u_mat_shininess == 0.0 ? 1.0
                              : (ndh > 0.0 ? pow(ndh, u_mat_shininess) : 0.0)) : 0.0;
    return (max(ndl, 0.0) * u_mat_diffuse + spec * u_mat_specular) * L.diffuse;
#else
    return max(ndl, 0.0) * u_mat_diffuse * L.diffuse;
#endif
}

void main() {
#if DEFERRED
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 g = texelFetch(u_g_surface, px, 0);  // drawn this frame (the depth test)
    v_position = g.x * vec3(u_ray.x * gl_FragCoord.x + u_ray.y,
                            u_ray.z * gl_FragCoord.y + u_ray.w, -1.0);
    // octahedral decoding: unfold the lower half, then the unit normal
    n = vec3(g.yz, 1.0 - abs(g.y) - abs(g.z));
    float fold = max(-n.z, 0.0);
    n.xy += vec2(n.x >= 0.0 ? -fold : fold, n.y >= 0.0 ? -fold : fold);
    n = normalize(n);
    Material M = u_materials[int(g.w)];
    u_base_color = M.base.rgb;
    u_mat_ambient = M.ambient.rgb;
    u_mat_diffuse = M.diffuse.rgb;
    u_mat_specular = M.specular.rgb;
    u_mat_shininess = M.specular.w;
#else
#if BATCHED
    Material M = u_materials[int(v_material)];
    u_base_color = M.base.rgb;
    u_mat_ambient = M.ambient.rgb;
    u_mat_diffuse = M.diffuse.rgb;
    u_mat_specular = M.specular.rgb;
    u_mat_shininess = M.specular.w;
#endif
    n = normalize(v_normal);
#endif
    to_eye = normalize(-v_position);
    vec3 c = u_base_color;
#if NUM_DIRECTIONAL > 0
    for (int i = 0; i < NUM_DIRECTIONAL; ++i)  // a constant count: unrolled
        c += u_mat_ambient * u_lights[i].ambient
             + bracket(u_lights[i], -u_lights[i].direction);
#endif
    ivec2 tile = ivec2(gl_FragCoord.xy) / TILE_SIZE;
    c += uintBitsToFloat(tile_word(NUM_TILES + tile.y * TILES_X + tile.x));
#if POSITIONAL
    uint head = tile_word(tile.y * TILES_X + tile.x);
    int count = int(head & 0xffffu);
    int first = int(head >> 16);
    // do-while: a loop with no iterations would still cost one on SIMD CPU rasterisers
    int k = 0;
    if (count > 0) do {
        int h = first + k;
        Light L = u_lights[int((tile_word(h >> 1) >> ((h & 1) << 4)) & 0xffffu)];
        vec3 d = L.position - v_position;
        float r2 = dot(d, d);
        float inv = inversesqrt(r2);
        float r = r2 * inv;
        vec3 l = r2 > 0.0 ? d * inv : n;
        float att = 1.0 / (L.attenuation.x + r * (L.attenuation.y + r * L.attenuation.z));
        // spot: max(-l.axis, 0)^exponent inside the cutoff, 0 outside; other lights: 1
        if (L.spot != 0.0) {
            float cs = -dot(l, L.direction);
            float e = L.exponent;
            att *= cs >= L.cos_cutoff ? (e == 0.0 ? 1.0 : (cs > 0.0 ? pow(cs, e) : 0.0)) : 0.0;
        }
#if LIGHT_AMBIENT
        c += att * (u_mat_ambient * L.ambient + bracket(L, l));
#else
        c += att * bracket(L, l);
#endif
        ++k;
    } while (k < count);
#endif
    if (u_clamp) c = clamp(c, 0.0, 1.0);
#if TEXTURED && DEFERRED
    c *= texelFetch(u_g_texel, px, 0).rgb;
#elif TEXTURED
    c *= texture(u_texture, v_uv).rgb;
#endif
    f_color = vec4(c, 1.0);
}
