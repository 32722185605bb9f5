// merged.glsl: far traffic (the paper, sec. 3.4): colour + environment merged into one
// reflection-space texture per paint (lightmap.glsl with BAKE_LIGHTS and BAKE_ENV, and AMBIENT
// when the scene has the ambient term: then rgb holds it and alpha the ambient irradiance too),
// one lookup a pixel; no flakes, no orange peel. The cost of a classical textured GL rendering.
#include "common_math.glsl"
#include "common_vertex.glsl"
#include "common_coat.glsl"
#include "common_surface.glsl"
#include "common_output.glsl"

#if defined VERTEX_SHADER
out vec3 v_reflect_eye;  // eye-space reflection of V, per vertex (the paper's texgen)
out float v_painted;
out vec3 v_base_colour;
void main() {
    vec3 V = vertex_to_eye();
    vec3 N = vertex_normal(V);
    v_reflect_eye = u_view_rot * reflect(-V, N);
    v_painted = in_painted;
    v_base_colour = in_base_colour;
    gl_Position = clip_position();
}

#elif defined FRAGMENT_SHADER
uniform sampler2D u_merged;
in vec3 v_reflect_eye;
in float v_painted;
in vec3 v_base_colour;
out vec4 f_colour;
void main() {
    vec4 baked = texture(u_merged, sphere_map_coord(safe_normalize(v_reflect_eye, vec3(0.0, 0.0, 1.0))));
    vec3 unpainted = fragment_base_colour(v_base_colour, v_painted) * baked.a;
    f_colour = frame_output(finite_or_zero(mix(unpainted, baked.rgb, fragment_painted(v_painted))));
}
#endif
