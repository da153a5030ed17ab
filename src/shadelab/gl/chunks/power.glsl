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
