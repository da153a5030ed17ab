// Gouraud's geometry shader: hands each fragment its triangle's three lit vertices (flat) and its
// perspective-correct barycentrics, so the fragment shader interpolates them as kernels.gouraud_color
// does: u = sum_j b_j u_j (emission + specular), x = sum_j b_j x_j (global ambient + ambient +
// diffuse), colour = u + t x.  One set of barycentrics serves every part, so a sum of per-term images
// (AOVs) is the colour to float32 rounding; GL's own interpolation sets up each varying's plane on its
// own, and per-light images then drifted up to ~1e-4 (relative) from the colour.
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
in vec3 v_e[];
in vec3 v_ad[];
in vec3 v_s[];
#if DIFFUSE_MAPS
in vec2 v_uv[];
flat in int v_mat[];
out vec2 g_uv;
flat out int g_mat;
#endif
#if TERMS_OUT
in vec3 v_te[];
in vec3 v_tg[];
in vec3 v_ta[];
in vec3 v_td[];
in vec3 v_ts[];
flat out vec3 g_term[15];        // term k of corner j at 3 k + j (e, g, a, d, s)
#endif
out vec3 g_b;
flat out vec3 g_u0;
flat out vec3 g_u1;
flat out vec3 g_u2;
flat out vec3 g_x0;
flat out vec3 g_x1;
flat out vec3 g_x2;

void main() {
    // flat outputs are taken from the provoking (last) vertex: only its are written
    gl_Position = gl_in[0].gl_Position;
    g_b = vec3(1.0, 0.0, 0.0);
#if DIFFUSE_MAPS
    g_uv = v_uv[0];
#endif
    EmitVertex();
    gl_Position = gl_in[1].gl_Position;
    g_b = vec3(0.0, 1.0, 0.0);
#if DIFFUSE_MAPS
    g_uv = v_uv[1];
#endif
    EmitVertex();
    gl_Position = gl_in[2].gl_Position;
    g_b = vec3(0.0, 0.0, 1.0);
    g_u0 = v_e[0] + v_s[0];
    g_u1 = v_e[1] + v_s[1];
    g_u2 = v_e[2] + v_s[2];
    g_x0 = v_ad[0];
    g_x1 = v_ad[1];
    g_x2 = v_ad[2];
#if TERMS_OUT
    for (int j = 0; j < 3; ++j) {
        g_term[j] = v_te[j];
        g_term[3 + j] = v_tg[j];
        g_term[6 + j] = v_ta[j];
        g_term[9 + j] = v_td[j];
        g_term[12 + j] = v_ts[j];
    }
#endif
#if DIFFUSE_MAPS
    g_uv = v_uv[2];
    g_mat = v_mat[2];
#endif
    EmitVertex();
    EndPrimitive();
}
