// lighting.incident: light arriving at p: l (unit, towards the light), A (attenuation), spot factor.
// d is measured in world units: dist_scale converts the frame's lengths to world lengths.
// The mistake no-attenuation: A = 1 for every light.
#include <light>
#include <normalize3>
#include <attenuation>
#include <spot_factor>
#include <mistakes>
struct Incident {
    vec3 l;
    float a;
    float s;
};

Incident incident(Light light, vec3 p, float dist_scale) {
    Incident inc;
    if (light.type == DIRECTIONAL) {
        inc.l = -light.dir;
        inc.a = 1.0;
        inc.s = 1.0;
        return inc;
    }
    vec3 dv = light.pos - p;
    float d = sqrt(dv.x * dv.x + dv.y * dv.y + dv.z * dv.z);
    inc.l = normalize3(dv);
    inc.a = mistake(NO_ATTENUATION) ? 1.0 : attenuation(light.att.x, light.att.y, light.att.z, d * dist_scale);
    inc.s = 1.0;
    if (light.type == SPOT) {
        float dot_sl = -(inc.l.x * light.dir.x + inc.l.y * light.dir.y + inc.l.z * light.dir.z);
        inc.s = spot_factor(dot_sl, light.cos_cutoff, light.spot_exp);
    }
    return inc;
}
