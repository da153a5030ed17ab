"""Fragments: what a rasterizer hands to shading, for every pixel (or sample).

  face  (H, W) int32   index of the visible triangle in the prepared face list, -1 = none
  bary  (H, W, 3) float32  perspective-correct barycentrics of the pixel centre with
                           respect to that triangle's three vertices (in face order)
  depth (H, W) float32  window depth z_win in [0, 1] (smaller = nearer), 1 where empty

The Numba rasterizer (pipeline.rasterize) and the NumPy reference (raster/reference.py) produce
the same face ids and barycentrics within float32 precision; the OpenGL backend shades on the GPU
and produces none.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Fragments:
    face: np.ndarray
    bary: np.ndarray
    depth: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.face.shape
