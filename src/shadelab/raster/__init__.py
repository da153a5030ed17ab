"""Rasterization: clip-space triangles -> Fragments (the contract between raster and shading)."""
