// lighting.normalize3: v / |v|; the zero vector stays zero (GLSL's normalize would give NaN).
vec3 normalize3(vec3 v) {
    float n = sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
    if (n > 0.0) {
        return v / n;
    }
    return vec3(0.0);
}
