// common_output.glsl: what a surface fragment writes.
//   DISPLAY_OUT: display-encoded sRGB straight into the 8-bit target (single-sample frames with
//                no pass blending in linear light: the separate display pass is folded in);
//   otherwise:   scene-linear RGB into the RGBA16F target, alpha = coverage.
#ifndef COMMON_OUTPUT
#define COMMON_OUTPUT
#include "common_display.glsl"

#if defined DISPLAY_OUT
uniform float u_exposure_ev;
vec4 frame_output(vec3 linear) { return vec4(display_encode(linear, u_exposure_ev), 1.0); }
#else
vec4 frame_output(vec3 linear) { return vec4(linear, 1.0); }
#endif

#endif
