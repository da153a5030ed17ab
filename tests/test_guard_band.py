"""The guard band never falls inside the frame: a frame wider than 2 * GUARD_PIXELS samples (the
guard in NDC would be below 1) still draws a triangle that crosses it out to its edges."""
import numpy as np

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene
from shadelab.kernels import GUARD_PIXELS


def test_frame_wider_than_the_guard_band_is_drawn_to_its_edges():
    width = int(2 * GUARD_PIXELS) + 4000            # 69536 pixels: the guard band used to clip at +-65536/2
    # one big triangle far beyond the frame (and the guard band) on every side, orthographic, facing
    # the camera: the view is 2 units high and width units wide
    quad = Mesh(np.array([[-4.0 * width, -10.0, 0.0], [4.0 * width, -10.0, 0.0], [0.0, 30.0, 0.0]]),
                np.array([[0, 1, 2]]), np.array([[0.0, 0.0, 1.0]] * 3))
    scene = Scene(objects=(Object(mesh=quad, material=Material(ambient=(0, 0, 0), diffuse=(0, 0, 0),
                                                               emission=(1.0, 0.5, 0.25))),),
                  lights=(Light(type="directional", direction=(0, 0, -1)),),
                  camera=Camera(eye=(0, 0, 3), projection="orthographic", height=2.0),
                  image=ImageSettings(width=width, height=1), render=RenderSettings(shading="flat"))
    img = shadelab.render(scene)
    assert img.shape == (1, width, 3)
    np.testing.assert_array_equal(img[0, :, 0], 1.0)     # every pixel, the first and last included
    np.testing.assert_array_equal(img[0, :, 2], 0.25)
