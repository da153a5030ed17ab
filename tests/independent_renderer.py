"""An independent float64 NumPy renderer of the contract's equations, with each classic mistake
injectable on purpose: the "someone else's renderer" that tests/test_check.py grades.

It shares no code with shadelab's renderer: it reads a Scene's plain data (camera, lights,
materials, render and image settings, object transform fields) and object-space meshes given as
arrays, and does everything else itself: its own look-at and model matrices, its own ray casting
(one ray per pixel centre through every triangle whose screen bounding box holds the centre,
Moller-Trumbore in eye space, so the barycentrics are the perspective-correct ones and the depth is
-z_eye; ties keep the earlier triangle), and the lighting of scene-format.md, "Lighting, exactly",
written out once below.  Only the final quantization is shadelab's (conventions.to_png_bytes).

Supported: perspective cameras, one sample per pixel, space "world" or "eye", any shading, lighting,
viewer, flat_normal, blinn_exponent, point/spot/directional lights, global ambient,
attenuate_ambient; no textures, no culling, no two-sided lighting (asked for, they raise).

Meshes: (positions (V, 3), faces (F, 3) counter-clockwise, normals (V, 3) unit), object space; the
tests give the same arrays to shadelab as a shadelab.Mesh (normals used as given).
"""
from __future__ import annotations

import math

import numpy as np

from shadelab.conventions import to_png_bytes


# --- geometry -----------------------------------------------------------------------------------

def uv_sphere(radius: float = 1.0, rings: int = 24, segments: int = 48):
    """A latitude-longitude sphere: (positions, faces, unit normals); poles as rings of coincident
    vertices (their degenerate triangles dropped)."""
    th = np.linspace(-math.pi / 2, math.pi / 2, rings + 1)
    ph = np.linspace(0.0, 2 * math.pi, segments + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")
    n = np.stack([np.cos(T) * np.cos(P), np.sin(T), -np.cos(T) * np.sin(P)], -1).reshape(-1, 3)
    faces = []
    for i in range(rings):
        for j in range(segments):
            a, b = i * (segments + 1) + j, i * (segments + 1) + j + 1
            c, d = b + segments + 1, a + segments + 1
            if i > 0:
                faces.append((a, b, c))
            if i < rings - 1:
                faces.append((a, c, d))
    return n * radius, np.array(faces, np.int64), n


def plane(size: float = 2.0, segments: int = 8):
    """A square in the XZ plane facing +Y: (positions, faces, normals)."""
    s = np.linspace(-size / 2, size / 2, segments + 1)
    X, Z = np.meshgrid(s, s, indexing="ij")
    p = np.stack([X, np.zeros_like(X), Z], -1).reshape(-1, 3)
    faces = []
    for i in range(segments):
        for j in range(segments):
            a = i * (segments + 1) + j
            b, c, d = a + segments + 1, a + segments + 2, a + 1      # +X, then +Z: CCW seen from +Y
            faces += [(a, d, c), (a, c, b)]
    return p, np.array(faces, np.int64), np.tile([0.0, 1.0, 0.0], (len(p), 1))


def _normalize(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def look_at(eye, target, up) -> np.ndarray:
    """view_from_world (4, 4): the eye at the origin looking down -Z, +Y up."""
    eye, target, up = (np.asarray(x, np.float64) for x in (eye, target, up))
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def model_matrix(obj) -> np.ndarray:
    """world_from_object: obj.matrix, else T Rz Ry Rx S (degrees)."""
    if obj.matrix is not None:
        return np.array(obj.matrix, np.float64)
    def rot(axis, deg):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        m = np.eye(4)
        m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
        return m
    t = np.eye(4)
    t[:3, 3] = obj.translate
    s = np.diag(list(obj.scale) + [1.0])
    rx, ry, rz = obj.rotate
    return t @ rot(2, rz) @ rot(1, ry) @ rot(0, rx) @ s


# --- lighting (scene-format.md, "Lighting, exactly") ---------------------------------------------

def _real_power(base, alpha):
    """base^alpha where a real power exists (an integer exponent keeps or flips the sign), else 0;
    elementwise, alpha (N,) or scalar."""
    alpha = np.broadcast_to(alpha, base.shape)
    mag = np.abs(base) ** alpha
    whole = alpha == np.floor(alpha)
    odd = whole & (np.mod(alpha, 2.0) == 1.0)
    return np.where(base >= 0, mag, np.where(whole, np.where(odd, -mag, mag), 0.0))


def shade_points(p, n, mat, lights, viewer, rs, mistakes):
    """Colour (N, 3) at points p (N, 3) with unit (or, under no-renormalize, not) normals n (N, 3), all
    in the lighting frame.  mat: dict of (N, 3)/(N,) arrays ka, kd, ks, alpha, ke; lights: dicts in
    the frame; viewer: ("local", e) or ("infinite", v), in the frame."""
    if viewer[0] == "local":
        v = _normalize(-p if "viewer-at-origin" in mistakes else viewer[1] - p)
    else:
        v = np.broadcast_to(viewer[1], p.shape)
    color = mat["ke"] + mat["ka"] * np.asarray(rs.global_ambient)
    alpha = mat["alpha"] * (4.0 if rs.lighting == "blinn-phong" and rs.blinn_exponent == "matched" else 1.0)
    for li in lights:
        if li["type"] == "directional":
            l = np.broadcast_to(-li["dir"] / np.linalg.norm(li["dir"]), p.shape)
            A = np.ones(len(p))
            spot = np.ones(len(p))
        else:
            dv = li["pos"] - p
            d = np.linalg.norm(dv, axis=1)
            l = dv / d[:, None]
            a, b, c = li["att"]
            A = np.ones(len(p)) if "no-attenuation" in mistakes else 1.0 / (a + b * d + c * d * d)
            spot = np.ones(len(p))
            if li["type"] == "spot":
                cos = -(l @ (li["dir"] / np.linalg.norm(li["dir"])))
                angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
                spot = np.where(angle > li["cutoff"], 0.0, np.maximum(cos, 0.0) ** li["exponent"])
        ndl = np.sum(n * l, axis=1)
        lam = ndl if "unclamped-diffuse" in mistakes else np.maximum(ndl, 0.0)
        if rs.lighting == "phong":
            r = 2.0 * ndl[:, None] * n - l
            if "reflect-sign" in mistakes:
                r = -r
            base = np.sum(r * v, axis=1)
        else:
            h = l + v
            h = h / 2.0 if "unnormalized-half" in mistakes else _normalize(h)
            base = np.sum(n * h, axis=1)
        if "clamp-after-pow" in mistakes:
            S = np.maximum(_real_power(base, alpha), 0.0)
        else:
            S = np.maximum(base, 0.0) ** alpha
        if "no-specular-guard" not in mistakes:
            S = np.where(ndl <= 0.0, 0.0, S)
        As = (A * spot)[:, None]
        amb = mat["ka"] * li["La"] * (As if rs.attenuate_ambient else 1.0)
        color = color + amb + As * mat["kd"] * li["Ld"] * lam[:, None] + As * mat["ks"] * li["Ls"] * S[:, None]
    return color


# --- the renderer ---------------------------------------------------------------------------------

def _material(obj):
    from shadelab import Material
    m = obj.material or Material()
    return dict(ka=np.array(m.ambient), kd=np.array(m.diffuse), ks=np.array(m.specular),
                alpha=float(m.shininess), ke=np.array(m.emission))


def render(scene, meshes, mistakes=()) -> np.ndarray:
    """The scene's image, (H, W, 3) float64 linear in [0, 1] (row 0 at the top), with the given
    classic mistakes made; meshes: one (positions, faces, normals) per scene object."""
    mistakes = set(mistakes)
    rs, im, cam = scene.render, scene.image, scene.camera
    if cam.projection != "perspective" or im.samples != 1 or rs.two_sided or rs.cull != "none" \
            or rs.space not in ("world", "eye"):
        raise NotImplementedError("the independent renderer does perspective, 1 sample, world/eye space only")
    W, H = im.width, im.height
    view = look_at(cam.eye, cam.target, cam.up)                 # view_from_world
    frame_from_world = np.eye(4) if rs.space == "world" else view
    eye_world = np.asarray(cam.eye, np.float64)
    forward = np.asarray(cam.target, np.float64) - eye_world
    if rs.viewer == "local":
        viewer = ("local", (frame_from_world @ np.append(eye_world, 1.0))[:3])
    else:
        viewer = ("infinite", _normalize(frame_from_world[:3, :3] @ -forward))
    lights = []
    for li in scene.lights:
        to_frame = np.eye(4) if "light-in-world" in mistakes else frame_from_world
        pos = None if li.position is None else (to_frame @ np.append(li.position, 1.0))[:3]
        d = None if li.direction is None else to_frame[:3, :3] @ np.asarray(li.direction, np.float64)
        lights.append(dict(type=li.type, pos=pos, dir=d, La=np.array(li.ambient), Ld=np.array(li.diffuse),
                           Ls=np.array(li.specular), att=li.attenuation, cutoff=li.spot_cutoff,
                           exponent=li.spot_exponent))
    # every object's vertices: eye space (for the rays) and the lighting frame (for the lighting)
    P_eye, P_f, N_f, faces, face_obj, mats = [], [], [], [], [], []
    base = 0
    for oi, (obj, (pos, fc, nrm)) in enumerate(zip(scene.objects, meshes)):
        M = model_matrix(obj)
        F = M if rs.space == "world" else view @ M               # frame_from_object
        ph = np.c_[pos, np.ones(len(pos))]
        P_eye.append((ph @ (view @ M).T)[:, :3])
        P_f.append((ph @ F.T)[:, :3])
        nmat = F[:3, :3] if "normals-by-model-matrix" in mistakes else np.linalg.inv(F[:3, :3]).T
        N_f.append(_normalize(nrm @ nmat.T))
        faces.append(fc + base)
        face_obj.append(np.full(len(fc), oi))
        mats.append(_material(obj))
        base += len(pos)
    P_eye, P_f, N_f = np.concatenate(P_eye), np.concatenate(P_f), np.concatenate(N_f)
    faces, face_obj = np.concatenate(faces), np.concatenate(face_obj)
    vert_obj = np.zeros(len(P_f), np.int64)
    for f, o in zip(faces, face_obj):
        vert_obj[f] = o

    def mat_of(objs):
        return {k: np.array([mats[o][k] for o in objs]) for k in mats[0]}

    # ray casting: pixel centres, eye space rays d = (x tan aspect, y tan, -1)
    tan_y = math.tan(math.radians(cam.fov_y) / 2)
    aspect = W / H
    z = -P_eye[:, 2]
    if np.any(z <= 0):
        raise NotImplementedError("geometry behind the eye")
    xs = (P_eye[:, 0] / z / (tan_y * aspect) + 1.0) * W / 2
    ys = (1.0 - P_eye[:, 1] / z / tan_y) * H / 2
    tx, ty = xs[faces], ys[faces]
    x0 = np.clip(np.ceil(tx.min(1) - 0.5), 0, W).astype(int)
    x1 = np.clip(np.floor(tx.max(1) - 0.5), -1, W - 1).astype(int)
    y0 = np.clip(np.ceil(ty.min(1) - 0.5), 0, H).astype(int)
    y1 = np.clip(np.floor(ty.max(1) - 0.5), -1, H - 1).astype(int)
    nx, ny = np.maximum(x1 - x0 + 1, 0), np.maximum(y1 - y0 + 1, 0)
    count = nx * ny
    tri = np.repeat(np.arange(len(faces)), count)
    k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    px = x0[tri] + k % nx[tri]
    py = y0[tri] + k // nx[tri]
    d = np.stack([((px + 0.5) * 2 / W - 1) * tan_y * aspect, (1 - (py + 0.5) * 2 / H) * tan_y,
                  -np.ones(len(px))], -1)
    p0, p1, p2 = (P_eye[faces[tri, i]] for i in range(3))
    e1, e2 = p1 - p0, p2 - p0
    pv = np.cross(d, e2)
    det = np.sum(e1 * pv, 1)
    ok = det != 0
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    tv = -p0
    u = np.sum(tv * pv, 1) * inv
    qv = np.cross(tv, e1)
    v = np.sum(d * qv, 1) * inv
    t = np.sum(e2 * qv, 1) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= cam.near) & (t <= cam.far)
    tri, px, py, u, v, t = tri[hit], px[hit], py[hit], u[hit], v[hit], t[hit]
    pix = py * W + px
    order = np.lexsort((tri, t, pix))                     # nearest, then the earlier triangle
    first = order[np.r_[True, pix[order][1:] != pix[order][:-1]]]
    pix, tri = pix[first], tri[first]
    bary = np.stack([1 - u[first] - v[first], u[first], v[first]], -1)

    out = np.empty((H * W, 3))
    out[:] = np.clip(np.asarray(im.background, np.float64), 0, 1)
    fv = faces[tri]                                          # (n, 3) vertex ids per covered pixel
    if rs.shading == "phong":
        p = np.einsum("nk,nkc->nc", bary, P_f[fv])
        n = np.einsum("nk,nkc->nc", bary, N_f[fv])
        if "no-renormalize" not in mistakes:
            n = _normalize(n)
        col = shade_points(p, n, mat_of(face_obj[tri]), lights, viewer, rs, mistakes)
    elif rs.shading == "gouraud":
        vc = shade_points(P_f, N_f, mat_of(vert_obj), lights, viewer, rs, mistakes)
        if "gl-vertex-clamp" in mistakes:
            vc = np.clip(vc, 0.0, 1.0)
        col = np.einsum("nk,nkc->nc", bary, vc[fv])
    elif rs.flat_normal == "face":
        q = P_f[faces]
        nf = _normalize(np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]))
        fcol = shade_points(q.mean(1), nf, mat_of(face_obj), lights, viewer, rs, mistakes)
        col = fcol[tri]
    else:                                                    # provoking: the last vertex's colour
        last = faces[:, 2]
        fcol = shade_points(P_f[last], N_f[last], mat_of(face_obj), lights, viewer, rs, mistakes)
        col = fcol[tri]
    out[pix] = np.clip(col, 0.0, 1.0)
    return out.reshape(H, W, 3)


def png(scene, meshes, mistakes=()) -> np.ndarray:
    """The PNG bytes (H, W, 3) uint8 this renderer writes: no-srgb skips the sRGB curve."""
    transfer = "linear" if "no-srgb" in mistakes else scene.image.transfer
    return to_png_bytes(render(scene, meshes, mistakes), transfer)
