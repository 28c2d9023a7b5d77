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
//   SURFACES          1 (deferred): each tile's surfaces from the G-buffer's pixels drawn
//                     this frame instead: their exact eye depths, largest material
//                     colours and, where they share one normal, (n.l)+ bounded by the
//                     light's height above them over its distance (tiling's bound with
//                     the pixels' own surfaces for the nodes' rectangles)
//   WIDTH, HEIGHT, TILE_SIZE, MAX_MATERIALS (SURFACES)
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
#if SURFACES
struct Material {
    vec4 base;
    vec4 ambient;
    vec4 diffuse;
    vec4 specular;
};
layout(std140, binding = 2) uniform Materials {
    Material u_materials[MAX_MATERIALS];
};
uniform sampler2D u_g_surface;   // x: eye depth -z, yz: octahedral normal, w: slot
uniform sampler2D u_depth_buffer;  // window depth: < 1 where drawn this frame
uniform vec4 u_ray;              // the pixel's ray, as lit.frag's
#endif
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
    float x_far = 0.0;                 // largest |x| of the tile's points (SURFACES)
#if SURFACES
    vec3 a_top = vec3(0.0), d_top = vec3(0.0), s_top = vec3(0.0), n0 = vec3(0.0);
    bool drawn = false, flat_tile = false;
    float low = 0.0;                   // min n0.x over the tile's points
    zn = INF;
    zf = -INF;
    vec2 oct_lo = vec2(INF), oct_hi = vec2(-INF);
    uvec4 slots = uvec4(0u);           // material slots < 128 seen, one bit each
    ivec2 p0 = tile * TILE_SIZE;
    ivec2 last_px = ivec2(WIDTH, HEIGHT) - 1;
    // Per pixel only what is cheap, branch-free (SIMD lanes stay together): pixels past
    // the image's edge are clamped to it (a repeated pixel changes nothing), undrawn
    // ones change nothing.
    for (int j = 0; j < TILE_SIZE; ++j)
        for (int i = 0; i < TILE_SIZE; ++i) {
            ivec2 px = min(p0 + ivec2(i, j), last_px);
            bool here = texelFetch(u_depth_buffer, px, 0).r < 1.0;
            vec4 g = texelFetch(u_g_surface, px, 0);
            zn = here ? min(zn, g.x) : zn;
            zf = here ? max(zf, g.x) : zf;
            oct_lo = here ? min(oct_lo, g.yz) : oct_lo;
            oct_hi = here ? max(oct_hi, g.yz) : oct_hi;
            int slot = here ? clamp(int(g.w), 0, MAX_MATERIALS - 1) : 0;
            if (here && slot >= 128) {     // rare: looked up at once
                Material M = u_materials[slot];
                a_top = max(a_top, M.ambient.rgb);
                d_top = max(d_top, M.diffuse.rgb);
                s_top = max(s_top, M.specular.rgb);
            }
            slots[(slot >> 5) & 3] |= here && slot < 128 ? 1u << (slot & 31) : 0u;
        }
    drawn = zn <= zf;
    for (int w = 0; w < 4; ++w)
        for (uint m = slots[w]; m != 0u; m &= m - 1u) {
            Material M = u_materials[32 * w + findLSB(m)];
            a_top = max(a_top, M.ambient.rgb);
            d_top = max(d_top, M.diffuse.rgb);
            s_top = max(s_top, M.specular.rgb);
        }
    // The tile's points lie in the hull of its corner rays (eye space, z = -1) at the
    // depths zn and zf: |x| and n0.x take their extremes at those 8 points.
    vec2 e0 = vec2(p0), e1 = vec2(min(p0 + TILE_SIZE, ivec2(WIDTH, HEIGHT)));
    vec3 rays[4] = vec3[4](
        vec3(u_ray.x * e0.x + u_ray.y, u_ray.z * e0.y + u_ray.w, -1.0),
        vec3(u_ray.x * e1.x + u_ray.y, u_ray.z * e0.y + u_ray.w, -1.0),
        vec3(u_ray.x * e0.x + u_ray.y, u_ray.z * e1.y + u_ray.w, -1.0),
        vec3(u_ray.x * e1.x + u_ray.y, u_ray.z * e1.y + u_ray.w, -1.0));
    for (int c = 0; c < 4; ++c)
        x_far = max(x_far, (drawn ? zf : 0.0) * length(rays[c]));
    if (drawn && all(lessThanEqual(oct_hi - oct_lo, vec2(OCT_TOLERANCE)))) {
        // every pixel's normal (lit.frag's decoding) within NORMAL_SLACK of n0's
        vec2 o = 0.5 * (oct_lo + oct_hi);
        n0 = vec3(o, 1.0 - abs(o.x) - abs(o.y));
        float fold = max(-n0.z, 0.0);
        n0.xy += vec2(n0.x >= 0.0 ? -fold : fold, n0.y >= 0.0 ? -fold : fold);
        n0 = normalize(n0);
        flat_tile = true;
        low = INF;
        for (int c = 0; c < 4; ++c) {
            float v = dot(n0, rays[c]);
            low = min(low, min(zn * v, zf * v));
        }
    }
    empty = !drawn;
    zn = zn * (1.0 - RELATIVE_SLACK);
    zf = zf * (1.0 + RELATIVE_SLACK);
#elif DEPTH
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
#if DEPTH || SURFACES
        d = max(d, max(zn + p.z, -p.z - zf));
#endif
        d = max(0.0, d - (GEOMETRIC_SLACK + RELATIVE_SLACK * (plen + x_far)));
#if SURFACES
        // The bracket with this tile's materials; where its points share the normal n0,
        // n.(p - x) <= n0.p - low (+ float and normal slack) over them, and n.l <= that
        // over d (<= 0: no diffuse, no specular).
        float ndl = 1.0, lit = 1.0;
        if (flat_tile) {
            float height = dot(n0, p) - low + GEOMETRIC_SLACK
                           + (RELATIVE_SLACK + NORMAL_SLACK) * (plen + x_far);
            // (n0 within NORMAL_SLACK of each pixel's normal: n.(p - x) moves by at
            // most NORMAL_SLACK |p - x| <= NORMAL_SLACK (|p| + |x|))
            ndl = height <= 0.0 ? 0.0 : (d > 0.0 ? min(1.0, height / d) : 1.0);
            lit = height <= 0.0 ? 0.0 : 1.0;
        }
        vec3 terms = L.diffuse * (d_top * ndl + s_top * lit) + L.ambient * a_top;
        float b = max(terms.r, max(terms.g, terms.b)) * BOUND_ROUND_UP;
        float bound = empty ? 0.0 : att_bound(min(b, r.x), L.attenuation, d);
#else
        float bound = empty ? 0.0 : att_bound(r.x, L.attenuation, d);
#endif
        if (bound > 0.0 && L.spot != 0.0 && r.z >= 0.0) {
            float visible = plen + u_visible;
            float len = min(visible, r.y);
            float sl = GEOMETRIC_SLACK + RELATIVE_SLACK * (plen + len);
            if (cone_off(p, L.direction, r.z, len, sl, DEPTH + SURFACES != 0, zn, zf,
                         planes))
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
