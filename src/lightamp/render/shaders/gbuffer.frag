// G-buffer pass of deferred lighting (gbuffer.vert does the rest): one RGBA32F target
//   x: linear eye depth (-z, metres; lit.frag rebuilds the position along the pixel's ray)
//   y, z: the normal, octahedral encoding (unit direction, eye space)
//   w: slot in lit.frag's Materials block
// Not cleared: lit.frag reads only pixels drawn this frame (its quads are depth-tested).
// TEXELS: a second target holds the texture colour; TEXTURED: this material has a
// texture (else white). BATCHED: the slot comes from gbuffer.vert.
#if BATCHED
flat in float v_material;
#define u_material v_material
#else
uniform float u_material;
#endif
uniform sampler2D u_texture;
in float v_depth;
in vec3 v_normal;
#if TEXTURED
in vec2 v_uv;
#endif
layout(location = 0) out vec4 g_surface;
#if TEXELS
layout(location = 1) out vec4 g_texel;
#endif

// Octahedral encoding of a direction (need not be unit): the point where it meets
// |x| + |y| + |z| = 1, the lower half folded over the diagonals. Exact to float32
// rounding, so the decoded direction is the interpolated normal's to ~1e-7.
vec2 octahedral(vec3 v) {
    vec3 p = v / (abs(v.x) + abs(v.y) + abs(v.z));
    vec2 s = vec2(p.x >= 0.0 ? 1.0 : -1.0, p.y >= 0.0 ? 1.0 : -1.0);
    return p.z >= 0.0 ? p.xy : (1.0 - abs(p.yx)) * s;
}

void main() {
    g_surface = vec4(v_depth, octahedral(v_normal), u_material);
#if TEXELS && TEXTURED
    g_texel = texture(u_texture, v_uv);
#elif TEXELS
    g_texel = vec4(1.0);
#endif
}
