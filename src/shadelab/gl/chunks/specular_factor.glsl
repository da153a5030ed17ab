// kernels.specular_factor: S = max(r.v, 0) ** alpha (Phong, r = 2 (n.l) n - l) or max(n.h, 0) ** alpha
// (Blinn-Phong, h = normalize(l + v)); 0 where n.l <= 0.  With MISTAKES, the kernel's variants:
// no-specular-guard (S kept where n.l <= 0), unnormalized-half (h = (l + v) / 2), reflect-sign
// (r' = -r), clamp-after-pow (max(signed_power(base, alpha), 0)).
#include <normalize3>
#include <power>
#include <mistakes>
#include <phong_spec>
#include <blinn_phong_spec>

// kernels.signed_power: x ** alpha for any x, the real power where one exists (a whole exponent keeps
// or flips the sign), 0 where none does.
float signed_power(float x, float alpha) {
    if (x >= 0.0) {
        return power(x, alpha);
    }
    if (alpha != floor(alpha)) {
        return 0.0;
    }
    float p = power(-x, alpha);
    return mod(alpha, 2.0) == 1.0 ? -p : p;
}

float specular_factor(vec3 n, vec3 l, vec3 v, float dot_nl, float alpha) {
#if BLINN
    vec3 h = l + v;
    if (mistake(UNNORMALIZED_HALF)) {
        h = 0.5 * h;
    } else {
        h = normalize3(h);
    }
    float base = n.x * h.x + n.y * h.y + n.z * h.z;
#else
    vec3 r = 2.0 * dot_nl * n - l;
    float base = r.x * v.x + r.y * v.y + r.z * v.z;
    if (mistake(REFLECT_SIGN)) {
        base = -base;
    }
#endif
    if (mistake(NO_SPECULAR_GUARD) || mistake(CLAMP_AFTER_POW)) {
        if (dot_nl <= 0.0 && !mistake(NO_SPECULAR_GUARD)) {
            return 0.0;
        }
        return mistake(CLAMP_AFTER_POW) ? max(signed_power(base, alpha), 0.0) : spec_power(max(base, 0.0), alpha);
    }
#if BLINN
    return blinn_phong_spec(dot_nl, base, alpha);
#else
    return phong_spec(dot_nl, base, alpha);
#endif
}
