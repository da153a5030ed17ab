// lighting.power: x ** alpha for x >= 0, with 0 ** 0 = 1; by squaring when alpha is a small whole number.
#define MAX_INT_EXPONENT 4096.0
float power(float x, float alpha) {
    if (alpha == 0.0) {
        return 1.0;
    }
    if (x <= 0.0) {
        return 0.0;
    }
    if (alpha <= MAX_INT_EXPONENT && alpha == floor(alpha)) {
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
    return pow(x, alpha);
}

// power for an alpha known to be a whole number in [0, MAX_INT_EXPONENT] (the ShadingKey's
// int_shininess: every material's exponent is): the same squaring loop, without compiling the pow()
// fallback (llvmpipe would evaluate it under a mask for every fragment).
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

#if INT_SHININESS
#define spec_power power_int
#else
#define spec_power power
#endif
