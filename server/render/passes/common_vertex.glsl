// common_vertex.glsl: the vertex inputs every mesh program reads and the one clip transform.
// Multi-pass draws depth-test EQUAL across programs, so clip positions must be bit-identical:
// every program computes them here, with gl_Position invariant.
#if defined VERTEX_SHADER
invariant gl_Position;
uniform mat4 u_view_proj;
uniform vec3 u_eye;
in vec3 in_position;
in vec3 in_normal;
in float in_painted;
in vec3 in_base_colour;

// Unit vector to the eye at this vertex (+z where the eye sits on the vertex).
vec3 vertex_to_eye() { return safe_normalize(u_eye - in_position, vec3(0.0, 0.0, 1.0)); }
// The vertex normal, falling back to V where the mesh gave a zero or NaN one.
vec3 vertex_normal(vec3 V) { return safe_normalize(in_normal, V); }
vec4 clip_position() { return u_view_proj * vec4(in_position, 1.0); }
#endif
