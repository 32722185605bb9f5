// lightmap.glsl: bakes a reflection-space sphere map for the current view orientation
// (the paper, sec. 2.2.1: "we can encode the lights contributions in a sphere map").
// With V fixed along the view axis, a texel (s, t) fixes the eye-space normal
// N = (x, y, sqrt(1 - x^2 - y^2)), x = 2s - 1, y = 2t - 1, and with it theta_h, theta_d and N.L
// of every light, so the texel holds sum_l c_l E_l max(N.L, 0) R(theta_h, theta_d) (rgb) and the
// irradiance luminance sum_l Y(c_l) E_l max(N.L, 0) (alpha). Variants:
//   BAKE_LIGHTS         the light map (spheremap light mode)
//   BAKE_ENV            the environment alone, blurred to this paint's DOI (ENV_SPHERE coat)
//   BAKE_LIGHTS+BAKE_ENV  the merged single texture: lights + k_gloss F_coat Env (far traffic)
//   AMBIENT (with BAKE_ENV+BAKE_LIGHTS)  adds a(theta) E_env(N) / pi to rgb and the luminance of
//                       E_env(N) / pi to alpha: the merged tier carries the ambient term too
#define ENV_CUBE
#include "common_math.glsl"
#include "common_table.glsl"
#include "common_lights.glsl"
#include "common_coat.glsl"
#include "common_ambient.glsl"
#include "common_display.glsl"

#if defined VERTEX_SHADER
out vec2 v_xy;
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    v_xy = p;
    gl_Position = vec4(p, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER
in vec2 v_xy;
out vec4 f_value;
void main() {
    // texel centre -> eye-space normal; outside the unit disc, use its rim (the texture is
    // sampled bilinearly, so the ring just outside must hold the rim value, not garbage)
    vec2 xy = v_xy;
    float d2 = dot(xy, xy);
    if (d2 > 1.0) { xy *= inversesqrt(d2); d2 = 1.0; }
    vec3 N_eye = vec3(xy, sqrt(max(1.0 - d2, 0.0)));
    mat3 eye_to_world = transpose(u_view_rot);
    vec3 N = eye_to_world * N_eye;
    vec3 V = eye_to_world * vec3(0.0, 0.0, 1.0);
    vec3 rgb = vec3(0.0);
    float alpha = 0.0;
#if defined BAKE_LIGHTS
    rgb += basecoat_lights(N, V);
    for (int i = 0; i < u_light_count; ++i)
        alpha += dot(u_light_rgb[i].rgb, u_luminance_weights) * max(dot(N, u_light_dir[i].xyz), 0.0);
#endif
#if defined BAKE_ENV
#if defined BAKE_LIGHTS
    rgb += coat_reflection(N, V) + ambient_basecoat(N, V);
    alpha += dot(ambient_irradiance(N), u_luminance_weights);
#else
    rgb = environment_radiance(reflect(-V, N));
#endif
#endif
    f_value = vec4(finite_or_zero(rgb), alpha);
}
#endif
