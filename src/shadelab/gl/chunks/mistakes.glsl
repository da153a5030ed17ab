// The classic mistakes the shading makes (../shared/spec/teaching.md; kernels.py params[MISTAKES]):
// u_mistakes holds the same bits as the CPU kernels' mask.  The ShadingKey's MISTAKES says whether any
// is set; without it mistake() is the constant false, so a plain render compiles none of their code.
#define NO_RENORMALIZE 1
#define NO_SPECULAR_GUARD 2
#define UNCLAMPED_DIFFUSE 4
#define REFLECT_SIGN 8
#define UNNORMALIZED_HALF 16
#define CLAMP_AFTER_POW 32
#define NO_ATTENUATION 64
#define VIEWER_AT_ORIGIN 128
#define VERTEX_CLAMP 256           // gl-vertex-clamp (GLSL reserves names starting GL_)
#if MISTAKES
uniform int u_mistakes;
#endif

bool mistake(int bit) {
#if MISTAKES
    return (u_mistakes & bit) != 0;
#else
    return false;
#endif
}
