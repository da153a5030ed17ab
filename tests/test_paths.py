"""render() (fused per tile) == the stage-by-stage path through Fragments == with the NumPy rasterizer."""
import dataclasses

import numpy as np
import pytest

from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene, render
from shadelab.pipeline import render_via_fragments

LIGHTS = (Light(type="point", position=(1.5, 2, 2.5), attenuation=(1, 0.1, 0.02)),
          Light(type="spot", position=(-1, 1, 3), direction=(1, -1, -3), spot_cutoff=20, spot_exponent=5))


def _scene(shading, samples=1, cull="none", two_sided=False, near=0.1):
    objs = (Object(primitive="torus", params=(("rings", 10), ("segments", 20)), rotate=(70, 10, 0),
                   material=Material(specular=(0.6, 0.6, 0.6), shininess=25)),
            Object(primitive="cube", translate=(0.2, -0.2, 1.2), rotate=(20, 30, 0),
                   material=Material(diffuse=(0.2, 0.5, 0.8))),
            Object(primitive="plane", translate=(0, -0.8, 0), scale=(3, 1, 3)))
    return Scene(objects=objs, lights=LIGHTS, camera=Camera(eye=(0.3, 0.8, 2.6), near=near),
                 image=ImageSettings(width=61, height=47, samples=samples, background=(0.1, 0.2, 0.3)),
                 render=RenderSettings(shading=shading, cull=cull, two_sided=two_sided))


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("samples,cull,two_sided,near", [(1, "none", False, 0.1), (2, "back", True, 0.1),
                                                          (1, "front", True, 1.5), (3, "none", False, 1.5)])
def test_fused_equals_fragments_equals_reference(shading, samples, cull, two_sided, near):
    sc = _scene(shading, samples, cull, two_sided, near)
    fused = render(sc)
    staged = render_via_fragments(sc)
    ref = render_via_fragments(sc, reference=True)
    assert fused.shape == (47, 61, 3) and fused.max() > 0.3
    # Fragments hold float32 barycentrics; the fused path keeps them in float64
    np.testing.assert_allclose(fused, staged, atol=1e-6)
    assert np.array_equal(fused == sc.image.background[0], staged == sc.image.background[0])
    np.testing.assert_allclose(fused, ref, atol=2e-5)


@pytest.mark.parametrize("two_sided", [False, True])
def test_fused_phong_tiles_equal_the_general_path_bit_for_bit(two_sided):
    # one object: every tile takes the fused plain-Phong path (tiles._plain_phong_pixels); the same
    # torus split into two objects (odd and even faces): every tile mixes them, so leaves it and takes
    # _phong_tile (entry list, regrouped by object).  Same pixels, bit for bit.
    from shadelab import Mesh
    from shadelab.mesh import torus
    t = torus(0.7, 0.3, 12, 24)
    mat = Material(specular=(0.6, 0.6, 0.6), shininess=25)
    common = dict(rotate=(70, 10, 0), material=mat)
    whole = (Object(mesh=t, **common),)
    halves = tuple(Object(mesh=Mesh(t.positions, t.faces[k::2], t.normals, t.uvs), **common) for k in (0, 1))
    shots = []
    for objs in (whole, halves):
        sc = Scene(objects=objs, lights=LIGHTS, camera=Camera(eye=(0.3, 0.8, 2.6)),
                   image=ImageSettings(width=80, height=72, background=(0.1, 0.2, 0.3)),
                   render=RenderSettings(shading="phong", two_sided=two_sided))
        shots.append(render(sc))
    assert (shots[0] != np.float32(0.1)).any() and shots[0].max() > 0.3
    assert np.array_equal(shots[0].view(np.uint32), shots[1].view(np.uint32))
