// lighting.view_vector: towards the eye at position `view` (LOCAL_VIEWER) or the constant unit `view`.
#include <normalize3>
vec3 view_vector(vec3 p, vec3 view) {
#if LOCAL_VIEWER
    return normalize3(view - p);
#else
    return view;
#endif
}
