"""Shared pieces of the benchmark scripts (not a test module; only the public shadelab API is used).

- geodesic spheres of a chosen triangle count (class-I subdivision of the icosahedron: 20 n^2 faces)
- the benchmark scene (camera, one point light, Blinn-Phong material, local viewer) as a shadelab.Scene
- the same scene drawn by Mesa llvmpipe through moderngl (EGL, headless) with a minimal GLSL program
- image agreement (8-bit levels, coverage overlap)
"""
from __future__ import annotations

import math
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
BUNNY = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "assets", "bunny", "stanford-bunny.obj"))

# nominal size -> icosahedron frequency n (20 n^2 triangles)
SPHERE_FREQ = {"10k": 22, "100k": 71, "1m": 224, "4m": 447}

# ---------------------------------------------------------------- the scene (shared by both renderers)
CAMERA = dict(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_y=45.0, near=0.1, far=100.0)
LIGHT = dict(position=(2.0, 2.5, 4.0), ambient=(0.3, 0.3, 0.3), diffuse=(1.0, 1.0, 1.0), specular=(1.0, 1.0, 1.0))
MATERIAL = dict(ambient=(0.2, 0.2, 0.2), diffuse=(0.8, 0.55, 0.35), specular=(0.5, 0.5, 0.5), shininess=32.0)
COVERAGE = 0.60   # fraction of the frame's pixels the sphere covers


def sphere_radius(coverage: float = COVERAGE) -> float:
    """Radius of a sphere at the origin whose silhouette covers `coverage` of a square frame."""
    d = float(np.linalg.norm(CAMERA["eye"]))
    t = math.tan(math.radians(CAMERA["fov_y"]) / 2)
    rho = math.sqrt(4 * coverage / math.pi)            # silhouette radius in NDC units
    alpha = math.atan(rho * t)                          # half-angle of the silhouette cone
    return d * math.sin(alpha)


# ---------------------------------------------------------------- meshes
def icosahedron():
    t = (1.0 + 5 ** 0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], np.float64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], np.int64)
    return v, f


def geodesic_sphere(freq: int, radius: float = 1.0):
    """(positions, faces, normals) of a class-I geodesic sphere: 20 * freq^2 CCW-outward triangles.

    Vertices shared by neighbouring icosahedron faces are merged exactly (by integer
    barycentric weights over the 12 icosahedron vertices), so the mesh is closed.
    """
    n = int(freq)
    iv, ifc = icosahedron()
    # barycentric grid (i along B, j along C) of one face
    ii, jj = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = ii + jj <= n
    gi, gj = ii[keep], jj[keep]
    P = len(gi)
    local = -np.ones((n + 1, n + 1), np.int64)
    local[gi, gj] = np.arange(P)
    # local triangles: "up" (i,j),(i+1,j),(i,j+1) and "down" (i+1,j),(i+1,j+1),(i,j+1)
    ui, uj = np.nonzero((ii + jj <= n - 1))
    up = np.stack([local[ui, uj], local[ui + 1, uj], local[ui, uj + 1]], 1)
    di, dj = np.nonzero((ii + jj <= n - 2))
    down = np.stack([local[di + 1, dj], local[di + 1, dj + 1], local[di, dj + 1]], 1)
    ltri = np.concatenate([up, down])
    # integer weights over the 12 icosahedron vertices for every (face, grid point)
    F = len(ifc)
    w = np.zeros((F, P, 12), np.int16)
    fa = np.arange(F)[:, None]
    w[fa, np.arange(P)[None, :], ifc[:, 0:1]] += (n - gi - gj)[None, :].astype(np.int16)
    w[fa, np.arange(P)[None, :], ifc[:, 1:2]] += gi[None, :].astype(np.int16)
    w[fa, np.arange(P)[None, :], ifc[:, 2:3]] += gj[None, :].astype(np.int16)
    w = np.ascontiguousarray(w.reshape(F * P, 12))
    keys = w.view(np.dtype((np.void, w.dtype.itemsize * 12))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    uw = w[first].astype(np.float64)
    pos = uw @ iv
    pos /= np.linalg.norm(pos, axis=1, keepdims=True)
    faces = (inverse.reshape(F, P)[:, ltri]).reshape(-1, 3).astype(np.int64)
    # orient counter-clockwise seen from outside
    p0, p1, p2 = pos[faces[:, 0]], pos[faces[:, 1]], pos[faces[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), p0 + p1 + p2) < 0
    faces[flip] = faces[flip][:, ::-1]
    normals = pos.copy()
    return pos * radius, faces, normals


def sphere_mesh(name: str):
    """(label, positions, faces, normals, model 4x4) of a nominal-size geodesic sphere."""
    pos, faces, nrm = geodesic_sphere(SPHERE_FREQ[name], sphere_radius())
    return pos, faces, nrm, np.eye(4)


def bunny_mesh(path: str = BUNNY):
    """The Stanford bunny loaded by shadelab.io.meshes.load_mesh, with a model matrix that centres it
    and scales its bounding sphere to about the benchmark sphere's size."""
    from shadelab.io.meshes import load_mesh
    m = load_mesh(path)
    lo, hi = m.positions.min(0), m.positions.max(0)
    c = (lo + hi) / 2
    r = float(np.linalg.norm(hi - lo)) / 2
    s = sphere_radius() * 1.15 / r
    model = np.diag([s, s, s, 1.0])
    model[:3, 3] = -c * s
    return m.positions, m.faces, m.normals, model


# ---------------------------------------------------------------- shadelab scene
def shadelab_scene(positions, faces, normals, model, size: int, shading: str, mesh=None):
    import shadelab
    if mesh is None:
        mesh = shadelab.Mesh(positions, faces, normals)
    obj = shadelab.Object(mesh=mesh, matrix=tuple(tuple(float(x) for x in r) for r in model),
                          material=shadelab.Material(**MATERIAL))
    return shadelab.Scene(objects=(obj,), lights=(shadelab.Light(type="point", **LIGHT),),
                          camera=shadelab.Camera(**CAMERA),
                          image=shadelab.ImageSettings(width=size, height=size),
                          render=shadelab.RenderSettings(shading=shading, lighting="blinn-phong", viewer="local"))


# ---------------------------------------------------------------- GL (moderngl + llvmpipe)
def look_at(eye, target, up):
    """The same view matrix as shadelab's (gluLookAt), so both renderers see the same scene."""
    import shadelab
    from shadelab.transforms import view_from_world
    return view_from_world(shadelab.Camera(eye=tuple(eye), target=tuple(target), up=tuple(up)))


def perspective(fov_y, aspect, near, far):
    f = 1.0 / math.tan(math.radians(fov_y) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


GLSL_LIGHT = """
uniform vec3 eye_pos;      // world space (local viewer)
uniform vec3 light_pos;    // world space point light, attenuation [1, 0, 0]
uniform vec3 La, Ld, Ls;
uniform vec3 ka, kd, ks, ke;
uniform float shininess;
vec3 blinn_phong(vec3 p, vec3 n) {
    vec3 l = normalize(light_pos - p);
    vec3 v = normalize(eye_pos - p);
    float ndl = dot(n, l);
    vec3 c = ke + ka * La + kd * Ld * max(ndl, 0.0);
    if (ndl > 0.0) {
        float nh = max(dot(n, normalize(l + v)), 0.0);
        c += ks * Ls * (shininess == 0.0 ? 1.0 : pow(nh, shininess));
    }
    return c;
}
"""

GLSL_VS = """
in vec3 in_pos;
in vec3 in_nrm;
uniform mat4 mvp;
uniform mat4 model;
uniform mat3 nmat;
out vec3 v_pos;
out vec3 v_nrm;
out vec3 v_col;
void main() {
    vec4 wp = model * vec4(in_pos, 1.0);
    v_pos = wp.xyz;
    v_nrm = normalize(nmat * in_nrm);
#ifdef GOURAUD
    v_col = blinn_phong(v_pos, v_nrm);       // per vertex, interpolated (perspective-correct, unclamped)
#else
    v_col = vec3(0.0);
#endif
    gl_Position = mvp * vec4(in_pos, 1.0);
}
"""

# flat: once per triangle, geometric face normal at the centroid (the contract's flat/"face")
GLSL_GS = """
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
in vec3 v_pos[];
flat out vec3 g_col;
void main() {
    vec3 p0 = v_pos[0], p1 = v_pos[1], p2 = v_pos[2];
    vec3 c = blinn_phong((p0 + p1 + p2) / 3.0, normalize(cross(p1 - p0, p2 - p0)));
    for (int i = 0; i < 3; ++i) { gl_Position = gl_in[i].gl_Position; g_col = c; EmitVertex(); }
    EndPrimitive();
}
"""

GLSL_FS = """
#ifdef FLAT
flat in vec3 g_col;
#else
in vec3 v_pos;
in vec3 v_nrm;
in vec3 v_col;
#endif
out vec4 f_color;
void main() {
#if defined(FLAT)
    vec3 c = g_col;
#elif defined(GOURAUD)
    vec3 c = v_col;
#else
    vec3 c = blinn_phong(v_pos, normalize(v_nrm));   // per pixel
#endif
    f_color = vec4(clamp(c, 0.0, 1.0), 1.0);
}
"""


def _src(stage: str, shading: str) -> str:
    return f"#version 330 core\n#define {shading.upper()}\n" + GLSL_LIGHT + stage


class GLBench:
    """One EGL context with llvmpipe; meshes uploaded once, one program per shading mode."""

    def __init__(self, float_target: bool = False):
        import moderngl
        self.moderngl = moderngl
        self.ctx = moderngl.create_standalone_context(backend="egl", require=330)
        self.float_target = float_target
        self.programs = {}
        for sh in ("flat", "gouraud", "phong"):
            kw = dict(vertex_shader=_src(GLSL_VS, sh), fragment_shader=_src(GLSL_FS, sh))
            if sh == "flat":
                kw["geometry_shader"] = _src(GLSL_GS, sh)
            self.programs[sh] = self.ctx.program(**kw)
        self.meshes = {}
        self.vaos = {}
        self.fbos = {}

    def make_current(self):
        """Make this context current again (after shadelab's own GL backend used its context)."""
        self.ctx.__enter__()

    @property
    def renderer(self) -> str:
        i = self.ctx.info
        return f"{i['GL_RENDERER']} / {i['GL_VERSION']}"

    def upload(self, key, positions, faces, normals, model):
        ctx = self.ctx
        vbo_p = ctx.buffer(np.ascontiguousarray(positions, np.float32).tobytes())
        vbo_n = ctx.buffer(np.ascontiguousarray(normals, np.float32).tobytes())
        ibo = ctx.buffer(np.ascontiguousarray(faces, np.uint32).tobytes())
        self.meshes[key] = (vbo_p, vbo_n, ibo, np.asarray(model, np.float64), len(faces))

    def _vao(self, key, shading):
        if (key, shading) not in self.vaos:
            vbo_p, vbo_n, ibo, _, _ = self.meshes[key]
            prog = self.programs[shading]
            content = [(vbo_p, "3f", "in_pos")]
            if "in_nrm" in prog:
                content.append((vbo_n, "3f", "in_nrm"))
            self.vaos[key, shading] = self.ctx.vertex_array(prog, content, index_buffer=ibo, index_element_size=4)
        return self.vaos[key, shading]

    def _fbo(self, size):
        if size not in self.fbos:
            dt = "f4" if self.float_target else "f1"
            fbo = self.ctx.simple_framebuffer((size, size), components=4, dtype=dt)
            out = np.empty((size, size, 4), np.float32 if self.float_target else np.uint8)
            self.fbos[size] = (fbo, out)
        return self.fbos[size]

    def setup(self, key, size, shading):
        """Bind program uniforms for one cell; returns a zero-argument frame function."""
        _, _, _, model, _ = self.meshes[key]
        prog = self.programs[shading]
        view = look_at(CAMERA["eye"], CAMERA["target"], CAMERA["up"])
        proj = perspective(CAMERA["fov_y"], 1.0, CAMERA["near"], CAMERA["far"])
        mvp = proj @ view @ model
        nmat = np.linalg.inv(model[:3, :3]).T

        def put(name, value):
            if name in prog:
                prog[name].write(np.ascontiguousarray(value, np.float32).tobytes())

        put("mvp", mvp.T)            # column-major
        put("model", model.T)
        put("nmat", nmat.T)
        put("eye_pos", CAMERA["eye"])
        put("light_pos", LIGHT["position"])
        put("La", LIGHT["ambient"]); put("Ld", LIGHT["diffuse"]); put("Ls", LIGHT["specular"])
        put("ka", MATERIAL["ambient"]); put("kd", MATERIAL["diffuse"]); put("ks", MATERIAL["specular"])
        put("ke", (0.0, 0.0, 0.0))
        if "shininess" in prog:
            prog["shininess"].value = float(MATERIAL["shininess"])
        vao = self._vao(key, shading)
        fbo, out = self._fbo(size)
        ctx, mgl = self.ctx, self.moderngl
        dt = "f4" if self.float_target else "f1"

        def frame():
            fbo.use()
            ctx.enable(mgl.DEPTH_TEST)
            ctx.depth_func = "<"
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            vao.render(mgl.TRIANGLES)
            ctx.finish()
            fbo.read_into(out, components=4, dtype=dt)
            return out
        return frame

    def image8(self, out):
        """(rgb uint8 top row first, coverage mask) of a frame's read-back array."""
        a = np.flipud(out)
        if self.float_target:
            rgb = np.floor(np.clip(a[..., :3], 0, 1) * 255 + 0.5).astype(np.uint8)
            cov = a[..., 3] > 0.5
        else:
            rgb, cov = a[..., :3].copy(), a[..., 3] > 127
        return rgb, cov


# ---------------------------------------------------------------- helpers
def to8(img):
    return np.floor(np.clip(img, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)


def agreement(sl_img, gl_rgb, gl_cov):
    """Compare shadelab's float image with the GL image: coverage of each, IoU of coverage,
    mean and 99th percentile |difference| (8-bit levels, all channels) where both cover."""
    a = to8(sl_img)
    # background is black and every lit point has at least the ambient term (> 0), so coverage = non-black
    sl_cov = a.max(axis=2) > 0
    inter = sl_cov & gl_cov
    union = sl_cov | gl_cov
    d = np.abs(a.astype(np.int16) - gl_rgb.astype(np.int16))[inter]
    return dict(cov_sl=sl_cov.mean(), cov_gl=gl_cov.mean(), iou=inter.sum() / max(union.sum(), 1),
                mad=float(d.mean()) if d.size else float("nan"),
                p99=float(np.percentile(d, 99)) if d.size else float("nan"))


def timed(fn):
    t = time.perf_counter()
    r = fn()
    return time.perf_counter() - t, r


def stats_ms(ts):
    ms = [t * 1e3 for t in ts]
    return statistics.median(ms), min(ms), max(ms)


def cpu_times():
    """(steal, total) jiffies of all CPUs from /proc/stat (steal: time the hypervisor gave this
    machine's CPUs to others), or None where there is no /proc/stat."""
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def steal_share(before, after) -> float | None:
    """The share of CPU time stolen by the hypervisor between two cpu_times() readings."""
    if before is None or after is None or after[1] <= before[1]:
        return None
    return (after[0] - before[0]) / (after[1] - before[1])


def fmt_ms(v: float) -> str:
    return f"{v:.0f}" if v >= 100 else (f"{v:.1f}" if v >= 10 else f"{v:.2f}")


def source_state() -> str:
    """The commit of the source tree and whether src/ has uncommitted edits (kernels change under benchmarks)."""
    import subprocess
    root = os.path.dirname(HERE)
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=root, capture_output=True,
                               text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "source: unknown"
    if not rev:
        return "source: not a git checkout"
    return f"source: {rev}" + (f" + uncommitted edits in {len(dirty.splitlines())} file(s) under src/" if dirty else "")


def cpu_line() -> str:
    """The CPU LLVM compiles the kernels for, and its widest vectors (AVX-512 or AVX2): the kernels are
    compiled for the host, so frame times and the ratios to llvmpipe are only comparable on one kind."""
    import llvmlite.binding as ll
    try:
        ll.initialize_native_target()
        name = ll.get_host_cpu_name()
        features = ll.get_host_cpu_features()
        wide = "avx512f" if features.get("avx512f") else "avx2" if features.get("avx2") else "no avx2"
    except Exception:  # noqa: BLE001 - just not reported
        return "cpu unknown"
    return f"cpu {name} ({wide})"


def env_line() -> str:
    import numba
    lp = os.environ.get("LP_NUM_THREADS", f"default ({os.cpu_count()})")
    return (f"python {sys.version.split()[0]}, numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads, "
            f"layer {numba.config.THREADING_LAYER}), numpy {np.__version__}, {os.cpu_count()} CPUs, {cpu_line()}, "
            f"LP_NUM_THREADS={lp}; {source_state()}; load average {os.getloadavg()[0]:.1f}")


def probe_shadelab_gl(timeout: float = 120.0):
    """None if shadelab.render(scene, backend="gl") works (tried in a subprocess, so a crash in a
    backend under construction cannot take the benchmark down), else a one-line reason."""
    import subprocess
    code = ("import sys; sys.path.insert(0, %r); import _common as C, shadelab;"
            "p, f, n, m = C.sphere_mesh('10k');"
            "img = shadelab.render(C.shadelab_scene(p, f, n, m, 64, 'phong'), backend='gl');"
            "assert img.shape == (64, 64, 3), img.shape") % HERE
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"timed out after {timeout:.0f} s"
    if r.returncode == 0:
        return None
    lines = [ln for ln in (r.stderr or "").strip().splitlines() if ln.strip()]
    last = lines[-1] if lines else f"exit status {r.returncode}"
    return (last if r.returncode > 0 else f"crashed (signal {-r.returncode}): {last}")[:200]


def shadelab_gl_frame(scene, own: "GLBench"):
    """A zero-argument timed frame for shadelab's GL backend; switches EGL contexts around it.
    Returns (frame, restore): call restore() (untimed) before using `own` again."""
    import shadelab

    def their_ctx():
        try:
            from shadelab.gl.backend import get_context
            return get_context()[0]
        except Exception:  # noqa: BLE001
            return None

    def frame():
        return shadelab.render(scene, backend="gl")

    def enter():
        c = their_ctx()
        if c is not None:
            c.__enter__()

    return enter, frame, own.make_current
