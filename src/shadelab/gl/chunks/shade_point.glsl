// lighting.shade_point: the whole local illumination model at one point, split for texturing:
// colour = e + ad + s, and a diffuse map's texel t gives e + t * ad + s.
#include <light_terms>
#include <view_vector>
#include <material>
struct Shade {
    vec3 e;
    vec3 ad;
    vec3 s;
};

uniform vec3 u_global_ambient;

Shade shade_point(vec3 p, vec3 n, vec3 view, Light lights[LIGHT_ARRAY], Material mat, float dist_scale) {
    vec3 v = view_vector(p, view);
    float alpha = mat.shininess;
    vec3 amb = u_global_ambient;
    vec3 dif = vec3(0.0);
    vec3 spe = vec3(0.0);
    for (int i = 0; i < N_LIGHTS; ++i) {
        Terms t = light_terms(lights[i], p, n, v, alpha, dist_scale);
        amb += lights[i].amb * t.fa;
        dif += t.fd;
        spe += t.fs;
    }
    Shade sh;
    sh.e = mat.ke;
    sh.ad = mat.ka * amb + mat.kd * dif;
    sh.s = mat.ks * spe;
    return sh;
}
