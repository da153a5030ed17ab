"""Conventions, stated once (see the contract, "Conventions").

- Right-handed world; the camera looks down -Z in eye (view) space, +Y up.
- Clip space is OpenGL's: visible when -w <= x, y, z <= w; NDC = clip / w.
- Screen (window) space: x_s = (x_ndc + 1) W / 2, y_s = (1 - y_ndc) H / 2, so image
  row 0 is the top row and pixel (x, y) has its centre at (x + 0.5, y + 0.5).
- Depth: z_win = (z_ndc + 1) / 2 in [0, 1], smaller = nearer; ties keep the earlier triangle.
- Front faces are counter-clockwise as seen by the camera (OpenGL's rule).
- Vertex positions are snapped to 1/SUBPIXEL of a pixel before rasterizing, so
  edge functions are exact integers and the top-left rule is exact.
- Colours are linear RGB; PNG bytes = floor(clamp(c, 0, 1) * 255 + 0.5), after the
  sRGB curve when transfer = "srgb".
"""
from __future__ import annotations

import numpy as np

# compiled into the kernels, so defined beside them (kernels.py: a change there invalidates the cache)
from .kernels import HALF, SUBPIXEL  # noqa: E402,F401  (8 bits of sub-pixel precision; a pixel's centre)


def srgb_encode(c: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1] (IEC 61966-2-1)."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(np.maximum(c, 0.0031308), 1 / 2.4) - 0.055)


def output_transfer(scene) -> str:
    """The transfer curve a scene's image is written with: [image].transfer, or "linear" under the
    classic mistake no-srgb (../shared/spec/teaching.md), which skips the curve at the output only."""
    if "no-srgb" in scene.render.mistakes:
        return "linear"
    return scene.image.transfer


def srgb_decode(t: np.ndarray) -> np.ndarray:
    """sRGB-encoded [0, 1] -> linear [0, 1] (the inverse curve, used on texels)."""
    t = np.asarray(t, np.float64)
    return np.where(t <= 0.04045, t / 12.92, np.power((np.maximum(t, 0.04045) + 0.055) / 1.055, 2.4))


def decode_transfer(texel: np.ndarray, transfer: str) -> np.ndarray:
    """A diffuse map's texel values are decoded by the inverse of the image transfer."""
    return srgb_decode(texel) if transfer == "srgb" else np.asarray(texel, np.float64)


def quantize(c: np.ndarray) -> np.ndarray:
    """[0, 1] floats -> uint8 bytes, round half up after clamping."""
    c = np.asarray(c, np.float64)
    if c.ndim == 0:
        return np.floor(np.clip(c, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return _quantize_in_place(c.copy())


def _quantize_in_place(a: np.ndarray) -> np.ndarray:
    """quantize() of a float64 array the caller owns, in place: the same operations without a
    temporary per step (in a fresh process each new frame-sized temporary costs page faults)."""
    np.clip(a, 0.0, 1.0, out=a)
    a *= 255.0
    a += 0.5
    np.floor(a, out=a)
    return a.astype(np.uint8)


def to_png_bytes(linear: np.ndarray, transfer: str) -> np.ndarray:
    """The final pixel: transfer curve, then quantize.  linear: (H, W, 3) in [0, 1]."""
    a = srgb_encode(linear) if transfer == "srgb" else np.array(linear, np.float64)    # a new array
    if a.ndim == 0:
        return quantize(a)
    return _quantize_in_place(a)
