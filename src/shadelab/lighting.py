"""The lighting equations of the contract live in kernels.py (shade_points and what it calls:
incident, specular_base, power_rows, spot_factor, specular_factor), beside the kernels that compile them in; this module
names them for Python code and for the OpenGL backend, whose GLSL mirrors them.

Material rows (MAT_FIELDS floats): KA rgb, KD rgb, KS rgb, SHININESS (the exponent actually used:
alpha, or 4 alpha for blinn_exponent = "matched"), KE rgb, DIFFUSE_MAP, NORMAL_MAP (texture ids,
-1 = none).  Params (PARAM_FIELDS floats): see kernels.py.
"""
from __future__ import annotations

from .kernels import (ATT_AMBIENT, BLINN, DIFFUSE_MAP, GLOBAL_AMBIENT, KA, KD, KE, KS, LOCAL_VIEWER,  # noqa: F401
                      MAT_FIELDS, NORMAL_MAP, PARAM_FIELDS, SHININESS, incident, power_rows, shade_points,
                      specular_base, specular_factor, spot_factor)
