// lighting.light_terms: one light's (ambient, diffuse, specular) factors at p, before the material colours:
// ambient_i = k_a * L_a * fa, diffuse_i = k_d * fd, specular_i = k_s * fs.
// BLINN and ATT_AMBIENT are compile-time switches (the ShadingKey).
#include <incident>
#include <lambert>
#include <phong_spec>
#include <blinn_phong_spec>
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
#if BLINN
    vec3 h = normalize3(l + v);
    float spec = blinn_phong_spec(dot_nl, n.x * h.x + n.y * h.y + n.z * h.z, alpha);
#else
    vec3 r = 2.0 * dot_nl * n - l;
    float spec = phong_spec(dot_nl, r.x * v.x + r.y * v.y + r.z * v.z, alpha);
#endif
    float kd = a * s * lambert(dot_nl);
    float ks = a * s * spec;
    t.fd = kd * light.dif;
    t.fs = ks * light.spe;
    return t;
}
