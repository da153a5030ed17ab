// lighting.spot_factor: dot_sl = -l . spot direction.  0 outside the cone, else max(dot_sl, 0) ** exponent.
#include <power>
float spot_factor(float dot_sl, float cos_cutoff, float exponent) {
    if (dot_sl < cos_cutoff) {
        return 0.0;
    }
    return power(max(dot_sl, 0.0), exponent);
}
