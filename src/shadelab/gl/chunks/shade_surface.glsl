// shading.shade_surface: light one surface point (the lighting frame; eye space when TANGENT_SPACE).
// n need not be unit; back = lit from the back (two-sided): the (perturbed) normal is negated.
// Mistakes (kernels.shade_points): no-renormalize (n as given where there is no normal map and no
// tangent space), viewer-at-origin (a local viewer at the frame's origin).
// u_views (RGBA32F, one texel per object; u_view_rows with UNIFORM_TABLES): (view xyz, dist_scale);
// view = the eye (local) or unit v.
#include <shade_point>
#include <tangent_frame>
#include <sample_texture>
#include <mistakes>
#if UNIFORM_TABLES
uniform vec4 u_view_rows[VIEW_ROWS];
vec4 view_row(int obj) {
#if ONE_OBJECT
    return u_view_rows[0];
#else
    return u_view_rows[obj];
#endif
}
#else
uniform sampler2D u_views;
vec4 view_row(int obj) {
    return texelFetch(u_views, ivec2(0, obj), 0);
}
#endif

Shade shade_surface(vec3 p, vec3 n, vec3 t, float tw, vec2 uv, int obj, Material mat, bool back) {
    vec4 vw = view_row(obj);
    float dist_scale = vw.w;
#if LOCAL_VIEWER
    if (mistake(VIEWER_AT_ORIGIN)) {
        vw.xyz = vec3(0.0);
    }
#endif
    Light lights[LIGHT_ARRAY];
    for (int i = 0; i < N_LIGHTS; ++i) {
        lights[i] = fetch_light(obj, i);
    }
    int nmap = mat.normal_map;
#if !TANGENT_SPACE && !NORMAL_MAPS
    // no material has a normal map (the ShadingKey), so nmap < 0 everywhere: only that path is compiled
    // (llvmpipe would otherwise run the tangent-frame path under a mask as well)
    if (!mistake(NO_RENORMALIZE)) {
        n = normalize3(n);
    }
    if (back) {
        n = -n;
    }
    return shade_point(p, n, vw.xyz, lights, mat, dist_scale);
#endif
#if !TANGENT_SPACE
    if (nmap < 0) {
        if (!mistake(NO_RENORMALIZE)) {
            n = normalize3(n);
        }
        if (back) {
            n = -n;
        }
        return shade_point(p, n, vw.xyz, lights, mat, dist_scale);
    }
#endif
    Frame fr = tangent_frame(n, t, tw);
    // the shading normal in tangent space
    vec3 nt = vec3(0.0, 0.0, 1.0);
#if NORMAL_MAPS
    if (nmap >= 0 && fr.ok) {
        vec3 c = sample_texture(nmap, uv.x, uv.y);
        vec3 q = normalize3(2.0 * c - 1.0);
        if (q.x != 0.0 || q.y != 0.0 || q.z != 0.0) {
            nt = q;
        }
    }
#endif
    if (back) {
        nt = -nt;
    }
#if !TANGENT_SPACE
    vec3 sn = normalize3(nt.x * fr.t + nt.y * fr.b + nt.z * fr.n);
    return shade_point(p, sn, vw.xyz, lights, mat, dist_scale);
#else
    // tangent space: the point is the origin; rows of the rotation are T, B, N
    for (int i = 0; i < N_LIGHTS; ++i) {
        vec3 d = lights[i].pos - p;
        lights[i].pos = vec3(dot(fr.t, d), dot(fr.b, d), dot(fr.n, d));
        d = lights[i].dir;
        lights[i].dir = vec3(dot(fr.t, d), dot(fr.b, d), dot(fr.n, d));
    }
#if LOCAL_VIEWER
    vec3 d = vw.xyz - p;       // the eye relative to the point
#else
    vec3 d = vw.xyz;
#endif
    vec3 view_t = vec3(dot(fr.t, d), dot(fr.b, d), dot(fr.n, d));
    return shade_point(vec3(0.0), nt, view_t, lights, mat, dist_scale);
#endif
}
