#define MAX_INT_EXPONENT 4096.0
// x ** alpha by repeated squaring for a whole alpha in [0, MAX_INT_EXPONENT], 0 ** 0 = 1.  Called
// directly when the ShadingKey's int_shininess says every exponent is whole, so the pow() fallback
// is not compiled (llvmpipe would evaluate it under a mask for every fragment).
float power_int(float x, float alpha) {
    if (alpha == 0.0) {
        return 1.0;
    }
    if (x <= 0.0) {
        return 0.0;
    }
    int n = int(alpha);
    float result = 1.0;
    float base = x;
    while (n > 0) {
        if ((n & 1) != 0) {
            result *= base;
        }
        base *= base;
        n >>= 1;
    }
    return result;
}

// kernels.power_rows (per point): x ** alpha for x >= 0, with 0 ** 0 = 1; by squaring when alpha is a small whole number.
float power(float x, float alpha) {
    if (alpha <= MAX_INT_EXPONENT && alpha == floor(alpha)) {
        return power_int(x, alpha);
    }
    if (x <= 0.0) {
        return 0.0;
    }
    return pow(x, alpha);
}

#if INT_SHININESS
#define spec_power power_int
#else
#define spec_power power
#endif
