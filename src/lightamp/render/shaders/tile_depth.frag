// Per-tile depth range, reduced on the GPU (render/depth.py): one fragment per screen
// tile and half tile, into an RG32F target of PARTS bands PART_ROWS rows apart; band p
// (rows p * PART_ROWS + tile_y) reduces rows [p, p + 1) * TILE_SIZE / PARTS of each tile,
// so llvmpipe's raster threads (one per 64-pixel bin) share the work. The CPU combines
// the bands.
//   x: the smallest window depth (the clear value 1.0 where nothing is drawn)
//   y: the largest window depth < 1.0 (0.0 where nothing is drawn)
// Texels past the image's edge are clamped to it: a repeated texel changes neither.
uniform sampler2D u_depth;   // the depth buffer (a depth texture, no compare mode)
out vec2 f_range;

void main() {
    ivec2 f = ivec2(gl_FragCoord.xy);
    int part = f.y / PART_ROWS;
    int tile_y = f.y - part * PART_ROWS;
    if (tile_y >= TILES_Y) discard;  // between the bands
    ivec2 last = textureSize(u_depth, 0) - 1;
    const int ROWS = TILE_SIZE / PARTS;
    ivec2 p0 = ivec2(f.x, tile_y) * TILE_SIZE + ivec2(0, part * ROWS);
    int rows = part == PARTS - 1 ? TILE_SIZE - part * ROWS : ROWS;
    float lo = 1.0, hi = 0.0;
    for (int j = 0; j < rows; ++j)
        for (int i = 0; i < TILE_SIZE; ++i) {
            float d = texelFetch(u_depth, min(p0 + ivec2(i, j), last), 0).r;
            lo = min(lo, d);
            hi = max(hi, d < 1.0 ? d : 0.0);
        }
    f_range = vec2(lo, hi);
}
