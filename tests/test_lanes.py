"""shadelab.lanes: plain Gouraud colours in SIMD lanes are the scalar expressions' bits; block maxima."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from shadelab.conventions import HALF, SUBPIXEL
from shadelab.lanes import PLANES, ROW, block_max, color4, keep_planes, row8
from shadelab.raster.kernels import BLOCK


@njit(cache=True)
def _scalar(pl, pa, x, y, final):
    """The scalar code's colour (tiles before lanes): planes c + x u + y v, / the denominator, clamp."""
    u = x * SUBPIXEL + HALF - pl[0]
    v = y * SUBPIXEL + HALF - pl[1]
    r = 1.0 / (pl[2] + pl[3] * u + pl[4] * v)
    c = ((pa[0] + pa[1] * u + pa[2] * v) * r, (pa[3] + pa[4] * u + pa[5] * v) * r,
         (pa[6] + pa[7] * u + pa[8] * v) * r)
    if final:
        c = (min(max(c[0], 0.0), 1.0), min(max(c[1], 0.0), 1.0), min(max(c[2], 0.0), 1.0))
    return np.float32(c[0]), np.float32(c[1]), np.float32(c[2])


@njit(cache=True)
def _both(P, A, xs, ys, final, lanes4, lanes8, scalar):
    """Per case k: kept row from P[k] (bary_planes' first 5) and A[k] (9 colour planes); ROW pixels
    from (xs[k], ys[k]) by color4 (lanes4), row8 (lanes8) and _scalar."""
    kept = np.full((3, PLANES), np.nan)
    for k in range(P.shape[0]):
        s = k % 3
        pl = (P[k, 0], P[k, 1], P[k, 2], P[k, 3], P[k, 4])
        pa = (A[k, 0], A[k, 1], A[k, 2], A[k, 3], A[k, 4], A[k, 5], A[k, 6], A[k, 7], A[k, 8])
        keep_planes(kept, s, pl, pa)
        row8(kept, s, xs[k], ys[k], final, lanes8[k].reshape(-1), 0)
        for i in range(ROW):
            u = (xs[k] + i) * SUBPIXEL + HALF - kept[s, 0]
            v = ys[k] * SUBPIXEL + HALF - kept[s, 1]
            lanes4[k, i, 0], lanes4[k, i, 1], lanes4[k, i, 2] = color4(kept, s, u, v, final)
            scalar[k, i, 0], scalar[k, i, 1], scalar[k, i, 2] = _scalar(pl, pa, xs[k] + i, ys[k], final)


@pytest.mark.parametrize("final", [True, False])
def test_lanes_give_the_scalar_bits(final):
    rng = np.random.default_rng(7)
    n = 4000
    P = rng.normal(size=(n, 5)) * np.array([2e5, 2e5, 1e4, 3.0, 3.0])
    P[:, 2] = np.abs(P[:, 2]) + 50.0
    # colour planes scaled so that the colours fall around [0, 1] (some clamped), a few huge, a few NaN
    A = rng.normal(size=(n, 9)) * P[:, 2:3] * np.array([1.0, 1e-4, 1e-4] * 3)
    A[::13] *= 1e6
    A[::17, 4] = np.nan
    xs, ys = rng.integers(0, 4096, n), rng.integers(0, 4096, n)
    got4, got8, want = (np.zeros((n, ROW, 3), np.float32) for _ in range(3))
    _both(P, A, xs, ys, final, got4, got8, want)
    assert np.array_equal(got4.view(np.uint32), want.view(np.uint32))
    assert np.array_equal(got8.view(np.uint32), want.view(np.uint32))
    inside = (want > 0.01) & (want < 0.99)
    assert inside.mean() > 0.2 and np.isnan(want).any()
    if final:
        assert ((want == 0) | (want == 1)).mean() > 0.1
    else:
        assert (np.abs(want) > 1.5).mean() > 0.05


def test_row8_writes_its_eight_pixels_only():
    kept = np.zeros((1, PLANES))
    keep_planes(kept, 0, (0.0, 0.0, 1.0, 0.0, 0.0), (0.25, 0.0, 0.0, 0.5, 0.0, 0.0, 0.75, 0.0, 0.0))
    out = np.full((4 + ROW) * 3, -7.0, np.float32)
    _row8_at(kept, out, 2)
    px = out.reshape(-1, 3)
    assert np.all(px[:2] == -7) and np.all(px[2 + ROW:] == -7)
    assert np.array_equal(px[2:2 + ROW], np.tile(np.float32([0.25, 0.5, 0.75]), (ROW, 1)))


@njit(cache=True)
def _row8_at(kept, out, pixel):
    row8(kept, 0, 5, 9, True, out, pixel)


def test_plain_gouraud_tiles_give_the_same_bits_with_and_without_the_row_test():
    # tiles._plain_gouraud_pixels on every tile of a frame, block rows that one triangle covers whole
    # coloured 8 at a time (row8) or pixel by pixel (color4): the same bits, and both paths taken
    from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
    from shadelab.pipeline import light_stage
    from shadelab.prepare import prepare
    from shadelab.raster.kernels import setup_and_bin
    from shadelab.workspace import fresh
    obj = Object(primitive="sphere", params=(("rings", 12), ("segments", 24)), rotate=(20, 30, 0),
                 material=Material(specular=(0.6, 0.6, 0.6), shininess=30))
    sc = Scene(objects=(obj,), lights=(Light(type="point", position=(2, 2, 3)),), camera=Camera(eye=(0, 0, 2.6)),
               image=ImageSettings(width=150, height=130, background=(0.1, 0.2, 0.3)),
               render=RenderSettings(shading="gouraud"))
    prep = prepare(sc)
    setup = setup_and_bin(prep.clip, prep.faces, prep.width, prep.height, fresh())
    _, front, back = light_stage(prep, summed=True)
    out = {}
    for row_test in (True, False):
        img = np.full((prep.height, prep.width, 3), -1.0, np.float32)
        _every_tile(setup, prep, front, back, row_test, img)
        out[row_test] = img
    assert np.array_equal(out[True].view(np.uint32), out[False].view(np.uint32))
    assert (out[True] >= 0).all() and out[True].max() > 0.3
    whole = _whole_rows(setup, prep.width, prep.height)
    assert 0.2 < whole[0] / whole[1] < 0.9           # rows coloured 8 at a time / covered block rows


def _every_tile(setup, prep, front, back, row_test, img):
    from shadelab.raster.kernels import rasterize_tile
    from shadelab.tiles import _plain_gouraud_pixels
    sv, tv, face, ci, cb, bounds, starts, items, tiles_x, _ = setup
    bg = tuple(float(c) for c in prep.background)
    for k in range(len(starts) - 1):
        x_lo, y_lo, x_hi, y_hi, tri, _ = rasterize_tile(k, tiles_x, prep.width, prep.height, sv, tv, bounds, items,
                                                        starts)
        _plain_gouraud_pixels(tri, face, sv, tv, ci, cb, prep.faces, front, back, prep.face_front, False, bg,
                              x_lo, y_lo, x_hi, y_hi, True, prep.width, img.reshape(-1), row_test)


def _whole_rows(setup, width, height):
    """(block rows one triangle covers whole, block rows with a covered pixel) over the frame."""
    from shadelab.raster.kernels import BW, rasterize_tile
    sv, tv, face, ci, cb, bounds, starts, items, tiles_x, _ = setup
    whole = covered = 0
    for k in range(len(starts) - 1):
        x_lo, y_lo, x_hi, y_hi, tri, _ = rasterize_tile(k, tiles_x, width, height, sv, tv, bounds, items, starts)
        rows = tri.reshape(-1, BW)
        covered += int((rows >= 0).any(axis=1).sum())
        whole += int(((rows == rows[:, :1]) & (rows[:, :1] >= 0)).all(axis=1).sum())
    return whole, covered


@njit(cache=True)
def _block_maxima(depth, out):
    for bn in range(out.shape[0]):
        out[bn] = block_max(depth, bn * BLOCK, BLOCK)


def test_block_max_is_each_blocks_largest_depth():
    rng = np.random.default_rng(4)
    depth = rng.random(64 * BLOCK)
    depth[::7] = np.inf                     # empty pixels
    depth[3 * BLOCK:4 * BLOCK] = np.inf     # an empty block
    depth[5 * BLOCK:6 * BLOCK] = 0.0        # a block at the near plane
    depth[9 * BLOCK + 31] = 2.0             # the largest in a block's last lane, then its first
    depth[10 * BLOCK] = 2.0
    out = np.empty(64)
    _block_maxima(depth, out)
    assert np.array_equal(out, depth.reshape(64, BLOCK).max(1))
