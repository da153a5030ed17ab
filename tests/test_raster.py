"""The Numba rasterizer (pipeline.rasterize) against the NumPy reference (raster.reference), the
triangle set-up and binning (pipeline.set_up), and the pixel conventions."""
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from helpers import raster_input, rasterize


def rasterize_reference(clip, faces, width, height):
    return rasterize(clip, faces, width, height, reference=True)


def _random_clip(rng, n_tris, spread=1.5, near_cross=False):
    V = 3 * n_tris
    p = rng.uniform(-spread, spread, (V, 3))
    w = rng.uniform(0.5, 2.0, (V, 1)) if not near_cross else rng.uniform(-0.5, 2.0, (V, 1))
    clip = np.concatenate([p[:, :2] * w, p[:, 2:] * np.abs(w) * 0.8, w], 1)
    faces = np.arange(V).reshape(-1, 3)
    return clip, faces


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("size", [(37, 29), (64, 64)])
def test_fast_matches_reference_on_random_triangles(seed, size):
    rng = np.random.default_rng(seed)
    clip, faces = _random_clip(rng, 40, near_cross=seed % 2 == 1)
    a = rasterize(clip, faces, *size)
    b = rasterize_reference(clip, faces, *size)
    assert np.array_equal(a.face, b.face)
    assert np.allclose(a.bary, b.bary, atol=1e-6)
    assert np.allclose(a.depth, b.depth, atol=1e-6)
    assert (a.face >= 0).sum() > 0


def test_triangles_index_shared_screen_vertices_and_clipped_polygons_their_own_rows():
    # pipeline.set_up: an unclipped triangle's vertex rows are its face's vertices; a clipped face's
    # polygon vertices get rows after the input vertices, and each such row is the snapped point its
    # clip barycentrics give (an independent check of the row bookkeeping, across chunks)
    from shadelab.conventions import SUBPIXEL
    from shadelab.kernels import CLIP_VERTICES, MAX_PIECES
    from shadelab.pipeline import set_up
    from shadelab.workspace import fresh
    rng = np.random.default_rng(3)
    clip, faces = _random_clip(rng, 400, near_cross=True)
    W, H = 90, 70
    sv, tv, face, ci, cb = set_up(raster_input(clip, faces, W, H), fresh())[0]
    used = face >= 0
    plain, clipped = used & (ci < 0), used & (ci >= 0)
    assert plain.sum() > 100 and clipped.sum() > 30
    assert np.array_equal(tv[plain], faces[face[plain]])
    V = len(clip)
    assert (tv[clipped] >= V).all() and len(sv) >= V + ci[clipped].max() // MAX_PIECES * CLIP_VERTICES + \
        CLIP_VERTICES
    p = np.einsum("tqk,tkc->tqc", cb[ci[clipped]], clip[faces[face[clipped]]])     # (n, 3, 4) clip space
    x = np.floor((p[..., 0] / p[..., 3] + 1) * 0.5 * W * SUBPIXEL + 0.5)
    y = np.floor((1 - p[..., 1] / p[..., 3]) * 0.5 * H * SUBPIXEL + 0.5)
    got = sv[tv[clipped]]
    assert np.array_equal(got[..., 0], x) and np.array_equal(got[..., 1], y)
    assert np.allclose(got[..., 3], 1 / p[..., 3], rtol=1e-9)      # (the polygon is clipped by lerps)


def test_tile_lists_are_in_increasing_triangle_order():
    # the depth test keeps the earlier triangle at equal depth by a strict test (kernels.raster_triangle):
    # right only because every tile's list is strictly increasing in t, clipped faces' extra triangles
    # included
    from shadelab.pipeline import set_up
    from shadelab.workspace import fresh
    rng = np.random.default_rng(7)
    clip, faces = _random_clip(rng, 300, near_cross=True)
    screen, bins = set_up(raster_input(clip, faces, 100, 70), fresh())
    assert (screen.clip_index[screen.face >= 0] >= 0).any()
    for k in range(len(bins.starts) - 1):
        lst = bins.items[bins.starts[k]:bins.starts[k + 1]]
        assert np.all(np.diff(lst) > 0)


def test_tile_lists_hold_exactly_the_triangles_whose_box_meets_the_tile():
    # binning (kernels.count_bins, fill_bins, in chunks): against every (tile, triangle) pair worked
    # out from the boxes in NumPy, for runs of small triangles in one tile, runs broken by large ones
    # across tiles, and clipped faces; and every box is the pixel centres' range of its triangle
    from shadelab.conventions import HALF, SUBPIXEL
    from shadelab.kernels import TILE
    from shadelab.pipeline import set_up
    from shadelab.workspace import fresh
    rng = np.random.default_rng(11)
    W, H = 5 * TILE - 7, 3 * TILE + 5
    small = rng.uniform(-0.95, 0.95, (600, 1, 2)) + rng.uniform(-0.01, 0.01, (600, 3, 2))
    small = small[np.argsort(small[:, 0, 0] // 0.2 * 10 + small[:, 0, 1] // 0.3, kind="stable")]  # runs per area
    big = rng.uniform(-1.3, 1.3, (60, 3, 2))
    tris = np.concatenate([small[:250], big[:30], small[250:], big[30:]])
    w = rng.uniform(0.5, 2.0, (len(tris), 3, 1))
    w[::37] = rng.uniform(-0.5, 2.0, (len(w[::37]), 3, 1))        # some faces cross the near plane: clipped
    z = rng.uniform(-0.8, 0.8, (len(tris), 3, 1))
    clip = np.concatenate([tris * w, z * np.abs(w), w], 2).reshape(-1, 4)
    faces = np.arange(len(clip)).reshape(-1, 3)
    screen, bins = set_up(raster_input(clip, faces, W, H), fresh())
    face, ci, bounds, starts, items, tiles_x = screen.face, screen.clip_index, bins.bounds, bins.starts, \
        bins.items, bins.tiles_x
    assert (ci[face >= 0] >= 0).any()
    tiles_y = (H + TILE - 1) // TILE
    assert (bins.tiles_x, bins.tiles_y) == ((W + TILE - 1) // TILE, tiles_y)
    live = (face >= 0) & (bounds[:, 0] <= bounds[:, 1]) & (bounds[:, 2] <= bounds[:, 3])
    xy = screen.sv[screen.tv[live], :2]                                     # (n, 3, 2) sub-pixels
    lo = np.maximum(np.ceil((xy.min(1) - HALF) / SUBPIXEL), 0)
    hi = np.minimum(np.floor((xy.max(1) - HALF) / SUBPIXEL), [W - 1, H - 1])
    assert np.array_equal(bounds[live][:, [0, 2]], lo) and np.array_equal(bounds[live][:, [1, 3]], hi)
    single = live & (bounds[:, 0] // TILE == bounds[:, 1] // TILE) & (bounds[:, 2] // TILE == bounds[:, 3] // TILE)
    assert single.sum() > 400 and (live & ~single).sum() > 30
    for k in range(tiles_x * tiles_y):
        tx, ty = k % tiles_x, k // tiles_x
        meets = live & (bounds[:, 0] // TILE <= tx) & (bounds[:, 1] // TILE >= tx) & \
            (bounds[:, 2] // TILE <= ty) & (bounds[:, 3] // TILE >= ty)
        assert np.array_equal(items[starts[k]:starts[k + 1]], np.flatnonzero(meets)), f"tile {k}"
    assert starts[-1] == len(items)


@pytest.mark.parametrize("seed", range(3))
def test_heavy_overdraw_matches_reference(seed):
    # hundreds of large triangles over one small frame: every pixel is won and lost many times
    rng = np.random.default_rng(100 + seed)
    clip, faces = _random_clip(rng, 400, spread=1.2)
    a = rasterize(clip, faces, 48, 40)
    b = rasterize_reference(clip, faces, 48, 40)
    assert np.array_equal(a.face, b.face)
    assert np.allclose(a.depth, b.depth, atol=1e-6)
    assert (a.face >= 0).mean() > 0.5


def test_shared_edges_claim_each_pixel_once():
    # a fan of triangles around a pixel centre, vertices on pixel centres: every pixel inside exactly once
    W = H = 32
    centre = np.array([16.5, 16.5])
    angles = np.linspace(0, 2 * np.pi, 13)[:-1]
    ring = centre + 10 * np.stack([np.cos(angles), np.sin(angles)], 1)
    ring = np.floor(ring) + 0.5
    pts = np.concatenate([[centre], ring])
    ndc = np.stack([pts[:, 0] / W * 2 - 1, 1 - pts[:, 1] / H * 2], 1)
    clip = np.concatenate([ndc, np.zeros((len(pts), 1)), np.ones((len(pts), 1))], 1)
    faces = np.array([[0, 1 + i, 1 + (i + 1) % 12] for i in range(12)])
    whole = rasterize(clip, faces, W, H).face >= 0
    count = np.zeros((H, W), int)
    for f in faces:
        count += rasterize(clip, f[None], W, H).face >= 0
    assert count.max() == 1
    assert np.array_equal(count == 1, whole)


def test_barycentrics_are_perspective_correct():
    # one triangle with different w: attribute = vertex id weights must reproduce clip-space interpolation
    clip = np.array([[-0.9, -0.9, 0.0, 1.0], [1.8, -1.8, 0.0, 2.0], [0.0, 0.9 * 0.5, 0.0, 0.5]])
    fr = rasterize(clip, np.array([[0, 1, 2]]), 16, 16)
    ys, xs = np.nonzero(fr.face >= 0)
    b = fr.bary[ys, xs].astype(np.float64)
    # interpolate clip coords with b, divide: must land on the pixel centre
    c = b @ clip
    x_ndc, y_ndc = c[:, 0] / c[:, 3], c[:, 1] / c[:, 3]
    assert np.allclose((x_ndc + 1) * 8, xs + 0.5, atol=5e-3)
    assert np.allclose((1 - y_ndc) * 8, ys + 0.5, atol=5e-3)


def test_row_zero_is_the_top_and_pixel_centres():
    # a triangle covering only the upper-left corner in NDC (x < 0, y > 0)
    clip = np.array([[-1.0, 1.0, 0, 1], [0.0, 1.0, 0, 1], [-1.0, 0.0, 0, 1]])
    fr = rasterize(clip, np.array([[0, 1, 2]]), 8, 8)
    cov = fr.face >= 0
    assert cov[0, 0] and not cov[7, 7] and not cov[0, 7]
    # corners (0,0), (4,0), (0,4) in pixels: centres with x + y + 1 < 4 are inside (6); the four on the
    # hypotenuse x + y + 1 = 4 lie on a bottom-right edge and are excluded by the top-left rule
    assert cov.sum() == 6
    assert not any(cov[y, 3 - y] for y in range(4))


def test_near_plane_clipping_keeps_the_visible_part():
    # a triangle crossing the near plane (w from -1 to 2): the part in front still draws
    clip = np.array([[-0.5, -0.5, -2.0, -1.0], [0.5, -0.5, 1.0, 2.0], [0.0, 0.8, 1.0, 2.0]])
    a = rasterize(clip, np.array([[0, 1, 2]]), 32, 32)
    b = rasterize_reference(clip, np.array([[0, 1, 2]]), 32, 32)
    assert (a.face >= 0).sum() > 20
    assert np.array_equal(a.face, b.face)
    assert np.all(a.bary[a.face >= 0] >= -1e-6)


def test_depth_ties_keep_the_earlier_triangle():
    clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [0, 1, 0, 1.0]] * 2)
    fr = rasterize(clip, np.array([[0, 1, 2], [3, 4, 5]]), 16, 16)
    assert set(np.unique(fr.face)) <= {-1, 0}


@pytest.mark.parametrize("first_facing", ["front", "back"])
@pytest.mark.parametrize("back_nearer", [False, True])
def test_depth_ties_keep_the_earlier_triangle_whichever_way_it_faces(first_facing, back_nearer):
    # triangles of either winding, the clockwise ones sometimes nearer: an equal-depth tie goes to the
    # earlier triangle, whichever way either faces
    tri = [[-1, -1, 0.3, 1], [1, -1, 0.3, 1], [0, 1, 0.3, 1.0]]      # counter-clockwise in NDC: front
    corner = [[-1, -1, -0.9, 1], [-1, -0.4, -0.9, 1], [-0.4, -1, -0.9, 1]]    # clockwise, nearer, no tie
    front, back = [[0, 1, 2]], [[0, 2, 1]]
    faces = np.array(front + back if first_facing == "front" else back + front)
    if back_nearer:                 # makes the clockwise group the nearer one on average
        faces = np.concatenate([faces, [[3, 4, 5]]])
    clip = np.array(tri + corner)
    fr = rasterize(clip, faces, 16, 16)
    assert set(np.unique(fr.face)) == ({-1, 0, 2} if back_nearer else {-1, 0})
    assert np.array_equal(fr.face, rasterize_reference(clip, faces, 16, 16).face)


@pytest.mark.parametrize("seed", range(4))
def test_mixed_facing_with_many_exact_ties_matches_reference(seed):
    # flat triangles on a few depth levels, wound either way at random, large ones and small ones
    # : winners decided by (depth, order) whichever way each is wound
    rng = np.random.default_rng(200 + seed)
    n = 300
    centre = rng.uniform(-1.1, 1.1, (n, 1, 2))
    size = np.where(rng.random((n, 1, 1)) < 0.5, 0.02, 0.6)
    xy = centre + size * rng.uniform(-1, 1, (n, 3, 2))
    level = rng.integers(0, 4, (n, 1, 1)) * 0.2 - 0.3
    clip = np.concatenate([xy, np.broadcast_to(level, (n, 3, 1)), np.ones((n, 3, 1))], 2).reshape(-1, 4)
    faces = np.arange(3 * n).reshape(-1, 3)
    a = rasterize(clip, faces, 96, 80)
    b = rasterize_reference(clip, faces, 96, 80)
    assert np.array_equal(a.face, b.face)
    x = xy[:, :, 0], xy[:, :, 1]
    area = (x[0][:, 1] - x[0][:, 0]) * (x[1][:, 2] - x[1][:, 0]) - (x[1][:, 1] - x[1][:, 0]) * (x[0][:, 2] - x[0][:, 0])
    won = np.unique(a.face[a.face >= 0])
    assert (area[won] > 0).any() and (area[won] < 0).any()      # both groups win pixels


def test_thousands_of_small_triangles_in_a_few_tiles_match_reference():
    # long tile lists of small triangles on a few depth levels, some tilted: exact ties and near ties
    rng = np.random.default_rng(9)
    n = 3000
    centre = rng.uniform(-1.0, 1.0, (n, 1, 2))
    xy = centre + 0.05 * rng.uniform(-1, 1, (n, 3, 2))
    zs = rng.integers(0, 3, (n, 1, 1)) * 0.25 + rng.uniform(-0.1, 0.1, (n, 3, 1)) * (rng.random((n, 1, 1)) < 0.5)
    clip = np.concatenate([xy, zs, np.ones((n, 3, 1))], 2).reshape(-1, 4)
    faces = np.arange(3 * n).reshape(-1, 3)
    a = rasterize(clip, faces, 60, 50)
    b = rasterize_reference(clip, faces, 60, 50)
    assert np.array_equal(a.face, b.face)
    assert np.array_equal(a.depth, b.depth)


@pytest.mark.parametrize("behind", [True, False])
def test_small_clockwise_triangles_behind_or_before_a_wall(behind):
    # small clockwise triangles behind a counter-clockwise wall (hidden) or in front of it (drawn):
    # the same winners and depths as the reference either way
    rng = np.random.default_rng(5)
    wall = [[-1.2, -1.2, 0.0, 1], [1.2, -1.2, 0.0, 1], [1.2, 1.2, 0.0, 1], [-1.2, 1.2, 0.0, 1]]
    c = rng.uniform(-0.9, 0.9, (400, 1, 2))
    small = c + np.array([[0, 0], [0, 0.03], [0.03, 0]])                # clockwise in NDC
    z = np.full((400, 3, 1), 0.5 if behind else -0.5)
    pts = np.concatenate([np.array(wall), np.concatenate([small, z, np.ones((400, 3, 1))], 2).reshape(-1, 4)])
    faces = np.concatenate([[[0, 1, 2], [0, 2, 3]], 4 + np.arange(1200).reshape(-1, 3)])
    a = rasterize(pts, faces, 128, 96)
    b = rasterize_reference(pts, faces, 128, 96)
    assert np.array_equal(a.face, b.face)
    assert np.array_equal(a.depth, b.depth)
    assert ((a.face >= 2).sum() == 0) == behind


@pytest.mark.parametrize("gap", [1e-15, 1e-9, 1e-3])
def test_stacked_layers_near_ties_give_the_same_winners(gap):
    # full-frame quads, slightly tilted, a gap apart in depth, drawn in shuffled order: near-ties
    # (1e-15) must be decided pixel by pixel, exactly as the reference decides them
    rng = np.random.default_rng(3)
    layers = rng.permutation(12)
    verts = []
    for k in layers:
        tilt = 0.1 * gap * rng.uniform(-1, 1, 2)        # layers never cross
        for x, y in ((-1.1, -1.1), (1.1, -1.1), (1.1, 1.1), (-1.1, 1.1)):
            verts.append([x, y, 0.2 + k * gap + tilt[0] * x + tilt[1] * y, 1.0])
    faces = np.array([[4 * i, 4 * i + 1, 4 * i + 2] if j == 0 else [4 * i, 4 * i + 2, 4 * i + 3]
                      for i in range(len(layers)) for j in range(2)])
    a = rasterize(np.array(verts), faces, 70, 45)
    b = rasterize_reference(np.array(verts), faces, 70, 45)
    assert np.array_equal(a.face, b.face)
    assert np.array_equal(a.depth, b.depth)
    assert (a.face >= 0).all()
    if gap >= 1e-9:             # far above rounding: the nearest layer (k = 0) wins every pixel
        assert set(np.unique(a.face // 2)) == {int(np.argmin(layers))}


@pytest.mark.parametrize("tiles_x, tiles_y", [(1, 1), (3, 5), (32, 32), (7, 2)])
@pytest.mark.parametrize("threads", [1, 2, 3, 16])
def test_tile_order_interleaves_rows_and_covers_every_tile_once(tiles_x, tiles_y, threads):
    from shadelab.pipeline import tile_order
    order = tile_order(tiles_x, tiles_y, threads)
    assert order.shape[0] == threads and order.dtype == np.int64
    tiles = order[order >= 0]                   # the runs, in order, without their padding
    assert sorted(tiles.tolist()) == list(range(tiles_x * tiles_y))
    for first, run in enumerate(order):
        pad = run < 0
        assert not pad.any() or pad[np.argmax(pad):].all()          # padding only at the end
        # worker `first`'s run: rows first, first + threads, ..., each left to right
        rows = list(range(first, tiles_y, threads))
        assert run[~pad].tolist() == [r * tiles_x + x for r in rows for x in range(tiles_x)]
    if threads == 1:
        assert np.array_equal(order[0], np.arange(tiles_x * tiles_y))

@given(data=st.data())
def test_property_fast_equals_reference_on_any_triangles(data):
    # hypothesis: any frame size, triangle count, spread (off-screen, guard band), w of either sign
    # (near/far clipping), depth levels with exact ties, and faces sharing vertices
    W = data.draw(st.integers(1, 140), label="width")
    H = data.draw(st.integers(1, 100), label="height")
    n = data.draw(st.integers(1, 60), label="triangles")
    seed = data.draw(st.integers(0, 2 ** 32 - 1), label="seed")
    spread = data.draw(st.sampled_from([0.5, 1.5, 40.0]), label="spread")
    rng = np.random.default_rng(seed)
    V = data.draw(st.integers(3, 3 * n), label="vertices")
    p = rng.uniform(-spread, spread, (V, 2))
    w = rng.uniform(-0.5, 2.0, (V, 1)) if data.draw(st.booleans(), label="clip") else rng.uniform(0.5, 2.0, (V, 1))
    z = np.round(rng.uniform(-1.2, 1.2, (V, 1)), 1)                     # few depth levels: ties
    clip = np.concatenate([p * w, z * np.abs(w), w], 1)
    faces = rng.integers(0, V, (n, 3))
    a = rasterize(clip, faces, W, H)
    b = rasterize_reference(clip, faces, W, H)
    assert np.array_equal(a.face, b.face)
    np.testing.assert_allclose(a.bary, b.bary, atol=1e-6)
    np.testing.assert_allclose(a.depth, b.depth, atol=1e-6)
