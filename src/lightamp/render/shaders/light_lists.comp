#version 430 core
// Per-tile light lists on the GPU (render/gpu_lists.py): one invocation per screen tile
// bounds every positional light's contribution there and leaves out the smallest bounds
// while their sum stays within the budget, as render/tiling.py does on the CPU (its
// module docstring states the bound; the constants below come from there). The bound is
// the CPU's without the per-tile materials and the flat-surface n.l (so it is never
// smaller): U = B * att(d) * reach, B the light's bracket bound over every material
// drawn, d the light's distance outside the tile's side planes and depth range, reach 0
// for a spot whose truncated cone misses the tile (the tail beyond the truncation
// counted as the CPU counts it).
//   MAX_LIGHTS        slots in the Lights block
//   FIRST_SLOT        block slot of the first positional light (directional ones first)
//   TILES_X, TILES_Y  tiles across and up
//   DEPTH             1: per-tile depth ranges from the reduction target (render/depth.py)
//   DEPTH_STEP        depth tiles per tile edge (the lists' tiles may be 2^k times larger)
//   DEPTH_TILES_X/Y   tiles of the reduction; DEPTH_PARTS bands DEPTH_PART_ROWS rows apart
//   LIST_WORDS        uint words of the Tiles block
//   GEOMETRIC_SLACK, RELATIVE_SLACK, DEPTH_SLACK, BOUND_ROUND_UP: float32 slack
//   WRITE_BOUNDS      1: every bound also goes to the Bounds buffer (tests)
// Output (the Tiles block lit.frag reads): word t = count | first << 16, word
// TILES + t the offset's float bits, word 2 TILES + j the halves of every light (the
// list of a tile that keeps every light, or whose list finds no room in the pool), then
// the pool: each tile's list, ascending, at an even half, allocated atomically.
layout(local_size_x = 8, local_size_y = 8) in;

#include "light_struct"
layout(std140, binding = 0) uniform Lights {
    Light u_lights[MAX_LIGHTS];
};
layout(std430, binding = 1) writeonly buffer Tiles {
    uint words[];
};
layout(std430, binding = 2) buffer Used {
    uint used;          // pool words taken (0 before the dispatch)
};
// Per positional light k (slot FIRST_SLOT + k): x the bracket bound B, y the distance
// beyond which B * att is a negligible part of the budget (the spot truncation), z
// tan(half cone) of the widened cone (< 0: no cone test), w 0.
layout(std430, binding = 3) readonly buffer Reach {
    vec4 reach[];
};
// Inward side planes (xyz unit normal, w offset; eye space): TILES_X left, TILES_X
// right, TILES_Y bottom, TILES_Y top.
layout(std430, binding = 4) readonly buffer Sides {
    vec4 sides[];
};
#if WRITE_BOUNDS
layout(std430, binding = 5) writeonly buffer Bounds {
    float bounds[];     // tile t, light k at t * u_positional + k
};
#endif

uniform int u_positional;        // positional lights this frame (≤ MAX_LIGHTS - FIRST_SLOT)
uniform float u_budget;          // the bounds left out of a tile may sum to this
uniform float u_visible;         // twice the farthest point of the view frustum, m
uniform dvec2 u_depth_to_eye;    // projection[2][2], projection[2][3] (GL: 1-based)
uniform sampler2D u_depth;       // the reduction: x min, y max window depth per tile

const int TILES = TILES_X * TILES_Y;
const int EVERY = 2 * TILES;                       // word of the every-light list
const float HUGE = 3.0e38;
const float INF = uintBitsToFloat(0x7f800000u);
float u[MAX_LIGHTS];

float att_bound(float b, vec3 k, float d) {
    float den = k.x + d * (k.y + d * k.z);
    return b > 0.0 ? (den > 0.0 ? min(b / den * BOUND_ROUND_UP, HUGE) : HUGE) : 0.0;
}

// The spot cone (apex p, unit axis a, widened half-angle tangent th), axial range [0,
// len], has no point inside the four planes and between the depths zn, zf
// (tiling._off_range, one pair).
bool cone_off(vec3 p, vec3 a, float th, float len, float sl, bool depth, float zn,
              float zf, vec4 planes[4]) {
    float t_lo = 0.0, t_hi = len;
    if (depth) {
        float q = -p.z;
        float rate = -a.z;
        float spread = th * sqrt(max(0.0, 1.0 - a.z * a.z));
        float up = rate + spread, dn = rate - spread;
        float lo = zn - sl, hi = zf + sl;
        // depth along the cone at t lies in [q + t dn, q + t up]: meet [lo, hi]
        if (up > 0.0) t_lo = max(t_lo, (lo - q) / up);
        else if (up < 0.0) t_hi = min(t_hi, (lo - q) / up);
        else if (q < lo) return true;
        if (dn < 0.0) t_lo = max(t_lo, (hi - q) / dn);
        else if (dn > 0.0) t_hi = min(t_hi, (hi - q) / dn);
        else if (q > hi) return true;
        if (t_lo > t_hi) return true;
    }
    for (int j = 0; j < 4; ++j) {
        float s_apex = dot(planes[j].xyz, p) + planes[j].w;
        float na = dot(a, planes[j].xyz);
        float grow = na + th * sqrt(max(0.0, 1.0 - na * na));
        if (s_apex + grow * (grow >= 0.0 ? t_hi : t_lo) < -sl) return true;
    }
    return false;
}

float eye_depth(float z) {  // window depth -> eye depth -z (perspective), in double
    double w = 2.0lf * clamp(double(z), 0.0lf, 1.0lf) - 1.0lf + u_depth_to_eye.x;
    return float(u_depth_to_eye.y / w);
}

void main() {
    ivec2 tile = ivec2(gl_GlobalInvocationID.xy);
    int n = u_positional;
    if (tile == ivec2(0)) {             // the every-light list, once
        for (int k = 0; k < n; k += 2) {
            uint a = uint(FIRST_SLOT + k);
            uint b = k + 1 < n ? uint(FIRST_SLOT + k + 1) : 0u;
            words[EVERY + k / 2] = a | b << 16;
        }
    }
    if (tile.x >= TILES_X || tile.y >= TILES_Y) return;
    int t = tile.y * TILES_X + tile.x;
    vec4 planes[4] = vec4[4](sides[tile.x], sides[TILES_X + tile.x],
                             sides[2 * TILES_X + tile.y], sides[2 * TILES_X + TILES_Y + tile.y]);
    bool empty = false;
    float zn = 0.0, zf = 0.0;
#if DEPTH
    // The smallest and largest window depth drawn over this tile's depth tiles and bands.
    float lo = 1.0, hi = 0.0;
    for (int j = 0; j < DEPTH_STEP; ++j)
        for (int i = 0; i < DEPTH_STEP; ++i) {
            ivec2 d = tile * DEPTH_STEP + ivec2(i, j);
            if (d.x >= DEPTH_TILES_X || d.y >= DEPTH_TILES_Y) continue;
            for (int part = 0; part < DEPTH_PARTS; ++part) {
                vec2 r = texelFetch(u_depth, ivec2(d.x, part * DEPTH_PART_ROWS + d.y), 0).xy;
                lo = min(lo, r.x);
                hi = max(hi, r.y);
            }
        }
    empty = lo >= 1.0;
    // ± DEPTH_SLACK window-depth steps (render/depth.py's _eye_ranges), then a relative
    // float32 margin.
    zn = eye_depth(lo - DEPTH_SLACK) * (1.0 - RELATIVE_SLACK);
    zf = eye_depth(hi + DEPTH_SLACK) * (1.0 + RELATIVE_SLACK);
#endif
    for (int k = 0; k < n; ++k) {
        Light L = u_lights[FIRST_SLOT + k];
        vec4 r = reach[k];
        vec3 p = L.position;
        float plen = length(p);
        float d = 0.0;
        for (int j = 0; j < 4; ++j)
            d = max(d, -(dot(planes[j].xyz, p) + planes[j].w));
#if DEPTH
        d = max(d, max(zn + p.z, -p.z - zf));
#endif
        d = max(0.0, d - (GEOMETRIC_SLACK + RELATIVE_SLACK * plen));
        float bound = empty ? 0.0 : att_bound(r.x, L.attenuation, d);
        if (bound > 0.0 && L.spot != 0.0 && r.z >= 0.0) {
            float visible = plen + u_visible;
            float len = min(visible, r.y);
            float sl = GEOMETRIC_SLACK + RELATIVE_SLACK * (plen + len);
            if (cone_off(p, L.direction, r.z, len, sl, DEPTH != 0, zn, zf, planes))
                bound = len < visible ? min(bound, att_bound(r.x, L.attenuation, max(d, len)))
                                      : 0.0;
        }
        u[k] = bound;
#if WRITE_BOUNDS
        bounds[t * n + k] = bound;
#endif
    }
    // Leave out the smallest bounds while their sum stays within the budget: the first
    // value (ascending, ties together) whose partial sum T(v) = sum of the bounds <= v
    // overflows is the cut; keep every bound >= it (tiling.tile_light_lists). T grows
    // with v and jumps only at bounds, so bisecting over the bits of v (non-negative
    // floats order as their bits) finds that bound in 31 passes, without sorting.
    float cut = INF;          // nothing overflows: every light left out
    float total = 0.0, top = 0.0;
    for (int k = 0; k < n; ++k) {
        total += u[k];
        top = max(top, u[k]);
    }
    if (total > u_budget) {
        uint lo = 0u, hi = floatBitsToUint(top);      // T(top) = total
        while (lo < hi) {
            uint mid = lo + ((hi - lo) >> 1);
            float v = uintBitsToFloat(mid), below = 0.0;
            for (int k = 0; k < n; ++k)
                below += u[k] <= v ? u[k] : 0.0;
            if (below > u_budget) hi = mid;
            else lo = mid + 1u;
        }
        cut = uintBitsToFloat(lo);
    }
    int count = 0;
    float left_out = 0.0;
    for (int k = 0; k < n; ++k) {
        if (u[k] >= cut) ++count;
        else left_out += u[k];
    }
    uint first = uint(2 * EVERY);     // in halves
    float offset = 0.5 * left_out;
    if (count < n && count > 0) {
        uint need = uint(count + 1) / 2u;
        uint at = atomicAdd(used, need);
        uint pool = uint(EVERY + (n + 1) / 2);
        if (pool + at + need <= uint(LIST_WORDS)) {
            first = 2u * (pool + at);
            uint w = pool + at, pending = 0u;
            int j = 0;
            for (int k = 0; k < n; ++k) {
                if (u[k] < cut) continue;
                uint s = uint(FIRST_SLOT + k);
                if ((j & 1) == 0) pending = s;
                else words[w + uint(j >> 1)] = pending | s << 16;
                ++j;
            }
            if ((j & 1) == 1) words[w + uint(j >> 1)] = pending;
        } else {                        // no room: every light, exactly
            count = n;
            offset = 0.0;
        }
    }
    words[t] = uint(count) | first << 16;
    words[TILES + t] = floatBitsToUint(offset);
}
