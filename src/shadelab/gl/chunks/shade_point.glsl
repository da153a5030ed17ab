// kernels.shade_points' body: the whole local illumination model at one point, split for texturing:
// colour = e + ad + s, and a diffuse map's texel t gives e + t * ad + s.  The terms are weighted as the
// kernel's params[TERMS:] weight them (u_terms: emission, global ambient, ambient, diffuse, specular;
// a light<i> image keeps the last three), and u_only_light >= 0 sums that light alone: in the WEIGHTED
// variant only; the image's program (and the per-term one) has the weights 1 compiled in.
// SLOT_COUNT > 0 (the per-term images' slots variant, fragment_main.glsl): each light's own part too,
// la[i] = k_a ambient_i + k_d diffuse_i (a diffuse map's texel multiplies it) and ls[i] = k_s specular_i,
// the sums themselves made exactly as in the image's program.
#include <light_terms>
#include <view_vector>
#include <material>
struct Shade {
    vec3 e;
    vec3 ad;         // g + a + d, the part a diffuse map's texel multiplies
    vec3 s;
    vec3 g;          // the terms apart (per-term images, TERMS_OUT): k_a global ambient,
    vec3 a;          // sum of ambient_i, sum of diffuse_i
    vec3 d;
#if SLOT_COUNT
    vec3 la[LIGHT_ARRAY];
    vec3 ls[LIGHT_ARRAY];
#endif
};

uniform vec3 u_global_ambient;
#if WEIGHTED
uniform float u_terms[5];
uniform int u_only_light;
#define TERM_WEIGHT(k) u_terms[k]
#else
#define TERM_WEIGHT(k) 1.0
#endif

Shade shade_point(vec3 p, vec3 n, vec3 view, Light lights[LIGHT_ARRAY], Material mat, float dist_scale) {
    vec3 v = view_vector(p, view);
    float alpha = mat.shininess;
    vec3 amb = vec3(0.0);
    vec3 dif = vec3(0.0);
    vec3 spe = vec3(0.0);
    Shade sh;
    for (int i = 0; i < N_LIGHTS; ++i) {
#if WEIGHTED
        if (u_only_light >= 0 && i != u_only_light) {
            continue;
        }
#endif
        Terms t = light_terms(lights[i], p, n, v, alpha, dist_scale);
        amb += lights[i].amb * t.fa;
        dif += t.fd;
        spe += t.fs;
#if SLOT_COUNT
        sh.la[i] = mat.ka * (lights[i].amb * t.fa) + mat.kd * t.fd;
        sh.ls[i] = mat.ks * t.fs;
#endif
    }
    sh.e = TERM_WEIGHT(0) * mat.ke;
    sh.g = (TERM_WEIGHT(1) * mat.ka) * u_global_ambient;
    sh.a = (TERM_WEIGHT(2) * mat.ka) * amb;
    sh.d = (TERM_WEIGHT(3) * mat.kd) * dif;
    sh.ad = sh.g + sh.a + sh.d;
    sh.s = (TERM_WEIGHT(4) * mat.ks) * spe;
    return sh;
}
