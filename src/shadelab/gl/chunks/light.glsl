// One light (lights.py's row), fetched from the RGBA32F texture u_lights: row obj * N_LIGHTS + i
// holds light i carried into object obj's lighting frame, as 6 texels repacked on the CPU
// (backend._texel_layout) so one fetch brings a vector and a scalar:
//   0: POS xyz, TYPE   1: DIR xyz, COS_CUTOFF   2: AMB rgb, SPOT_EXP   3: DIF rgb, 0   4: SPE rgb, 0
//   5: ATT abc, 0      (the same float32 values as the packed row; 6 fetches per light instead of 21).
// UNIFORM_TABLES (the tables fit the uniform budget): the texels live in a uniform array instead.
#define DIRECTIONAL 0
#define POINT 1
#define SPOT 2
const int LIGHT_TYPE_OF[LIGHT_ARRAY] = LIGHT_TYPES;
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

#if UNIFORM_TABLES
uniform vec4 u_light_rows[LIGHT_ROWS];        // the same texels in a uniform array (small tables)
vec4 light_texel(int row, int k) {
    return u_light_rows[row * 6 + k];
}
#else
uniform sampler2D u_lights;
vec4 light_texel(int row, int k) {
    return texelFetch(u_lights, ivec2(k, row), 0);
}
#endif

Light fetch_light(int obj, int i) {
#if ONE_OBJECT
    int row = i;                     // one object: a constant index
#else
    int row = obj * N_LIGHTS + i;
#endif
    vec4 t0 = light_texel(row, 0);
    vec4 t1 = light_texel(row, 1);
    vec4 t2 = light_texel(row, 2);
    Light lt;
    lt.type = LIGHT_TYPE_OF[i];        // = int(t0.w), compiled in (ShadingKey.light_types): no branch on it
    lt.pos = t0.xyz;
    lt.dir = t1.xyz;
    lt.cos_cutoff = t1.w;
    lt.amb = t2.xyz;
    lt.spot_exp = t2.w;
    lt.dif = light_texel(row, 3).xyz;
    lt.spe = light_texel(row, 4).xyz;
    lt.att = light_texel(row, 5).xyz;
    return lt;
}
