"""Where each shading mode evaluates the lighting, in kernels.py:

- flat: once per face (kernels.light_points: the face normal at the centroid, or the provoking =
  last vertex), the pixels take the face's colour;
- gouraud: once per vertex (kernels.light_points), the parts interpolated per pixel;
- phong: once per pixel (kernels.sample_color -> surface_terms) with the interpolated,
  renormalized normal and position.

kernels.sample_color is the one pixel path of each mode.  This module names the pieces that other
code (the OpenGL backend) uses.
"""
from __future__ import annotations

from .kernels import resolve, sample_texture, tangent_frame  # noqa: F401
