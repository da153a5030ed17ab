"""The choice of lighting space must not change the image (rigid motion and uniform scale)."""
import itertools

import numpy as np
import pytest

from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene, render

LIGHTS = (Light(type="point", position=(1.5, 2.0, 2.5), diffuse=(0.9, 0.7, 0.5), specular=(1, 1, 1),
                attenuation=(0.6, 0.2, 0.05), ambient=(0.05, 0.1, 0.0)),
          Light(type="spot", position=(-2, 1.0, 2.0), direction=(2, -1, -2), spot_cutoff=25, spot_exponent=4,
                diffuse=(0.3, 0.5, 0.9), specular=(0.5, 0.5, 0.5), attenuation=(1, 0.1, 0.0)),
          Light(type="directional", direction=(0.3, -1, -0.2), diffuse=(0.2, 0.2, 0.2), specular=(0.3, 0.3, 0.3)))
MAT = Material(ambient=(0.2, 0.1, 0.1), diffuse=(0.7, 0.6, 0.5), specular=(0.6, 0.6, 0.6), shininess=30,
               emission=(0.02, 0.0, 0.03))


def _scene(shading, space, lighting, viewer, flat_normal="face", two_sided=False):
    objs = (Object(primitive="torus", params=(("rings", 12), ("segments", 24)), rotate=(35, 20, -10),
                   translate=(0.2, 0.1, -0.3), scale=(1.3, 1.3, 1.3), material=MAT),
            Object(primitive="cube", rotate=(10, 40, 5), translate=(-0.9, -0.6, 0.2), scale=(0.6, 0.6, 0.6),
                   material=MAT))
    return Scene(objects=objs, lights=LIGHTS, camera=Camera(eye=(0.5, 1.2, 4.0), target=(0, 0, 0), fov_y=45),
                 image=ImageSettings(width=64, height=64),
                 render=RenderSettings(shading=shading, space=space, lighting=lighting, viewer=viewer,
                                       flat_normal=flat_normal, two_sided=two_sided, attenuate_ambient=True,
                                       global_ambient=(0.05, 0.05, 0.05)))


@pytest.mark.parametrize("shading,flat_normal", [("flat", "face"), ("flat", "provoking"), ("gouraud", "face"),
                                                 ("phong", "face")])
@pytest.mark.parametrize("lighting,viewer", [("phong", "local"), ("blinn-phong", "infinite")])
def test_same_image_in_every_space(shading, flat_normal, lighting, viewer):
    images = {space: render(_scene(shading, space, lighting, viewer, flat_normal))
              for space in ("object", "world", "eye", "tangent")}
    assert images["eye"].max() > 0.2
    for space, img in images.items():
        np.testing.assert_allclose(img, images["eye"], atol=2e-5, err_msg=space)


def test_spaces_really_differ_in_their_frames():
    """Object space is not eye space renamed: the light rows carried into each frame differ."""
    from shadelab.prepare import prepare
    a = prepare(_scene("phong", "object", "phong", "local"))
    b = prepare(_scene("phong", "eye", "phong", "local"))
    assert not np.allclose(a.lights[0, 0, 1:4], b.lights[0, 0, 1:4])
    assert not np.allclose(a.p, b.p)
    assert a.dist_scale[0] == pytest.approx(1.3)


def test_camera_matrices_and_world_lights_are_shared_read_only_and_follow_the_scene():
    # prepare caches them per (frozen, hashable) camera and lights; a changed camera or light must
    # still change the image, and going back must give the first image again, bit for bit
    import dataclasses

    from shadelab import transforms as tf
    from shadelab.lights import pack_lights_world
    from shadelab.prepare import _camera_matrices, _lights_world
    sc = _scene("phong", "world", "blinn-phong", "infinite")
    v, c, w = _camera_matrices(sc.camera, 1.0)
    np.testing.assert_array_equal(v, tf.view_from_world(sc.camera))
    np.testing.assert_array_equal(c, tf.clip_from_view(sc.camera, 1.0))
    np.testing.assert_array_equal(w, np.linalg.inv(tf.view_from_world(sc.camera)))
    np.testing.assert_array_equal(_lights_world(sc.lights), pack_lights_world(sc.lights))
    assert _camera_matrices(sc.camera, 1.0)[0] is v and not v.flags.writeable
    assert not _lights_world(sc.lights).flags.writeable
    first = render(sc)
    moved = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, eye=(0.6, 1.2, 4.0)))
    dimmed = dataclasses.replace(sc, lights=(dataclasses.replace(LIGHTS[0], diffuse=(0.3, 0.7, 0.5)),) + LIGHTS[1:])
    for other in (moved, dimmed):
        assert not np.array_equal(render(other), first)
    assert np.array_equal(render(sc).view(np.uint32), first.view(np.uint32))
