// The vertex shader.  Positions arrive already in clip space (prepare.py's vertex stage, shared with the
// CPU path); everything else is passed through for GL to interpolate perspective-correctly.
// Triangles are drawn non-indexed, so per-face data rides along as flat attributes.
in vec4 in_clip;
#if SHADING == SHADING_FLAT
in vec3 in_color;              // shading.light_faces, computed on the CPU
flat out vec3 v_color;
#elif SHADING == SHADING_GOURAUD
in vec3 in_e;                  // shading.light_vertices (front), computed on the CPU
in vec3 in_ad;
in vec3 in_s;
out vec3 v_e;
out vec3 v_ad;
out vec3 v_s;
#if TWO_SIDED
in vec3 in_be;                 // light_vertices with back = True
in vec3 in_bad;
in vec3 in_bs;
out vec3 v_be;
out vec3 v_bad;
out vec3 v_bs;
#endif
#if DIFFUSE_MAPS
in vec2 in_uv;
in int in_mat;
out vec2 v_uv;
flat out int v_mat;
#endif
#else
in vec3 in_p;                  // position and unit normal in the lighting frame
in vec3 in_n;
in vec4 in_t;                  // unit tangent xyz; w = the handedness of the face's first vertex
in vec2 in_uv;
in int in_obj;
in int in_mat;
out vec3 v_p;
out vec3 v_n;
out vec3 v_t;
flat out float v_tw;
out vec2 v_uv;
flat out int v_obj;
flat out int v_mat;
#endif

void main() {
    gl_Position = in_clip;
#if SHADING == SHADING_FLAT
    v_color = in_color;
#elif SHADING == SHADING_GOURAUD
    v_e = in_e;
    v_ad = in_ad;
    v_s = in_s;
#if TWO_SIDED
    v_be = in_be;
    v_bad = in_bad;
    v_bs = in_bs;
#endif
#if DIFFUSE_MAPS
    v_uv = in_uv;
    v_mat = in_mat;
#endif
#else
    v_p = in_p;
    v_n = in_n;
    v_t = in_t.xyz;
    v_tw = in_t.w;
    v_uv = in_uv;
    v_obj = in_obj;
    v_mat = in_mat;
#endif
}
