// The geometry AOVs' fragment shader, per sample at its surface point, whatever the shading mode
// (all interpolated perspective-correctly):
//   target 0: the unit shading normal in the lighting frame (the interpolated normal renormalized;
//             where the material has a normal map (Phong), normalize(n_t.x T + n_t.y B + n_t.z N) as
//             shade_surface makes it; negated on back faces of two-sided lighting), and 1 = covered
//             (the target is cleared to 0); backend.render_gl_aovs carries it to world space
//   target 1: the world-space position, and -z_eye
//   target 2: the texture coordinates, the face's index in its object, the object's index
#include <material>
#include <tangent_frame>
#include <sample_texture>
in vec3 v_p;
in vec3 v_n;
in vec3 v_t;
flat in float v_tw;
in vec2 v_uv;
in vec2 v_uv_aov;
in float v_depth;
flat in float v_face;
flat in int v_obj;
flat in int v_mat;
flat in int v_back;
layout(location = 0) out vec4 out_normal;
layout(location = 1) out vec4 out_position;
layout(location = 2) out vec4 out_uv_ids;

void main() {
    vec3 n = normalize3(v_n);
#if NORMAL_MAPS
    Material mat = fetch_material(v_mat);
    if (mat.normal_map >= 0) {
        Frame fr = tangent_frame(v_n, v_t, v_tw);
        vec3 nt = vec3(0.0, 0.0, 1.0);
        if (fr.ok) {
            vec3 c = sample_texture(mat.normal_map, v_uv.x, v_uv.y);
            vec3 q = normalize3(2.0 * c - 1.0);
            if (q.x != 0.0 || q.y != 0.0 || q.z != 0.0) {
                nt = q;
            }
        }
        n = normalize3(nt.x * fr.t + nt.y * fr.b + nt.z * fr.n);
    }
#endif
#if TWO_SIDED
    if (v_back != 0) {
        n = -n;
    }
#endif
    out_normal = vec4(n, 1.0);
    out_position = vec4(v_p, v_depth);
    out_uv_ids = vec4(v_uv_aov, v_face, float(v_obj));
}
