// The vertex shader.  Positions arrive already in clip space (prepare.py's vertex stage, shared with the
// CPU path).  Triangles are drawn non-indexed (3 vertices per face), so per-face data rides along as
// attributes repeated on a face's 3 vertices.  The surface point's geometry arrives in the lighting
// frame, computed on the CPU without any lighting:
//   phong:   each vertex's own position, unit normal, tangent (w of the face's first vertex), uv;
//            passed on for GL to interpolate perspective-correctly (the lighting runs per pixel).
//   gouraud: each vertex's own position, unit normal, tangent and w, uv; lit here, per vertex
//            (shading.light_vertices' body), and the three parts interpolated perspective-correctly.
//   flat:    the same point on all 3 vertices of a face (shading.light_faces' inputs): the centroid,
//            the geometric normal (p1 - p0) x (p2 - p0), the summed tangent and the centroid's uv
//            (`face`), or the last vertex's position, normal, tangent and uv (`provoking`); w of the
//            face's first vertex.  Lit here with the texel applied; the colour is passed `flat`.
// TERMS_OUT (the per-term images' program): the terms apart too, for fragment_main's targets 1-5.
// The mistake gl-vertex-clamp (Gouraud): each vertex's colour clamped to [0, 1] and interpolated
// whole (as kernels.light_points: the texel then multiplies nothing).
// in_back = 1 where two_sided and the face is a back face (prep.face_front, as the CPU decides).
// (Chunks are included unconditionally: an include emits a chunk once, so it must not sit in an #if.)
#include <shade_surface>
#include <texel_factor>
#include <mistakes>
#include <term_slots>
in vec4 in_clip;
in vec3 in_p;
in vec3 in_n;
in vec4 in_t;
in vec2 in_uv;
in int in_obj;
in int in_mat;
in int in_back;
#if SHADING == SHADING_FLAT
flat out vec3 v_color;
#if SLOT_COUNT
flat out vec3 v_slot[SLOT_COUNT];    // term_slots.glsl: the slots SLOT_FIRST.. of this face
#endif
#if TERMS_OUT
flat out vec3 v_term[5];         // e, t g, t a, t d, s (fragment_main: the per-term targets)
#endif
#elif SHADING == SHADING_GOURAUD
out vec3 v_e;
out vec3 v_ad;
out vec3 v_s;
#if TERMS_OUT
out vec3 v_te;                   // the terms e, g, a, d, s apart (untextured, unclamped)
out vec3 v_tg;
out vec3 v_ta;
out vec3 v_td;
out vec3 v_ts;
#endif
#if DIFFUSE_MAPS
out vec2 v_uv;
flat out int v_mat;
#endif
#else
out vec3 v_p;
out vec3 v_n;
out vec3 v_t;
flat out float v_tw;
out vec2 v_uv;
flat out int v_obj;
flat out int v_mat;
flat out int v_back;
#endif

void main() {
    gl_Position = in_clip;
#if SHADING == SHADING_PHONG
    v_p = in_p;
    v_n = in_n;
    v_t = in_t.xyz;
    v_tw = in_t.w;
    v_uv = in_uv;
    v_obj = in_obj;
    v_mat = in_mat;
    v_back = in_back;
#else
    Material mat = fetch_material(in_mat);
    bool back = false;
#if TWO_SIDED
    back = in_back != 0;
#endif
    Shade sh = shade_surface(in_p, in_n, in_t.xyz, in_t.w, in_uv, in_obj, mat, back);
#if SHADING == SHADING_FLAT
    vec3 t = texel_factor(mat, in_uv);
    v_color = sh.e + t * sh.ad + sh.s;
#if SLOT_COUNT
    for (int j = 0; j < SLOT_COUNT; ++j) {
        v_slot[j] = slot_value(SLOT_FIRST + j, v_color, sh, t);
    }
#endif
#if TERMS_OUT
    v_term[0] = sh.e;
    v_term[1] = t * sh.g;
    v_term[2] = t * sh.a;
    v_term[3] = t * sh.d;
    v_term[4] = sh.s;
#endif
#else
    v_e = sh.e;
    v_ad = sh.ad;
    v_s = sh.s;
    if (mistake(VERTEX_CLAMP)) {      // OpenGL's per-vertex clamp (kernels.light_points)
        v_e = clamp(sh.e + sh.s + sh.ad, 0.0, 1.0);
        v_ad = vec3(0.0);
        v_s = vec3(0.0);
    }
#if TERMS_OUT
    v_te = sh.e;
    v_tg = sh.g;
    v_ta = sh.a;
    v_td = sh.d;
    v_ts = sh.s;
#endif
#if DIFFUSE_MAPS
    v_uv = in_uv;
    v_mat = in_mat;
#endif
#endif
#endif
}
