// shading.tangent_frame: orthonormal (T, B, N) from a normal and a tangent: T re-orthogonalized
// against N, B = w (N x T).  ok = false where T vanishes (an arbitrary perpendicular T is used).
#include <normalize3>
struct Frame {
    vec3 t;
    vec3 b;
    vec3 n;
    bool ok;
};

Frame tangent_frame(vec3 n, vec3 t, float w) {
    n = normalize3(n);
    float d = n.x * t.x + n.y * t.y + n.z * t.z;
    t = normalize3(t - d * n);
    bool ok = t.x != 0.0 || t.y != 0.0 || t.z != 0.0;
    if (!ok) {
        if (abs(n.x) < 0.9) {
            t = normalize3(vec3(0.0, n.z, -n.y));     // N x X
        } else {
            t = normalize3(vec3(-n.z, 0.0, n.x));     // N x Y
        }
        if (t.x == 0.0 && t.y == 0.0 && t.z == 0.0) {
            t.x = 1.0;
        }
    }
    float sgn = w >= 0.0 ? 1.0 : -1.0;
    Frame f;
    f.t = t;
    f.b = sgn * vec3(n.y * t.z - n.z * t.y, n.z * t.x - n.x * t.z, n.x * t.y - n.y * t.x);
    f.n = n;
    f.ok = ok;
    return f;
}
