"""The probe (../shared/spec/teaching.md, "The probe"): every vector and term at one pixel, as the
renderer computed them.

The pixel centre's fragment (face, barycentrics) comes from the renderer's own rasterizer; the
point is then lit by the renderer's own per-pixel path (kernels.shade_points through
shade_fragments, with an output wide enough for the probe's columns, kernels.PR_P...), so every
vector and number below is the one the lighting used.  For flat and Gouraud the per-light numbers
are those at the pixel's surface point (what Phong would use there) and ``color`` is what the
pixel gets from the face or the vertices (``lit_points`` lists them with their weights).
Vectors are reported in the scene's lighting space (``space``; for "tangent" the point's own T, B,
N frame) and in world space.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import kernels as K
from .errors import ShadelabError
from .scene import Scene


def _unit(x: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(x))
    return x / n if n > 0 else x


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Degrees between two vectors (0 for a zero vector)."""
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0 or nb == 0:
        return 0.0
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b) / (na * nb)))))


def _vec(x) -> list[float]:
    return [float(v) for v in x]


def _shade_one(prep, lit, face: int, bary, columns: int) -> np.ndarray:
    """color_samples of the one fragment (face, bary) with `columns` extra output columns: (3 +
    columns,) float32 (rgb, then kernels' TERM and PR columns)."""
    from . import threads
    out = np.zeros((1, 1, 3 + columns), np.float32)
    face_a = np.array([[face]], np.int32)
    bary_a = np.asarray(bary, np.float32).reshape(1, 1, 3)
    threads.run(K.shade_fragments, ((prep.geometry, prep.look, lit), (face_a, bary_a), out), 1)
    return out[0, 0]


def probe(scene: Scene, x: int, y: int) -> dict:
    """Everything at pixel (x, y) (row 0 at the top) as the JSON object of teaching.md."""
    from .transforms import world_from_frames
    from .compile import FRAGMENT_KERNELS, RENDER_KERNELS, ensure_compiled
    from .pipeline import light, rasterize
    from .prepare import prepare
    im = scene.image
    if not (0 <= x < im.width and 0 <= y < im.height):
        raise ShadelabError(f"({x}, {y}) is outside the {im.width}x{im.height} image", file=scene.source,
                            field="--pixel")
    # the vertex stage, set-up and the Fragments kernels (not the tile renderer: a probe shades one
    # fragment); light_points for flat and Gouraud
    skip = ("render_tiles", "resolve") + (("light_points",) if scene.render.shading == "phong" else ())
    ensure_compiled(tuple(n for n in RENDER_KERNELS if n not in skip) + FRAGMENT_KERNELS)
    one = dataclasses.replace(scene, image=dataclasses.replace(im, samples=1))   # the pixel's centre
    prep = prepare(one)
    frags = rasterize(prep)
    face = int(frags.face[y, x])
    if face < 0:
        return {"pixel": [x, y], "covered": False}
    bary = frags.bary[y, x].astype(np.float64)
    L = len(scene.lights)
    terms = K.wide_columns(L)
    # the point lit per pixel with every other setting as the scene's
    phong = prep if scene.render.shading == "phong" else prepare(
        dataclasses.replace(one, render=dataclasses.replace(one.render, shading="phong")))
    row = _shade_one(phong, light(phong), face, bary, terms + K.probe_columns(L)).astype(np.float64)
    pr = 3 + terms
    fc = prep.geometry.fc
    obj = int(fc[face, K.FOBJ])
    starts = np.searchsorted(fc[:, K.FOBJ], np.arange(len(scene.objects)))
    world_from_frame = world_from_frames(scene)[obj]
    tbn = row[pr + K.PR_TBN:pr + K.PR_TBN + 9].reshape(3, 3)          # rows T, B, N in the frame
    # a direction of the evaluation frame in world space; positions likewise
    lin = world_from_frame[:3, :3] @ tbn.T
    normal_lin = np.linalg.inv(lin).T

    def world_dir(v):
        return _vec(_unit(lin @ v))

    p = row[pr + K.PR_P:pr + K.PR_P + 3]
    n = row[pr + K.PR_N:pr + K.PR_N + 3]
    v = row[pr + K.PR_V:pr + K.PR_V + 3]
    tangent = scene.render.space == "tangent"
    p_eval = np.zeros(3) if tangent else p
    lights = []
    for i, lt in enumerate(scene.lights):
        c = pr + K.PR_LIGHTS + K.PR_PER_LIGHT * i
        l, r, h = (row[c + k:c + k + 3] for k in (K.PL_L, K.PL_R, K.PL_H))
        directional = lt.type == "directional"
        lights.append({
            "l": _vec(l), "d": None if directional else float(row[c + K.PL_D]),
            "attenuation": None if directional else float(row[c + K.PL_A]), "spot": float(row[c + K.PL_SPOT]),
            "r": _vec(r), "h": _vec(h), "n.l": float(row[c + K.PL_NL]), "r.v": float(row[c + K.PL_RV]),
            "n.h": float(row[c + K.PL_NH]), "angle_rv": _angle(r, v), "angle_nh": _angle(n, h),
            "ambient": _vec(row[c + K.PL_AMB:c + K.PL_AMB + 3]), "diffuse": _vec(row[c + K.PL_DIF:c + K.PL_DIF + 3]),
            "specular": _vec(row[c + K.PL_SPE:c + K.PL_SPE + 3]),
            "world": {"l": world_dir(l), "r": world_dir(r), "h": world_dir(h)},
        })
    world_p = world_from_frame[:3, :3] @ p + world_from_frame[:3, 3]      # (tangent: p is in eye space)
    result = {
        "pixel": [x, y], "covered": True, "object": obj, "face": int(face - starts[obj]), "bary": _vec(bary),
        "space": scene.render.space, "p": _vec(p_eval), "n": _vec(n), "v": _vec(v),
        "world": {"p": _vec(world_p), "n": _vec(_unit(normal_lin @ n)), "v": world_dir(v)},
        "lights": lights,
        "emission": _vec(row[3 + K.TERM_E:3 + K.TERM_E + 3]),
        "global_ambient": _vec(row[3 + K.TERM_G:3 + K.TERM_G + 3]),
    }
    if scene.render.shading == "phong":
        result["color"] = _vec(row[:3])
    else:
        lit = light(prep, width=K.LIT_FIELDS)
        result["color"] = _vec(_shade_one(prep, lit, face, bary, 0)[:3])
        result["lit_points"] = _lit_points(scene, prep, lit, face, bary)
    return result


def _lit_points(scene: Scene, prep, lit: np.ndarray, face: int, bary) -> list[dict]:
    """Where flat or Gouraud lit the pixel's colour: the face's point, or each vertex, with its
    normal (lighting frame), colour and interpolation weight."""
    fc, vtx = prep.geometry.fc, prep.geometry.vtx
    corners = [int(i) for i in fc[face, :3]]
    back = 1 if (scene.render.two_sided and fc[face, K.FFRONT] == 0 and lit.shape[1] == 2) else 0
    if scene.render.shading == "flat":
        if scene.render.flat_normal == "provoking":
            i = corners[2]
            p, n = vtx[i, K.VP:K.VP + 3], vtx[i, K.VN:K.VN + 3]
        else:
            q = vtx[corners, K.VP:K.VP + 3]
            p, n = q.mean(axis=0), _unit(np.cross(q[1] - q[0], q[2] - q[0]))
        return [{"p": _vec(p), "n": _vec(n), "color": _vec(lit[face, 0, :3]), "weight": 1.0}]
    return [{"p": _vec(vtx[i, K.VP:K.VP + 3]), "n": _vec(vtx[i, K.VN:K.VN + 3]),
             "color": _vec(lit[i, back, :3] + lit[i, back, 3:6]), "weight": float(b)}
            for i, b in zip(corners, bary)]


def format_table(r: dict) -> str:
    """The probe's result as a readable table."""
    def f(v):
        if v is None:
            return "-"
        if isinstance(v, list):
            return "(" + ", ".join(f"{x: .4f}" for x in v) + ")"
        return f"{v:.4f}"
    if not r["covered"]:
        return f"pixel {tuple(r['pixel'])}: not covered (background)"
    lines = [f"pixel {tuple(r['pixel'])}: object {r['object']}, triangle {r['face']}, "
             f"barycentrics {f(r['bary'])}",
             f"  lighting space: {r['space']}",
             f"  {'':10}{'in ' + r['space'] + ' space':<30}  world",
             *(f"  {k:<10}{f(r[k]):<30}  {f(r['world'][k])}" for k in ("p", "n", "v"))]
    for i, lt in enumerate(r["lights"]):
        lines.append(f"  light {i}:")
        for k in ("l", "r", "h"):
            lines.append(f"    {k:<12}{f(lt[k]):<30}  {f(lt['world'][k])}")
        for k in ("d", "attenuation", "spot", "n.l", "r.v", "n.h"):
            lines.append(f"    {k:<12}{f(lt[k])}")
        lines.append(f"    {'angle(r,v)':<12}{lt['angle_rv']:.4f} deg")
        lines.append(f"    {'angle(n,h)':<12}{lt['angle_nh']:.4f} deg")
        for k in ("ambient", "diffuse", "specular"):
            lines.append(f"    {k:<12}{f(lt[k])}")
    lines += [f"  {'emission':<12}{f(r['emission'])}", f"  {'global amb.':<12}{f(r['global_ambient'])}",
              f"  {'color':<12}{f(r['color'])}"]
    for q in r.get("lit_points", []):
        lines.append(f"  lit point  p {f(q['p'])} n {f(q['n'])} color {f(q['color'])} weight {q['weight']:.4f}")
    return "\n".join(lines)


def write_svg(r: dict, path: str) -> None:
    """The vectors n, l, v, r, h of the probe's first light (every light's l, r, h), drawn in the
    plane of n and v (n up), with angle(r, v) and angle(n, h) marked: an SVG file (matplotlib)."""
    try:
        import matplotlib
    except ImportError:
        raise ShadelabError("drawing the figure needs matplotlib: pip install 'shadelab[lab]'",
                            field="--svg") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .io.images import replacing
    n, v = np.array(r["n"]), np.array(r["v"])
    e1 = _unit(n)
    e2 = v - (v @ e1) * e1
    e2 = _unit(e2) if np.linalg.norm(e2) > 1e-9 else _unit(np.cross(e1, [1.0, 0.0, 0.0]) if abs(e1[0]) < 0.9
                                                          else np.cross(e1, [0.0, 1.0, 0.0]))

    def flat(x):
        x = np.asarray(x, np.float64)
        return float(x @ e2), float(x @ e1)

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot([-1.2, 1.2], [0, 0], color="0.6", lw=1)
    colours = {"n": "black", "v": "tab:green", "l": "tab:orange", "r": "tab:red", "h": "tab:blue"}

    def arrow(vec, name, colour, label):
        x, y = flat(vec)
        ax.annotate("", xy=(x, y), xytext=(0, 0), arrowprops=dict(arrowstyle="->", color=colour, lw=1.8))
        ax.text(x * 1.08, y * 1.08, label, color=colour, fontsize=11, ha="center", va="center")

    arrow(n, "n", colours["n"], "n")
    arrow(v, "v", colours["v"], "v")
    notes = []
    for i, lt in enumerate(r["lights"]):
        sfx = "" if len(r["lights"]) == 1 else str(i)
        arrow(_unit(np.array(lt["l"])), "l", colours["l"], "l" + sfx)
        arrow(_unit(np.array(lt["r"])), "r", colours["r"], "r" + sfx)
        arrow(_unit(np.array(lt["h"])), "h", colours["h"], "h" + sfx)
        notes.append(f"light {i}: angle(r,v) = {lt['angle_rv']:.2f} deg, angle(n,h) = {lt['angle_nh']:.2f} deg"
                     f", n.l = {lt['n.l']:.3f}")
        if i == 0:
            for a, b, radius, colour in ((lt["r"], r["v"], 0.35, colours["r"]), (r["n"], lt["h"], 0.5, colours["h"])):
                t0, t1 = (math.degrees(math.atan2(*reversed(flat(_unit(np.array(q)))))) for q in (a, b))
                from matplotlib.patches import Arc
                lo, hi = sorted((t0, t1))
                if hi - lo > 180:
                    lo, hi = hi, lo + 360
                ax.add_patch(Arc((0, 0), 2 * radius, 2 * radius, theta1=lo, theta2=hi, color=colour, lw=1))
    ax.set_aspect("equal")
    ax.set_xlim(-1.4, 1.4)
    ax.set_ylim(-0.6, 1.4)
    ax.axis("off")
    ax.set_title(f"pixel {tuple(r['pixel'])} ({r['space']} space; the plane of n and v)", fontsize=10)
    fig.text(0.02, 0.02, "\n".join(notes), fontsize=8, va="bottom")

    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, format="svg")
    finally:
        plt.close(fig)

