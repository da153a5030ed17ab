// The per-term images' slots variant (SLOT_COUNT > 0; flat and Phong): every colour term of one draw
// as numbered vec3 slots, 0 color (e + t ad + s, the image's colour unclamped), 1-5 the terms e, t g,
// t a, t d, s (t: the diffuse map's texel, 1 without), 6 + i light i (t la[i] + ls[i], shade_point).
// One draw writes slots SLOT_FIRST .. SLOT_FIRST + SLOT_COUNT - 1 into SLOT_TARGETS RGBA32F targets,
// 4 floats each (fragment_main.glsl's output_slots; backend._slot_frames reads them back).
#include <shade_point>
#if SLOT_COUNT
#if SHADING == SHADING_GOURAUD
#error "the slots variant is for flat and Phong (Gouraud draws its terms with TERMS_OUT)"
#endif
vec3 slot_value(int k, vec3 c, Shade sh, vec3 t) {
    if (k == 0) {
        return c;
    } else if (k == 1) {
        return sh.e;
    } else if (k == 2) {
        return t * sh.g;
    } else if (k == 3) {
        return t * sh.a;
    } else if (k == 4) {
        return t * sh.d;
    } else if (k == 5) {
        return sh.s;
    }
    int i = clamp(k - 6, 0, LIGHT_ARRAY - 1);
    return t * sh.la[i] + sh.ls[i];
}
#endif
