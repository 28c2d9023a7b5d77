// G-buffer pass of deferred lighting: what lit.frag needs of each pixel's nearest surface
// (lit.vert does the rest). TEXELS: a third target holds the texture colour; TEXTURED:
// this material has a texture (else white).
uniform float u_material;       // slot in lit.frag's Materials block
uniform sampler2D u_texture;
in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
layout(location = 0) out vec4 g_position;
layout(location = 1) out vec4 g_normal;
#if TEXELS
layout(location = 2) out vec4 g_texel;
#endif

void main() {
    g_position = vec4(v_position, u_material);
    g_normal = vec4(normalize(v_normal), 0.0);
#if TEXELS && TEXTURED
    g_texel = texture(u_texture, v_uv);
#elif TEXELS
    g_texel = vec4(1.0);
#endif
}
