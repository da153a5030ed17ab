// lighting.blinn_phong_spec: 0 where n.l <= 0, else max(n.h, 0) ** alpha.
#include <power>
float blinn_phong_spec(float dot_nl, float dot_nh, float alpha) {
    if (dot_nl <= 0.0) {
        return 0.0;
    }
    return spec_power(max(dot_nh, 0.0), alpha);
}
