// The contract's texture sample (shading.sample_texture): bilinear between the four nearest texel
// centres, repeat-wrapped, at (u, v) of texture tid in the atlas; texel (i, j) (row 0 = the image's top
// row) is centred at ((i + .5) / W, 1 - (j + .5) / H).  Done by hand with texelFetch so GL's own
// filtering and wrapping play no part.  u_tex_data: RGB32F atlas, texel k at (k % width, k / width);
// u_tex_info: row tid = (offset, width, height).  (u, v) arrive near 0 (the backend takes each face's
// whole part off: backend._repeat_reduced), so u * W holds the texel position to float32 precision.
uniform sampler2D u_tex_data;
uniform isampler2D u_tex_info;

vec3 atlas_texel(int k) {
    int aw = textureSize(u_tex_data, 0).x;
    return texelFetch(u_tex_data, ivec2(k % aw, k / aw), 0).rgb;
}

// i mod n in [0, n) for any i and n > 0, with % only on non-negative operands: GLSL leaves % undefined
// when an operand is negative (llvmpipe computes it as unsigned: -1 % 3 gave 0, -3 % 3 gave 1).
int wrap(int i, int n) {
    return i >= 0 ? i % n : (n - 1) - ((-1 - i) % n);
}

vec3 sample_texture(int tid, float u, float v) {
    ivec4 info = texelFetch(u_tex_info, ivec2(0, tid), 0);
    int off = info.x;
    int w = info.y;
    int h = info.z;
    float x = u * float(w) - 0.5;
    float y = (1.0 - v) * float(h) - 0.5;
    float fx = floor(x);
    float fy = floor(y);
    float ax = x - fx;
    float ay = y - fy;
    int i0 = wrap(int(fx), w);
    int j0 = wrap(int(fy), h);
    int i1 = (i0 + 1) % w;
    int j1 = (j0 + 1) % h;
    vec3 c = vec3(0.0);
    c += ((1.0 - ax) * (1.0 - ay)) * atlas_texel(off + j0 * w + i0);
    c += (ax * (1.0 - ay)) * atlas_texel(off + j0 * w + i1);
    c += ((1.0 - ax) * ay) * atlas_texel(off + j1 * w + i0);
    c += (ax * ay) * atlas_texel(off + j1 * w + i1);
    return c;
}
