// The fragment shader: writes the linear colour (unclamped, or clamped with u_clamp_output) and alpha = 1
// (coverage) to a float32 target.
// flat: the face's colour, lit in the vertex shader; gouraud: u + t * x from the parts lit per vertex
// in the vertex shader, interpolated here by the barycentrics of gouraud_geometry.glsl (the texel t
// sampled here, per pixel);
// phong: shading.shade_phong's body, the lighting evaluated here per pixel.
// (Chunks are included unconditionally: an include emits a chunk once, so it must not sit in an #if.)
#include <shade_surface>
#include <texel_factor>
#include <term_slots>
#if SLOT_COUNT
// the slots variant (term_slots.glsl), SLOT_TARGETS = ceil(3 SLOT_COUNT / 4) targets: slot k < SLOT_TARGETS
// is target k's xyz (read back as RGB straight into its image); the floats of the later slots follow
// one another in the targets' w, slot SLOT_TARGETS + i's x, y, z in the w of targets 3 i .. 3 i + 2
layout(location = 0) out vec4 slots[SLOT_TARGETS];     // targets 0 .. SLOT_TARGETS - 1
void output_slots(vec3 v[SLOT_COUNT]) {
    float w[SLOT_TARGETS];
    for (int k = 0; k < SLOT_TARGETS; ++k) {
        w[k] = 0.0;
    }
    for (int j = SLOT_TARGETS; j < SLOT_COUNT; ++j) {
        w[3 * (j - SLOT_TARGETS)] = v[j].x;
        w[3 * (j - SLOT_TARGETS) + 1] = v[j].y;
        w[3 * (j - SLOT_TARGETS) + 2] = v[j].z;
    }
    for (int k = 0; k < SLOT_TARGETS; ++k) {
        slots[k] = vec4(v[k], w[k]);
    }
}
#else
layout(location = 0) out vec4 frag;
#endif
#if TERMS_OUT
// the per-term images' program: the terms, each as the colour is made of them (targets 1-5)
layout(location = 1) out vec4 term_e;
layout(location = 2) out vec4 term_g;
layout(location = 3) out vec4 term_a;
layout(location = 4) out vec4 term_d;
layout(location = 5) out vec4 term_s;
void output_terms(vec3 e, vec3 g, vec3 a, vec3 d, vec3 s) {
    term_e = vec4(e, 1.0);
    term_g = vec4(g, 1.0);
    term_a = vec4(a, 1.0);
    term_d = vec4(d, 1.0);
    term_s = vec4(s, 1.0);
}
#endif

// u_clamp_output (one sample per pixel): the colour is clamped to [0, 1] here, as kernels.resolve would
// clamp it, so the read-back target already is the image.  A uniform, not a #define: the unclamped
// `color` AOV comes from the very program that draws the image, so clamping it gives the same bits.
uniform int u_clamp_output;
vec4 output_color(vec3 c) {
    if (u_clamp_output != 0) {
        return vec4(clamp(c, 0.0, 1.0), 1.0);
    }
    return vec4(c, 1.0);
}
#if SHADING == SHADING_FLAT
flat in vec3 v_color;
#if SLOT_COUNT
flat in vec3 v_slot[SLOT_COUNT];  // vertex_main.glsl: the face's slot values
#endif
#if TERMS_OUT
flat in vec3 v_term[5];
#endif
#elif SHADING == SHADING_GOURAUD
in vec3 g_b;                     // gouraud_geometry.glsl: barycentrics and the three lit vertices
flat in vec3 g_u0;
flat in vec3 g_u1;
flat in vec3 g_u2;
flat in vec3 g_x0;
flat in vec3 g_x1;
flat in vec3 g_x2;
#if TERMS_OUT
flat in vec3 g_term[15];
vec3 corner_mix(int k) {
    return g_b.x * g_term[3 * k] + g_b.y * g_term[3 * k + 1] + g_b.z * g_term[3 * k + 2];
}
#endif
#if DIFFUSE_MAPS
in vec2 g_uv;
flat in int g_mat;
#endif
#else
in vec3 v_p;
in vec3 v_n;
in vec3 v_t;
flat in float v_tw;
in vec2 v_uv;
flat in int v_obj;
flat in int v_mat;
flat in int v_back;
#endif

void main() {
#if SHADING == SHADING_FLAT
#if SLOT_COUNT
    output_slots(v_slot);
#else
    frag = output_color(v_color);
#endif
#if TERMS_OUT
    output_terms(v_term[0], v_term[1], v_term[2], v_term[3], v_term[4]);
#endif
#elif SHADING == SHADING_GOURAUD
    vec3 t = vec3(1.0);
#if DIFFUSE_MAPS
    t = texel_factor(fetch_material(g_mat), g_uv);
#endif
    vec3 u = g_b.x * g_u0 + g_b.y * g_u1 + g_b.z * g_u2;
    vec3 x = g_b.x * g_x0 + g_b.y * g_x1 + g_b.z * g_x2;
    frag = output_color(u + t * x);
#if TERMS_OUT
    output_terms(corner_mix(0), t * corner_mix(1), t * corner_mix(2), t * corner_mix(3), corner_mix(4));
#endif
#else
    Material mat = fetch_material(v_mat);
    bool back = false;
#if TWO_SIDED
    back = v_back != 0;
#endif
    Shade sh = shade_surface(v_p, v_n, v_t, v_tw, v_uv, v_obj, mat, back);
    vec3 t = texel_factor(mat, v_uv);
#if SLOT_COUNT
    vec3 c = sh.e + t * sh.ad + sh.s;       // the image's colour, as the #else branch makes it
    vec3 v[SLOT_COUNT];
    for (int j = 0; j < SLOT_COUNT; ++j) {
        v[j] = slot_value(SLOT_FIRST + j, c, sh, t);
    }
    output_slots(v);
#else
    frag = output_color(sh.e + t * sh.ad + sh.s);
#endif
#if TERMS_OUT
    output_terms(sh.e, t * sh.g, t * sh.a, t * sh.d, sh.s);
#endif
#endif
}
