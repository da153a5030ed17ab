"""``shadelab check``: grade an image made by someone else's renderer for a scene, and name the mistake.

    shadelab check IMAGE.png SCENE [--diff OUT.png] [--json]
    shadelab check DIR SCENE [--csv OUT.csv] [--diff DIR_OUT] [--json]

The contract is the checker section of ../shared/spec/teaching.md:

- Pass when at most 0.2 % of the pixels differ from shadelab's reference by more than 2/255 in any
  channel (``frac_off``) and coverage differs in at most 0.1 % of the pixels
  (``coverage_mismatch``); exit status 0 on pass, 1 on fail, 2 on bad input.
- Coverage: a pixel is covered in the reference where a triangle covers any of its samples (found
  exactly from two renders with different backgrounds: pixel(B) = c X + (1 - c) B, so the covered
  fraction c comes from pixel(B1) - pixel(B2)); a pixel is covered in the image where its bytes
  differ from the scene's background bytes.  Coverage differs where the image draws where the
  reference has no triangle, or shows the background where the reference is covered and does not
  itself show the background colour (a covered reference pixel that has the background's bytes
  cannot be told apart in an image, so it never counts).  This is the conformance rule of
  ../shared/conformance/compare.py with the reference's coverage taken from the renderer.
- On fail, the diagnosis: the scene rendered with each variant that applies to it (each classic
  mistake alone, the other values of shading, lighting, viewer, flat_normal and blinn_exponent,
  ``transfer=srgb`` for an image written with the sRGB curve where the scene is linear, and
  ``samples=1`` where the scene supersamples), ranked by frac_off (then by mean error).  A variant
  explains the image when the image passes against it (against its own background bytes and, for
  samples=1, its own coverage).  Where no single variant does, pairs are tried: the best single with every other
  single, then the second best with every other, ..., up to the 3rd best, stopping after the first
  of them whose pairs explain the image; the pairs are ranked with the singles.  See APPLIES for
  when a variant applies.

Images (read_image): RGB as is; grey replicated; palette expanded; alpha composited over the scene's
background; 16-bit grey scaled by 257 (rounded); 16-bit RGB(A) PNGs come through Pillow as their
samples' high bytes (within 1/255 of v/257, inside the tolerance); a size other than the scene's,
or a mode with no RGB meaning (CMYK, float), is refused with one line (exit 2).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ShadelabError
from ..scene import BLINN_EXPONENTS, FLAT_NORMALS, LIGHTINGS, MISTAKES, SHADINGS, VIEWERS, Scene

#: the conformance tolerance (teaching.md, "The checker")
MAX_LEVELS = 2            # a channel more than 2/255 off ...
MAX_FRAC_OFF = 0.002      # ... in at most 0.2 % of the pixels
MAX_COVERAGE = 0.001      # coverage differs in at most 0.1 % of the pixels
#: pairs: each of this many best singles with every other single
PAIR_SEEDS = 3
#: diagnosis lines printed (--json lists every variant tried)
SHOWN = 5

_CONTRACT = "scene-format.md, Lighting, exactly"
#: one sentence per variant: what it is, and where the course (the contract) explains it
EXPLAIN = {
    "mistake:normals-by-model-matrix": (
        "vertex normals were carried by the model(view) matrix itself instead of its inverse transpose, "
        "so under a non-uniform scale they lean away from the true surface normal",
        f"{_CONTRACT}: 'Normals go to eye and world space through the inverse transpose'"),
    "mistake:no-renormalize": (
        "Phong shading used the interpolated normal without renormalizing it, so it is shorter than 1 "
        "inside each triangle and the lighting darkens and facets there",
        f"{_CONTRACT}: 'phong: ... the interpolated, renormalized normal'"),
    "mistake:no-specular-guard": (
        "the specular term was kept where n.l <= 0, so highlights appear on the side facing away from the "
        "light", f"{_CONTRACT}: 'S = 0 where n.l <= 0'"),
    "mistake:unclamped-diffuse": (
        "the diffuse term used n.l instead of max(n.l, 0), so surfaces facing away from a light are "
        "darkened below their ambient level", f"{_CONTRACT}: 'diffuse_i = A * spot * k_d * L_d * max(n.l, 0)'"),
    "mistake:reflect-sign": (
        "the reflection vector has the wrong sign (GLSL's reflect(l, n) where reflect(-l, n) is meant), so "
        "the Phong highlight is lost: r.v is large only where r points away from the viewer",
        f"{_CONTRACT}: 'r = 2 (n.l) n - l'"),
    "mistake:unnormalized-half": (
        "the halfway vector was taken as (l + v) / 2 without normalizing it, so n.h is too small and the "
        "Blinn-Phong highlight is dim and narrow", f"{_CONTRACT}: 'h = normalize(l + v)'"),
    "mistake:clamp-after-pow": (
        "the clamp came after the power, max((r.v)^alpha, 0), so an even exponent turns a negative r.v "
        "(or n.h) into a second, spurious highlight", f"{_CONTRACT}: 'max(r.v, 0)^alpha'"),
    "mistake:light-in-world": (
        "the lights' world-space positions and directions were used as coordinates of the lighting space "
        "(eye or object) without carrying them there", f"{_CONTRACT}: 'position = ... (world space)' and "
        "[render] space in scene-format.md, Schema"),
    "mistake:no-attenuation": (
        "point and spot lights were not attenuated with distance (A = 1), so they are too bright",
        f"{_CONTRACT}: 'A = 1 / (a + b d + c d^2)'"),
    "mistake:viewer-at-origin": (
        "the local viewer was taken at the origin of the lighting space (v = normalize(-p)), which is the "
        "camera only in eye space", f"{_CONTRACT}: 'Local viewer: v = normalize(e - p)'"),
    "mistake:gl-vertex-clamp": (
        "each Gouraud vertex colour was clamped to [0, 1] before interpolating (OpenGL's default), which "
        "flattens bright highlights", "scene-format.md, Conventions: 'Gouraud vertex colors are "
        "interpolated unclamped'"),
    "mistake:no-srgb": (
        "the image was written with linear values where the scene asks for the sRGB curve, so it is too "
        "dark", "scene-format.md, Conventions: 'with the sRGB curve applied first when [image].transfer = "
        "\"srgb\"'"),
    "transfer=srgb": (
        "the image was written with the sRGB curve where the scene's transfer is linear, so it is too "
        "bright", "scene-format.md, Conventions and [image] transfer"),
    "samples=1": ("the image has one sample per pixel where the scene asks for N x N supersampling, so its "
                  "edges are jagged", "scene-format.md, Conventions: 'With samples = N, each pixel is the mean "
                  "of an N x N grid of samples'"),
    "shading=flat": ("the image is shaded flat: one colour per triangle",
                     f"{_CONTRACT}: 'Shading decides where this is evaluated', flat"),
    "shading=gouraud": ("the image is Gouraud-shaded: lit at the vertices, colours interpolated",
                        f"{_CONTRACT}: 'Shading decides where this is evaluated', gouraud"),
    "shading=phong": ("the image is Phong-shaded: lit at every pixel with the interpolated normal",
                      f"{_CONTRACT}: 'Shading decides where this is evaluated', phong"),
    "lighting=phong": ("the highlight is Phong's max(r.v, 0)^alpha, not Blinn-Phong's n.h",
                       f"{_CONTRACT}: specular_i, lighting = \"phong\""),
    "lighting=blinn-phong": ("the highlight is Blinn-Phong's max(n.h, 0)^alpha', not Phong's r.v",
                             f"{_CONTRACT}: specular_i, lighting = \"blinn-phong\""),
    "viewer=local": ("v points to the eye from each point (a local viewer), not along one direction",
                     f"{_CONTRACT}: 'Local viewer: v = normalize(e - p)'"),
    "viewer=infinite": ("v is one direction for every point (an infinite viewer), not towards the eye",
                        f"{_CONTRACT}: 'Infinite viewer: v = -(view direction)'"),
    "flat_normal=face": ("flat shading lit with the face normal at the centroid",
                         f"{_CONTRACT}: flat, 'face'"),
    "flat_normal=provoking": ("flat shading took the last vertex's colour (OpenGL's GL_FLAT), not the "
                              "face normal at the centroid", f"{_CONTRACT}: flat, 'provoking'"),
    "blinn_exponent=same": ("Blinn-Phong used the shininess itself as its exponent",
                            "scene-format.md, Schema: [render] blinn_exponent"),
    "blinn_exponent=matched": ("Blinn-Phong used 4 x shininess as its exponent (matched to Phong's "
                               "highlight size)", "scene-format.md, Schema: [render] blinn_exponent; "
                               "teaching.md, The probe"),
}


# --- variants ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Variant:
    """One way an image can differ from the contract: [render] fields replaced, mistakes made, and
    the output transfer (None: the scene's, or "linear" under no-srgb)."""

    name: str
    render: tuple[tuple[str, Any], ...] = ()
    mistakes: tuple[str, ...] = ()
    transfer: str | None = None
    #: [image] fields replaced
    image: tuple[tuple[str, Any], ...] = ()

    @property
    def parts(self) -> int:
        return self.name.count("+") + 1

    def combine(self, other: "Variant") -> "Variant | None":
        """Both variants at once, or None where they set one field two ways (or repeat a part)."""
        mine, theirs = dict(self.render), dict(other.render)
        if any(k in mine for k in theirs) or set(self.mistakes) & set(other.mistakes):
            return None
        if (self.transfer is not None and other.transfer is not None) or (self.image and other.image):
            return None
        return Variant(f"{self.name}+{other.name}", self.render + other.render, self.mistakes + other.mistakes,
                       self.transfer or other.transfer, self.image + other.image)

    def scene(self, scene: Scene) -> Scene:
        rs = dataclasses.replace(scene.render, **dict(self.render),
                                 mistakes=tuple(scene.render.mistakes) + self.mistakes)
        return dataclasses.replace(scene, render=rs, image=dataclasses.replace(scene.image, **dict(self.image)))


def _frame_is_similarity(m3: np.ndarray) -> bool:
    """Whether a 3x3 matrix is a rotation times a uniform scale (M^T M = c I): then its inverse
    transpose is a multiple of itself and normals-by-model-matrix cannot change a normal."""
    g = m3.T @ m3
    c = np.trace(g) / 3.0
    return bool(np.allclose(g, c * np.eye(3), rtol=0, atol=1e-9 * max(c, 1e-300)))


def _model_frames(scene: Scene) -> list[np.ndarray]:
    from .. import transforms as tf
    view = tf.view_from_world(scene.camera)
    space = scene.render.space
    out = []
    for obj in scene.objects:
        model = tf.world_from_object(obj)
        out.append(model if space == "world" else view @ model)
    return out


def _has_attenuation(scene: Scene) -> bool:
    return any(li.type != "directional" and tuple(li.attenuation) != (1.0, 0.0, 0.0) for li in scene.lights)


def _light_frame_not_world(scene: Scene) -> bool:
    from .. import transforms as tf
    space = scene.render.space
    if space == "world" or not scene.lights:
        return False
    if space == "object":
        return any(not np.allclose(tf.world_from_object(o), np.eye(4)) for o in scene.objects)
    return not np.allclose(tf.view_from_world(scene.camera), np.eye(4))


#: when each mistake can change the image (the table of teaching.md); a variant that applies is
#: still dropped when its image is the reference's to the byte
APPLIES = {
    "normals-by-model-matrix": lambda s: s.render.space != "object"
    and (s.render.shading != "flat" or s.render.flat_normal == "provoking")
    and any(not _frame_is_similarity(m[:3, :3]) for m in _model_frames(s)),
    "no-renormalize": lambda s: s.render.shading == "phong",
    "no-specular-guard": lambda s: bool(s.lights),
    "unclamped-diffuse": lambda s: bool(s.lights),
    "reflect-sign": lambda s: s.render.lighting == "phong" and bool(s.lights),
    "unnormalized-half": lambda s: s.render.lighting == "blinn-phong" and bool(s.lights),
    "clamp-after-pow": lambda s: bool(s.lights),
    "light-in-world": _light_frame_not_world,
    "no-attenuation": _has_attenuation,
    "viewer-at-origin": lambda s: s.render.viewer == "local" and s.render.space != "eye" and bool(s.lights),
    "gl-vertex-clamp": lambda s: s.render.shading == "gouraud",
    "no-srgb": lambda s: s.image.transfer == "srgb",
}


def candidates(scene: Scene) -> list[Variant]:
    """The single variants that apply to the scene (before dropping those identical to the reference)."""
    rs = scene.render
    out = [Variant(f"mistake:{m}", mistakes=(m,)) for m in MISTAKES
           if m not in rs.mistakes and APPLIES[m](scene)]
    for field, values in (("shading", SHADINGS), ("lighting", LIGHTINGS), ("viewer", VIEWERS),
                          ("flat_normal", FLAT_NORMALS), ("blinn_exponent", BLINN_EXPONENTS)):
        for value in values:
            if value == getattr(rs, field):
                continue
            v = Variant(f"{field}={value}", ((field, value),))
            # flat_normal acts only under flat shading, blinn_exponent only under Blinn-Phong:
            # elsewhere they come with the setting that makes them act (one choice of the student)
            if field == "flat_normal" and rs.shading != "flat":
                v = Variant(f"shading=flat+{v.name}", (("shading", "flat"), (field, value)))
            if field == "blinn_exponent" and rs.lighting != "blinn-phong":
                v = Variant(f"lighting=blinn-phong+{v.name}", (("lighting", "blinn-phong"), (field, value)))
            out.append(v)
    if scene.image.transfer == "linear":
        out.append(Variant("transfer=srgb", transfer="srgb"))
    if scene.image.samples > 1:
        out.append(Variant("samples=1", image=(("samples", 1),)))
    return out


# --- images -----------------------------------------------------------------------------------

def read_image(path: str, scene: Scene) -> np.ndarray:
    """The image at path as (H, W, 3) uint8, checked against the scene's size (see the module doc)."""
    from PIL import Image
    try:
        im = Image.open(path)
        w, h = im.size
        if (w, h) != (scene.image.width, scene.image.height):     # before decoding: no bomb is decoded
            raise ShadelabError(f"the image is {w}x{h} but the scene renders {scene.image.width}x"
                                f"{scene.image.height} ([image] width, height); render at the scene's size",
                                file=path, field="size")
        im.load()
    except ShadelabError:
        raise
    except FileNotFoundError:
        raise ShadelabError("no such file", file=path) from None
    except IsADirectoryError:
        raise ShadelabError("is a folder, not an image", file=path) from None
    except Exception as e:  # noqa: BLE001 - Pillow's decoders fail in many ways on broken files
        raise ShadelabError(f"cannot read the image: {type(e).__name__}: {e}", file=path) from None
    mode = im.mode
    bg = _background_bytes(scene).astype(np.float64)
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        a = np.asarray(im).astype(np.float64)
        if a.min() < 0 or a.max() > 65535:
            raise ShadelabError("a 32-bit integer image; expected 8- or 16-bit RGB or grey", file=path,
                                field="image")
        rgb = np.repeat(np.floor(a / 257.0 + 0.5)[..., None], 3, axis=2)
    elif mode in ("1", "L", "P", "RGB", "RGBA", "LA", "PA", "La", "RGBa", "RGBX", "YCbCr"):
        if mode == "P":
            im = im.convert("RGBA" if "transparency" in im.info else "RGB")
        elif mode == "1":
            im = im.convert("L")
        elif mode in ("La", "RGBa"):
            im = im.convert("RGBA")
        elif mode in ("RGBX", "YCbCr"):
            im = im.convert("RGB")
        elif mode == "PA":
            im = im.convert("RGBA")
        a = np.asarray(im).astype(np.float64)
        if a.ndim == 2:
            a = a[..., None]
        alpha = None
        if a.shape[2] in (2, 4):
            alpha, a = a[..., -1:] / 255.0, a[..., :-1]
        rgb = np.repeat(a, 3, axis=2) if a.shape[2] == 1 else a
        if alpha is not None and np.any(alpha < 1.0):
            rgb = np.floor(rgb * alpha + bg * (1.0 - alpha) + 0.5)
    else:
        raise ShadelabError(f"image mode {mode} has no RGB meaning here; save it as an 8-bit RGB PNG",
                            file=path, field="image")
    return np.ascontiguousarray(rgb.astype(np.uint8))


def _background_bytes(scene: Scene) -> np.ndarray:
    from ..conventions import to_png_bytes
    bg = np.clip(np.asarray(scene.image.background, np.float64), 0.0, 1.0)
    return to_png_bytes(bg.reshape(1, 1, 3), scene.image.transfer).reshape(3)


# --- grading ----------------------------------------------------------------------------------

@dataclass
class Score:
    name: str
    frac_off: float
    mean_abs: float
    coverage_mismatch: float = 0.0

    @property
    def within(self) -> bool:
        """The image passes against this variant."""
        return self.frac_off <= MAX_FRAC_OFF and self.coverage_mismatch <= MAX_COVERAGE

    @property
    def key(self):
        return (self.frac_off, self.mean_abs, self.name.count("+"))


@dataclass
class Result:
    passed: bool
    frac_off: float
    coverage_mismatch: float
    diagnosis: list[Score]
    #: the best variant comes within the tolerance
    explained: bool

    def as_json(self) -> dict:
        return {"pass": self.passed, "frac_off": self.frac_off, "coverage_mismatch": self.coverage_mismatch,
                "diagnosis": [{"name": s.name, "frac_off": s.frac_off} for s in self.diagnosis]}


class Grader:
    """The reference and every variant of one scene, rendered once (in this process, with the kernels
    compiled once) and kept, to grade any number of images against them.

    reference: (H, W, 3) uint8, the PNG shadelab writes; covered: (H, W) bool, a triangle covers some
    sample of the pixel; background: (3,) uint8.
    """

    def __init__(self, scene: Scene):
        from ..conventions import output_transfer, to_png_bytes
        from ..pipeline import render
        self.scene = scene
        self._render, self._to_png, self._output_transfer = render, to_png_bytes, output_transfer
        self._images: dict[Variant, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._singles: list[Variant] | None = None
        self.reference, self.background, self.covered = self._variant(Variant("reference"))

    def _coverage(self, scene: Scene, linear: np.ndarray) -> np.ndarray:
        """(H, W) bool: a triangle covers some sample of the pixel, from a second render on another
        background (pixel(B) = c X + (1 - c) B, so pixel(B1) - pixel(B2) = (1 - c) (B1 - B2))."""
        b1 = np.clip(np.asarray(scene.image.background, np.float64), 0.0, 1.0)
        b2 = np.where(b1 > 0.5, 0.0, 1.0)          # at least 0.5 away in every channel
        other = self._render(dataclasses.replace(scene, image=dataclasses.replace(scene.image, background=tuple(b2))))
        k = int(np.argmax(np.abs(b1 - b2)))
        uncovered = (linear[..., k].astype(np.float64) - other[..., k]) / (b1[k] - b2[k])   # 1 - c
        return uncovered < 1.0 - 1e-4

    @staticmethod
    def _image_key(sc: Scene) -> tuple:
        """What the linear image depends on: the scene but the output-only mistake no-srgb."""
        mistakes = tuple(m for m in sc.render.mistakes if m != "no-srgb")
        return (dataclasses.replace(sc.render, mistakes=mistakes), sc.image, sc.camera, sc.lights, sc.objects)

    def image(self, v: Variant) -> np.ndarray:
        """The PNG bytes of variant v, (H, W, 3) uint8 (rendered once)."""
        return self._variant(v)[0]

    def _variant(self, v: Variant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(the PNG bytes of v, its background's bytes (3,), its coverage (H, W) bool), made once: the
        transfer variants write the background with another curve; only the reference and variants
        that change [image] (samples=1) have a coverage of their own, the rest share the reference's."""
        if v not in self._images:
            sc = v.scene(self.scene)
            transfer = v.transfer or self._output_transfer(sc)
            bg = np.clip(np.asarray(sc.image.background, np.float64), 0.0, 1.0).reshape(1, 1, 3)
            key = self._image_key(sc)
            if self._images and key == self._reference_key:     # another transfer of the reference's image
                linear = self._reference_linear
            else:
                linear = self._render(sc)
            if not self._images:
                self._reference_key, self._reference_linear = key, linear
            covered = self._coverage(sc, linear) if (v.image or not self._images) else self.covered
            self._images[v] = (self._to_png(linear, transfer), self._to_png(bg, transfer).reshape(3), covered)
        return self._images[v]

    def score(self, image: np.ndarray, v: Variant) -> Score:
        """How well variant v explains the image."""
        return Score(v.name, *self.compare(image, self.image(v)), self.coverage_mismatch(image, v))

    def singles(self) -> list[Variant]:
        """The variants that apply and whose image is not the reference's."""
        if self._singles is None:
            self._singles = []
            for v in candidates(self.scene):
                try:
                    image = self.image(v)
                except ShadelabError:       # a variant the scene cannot be rendered with: it explains nothing
                    continue
                if not np.array_equal(image, self.reference):
                    self._singles.append(v)
        return self._singles

    def compare(self, image: np.ndarray, against: np.ndarray) -> tuple[float, float]:
        """(frac_off, mean_abs) of image against one rendering: the fraction of pixels with a channel more
        than 2/255 off, and the mean absolute difference in 8-bit levels."""
        d = np.abs(image.astype(np.int16) - against.astype(np.int16))
        return float(np.mean(d.max(axis=2) > MAX_LEVELS)), float(d.mean())

    def coverage_mask(self, image: np.ndarray, v: Variant | None = None) -> np.ndarray:
        """(H, W) bool: the pixels whose coverage differs (the rule in the module docstring), against
        the reference or variant v (its image, background bytes and coverage)."""
        reference, background, covered = self._variant(v or Variant("reference"))
        img_bg = np.all(image == background, axis=2)
        ref_bg = np.all(reference == background, axis=2)
        return (covered & img_bg & ~ref_bg) | (~covered & ~img_bg)

    def coverage_mismatch(self, image: np.ndarray, v: Variant | None = None) -> float:
        """The fraction of pixels whose coverage differs (coverage_mask)."""
        return float(np.mean(self.coverage_mask(image, v)))

    def grade(self, image: np.ndarray, diagnose: bool = True) -> Result:
        """Grade an (H, W, 3) uint8 image of the scene: the verdict, and on fail the diagnosis."""
        frac_off, _ = self.compare(image, self.reference)
        cov = self.coverage_mismatch(image)
        cov_ok = cov <= MAX_COVERAGE
        passed = frac_off <= MAX_FRAC_OFF and cov_ok
        if passed or not diagnose:
            return Result(passed, frac_off, cov, [], False)
        singles = self.singles()
        scores = {v: self.score(image, v) for v in singles}
        ranked = sorted(singles, key=lambda v: scores[v].key)
        if not (ranked and scores[ranked[0]].within):
            for seed in ranked[:PAIR_SEEDS]:
                for other in ranked:
                    pair = seed.combine(other) if singles.index(seed) < singles.index(other) else other.combine(seed)
                    if pair is None or pair in scores:
                        continue
                    try:
                        scores[pair] = self.score(image, pair)
                    except ShadelabError:
                        continue
                if any(sc.within for sc in scores.values()):
                    break           # this seed's pairs explain the image; the later seeds are worse singles
        diagnosis = sorted(scores.values(), key=lambda s: s.key)
        explained = bool(diagnosis) and diagnosis[0].within
        return Result(False, frac_off, cov, diagnosis, explained)


# --- the difference image -----------------------------------------------------------------------

#: heat-map stops: (8-bit level of the largest channel difference, RGB)
_HEAT = ((0, (0, 0, 0)), (2, (40, 40, 90)), (3, (120, 0, 160)), (8, (220, 30, 30)), (32, (255, 170, 0)),
         (128, (255, 255, 220)))
_COVERAGE_COLOUR = (0, 220, 220)


def heat(levels: np.ndarray) -> np.ndarray:
    """(H, W) largest channel difference in 8-bit levels -> (H, W, 3) uint8 heat colours: black at 0,
    dark blue up to the tolerance (2), then purple, red, orange, white (log-spaced stops)."""
    x = np.log1p(np.asarray(levels, np.float64))
    stops = np.log1p(np.array([s for s, _ in _HEAT], np.float64))
    cols = np.array([c for _, c in _HEAT], np.float64)
    out = np.stack([np.interp(x, stops, cols[:, k]) for k in range(3)], axis=-1)
    out[np.asarray(levels) > MAX_LEVELS] = np.maximum(out[np.asarray(levels) > MAX_LEVELS], (90, 0, 120))
    return out.astype(np.uint8)


def difference_image(grader: Grader, image: np.ndarray, title: str = "") -> np.ndarray:
    """reference | image | heat map of the difference (coverage mismatches in cyan), titled, with a
    legend of the heat colours under them: (H', W', 3) uint8."""
    from PIL import Image, ImageDraw
    ref = grader.reference
    levels = np.abs(image.astype(np.int16) - ref.astype(np.int16)).max(axis=2)
    hm = heat(levels)
    hm[grader.coverage_mask(image)] = _COVERAGE_COLOUR
    h, w = ref.shape[:2]
    zoom = max(1, -(-160 // w))                  # panels at least 160 px wide, so the labels fit
    panels = [np.repeat(np.repeat(p, zoom, 0), zoom, 1) for p in (ref, image, hm)]
    pw, ph, gap, top, legend = w * zoom, h * zoom, 6, 16, 44
    W = 3 * pw + 2 * gap
    canvas = Image.new("RGB", (W, top + ph + legend), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for i, (p, label) in enumerate(zip(panels, ("reference (shadelab)", "image", "difference"))):
        canvas.paste(Image.fromarray(p, "RGB"), (i * (pw + gap), top))
        draw.text((i * (pw + gap) + 2, 2), label, fill=(0, 0, 0))
    y = top + ph + 6
    bar_w = min(W - 120, 360)
    ramp = np.linspace(0, np.log1p(255), bar_w)
    bar = heat(np.expm1(ramp))[None].repeat(10, 0)
    canvas.paste(Image.fromarray(np.ascontiguousarray(bar), "RGB"), (2, y))
    for lv in (0, 2, 8, 32, 128, 255):
        x = 2 + int(round(np.log1p(lv) / np.log1p(255) * (bar_w - 1)))
        draw.line([(x, y + 10), (x, y + 13)], fill=(0, 0, 0))
        draw.text((min(x, 2 + bar_w - 18), y + 14), str(lv), fill=(0, 0, 0))
    draw.text((2, y + 26), "largest channel difference, levels of 255 (pass: at most 2)", fill=(0, 0, 0))
    cx = 2 + bar_w + 12
    draw.rectangle([cx, y, cx + 10, y + 10], fill=_COVERAGE_COLOUR)
    draw.text((cx + 14, y), "coverage", fill=(0, 0, 0))
    draw.text((cx + 14, y + 11), "differs", fill=(0, 0, 0))
    if title:
        draw.text((cx, y + 26), title[:40], fill=(0, 0, 0))
    return np.asarray(canvas)


# --- the report ---------------------------------------------------------------------------------

def _pct(x: float) -> str:
    return f"{100 * x:.2f} %"


def explain(name: str) -> str:
    """One sentence for a variant (for a pair or a composite, each part's), with where the course
    explains it."""
    parts = []
    for part in name.split("+"):
        what, where = EXPLAIN.get(part, (part, "scene-format.md"))
        parts.append(f"{what} (course: {where})")
    return "; and ".join(parts) + "."


def report(path: str, result: Result) -> str:
    """The text report of one image."""
    verdict = "PASS" if result.passed else "FAIL"
    lines = [f"{path}: {verdict}",
             f"  pixels off by more than 2/255: {_pct(result.frac_off):>8}  (pass: at most {_pct(MAX_FRAC_OFF)})",
             f"  coverage differs:              {_pct(result.coverage_mismatch):>8}  (pass: at most "
             f"{_pct(MAX_COVERAGE)})"]
    if result.passed:
        return "\n".join(lines)
    if not result.diagnosis:
        lines.append("diagnosis: no variant applies to this scene")
        return "\n".join(lines)
    lines.append("diagnosis, best first (remaining = pixels still off against that variant):")
    for i, s in enumerate(result.diagnosis[:SHOWN], 1):
        lines.append(f"  {i}. {s.name}  remaining {_pct(s.frac_off)}: {explain(s.name)}")
    best = result.diagnosis[0]
    if result.explained:
        lines.append(f"=> {best.name} explains the image.")
    elif best.coverage_mismatch > MAX_COVERAGE:
        lines.append("=> none of the known mistakes (the coverage differs: the background, geometry or camera is not "
                     "the scene's).")
    else:
        lines.append(f"=> none of the known mistakes (the closest, {best.name}, leaves "
                     f"{_pct(best.frac_off)} of the pixels off).")
    return "\n".join(lines)
