// shading._texel_factor: the diffuse map's filtered texel, or 1 without a map.
#include <material>
#include <sample_texture>
vec3 texel_factor(Material mat, vec2 uv) {
#if !DIFFUSE_MAPS
    return vec3(1.0);        // no material has a diffuse map (the ShadingKey): no sampling code at all
#endif
    if (mat.diffuse_map < 0) {
        return vec3(1.0);
    }
    return sample_texture(mat.diffuse_map, uv.x, uv.y);
}
