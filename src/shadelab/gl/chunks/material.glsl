// One material (lighting.py's row), fetched from the RGBA32F texture u_materials: row `row` holds
// 4 texels, repacked on the CPU (backend._texel_layout) so one fetch brings a colour and a scalar:
//   0: KA rgb, SHININESS   1: KD rgb, DIFFUSE_MAP   2: KS rgb, NORMAL_MAP   3: KE rgb, 0
// (the same float32 values as the packed row; 4 fetches per material instead of 15).
// UNIFORM_TABLES (the tables fit the uniform budget): the texels live in a uniform array instead.
struct Material {
    vec3 ka;
    vec3 kd;
    vec3 ks;
    float shininess;
    vec3 ke;
    int diffuse_map;
    int normal_map;
};

#if UNIFORM_TABLES
uniform vec4 u_material_rows[MAT_ROWS];       // the same texels in a uniform array (small tables)
vec4 material_texel(int row, int k) {
    return u_material_rows[row * 4 + k];
}
#else
uniform sampler2D u_materials;
vec4 material_texel(int row, int k) {
    return texelFetch(u_materials, ivec2(k, row), 0);
}
#endif

Material fetch_material(int row) {
#if ONE_MATERIAL
    row = 0;                         // one material: a constant index
#endif
    vec4 t0 = material_texel(row, 0);
    vec4 t1 = material_texel(row, 1);
    vec4 t2 = material_texel(row, 2);
    vec4 t3 = material_texel(row, 3);
    Material m;
    m.ka = t0.xyz;
    m.shininess = t0.w;
    m.kd = t1.xyz;
    m.diffuse_map = int(t1.w);
    m.ks = t2.xyz;
    m.normal_map = int(t2.w);
    m.ke = t3.xyz;
    return m;
}
