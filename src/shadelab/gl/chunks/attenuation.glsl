// lighting.attenuation: 1 / (a + b d + c d^2).
float attenuation(float a, float b, float c, float d) {
    return 1.0 / (a + b * d + c * d * d);
}
