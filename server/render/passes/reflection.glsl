// reflection.glsl: the distance pass of the floor's planar reflection (passes/reflection.py).
// Reads the depth of the mirrored car and writes, per texel of the reflection, the distance
// from the floor point x to the reflected surface point p, premultiplied by coverage:
//   (a d, a), a = 1 where the car was drawn, d = |p - x|
// so that its mip chain averages the distances of the covered texels only (d = r / g at any
// level): the stage pass picks the blur of the reflection from it (stage.glsl FLOOR_REFLECTION).
// p: the depth unprojected through the mirrored view (it is the real car point); x: where the
// line from the mirrored eye E' = (e.x, -e.y, e.z) to p crosses the floor y = 0,
//   x = E' + t (p - E'), t = e.y / (p.y + e.y),  so  d = (1 - t) |p - E'|.
// REDUCE: the whole reflection's mean (a d, a) into a 1 x 1 target, every texel of mip level
// u_level summed in one fragment (the floor's "beyond the car" term and its "no car at all" test).
// Not the chain's last level: glGenerateMipmap of an odd-sized level is not a box average on
// Mesa (a bilinear blit: 3 -> 1 takes the middle texel alone), so the 1 x 1 level of a 448 x 252
// reflection is a sample of the middle rows, 0 where the car is in the bottom ones.
#if defined VERTEX_SHADER
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    gl_Position = vec4(p, 0.0, 1.0);
}
#elif defined FRAGMENT_SHADER && defined REDUCE
uniform sampler2D u_distance;
uniform int u_level;
out vec4 f_mean;
void main() {
    ivec2 size = textureSize(u_distance, u_level);
    vec2 sum = vec2(0.0);
    for (int y = 0; y < size.y; ++y) {
        vec2 row = vec2(0.0);  // a row at a time: fewer large-plus-small float sums
        for (int x = 0; x < size.x; ++x) row += texelFetch(u_distance, ivec2(x, y), u_level).rg;
        sum += row;
    }
    f_mean = vec4(sum / float(size.x * size.y), 0.0, 0.0);
}
#elif defined FRAGMENT_SHADER
uniform sampler2D u_depth;
uniform mat4 u_inv_view_proj;   // of the mirrored (oblique) view
uniform vec3 u_mirrored_eye;
out vec4 f_distance;
void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec2 uv = (gl_FragCoord.xy) / vec2(textureSize(u_depth, 0));
    float depth = texelFetch(u_depth, texel, 0).r;
    if (depth >= 1.0) {
        f_distance = vec4(0.0);
        return;
    }
    vec4 q = u_inv_view_proj * vec4(uv * 2.0 - 1.0, depth * 2.0 - 1.0, 1.0);
    vec3 p = q.xyz / q.w;
    float ey = -u_mirrored_eye.y;
    float t = ey / max(max(p.y, 0.0) + ey, 1e-6);
    float d = (1.0 - t) * length(p - u_mirrored_eye);
    f_distance = vec4(d, 1.0, 0.0, 0.0);
}
#endif
