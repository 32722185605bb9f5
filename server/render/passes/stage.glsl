// stage.glsl: the floor and the backdrop behind the car, per cell, composited UNDER what the
// surfaces drew (blend ONE_MINUS_DST_ALPHA, ONE: the surfaces' alpha is their coverage, so
// antialiased edges and glass keep their share of the backdrop; each cell was cleared to 0, so
// cells a layout leaves empty keep the flat background).
// Mirrors server/stage/shading.py line for line (its docstring has the equations):
//   floor:    C = (1 - F) L0 S + F Env_r(R) ao          (REFLECTIVE; else C = L0 S)
//             C = (1 - F) L0 S + F [Car_r + (1 - a_car) Env_r(R) ao]   (REFLECTIVE + FLOOR_REFLECTION:
//             the car mirrored in the floor, Car_r premultiplied by its coverage a_car; passes/reflection.py)
//   S = (E_amb ao + E_dir vis) / (E_amb + E_dir)         ao, vis: the baked occlusion (RG)
//   backdrop: Env(normalize(q - c)) at the proxy's wall / ceiling / dome q
// Variants: STAGE_ROOM | STAGE_DOME | STAGE_STUDIO (server/stage/proxy.py), REFLECTIVE,
// DISPLAY_OUT (display sRGB under display sRGB: the single-sample direct frames),
// STAGE_VERTEX (the interactive tier: the radiance computed at the vertices of a screen grid,
// u_grid_cells a side, and interpolated: a few thousand evaluations instead of one a pixel; the
// still frame computes it per pixel). Either way the geometry sits on the far plane, so a depth
// test (one-sample frames) skips the pixels the surfaces covered.
#include "common_math.glsl"
#include "common_output.glsl"

uniform mat4 u_inv_view_proj;
uniform vec4 u_viewport;          // x, y, w, h (GL pixels)
uniform vec3 u_eye;
uniform samplerCube u_env;        // the map, no blur
uniform samplerCube u_env_rough;  // the map blurred by the floor's roughness
uniform sampler2D u_occlusion;    // r: ao, g: the light set's vis (server/stage/bake.py)
uniform vec2 u_grid_origin;       // world (x0, z0) of the occlusion grid, metres
uniform vec2 u_grid_size;         // its extent, metres
uniform vec3 u_E_amb;
uniform vec3 u_E_dir;
uniform vec3 u_studio_floor;
uniform float u_centre_y;         // the map's centre of projection, metres above the floor
uniform vec3 u_room;              // half_x, half_z, ceiling
uniform float u_radius;
#if defined FLOOR_REFLECTION
uniform sampler2D u_reflection;           // the mirrored car: premultiplied linear RGB, a coverage; mips
uniform sampler2D u_reflection_distance;  // (a d, a): coverage-weighted distance floor -> car, metres; mips
uniform sampler2D u_reflection_mean;      // 1 x 1: its mean over the whole reflection (reflection.glsl REDUCE)
uniform float u_reflection_texels_per_rad;
uniform float u_blur_tan;                 // tan of the floor's blur lobe (shading.floor_blur_rad)
uniform float u_near_car_lod;             // STAGE_VERTEX: the distance mip of ~64 cell pixels
#endif
vec2 g_ndc;                               // the pixel being shaded, cell NDC
#if defined STAGE_VERTEX && defined FLOOR_REFLECTION
// the interactive tier: the grid's vertices give the floor without the car (linear and display),
// the two terms the car's reflection changes, (F Env_r ao, F), and the floor point; each pixel
// near the car adds the display change of F Car_r - a_car F Env_r ao, its own reflection lookup
#define SPLIT_REFLECTION
vec4 g_split = vec4(0.0);
vec3 g_floor = vec3(0.0);
#endif

const float FLOOR_IOR = 1.5;               // shading.FLOOR_IOR
const float STUDIO_FALLOFF = 0.55;         // shading.STUDIO_FALLOFF
const float STUDIO_FALLOFF_HEIGHT = 0.5;   // shading.STUDIO_FALLOFF_HEIGHT

bool inside_proxy(vec3 p) {
#if defined STAGE_ROOM
    return abs(p.x) <= u_room.x && abs(p.z) <= u_room.y && p.y <= u_room.z;
#elif defined STAGE_DOME
    return length(p - vec3(0.0, u_centre_y, 0.0)) <= u_radius;
#else
    return true;
#endif
}

// shading.backdrop_direction
vec3 backdrop_direction(vec3 o, vec3 d) {
    vec3 c = vec3(0.0, u_centre_y, 0.0);
    float t = 1e30;
#if defined STAGE_ROOM
    if (abs(d.x) > 1e-9) t = min(t, (sign(d.x) * u_room.x - o.x) / d.x);
    if (abs(d.z) > 1e-9) t = min(t, (sign(d.z) * u_room.y - o.z) / d.z);
    if (d.y > 1e-9) t = min(t, (u_room.z - o.y) / d.y);
    else if (d.y < -1e-9) t = min(t, -o.y / d.y);
#elif defined STAGE_DOME
    vec3 oc = o - c;
    float b = dot(oc, d);
    float disc = b * b - (dot(oc, oc) - u_radius * u_radius);
    t = -b + sqrt(max(disc, 0.0));
#else
    return d;
#endif
    if (!inside_proxy(o)) return d;
    vec3 q = o + max(t, 0.0) * d;
    return safe_normalize(q - c, d);
}

#if defined FLOOR_REFLECTION
// The car in the floor at floor point x, blurred by the roughness: a Gaussian lobe of tan u_blur_tan
// about the mirror ray spreads a car point at distance D from x over a disc of radius D tan on
// it, seen from the eye at |e - x| + D (the virtual image): r = D tan / (|e - x| + D) radians,
// that many reflection texels times u_reflection_texels_per_rad. A box mip of side 2^L has the
// standard deviation 2^L / sqrt(12) of a Gaussian: L = log2(sqrt(12) r). D from the distance
// mips (coverage-weighted sums, trilinear: continuous across the frame, so the blur has no step):
// the covered texels at level 1 where there are some, their neighbourhood at level 4 beside the
// car, the whole reflection's mean beyond (u_reflection_mean: the chain's last level is not a
// mean on Mesa, reflection.glsl REDUCE), each level weighted 10x the next coarser one.
vec4 floor_reflection(vec3 x) {
    vec2 uv = g_ndc * 0.5 + 0.5;
    vec2 all_ = texelFetch(u_reflection_mean, ivec2(0), 0).rg;
    if (all_.g <= 1e-9) return vec4(0.0);  // no car in the reflection at all
    vec2 wide = textureLod(u_reflection_distance, uv, 4.0).rg;
    vec2 fine = textureLod(u_reflection_distance, uv, 1.0).rg;
    vec2 sum = fine + 0.1 * wide + 0.01 * all_;
    float D = sum.r / sum.g;
    float r = D * u_blur_tan / max(length(u_eye - x) + D, 1e-6);
    float lod = log2(max(3.4641 * r * u_reflection_texels_per_rad, 1.0));
    if (lod < 1.0) return textureLod(u_reflection, uv, lod);
    // four taps a level finer on a rotated grid (RGSS offsets, in level-L texels): a rounder
    // kernel of the same width than one bilinear tap of the box mip, whose tent draws a bright
    // highlight as a square
    vec2 h = exp2(lod) / vec2(textureSize(u_reflection, 0));
    return 0.25 * (textureLod(u_reflection, uv + h * vec2(0.125, 0.375), lod - 1.0)
                 + textureLod(u_reflection, uv + h * vec2(0.375, -0.125), lod - 1.0)
                 + textureLod(u_reflection, uv + h * vec2(-0.125, -0.375), lod - 1.0)
                 + textureLod(u_reflection, uv + h * vec2(-0.375, 0.125), lod - 1.0));
}
#endif

vec4 stage_radiance(vec3 d) {
    vec3 e = u_eye;
    bool eye_inside = inside_proxy(e);
    bool on_floor = false;
    vec3 x = vec3(0.0);
    if (e.y > 0.0 && d.y < -1e-9) {
        x = e + (e.y / -d.y) * d;
        x.y = 0.0;
        on_floor = !eye_inside || inside_proxy(x + vec3(0.0, 1e-6, 0.0));
    }
    if (!on_floor) {
#if defined STAGE_STUDIO
        float s = clamp(d.y / STUDIO_FALLOFF_HEIGHT, 0.0, 1.0);
        return vec4(u_studio_floor * (1.0 - STUDIO_FALLOFF * s * s * (3.0 - 2.0 * s)), 0.0);
#else
        return vec4(textureLod(u_env, backdrop_direction(e, d), 0.0).rgb, 0.0);
#endif
    }
#if defined STAGE_STUDIO
    vec3 L0 = u_studio_floor;
#else
    vec3 L0 = textureLod(u_env, normalize(x - vec3(0.0, u_centre_y, 0.0)), 0.0).rgb;
#endif
    // GL_LINEAR with CLAMP_TO_EDGE over cell centres is FloorBake.sample
    vec2 occ = textureLod(u_occlusion, (x.xz - u_grid_origin) / u_grid_size, 0.0).rg;
    vec3 S = (u_E_amb * occ.r + u_E_dir * occ.g) / max(u_E_amb + u_E_dir, vec3(1e-9));
    vec3 C = L0 * S;
#if defined REFLECTIVE
    float F = fresnel_dielectric(-d.y, FLOOR_IOR);
    vec3 R = vec3(d.x, -d.y, d.z);
    vec3 refl = textureLod(u_env_rough, backdrop_direction(x + vec3(0.0, 1e-4, 0.0), R), 0.0).rgb;
#if defined SPLIT_REFLECTION
    g_split = vec4(F * refl * occ.r, F);
    g_floor = x;
    C = (1.0 - F) * C + F * refl * occ.r;
#elif defined FLOOR_REFLECTION
    vec4 car = floor_reflection(x);
#if defined REFLECTION_OUT
    return car.rgba;  // the reflection as the floor reads it (tests: the input both sides use)
#endif
    C = (1.0 - F) * C + F * (car.rgb + (1.0 - car.a) * refl * occ.r);
#else
    C = (1.0 - F) * C + F * refl * occ.r;
#endif
#endif
    return vec4(C, 0.0);
}


// the world direction through a point of the cell, ndc in [-1, 1]^2
vec3 view_direction(vec2 ndc) {
    vec4 far = u_inv_view_proj * vec4(ndc, 1.0, 1.0);
    return safe_normalize(far.xyz / far.w - u_eye, vec3(0.0, 0.0, -1.0));
}

vec4 stage_output(vec2 ndc) {
    g_ndc = ndc;
#if defined REFLECTION_OUT
    return stage_radiance(view_direction(ndc));
#else
    return frame_output(max(finite_or_zero(stage_radiance(view_direction(ndc)).rgb), vec3(0.0)));
#endif
}

#if defined VERTEX_SHADER
#if defined STAGE_VERTEX
uniform ivec2 u_grid_cells;
out vec4 v_colour;
#if defined SPLIT_REFLECTION
out vec4 v_split;
out vec3 v_floor;
out vec4 v_display;
#endif
void main() {
    // two triangles a cell, six vertices, from gl_VertexID (no buffer)
    int quad = gl_VertexID / 6;
    int corner = gl_VertexID % 6;
    const ivec2 CORNERS[6] = ivec2[6](ivec2(0, 0), ivec2(1, 0), ivec2(1, 1), ivec2(0, 0), ivec2(1, 1), ivec2(0, 1));
    ivec2 cell = ivec2(quad % u_grid_cells.x, quad / u_grid_cells.x) + CORNERS[corner];
    vec2 ndc = vec2(cell) / vec2(u_grid_cells) * 2.0 - 1.0;
#if defined SPLIT_REFLECTION
    g_ndc = ndc;
    v_colour = vec4(max(finite_or_zero(stage_radiance(view_direction(ndc)).rgb), vec3(0.0)), 0.0);
    v_display = frame_output(v_colour.rgb);
    // the car's reflection within ~4 grid cells (the distance mip of ~64 cell pixels): only the
    // pixels of triangles near it pay for the lookup and the per-pixel display encoding
    float near_car = textureLod(u_reflection_distance, ndc * 0.5 + 0.5, u_near_car_lod).g;
    v_split = near_car > 0.0 ? g_split : vec4(0.0);
    v_floor = g_floor;
#else
    v_colour = stage_output(ndc);
#endif
    gl_Position = vec4(ndc, 1.0, 1.0);
}
#else
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    gl_Position = vec4(p, 1.0, 1.0);
}
#endif

#elif defined FRAGMENT_SHADER
out vec4 f_colour;
#if defined STAGE_VERTEX
in vec4 v_colour;
#if defined SPLIT_REFLECTION
in vec4 v_split;
in vec3 v_floor;
in vec4 v_display;
void main() {
    if (v_split.a <= 0.0) {
        f_colour = v_display;  // no car in the floor here: as without the reflection
        return;
    }
    g_ndc = (gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw * 2.0 - 1.0;
    vec4 car = floor_reflection(v_floor);
    // the car's change, encoded here, on the grid's display value: where the car is not seen the
    // pixel is the grid's value exactly (no seam at the edge of the cells near the car)
    vec3 C = v_colour.rgb;
    vec4 with_car = frame_output(max(C + v_split.a * car.rgb - car.a * v_split.rgb, vec3(0.0)));
    f_colour = v_display + (with_car - frame_output(C));
}
#else
void main() { f_colour = v_colour; }
#endif
#else
void main() {
    f_colour = stage_output((gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw * 2.0 - 1.0);
}
#endif
#endif
