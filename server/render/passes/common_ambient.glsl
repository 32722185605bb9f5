// common_ambient.glsl: the environment's diffuse light on the basecoat (DESIGN sec. 2 "Light",
// the optional ambient term), docs/paint-model.md sec. 1:
//   C_ambient = a(theta) E_env(N) / pi
// E_env(N) / pi: the environment's irradiance over the hemisphere of N divided by pi (what a white
// diffuser facing N shows), from a small cube map holding the exact cosine integral of the map
// (environment.Environment.irradiance). 9-term spherical harmonics (Ramamoorthi & Hanrahan 2001)
// were measured 4 % mean / 15 % max off on the showroom and 6 % / 43 % on low-sun (the worst at
// downward normals, ringing from the bright sky), so the cube is used; it costs one fetch, as
// the 9 SH terms cost 9 multiply-adds. a(theta): the basecoat's
// directional-hemispherical reflectance at theta = acos(N.V), baked from the colour table less the
// coat's Fresnel share k_gloss F_coat(theta), which the coat term already carries
// (table.bake_albedo). No extra (1 - F) factors: the table, like the lights' term, already holds
// what the coat lets through. Flakes do not modulate it (their mean is 1).
// AMBIENT off: every function returns 0 and nothing is sampled.
#ifndef COMMON_AMBIENT
#define COMMON_AMBIENT

#if defined AMBIENT
uniform samplerCube u_irradiance_cube;  // rgb: E_env(N) / pi, world normal
uniform sampler2D u_albedo;             // (M, 1): a(theta) at theta = 0 .. 90 deg in M - 1 steps
#endif

// E_env(N) / pi for a world-space unit normal.
vec3 ambient_irradiance(vec3 N) {
#if defined AMBIENT
    return max(textureLod(u_irradiance_cube, N, 0.0).rgb, vec3(0.0));
#else
    return vec3(0.0);
#endif
}

// a(theta) E_env(N) / pi for unit N, V (the basecoat under the environment).
vec3 ambient_basecoat(vec3 N, vec3 V) {
#if defined AMBIENT
    float M = float(textureSize(u_albedo, 0).x);
    float theta = acos_deg(clamp(dot(N, V), 0.0, 1.0));
    vec3 a = textureLod(u_albedo, vec2((theta / 90.0 * (M - 1.0) + 0.5) / M, 0.5), 0.0).rgb;
    return a * ambient_irradiance(N);
#else
    return vec3(0.0);
#endif
}

#endif
