// The classic mistakes the shading makes (../shared/spec/teaching.md; kernels.py params[MISTAKES]):
// u_mistakes holds the same bits as the CPU kernels' mask; their names (NO_RENORMALIZE ...
// VERTEX_CLAMP) are defined from kernels.py's by program.mistake_bits.  The ShadingKey's MISTAKES says
// whether any is set; without it mistake() is the constant false, so a plain render compiles none of
// their code.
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
