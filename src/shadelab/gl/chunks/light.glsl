// One packed light row (lights.py), fetched from the R32F texture u_lights:
// row obj * N_LIGHTS + i holds light i carried into object obj's lighting frame.
#include <layouts>
struct Light {
    int type;
    vec3 pos;
    vec3 dir;
    vec3 amb;
    vec3 dif;
    vec3 spe;
    vec3 att;
    float cos_cutoff;
    float spot_exp;
};

uniform sampler2D u_lights;

float light_field(int row, int field) {
    return texelFetch(u_lights, ivec2(field, row), 0).r;
}

vec3 light_vec3(int row, int field) {
    return vec3(light_field(row, field), light_field(row, field + 1), light_field(row, field + 2));
}

Light fetch_light(int obj, int i) {
    int row = obj * N_LIGHTS + i;
    Light lt;
    lt.type = int(light_field(row, TYPE));
    lt.pos = light_vec3(row, POS);
    lt.dir = light_vec3(row, DIR);
    lt.amb = light_vec3(row, AMB);
    lt.dif = light_vec3(row, DIF);
    lt.spe = light_vec3(row, SPE);
    lt.att = light_vec3(row, ATT);
    lt.cos_cutoff = light_field(row, COS_CUTOFF);
    lt.spot_exp = light_field(row, SPOT_EXP);
    return lt;
}
