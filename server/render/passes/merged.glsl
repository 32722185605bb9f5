// merged.glsl: far traffic (the paper, sec. 3.4): colour + environment merged into one
// reflection-space texture per paint (lightmap.glsl with BAKE_LIGHTS and BAKE_ENV), one lookup
// a pixel; no flakes, no orange peel. The cost of a classical textured GL rendering.
#include "common_math.glsl"
#include "common_coat.glsl"
#include "common_output.glsl"

#if defined VERTEX_SHADER
// multi-pass draws depth-test EQUAL across programs: clip positions must be bit-identical
invariant gl_Position;
uniform mat4 u_view_proj;
uniform vec3 u_eye;
in vec3 in_position;
in vec3 in_normal;
in float in_painted;
in vec3 in_base_colour;
out vec3 v_reflect_eye;  // eye-space reflection of V, per vertex (the paper's texgen)
out float v_painted;
out vec3 v_base_colour;
void main() {
    vec3 V = safe_normalize(u_eye - in_position, vec3(0.0, 0.0, 1.0));
    vec3 N = safe_normalize(in_normal, V);
    v_reflect_eye = u_view_rot * reflect(-V, N);
    v_painted = in_painted;
    v_base_colour = in_base_colour;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER
uniform sampler2D u_merged;
in vec3 v_reflect_eye;
in float v_painted;
in vec3 v_base_colour;
out vec4 f_colour;
void main() {
    vec4 baked = texture(u_merged, sphere_map_coord(safe_normalize(v_reflect_eye, vec3(0.0, 0.0, 1.0))));
    vec3 unpainted = v_base_colour * baked.a;
    f_colour = frame_output(finite_or_zero(mix(unpainted, baked.rgb, clamp(v_painted, 0.0, 1.0))));
}
#endif
