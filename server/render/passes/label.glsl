// label.glsl: a text label (rasterised by Pillow, display-referred RGBA) drawn as a quad over
// the displayed frame with alpha blending.
#if defined VERTEX_SHADER
uniform vec4 u_rect;  // x0, y0, x1, y1 in normalised device coordinates
out vec2 v_uv;
void main() {
    // triangle strip (0,0) (1,0) (0,1) (1,1) from gl_VertexID
    vec2 t = vec2(float(gl_VertexID & 1), float((gl_VertexID >> 1) & 1));
    v_uv = vec2(t.x, 1.0 - t.y);  // Pillow's row 0 is the top
    gl_Position = vec4(mix(u_rect.xy, u_rect.zw, t), 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER
uniform sampler2D u_text;
in vec2 v_uv;
out vec4 f_colour;
void main() {
    f_colour = texture(u_text, v_uv);
}
#endif
