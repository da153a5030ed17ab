// lighting.phong_spec: 0 where n.l <= 0, else max(r.v, 0) ** alpha.
#include <power>
float phong_spec(float dot_nl, float dot_rv, float alpha) {
    if (dot_nl <= 0.0) {
        return 0.0;
    }
    return spec_power(max(dot_rv, 0.0), alpha);
}
