// common_table.glsl: colour-table lookup R(geometry), docs/architecture.md "Colour table
// texture coordinates". TABLE_TA selects the paper's (theta, alpha); default is Rusinkiewicz
// (theta_h, theta_d) ('hd'). A coordinate c in [0, 1] maps to (c (N-1) + 0.5) / N so that
// c = 0 and c = 1 land on texel centres.
#ifndef COMMON_TABLE
#define COMMON_TABLE

uniform sampler2D u_table;   // (N, N) RGB16F, row = v, column = u
uniform float u_table_size;  // N

vec2 table_texcoord(vec2 c) {
    return (clamp(c, 0.0, 1.0) * (u_table_size - 1.0) + 0.5) / u_table_size;
}

// Reflectance factor (linear RGB, 1 = white diffuser) for unit N, V, L.
vec3 table_reflectance(vec3 N, vec3 V, vec3 L) {
#if defined TABLE_TA
    // the paper: theta = angle(N, V), alpha = angle(R_L, V), R_L = 2 (N.L) N - L
    float theta = acos_deg(dot(N, V));
    vec3 R_L = 2.0 * dot(N, L) * N - L;
    float alpha = acos_deg(dot(R_L, V));
    vec2 c = vec2(theta / 90.0, sqrt(alpha / 180.0));
#else
    // Rusinkiewicz 1998: H = normalize(L + V); L = -V has theta_h = theta_d = 90 (geometry.py)
    vec3 H = safe_normalize(L + V, vec3(0.0));
    float theta_h = dot(H, H) > 0.0 ? acos_deg(dot(N, H)) : 90.0;
    float theta_d = dot(H, H) > 0.0 ? acos_deg(dot(L, H)) : 90.0;
    vec2 c = vec2(sqrt(min(theta_h, 90.0) / 90.0), theta_d / 90.0);
#endif
    return max(textureLod(u_table, table_texcoord(c), 0.0).rgb, vec3(0.0));
}

#endif
