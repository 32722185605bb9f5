// common_display.glsl: the one display transform, a line-for-line mirror of
// server/paint/colorimetry.display_encode:
//   x * 2^EV -> gamut map toward grey at equal Y -> tone curve (knee 0.8) -> sRGB OETF.
#ifndef COMMON_DISPLAY
#define COMMON_DISPLAY

// Y row of the sRGB RGB->XYZ matrix (colorimetry.LUMINANCE_WEIGHTS); set by the pass from Python.
uniform vec3 u_luminance_weights;
// colorimetry.TONE_KNEE: identity below 0.8 keeps colours up to about L* 92 exact on screen.
uniform float u_tone_knee;

// colorimetry.gamut_map: move toward the achromatic colour of equal luminance until the
// smallest component is zero; HDR above 1 kept; NaN -> 0.
vec3 gamut_map(vec3 rgb) {
    rgb = finite_or_zero(rgb);
    float Y = max(dot(rgb, u_luminance_weights), 0.0);
    float low = min(rgb.r, min(rgb.g, rgb.b));
    float t = 1.0;
    if (low < 0.0) {
        float denom = Y - low;
        t = denom > 0.0 ? Y / denom : 0.0;
    }
    t = clamp(t, 0.0, 1.0);
    return max(vec3(Y) + t * (rgb - vec3(Y)), vec3(0.0));
}

// colorimetry.tone_curve: knee + w (1 - exp(-(x - knee) / w)), C1 at the knee, asymptote 1.
vec3 tone_curve(vec3 x) {
    x = max(x, vec3(0.0));
    float w = 1.0 - u_tone_knee;
    vec3 rolled = u_tone_knee + w * (1.0 - exp(-(x - u_tone_knee) / w));
    return mix(x, rolled, greaterThan(x, vec3(u_tone_knee)));
}

// IEC 61966-2-1 sRGB OETF (colour.cctf_encoding(..., 'sRGB')).
vec3 srgb_oetf(vec3 L) {
    L = clamp(L, 0.0, 1.0);
    vec3 low = 12.92 * L;
    vec3 high = 1.055 * pow(L, vec3(1.0 / 2.4)) - 0.055;
    return mix(low, high, greaterThan(L, vec3(0.0031308)));
}

vec3 display_encode(vec3 rgb_linear, float exposure_ev) {
    vec3 x = gamut_map(rgb_linear * exp2(exposure_ev));
    return clamp(srgb_oetf(tone_curve(x)), 0.0, 1.0);
}

#endif
