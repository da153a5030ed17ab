// lighting.light_terms: one light's (ambient, diffuse, specular) factors at p, before the material colours:
// ambient_i = k_a * L_a * fa, diffuse_i = k_d * fd, specular_i = k_s * fs.
// BLINN and ATT_AMBIENT are compile-time switches (the ShadingKey); the mistakes (mistakes.glsl) are
// kernels.shade_points': unclamped-diffuse (n.l for max(n.l, 0)), and specular_factor's.
#include <incident>
#include <lambert>
#include <specular_factor>
struct Terms {
    float fa;
    vec3 fd;
    vec3 fs;
};

Terms light_terms(Light light, vec3 p, vec3 n, vec3 v, float alpha, float dist_scale) {
    Incident inc = incident(light, p, dist_scale);
    vec3 l = inc.l;
    float a = inc.a;
    float s = inc.s;
    Terms t;
#if ATT_AMBIENT
    t.fa = a * s;
#else
    t.fa = 1.0;
#endif
    float dot_nl = n.x * l.x + n.y * l.y + n.z * l.z;
    float spec = specular_factor(n, l, v, dot_nl, alpha);
    float kd = a * s * (mistake(UNCLAMPED_DIFFUSE) ? dot_nl : lambert(dot_nl));
    float ks = a * s * spec;
    t.fd = kd * light.dif;
    t.fs = ks * light.spe;
    return t;
}
