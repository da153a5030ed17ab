// One packed material row (lighting.py), fetched from the R32F texture u_materials.
#include <layouts>
struct Material {
    vec3 ka;
    vec3 kd;
    vec3 ks;
    float shininess;
    vec3 ke;
    int diffuse_map;
    int normal_map;
};

uniform sampler2D u_materials;

float material_field(int row, int field) {
    return texelFetch(u_materials, ivec2(field, row), 0).r;
}

vec3 material_vec3(int row, int field) {
    return vec3(material_field(row, field), material_field(row, field + 1), material_field(row, field + 2));
}

Material fetch_material(int row) {
    Material m;
    m.ka = material_vec3(row, KA);
    m.kd = material_vec3(row, KD);
    m.ks = material_vec3(row, KS);
    m.shininess = material_field(row, SHININESS);
    m.ke = material_vec3(row, KE);
    m.diffuse_map = int(material_field(row, DIFFUSE_MAP));
    m.normal_map = int(material_field(row, NORMAL_MAP));
    return m;
}
