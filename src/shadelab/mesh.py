"""Mesh arrays, normal and tangent generation, built-in primitives.

A ``Mesh`` is an indexed triangle mesh in object space:
  positions (V, 3) float64, normals (V, 3) float64 (not necessarily unit),
  uvs (V, 2) float64 or None, tangents (V, 4) float64 (xyz, handedness w) or None,
  faces (F, 3) int64 counter-clockwise = front,
  face_material (F,) int32 index into ``materials`` (the file's own materials; None = default).
Vertices are already split by (position, uv, normal); ``position_id`` (V,) groups
vertices that share a position (the OBJ ``v`` index), used for generated normals.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ShadelabError

#: a mesh with more vertices than this is rendered with them in fetch order (Mesh.in_fetch_order).  The
#: 1M-face benchmark sphere (502k vertices, numbered by np.unique of their grid keys) rendered 1.30-1.57x
#: as fast in fetch order, the same bits; the 100k one (50k vertices: its screen vertices fit the 2 MB
#: L2) 1.00-1.12x, within the noise, for ~8 ms of reordering once.
FETCH_ORDER_VERTICES = 1 << 16


@dataclass(eq=False)
class Mesh:
    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    tangents: np.ndarray | None = None
    face_material: np.ndarray | None = None
    materials: tuple = ()
    position_id: np.ndarray | None = None
    source: str | None = None
    #: the file (or caller) supplied the normals; False when they were generated here
    normals_given: bool | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64).reshape(-1, 3)
        n = len(self.positions)
        where = self.source or "mesh"
        if not np.all(np.isfinite(self.positions)):
            raise ShadelabError("vertex positions contain NaN or infinity", file=where, field="vertices")
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= n):
            raise ShadelabError(f"face index out of range (mesh has {n} vertices)", file=where, field="faces")
        if self.face_material is None:
            self.face_material = np.zeros(len(self.faces), np.int32)
        if self.position_id is None:
            self.position_id = np.arange(n, dtype=np.int64)
        if self.normals_given is None:
            self.normals_given = self.normals is not None
        if self.normals is None:
            self.normals = area_weighted_normals(self.positions, self.faces, self.position_id)
        else:
            self.normals = np.asarray(self.normals, np.float64).reshape(n, 3)
            self.normals = np.where(np.isfinite(self.normals), self.normals, 0.0)
        if self.uvs is not None:
            self.uvs = np.asarray(self.uvs, np.float64).reshape(n, 2)
            self.uvs = np.where(np.isfinite(self.uvs), self.uvs, 0.0)
        if self.tangents is not None:
            self.tangents = np.asarray(self.tangents, np.float64).reshape(n, 4)

    def welded(self) -> "Mesh":
        """``weld = true``: generated normals are shared by all vertices at equal positions.

        A mesh whose normals were given keeps them (welding only changes how normals are generated).
        """
        if self.normals_given:
            return self
        if "welded" not in self._cache:
            _, pid = np.unique(self.positions, axis=0, return_inverse=True)
            self._cache["welded"] = Mesh(self.positions, self.faces, None, self.uvs, self.tangents,
                                         self.face_material, self.materials, pid.reshape(-1), self.source,
                                         normals_given=False)
        return self._cache["welded"]

    def shaded(self, weld: bool = False, crease_angle: float = 180.0) -> "Mesh":
        """The mesh an object with these ``weld`` and ``crease_angle`` fields renders (cached).

        weld: welded() first.  crease_angle < 180 (degrees), with generated normals: each face corner's
        normal is the area-weighted mean of only those faces around its position whose face normals are
        within crease_angle of its own (itself included); vertices whose corners then get different
        normals are split (each copy keeps the position, uv and position id).  A mesh whose normals were
        given (the file's own) is returned as it is: those are used as given either way.
        """
        mesh = self.welded() if weld else self
        if crease_angle >= 180.0 or mesh.normals_given:
            return mesh
        key = ("crease", float(crease_angle))
        if key not in mesh._cache:
            mesh._cache[key] = _creased(mesh, float(crease_angle))
        return mesh._cache[key]

    def vertex_tangents(self) -> np.ndarray:
        """(V, 4) tangents: the mesh's own, else generated by the contract's rule (cached)."""
        if self.tangents is not None:
            return self.tangents
        if "tangents" not in self._cache:
            if "fetched_from" in self._cache:       # in_fetch_order's mesh: its source's, renumbered
                source, order = self._cache["fetched_from"]
                self._cache["tangents"] = np.take(source.vertex_tangents(), order, axis=0)
            else:
                self._cache["tangents"] = generate_tangents(self.positions, self.normals, self.uvs, self.faces)
        return self._cache["tangents"]

    def in_fetch_order(self) -> "Mesh":
        """This mesh with its vertices renumbered in the order its faces first use them (fetch_order).

        The faces stay in their order (so do depth ties) and every vertex keeps its own attributes, so
        the image is the same; but the per-vertex rows that neighbouring faces read (screen vertices,
        colours, normals) then lie near each other in memory, and triangle set-up and rasterization
        hit the cache instead of waiting on it.  Cached; self when the mesh has at most
        FETCH_ORDER_VERTICES vertices or is in that order already.
        """
        if len(self.positions) <= FETCH_ORDER_VERTICES:
            return self
        if "fetch_order" not in self._cache:
            order = fetch_order(self.faces, len(self.positions))
            if np.array_equal(order, np.arange(len(order))):
                self._cache["fetch_order"] = self
            else:
                new_id = np.empty_like(order)
                new_id[order] = np.arange(len(order))

                def rows(a):      # (np.take: 2-3x as fast as a[order] on (V, k) arrays)
                    return None if a is None else np.take(a, order, axis=0)

                m = Mesh(rows(self.positions), np.take(new_id, self.faces), rows(self.normals), rows(self.uvs),
                         rows(self.tangents), self.face_material, self.materials, rows(self.position_id),
                         self.source, self.normals_given)
                m._cache["fetched_from"] = (self, order)
                self._cache["fetch_order"] = m
        return self._cache["fetch_order"]


def fetch_order(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V,) the vertex ids in the order faces (F, 3) first use them, face by face and corner by corner;
    vertices no face uses come last, in their own order."""
    flat = faces.reshape(-1)
    first = np.full(n_vertices, len(flat), np.int64)
    np.minimum.at(first, flat, np.arange(len(flat)))
    return np.argsort(first, kind="stable")


def face_normals_unnormalized(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) (p1 - p0) x (p2 - p0): direction of the CCW face normal, length = 2 * area."""
    p0, p1, p2 = (positions[faces[:, k]] for k in range(3))
    with np.errstate(over="ignore", invalid="ignore"):   # extreme inputs: normalize_rows zeroes them
        return np.cross(p1 - p0, p2 - p0)


def normalize_rows(v: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; zero (or non-finite) rows become zero."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        out = np.where((n > 0) & np.isfinite(n), v / np.where(n > 0, n, 1.0), 0.0)
    return out


def area_weighted_normals(positions: np.ndarray, faces: np.ndarray, position_id: np.ndarray) -> np.ndarray:
    """(V, 3) unit vertex normals: the area-weighted mean of the face normals sharing each position id."""
    fn = face_normals_unnormalized(positions, faces)  # |fn| = 2 * area: area weighting for free
    n_ids = int(position_id.max()) + 1 if len(position_id) else 0
    acc = np.zeros((n_ids, 3))
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(3):
            np.add.at(acc, position_id[faces[:, k]], fn)
        return normalize_rows(acc[position_id])


def corner_normals(positions: np.ndarray, faces: np.ndarray, position_id: np.ndarray,
                   crease_angle: float) -> np.ndarray:
    """(F, 3, 3) unit normal of each face corner: the area-weighted mean of the face normals of the faces
    sharing the corner's position id whose unit normals are within crease_angle degrees of the corner's
    own face (itself included)."""
    fn = face_normals_unnormalized(positions, faces)
    fu = normalize_rows(fn)
    F = len(faces)
    pid = position_id[faces].reshape(-1)                 # (3F,) position of each corner
    face_of = np.repeat(np.arange(F), 3)
    order = np.argsort(pid, kind="stable")
    sorted_pid = pid[order]
    starts = np.flatnonzero(np.r_[True, sorted_pid[1:] != sorted_pid[:-1]])
    sizes = np.diff(np.r_[starts, len(order)])
    group = np.repeat(np.arange(len(starts)), sizes)     # group of each sorted corner
    counts = sizes[group]                                # pairs per sorted corner
    i = np.repeat(np.arange(len(order)), counts)
    offsets = np.cumsum(counts) - counts
    j = starts[group[i]] + (np.arange(len(i)) - offsets[i])
    fi, fj = face_of[order[i]], face_of[order[j]]
    cos_limit = math.cos(math.radians(crease_angle))
    with np.errstate(over="ignore", invalid="ignore"):
        keep = (np.sum(fu[fi] * fu[fj], axis=1) >= cos_limit - 1e-12) | (fi == fj)
        acc = np.zeros((3 * F, 3))
        np.add.at(acc, order[i[keep]], fn[fj[keep]])
        return normalize_rows(acc).reshape(F, 3, 3)


def _creased(mesh: "Mesh", crease_angle: float) -> "Mesh":
    """mesh with normals by corner_normals, its vertices split where their corners' normals differ."""
    cn = corner_normals(mesh.positions, mesh.faces, mesh.position_id, crease_angle).reshape(-1, 3)
    vid = mesh.faces.reshape(-1)
    keys = np.concatenate([vid[:, None].astype(np.int64), np.ascontiguousarray(cn).view(np.int64)], axis=1)
    uniq, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    src = vid[first]

    def rows(a):
        return None if a is None else a[src]

    out = Mesh(mesh.positions[src], inverse.reshape(-1, 3), cn[first], rows(mesh.uvs), rows(mesh.tangents),
               mesh.face_material, mesh.materials, mesh.position_id[src], mesh.source, normals_given=False)
    return out


def duplicate_seams(mesh: "Mesh", min_degrees: float = 1.0, max_degrees: float = 60.0) -> int:
    """How many vertices share their position with a vertex of another position id and have a generated
    normal that differs from it by between min_degrees and max_degrees (the creases of unwelded patch seams,
    as in the Utah teapot; larger angles are taken for edges meant to be sharp).  0 when the normals were
    given."""
    if mesh.normals_given or len(mesh.positions) == 0:
        return 0
    _, welded = np.unique(mesh.positions, axis=0, return_inverse=True)
    welded = welded.reshape(-1)
    if len(np.unique(welded)) == len(np.unique(mesh.position_id)):
        return 0
    n = normalize_rows(mesh.normals)
    acc = np.zeros((int(welded.max()) + 1, 3))
    np.add.at(acc, welded, n)
    mean = normalize_rows(acc)[welded]
    cos = np.sum(n * mean, axis=1)
    bad = (cos < math.cos(math.radians(min_degrees / 2))) & (cos > math.cos(math.radians(max_degrees)))
    return int(np.count_nonzero(bad))


def generate_tangents(positions, normals, uvs, faces) -> np.ndarray:
    """(V, 4) tangents by the contract's rule: per-face T_f, B_f summed per vertex, Gram-Schmidt, handedness.

    Without uvs (or where a vertex gets no tangent), an arbitrary unit tangent
    perpendicular to the normal is used, so tangent-space lighting still works.
    """
    with np.errstate(over="ignore", invalid="ignore"):   # extreme inputs: normalize_rows zeroes them
        return _generate_tangents(positions, normals, uvs, faces)


def _generate_tangents(positions, normals, uvs, faces) -> np.ndarray:
    V = len(positions)
    n = normalize_rows(normals)
    T = np.zeros((V, 3))
    B = np.zeros((V, 3))
    if uvs is not None and len(faces):
        p0, p1, p2 = (positions[faces[:, k]] for k in range(3))
        t0, t1, t2 = (uvs[faces[:, k]] for k in range(3))
        e1, e2 = p1 - p0, p2 - p0
        du1, dv1 = (t1 - t0).T
        du2, dv2 = (t2 - t0).T
        r = du1 * dv2 - du2 * dv1
        ok = r != 0
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(ok, 1.0 / np.where(ok, r, 1.0), 0.0)[:, None]
        Tf = (dv2[:, None] * e1 - dv1[:, None] * e2) * inv
        Bf = (du1[:, None] * e2 - du2[:, None] * e1) * inv
        for k in range(3):
            np.add.at(T, faces[:, k], Tf)
            np.add.at(B, faces[:, k], Bf)
    T = T - n * np.sum(n * T, axis=1, keepdims=True)
    T = normalize_rows(T)
    missing = np.all(T == 0, axis=1)
    if np.any(missing):
        T[missing] = any_perpendicular(n[missing])
    w = np.where(np.sum(np.cross(n, T) * B, axis=1) >= 0, 1.0, -1.0)
    return np.concatenate([T, w[:, None]], axis=1)


def any_perpendicular(n: np.ndarray) -> np.ndarray:
    """(N, 3) unit vectors perpendicular to each row of n (any unit vector where n is zero)."""
    a = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t = normalize_rows(np.cross(n, a))
    t[np.all(t == 0, axis=1)] = (1.0, 0.0, 0.0)
    return t


# --- built-in primitives (object space, CCW outward) -------------------------------------------

def primitive(name: str, params: dict) -> Mesh:
    """A built-in mesh: sphere(radius, rings, segments), cube(size), plane(size, segments),
    torus(major_radius, minor_radius, rings, segments); all with normals and uvs.  Cached, like mesh
    files: a re-render builds (and reorders, Mesh.in_fetch_order) it only once."""
    return _primitive(name, tuple(sorted(params.items())))


@functools.lru_cache(maxsize=8)
def _primitive(name: str, items: tuple) -> Mesh:
    params = dict(items)
    allowed = {"sphere": {"radius", "rings", "segments"}, "cube": {"size"},
               "plane": {"size", "segments"}, "torus": {"major_radius", "minor_radius", "rings", "segments"}}
    for k, v in params.items():
        if k not in allowed[name]:
            raise ShadelabError(f"not a parameter of {name} (valid: {', '.join(sorted(allowed[name]))})",
                                field=f"objects.{k}")
        if k in ("rings", "segments") and (v != int(v) or not 1 <= v <= 4096):
            raise ShadelabError(f"must be a whole number in [1, 4096], got {v}", field=f"objects.{k}")
        if k not in ("rings", "segments") and not v > 0:
            raise ShadelabError(f"must be > 0, got {v}", field=f"objects.{k}")
    p = {k: float(v) for k, v in params.items()}
    if name == "sphere":
        return uv_sphere(p.get("radius", 1.0), int(p.get("rings", 32)), int(p.get("segments", 64)))
    if name == "cube":
        return cube(p.get("size", 1.0))
    if name == "plane":
        return plane(p.get("size", 2.0), int(p.get("segments", 1)))
    return torus(p.get("major_radius", 0.7), p.get("minor_radius", 0.3), int(p.get("rings", 32)),
                 int(p.get("segments", 64)))


def _grid_faces(rows: int, cols: int) -> np.ndarray:
    """Faces of a (rows+1) x (cols+1) vertex grid, row-major, CCW when rows go 'up' in v."""
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (i * (cols + 1) + j).ravel()
    b, c, d = a + 1, a + cols + 2, a + cols + 1
    return np.stack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)], 1).reshape(-1, 3)


def uv_sphere(radius: float = 1.0, rings: int = 32, segments: int = 64) -> Mesh:
    rings, segments = max(rings, 2), max(segments, 3)
    v = np.linspace(0.0, 1.0, rings + 1)          # 0 = south pole
    u = np.linspace(0.0, 1.0, segments + 1)
    V, U = np.meshgrid(v, u, indexing="ij")
    theta, phi = (V - 0.5) * math.pi, U * 2 * math.pi
    n = np.stack([np.cos(theta) * np.cos(phi), np.sin(theta), -np.cos(theta) * np.sin(phi)], -1).reshape(-1, 3)
    uv = np.stack([U, V], -1).reshape(-1, 2)
    faces = _grid_faces(rings, segments)
    p = n * radius
    keep = np.linalg.norm(face_normals_unnormalized(p, faces), axis=1) > 1e-12 * radius * radius
    return Mesh(p, faces[keep], n, uv)


def torus(major: float = 0.7, minor: float = 0.3, rings: int = 32, segments: int = 64) -> Mesh:
    rings, segments = max(rings, 3), max(segments, 3)
    u = np.linspace(0.0, 1.0, segments + 1)        # around the main ring (about +Y)
    v = np.linspace(0.0, 1.0, rings + 1)           # around the tube
    V, U = np.meshgrid(v, u, indexing="ij")
    phi, theta = U * 2 * math.pi, V * 2 * math.pi
    ring = np.stack([np.cos(phi), np.zeros_like(phi), -np.sin(phi)], -1)
    n = np.cos(theta)[..., None] * ring + np.sin(theta)[..., None] * np.array([0.0, 1.0, 0.0])
    p = major * ring + minor * n
    return Mesh(p.reshape(-1, 3), _grid_faces(rings, segments), n.reshape(-1, 3),
                np.stack([U, V], -1).reshape(-1, 2))


def plane(size: float = 2.0, segments: int = 1) -> Mesh:
    """A square in the XZ plane facing +Y; u = along +X, v = along -Z."""
    s = np.linspace(-size / 2, size / 2, segments + 1)
    t = np.linspace(0.0, 1.0, segments + 1)
    Z, X = np.meshgrid(s[::-1], s, indexing="ij")
    p = np.stack([X, np.zeros_like(X), Z], -1).reshape(-1, 3)
    Vv, Uu = np.meshgrid(t, t, indexing="ij")
    uv = np.stack([Uu, Vv], -1).reshape(-1, 2)
    n = np.tile([0.0, 1.0, 0.0], (len(p), 1))
    return Mesh(p, _grid_faces(segments, segments), n, uv)


def cube(size: float = 1.0) -> Mesh:
    """An axis-aligned cube centred at the origin, one normal per face, uv [0,1]^2 on every face."""
    h = size / 2
    pos, nrm, uvs, faces = [], [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            a = np.zeros(3)
            a[(axis + 1) % 3] = 1.0
            b = np.cross(n, a)
            base = len(pos)
            for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                pos.append(h * (n + (2 * du - 1) * a + (2 * dv - 1) * b))
                nrm.append(n)
                uvs.append((du, dv))
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return Mesh(np.array(pos), np.array(faces), np.array(nrm), np.array(uvs, float))
