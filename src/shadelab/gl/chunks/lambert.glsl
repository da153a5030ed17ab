// lighting.lambert
float lambert(float dot_nl) {
    return max(dot_nl, 0.0);
}
