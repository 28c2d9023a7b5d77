// Per-tile depth range, reduced on the GPU (render/depth.py): one fragment per screen
// tile of TILE_SIZE pixels, drawn into a (tiles_x, tiles_y) RG32F target.
//   x: the smallest window depth in the tile (the clear value 1.0 where nothing is drawn)
//   y: the largest window depth < 1.0 in the tile (0.0 where nothing is drawn)
// Texels past the image's edge are clamped to it: a repeated texel changes neither.
uniform sampler2D u_depth;   // the depth buffer (a depth texture, no compare mode)
out vec2 f_range;

void main() {
    ivec2 last = textureSize(u_depth, 0) - 1;
    ivec2 p0 = ivec2(gl_FragCoord.xy) * TILE_SIZE;
    float lo = 1.0, hi = 0.0;
    for (int j = 0; j < TILE_SIZE; ++j)
        for (int i = 0; i < TILE_SIZE; ++i) {
            float d = texelFetch(u_depth, min(p0 + ivec2(i, j), last), 0).r;
            lo = min(lo, d);
            hi = max(hi, d < 1.0 ? d : 0.0);
        }
    f_range = vec2(lo, hi);
}
