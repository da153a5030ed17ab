"""Lights packed into float64 rows for the kernels, carried into a lighting frame.

The only switch on light type is ``kernels.incident``, which reads these rows (the layout is
defined there, beside it).
A row (LIGHT_FIELDS floats), all vectors in the frame the lighting is evaluated in:
  TYPE (0 directional, 1 point, 2 spot), POS xyz, DIR xyz (unit, the way the light
  travels), AMB rgb (L_a), DIF rgb (L_d), SPE rgb (L_s), ATT (a, b, c),
  COS_CUTOFF (cos of the cone half-angle; -2 = no cone), SPOT_EXP.
"""
from __future__ import annotations

import math

import numpy as np

from .kernels import (AMB, ATT, COS_CUTOFF, DIF, DIR, DIRECTIONAL, LIGHT_FIELDS, POINT, POS, SPE, SPOT,  # noqa: F401
                      SPOT_EXP, TYPE)
_TYPES = {"directional": DIRECTIONAL, "point": POINT, "spot": SPOT}


def pack_lights_world(lights) -> np.ndarray:
    """(L, LIGHT_FIELDS) rows in world space from scene.Light objects."""
    out = np.zeros((len(lights), LIGHT_FIELDS))
    for i, lt in enumerate(lights):
        row = out[i]
        row[TYPE] = _TYPES[lt.type]
        if lt.position is not None:
            row[POS:POS + 3] = lt.position
        if lt.direction is not None:
            d = np.asarray(lt.direction, np.float64)
            row[DIR:DIR + 3] = d / np.linalg.norm(d)
        row[AMB:AMB + 3], row[DIF:DIF + 3], row[SPE:SPE + 3] = lt.ambient, lt.diffuse, lt.specular
        row[ATT:ATT + 3] = lt.attenuation
        cutoff = lt.spot_cutoff if lt.type == "spot" else 180.0
        row[COS_CUTOFF] = -2.0 if cutoff >= 180.0 else math.cos(math.radians(cutoff))
        row[SPOT_EXP] = lt.spot_exponent
    return out


def lights_to_frame(rows_world: np.ndarray, frame_from_world: np.ndarray) -> np.ndarray:
    """Carry light rows into a frame: positions as points, directions as vectors (renormalized)."""
    out = rows_world.copy()
    if len(out) == 0:
        return out
    lin = frame_from_world[:3, :3]
    out[:, POS:POS + 3] = rows_world[:, POS:POS + 3] @ lin.T + frame_from_world[:3, 3]
    d = rows_world[:, DIR:DIR + 3] @ lin.T
    n = np.linalg.norm(d, axis=1, keepdims=True)
    out[:, DIR:DIR + 3] = np.where(n > 0, d / np.where(n > 0, n, 1), 0.0)
    return out
