// The fragment shader: writes the unclamped linear colour and alpha = 1 (coverage) to a float32 target.
// flat: the face's colour, lit in the vertex shader; gouraud: e + t * ad + s from the parts lit per
// vertex in the vertex shader and interpolated (the texel t sampled here, per pixel);
// phong: shading.shade_phong's body, the lighting evaluated here per pixel.
// (Chunks are included unconditionally: an include emits a chunk once, so it must not sit in an #if.)
#include <shade_surface>
#include <texel_factor>
layout(location = 0) out vec4 frag;
#if SHADING == SHADING_FLAT
flat in vec3 v_color;
#elif SHADING == SHADING_GOURAUD
in vec3 v_e;
in vec3 v_ad;
in vec3 v_s;
#if DIFFUSE_MAPS
in vec2 v_uv;
flat in int v_mat;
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
    frag = vec4(v_color, 1.0);
#elif SHADING == SHADING_GOURAUD
    vec3 t = vec3(1.0);
#if DIFFUSE_MAPS
    t = texel_factor(fetch_material(v_mat), v_uv);
#endif
    frag = vec4(v_e + t * v_ad + v_s, 1.0);
#else
    Material mat = fetch_material(v_mat);
    bool back = false;
#if TWO_SIDED
    back = v_back != 0;
#endif
    Shade sh = shade_surface(v_p, v_n, v_t, v_tw, v_uv, v_obj, mat, back);
    vec3 t = texel_factor(mat, v_uv);
    frag = vec4(sh.e + t * sh.ad + sh.s, 1.0);
#endif
}
