// The geometry AOVs' vertex shader (teaching.md: normal, position, depth, uv, face, object).  The same
// clip-space positions as the image's program (so the same samples are covered, by the same faces);
// the rest per vertex of the expanded (3 per face) triangle list, from backend._geometry_attributes:
// the world-space position, the unit normal, unit tangent and handedness (w of the face's first
// vertex) in the lighting frame, the texture coordinates (in_uv reduced per face for sampling the normal map, in_uv_aov as
// given), -z_eye, and per face its index in its object, its object, material row and back flag.
in vec4 in_clip;
in vec3 in_p;
in vec3 in_n;
in vec4 in_t;
in vec2 in_uv;
in vec2 in_uv_aov;
in float in_depth;
in float in_face;
in int in_obj;
in int in_mat;
in int in_back;
out vec3 v_p;
out vec3 v_n;
out vec3 v_t;
flat out float v_tw;
out vec2 v_uv;
out vec2 v_uv_aov;
out float v_depth;
flat out float v_face;
flat out int v_obj;
flat out int v_mat;
flat out int v_back;

void main() {
    gl_Position = in_clip;
    v_p = in_p;
    v_n = in_n;
    v_t = in_t.xyz;
    v_tw = in_t.w;
    v_uv = in_uv;
    v_uv_aov = in_uv_aov;
    v_depth = in_depth;
    v_face = in_face;
    v_obj = in_obj;
    v_mat = in_mat;
    v_back = in_back;
}
