"""The built-in demo: one procedural scene shaded flat, Gouraud and Phong, side by side and labelled."""
from __future__ import annotations


import numpy as np

from .scene import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene

PANEL = 320


def demo_scene(shading: str) -> Scene:
    """A torus and a sphere under a point light and a blue fill light; needs no data files."""
    gold = Material(ambient=(0.25, 0.2, 0.1), diffuse=(0.8, 0.6, 0.25), specular=(0.7, 0.7, 0.7), shininess=40)
    blue = Material(ambient=(0.05, 0.08, 0.2), diffuse=(0.2, 0.35, 0.85), specular=(0.9, 0.9, 0.9), shininess=80)
    return Scene(
        objects=(Object(primitive="torus", params=(("rings", 16), ("segments", 32)), rotate=(55, 0, 0),
                        translate=(0, 0.38, 0), scale=(0.85, 0.85, 0.85), material=gold),
                 Object(primitive="sphere", params=(("radius", 0.42), ("rings", 10), ("segments", 20)),
                        translate=(0, -0.72, 0.35), material=blue)),
        lights=(Light(type="point", position=(2.5, 3.0, 4.0), diffuse=(1, 0.95, 0.9), specular=(1, 1, 1),
                      attenuation=(1, 0.0, 0.01)),
                Light(type="directional", direction=(1, 0.2, -0.5), diffuse=(0.15, 0.2, 0.4), specular=(0, 0, 0))),
        camera=Camera(eye=(0, 0.4, 3.6), target=(0, -0.1, 0), fov_y=40),
        image=ImageSettings(width=PANEL, height=PANEL, background=(0.06, 0.06, 0.08), samples=2),
        render=RenderSettings(shading=shading, global_ambient=(0.1, 0.1, 0.1)))


def demo_image(backend: str = "cpu") -> np.ndarray:
    """(PANEL + label, 3 * PANEL, 3) uint8: flat | gouraud | phong, each with its name underneath."""
    from PIL import Image, ImageDraw, ImageFont
    from .conventions import to_png_bytes
    from .pipeline import render
    panels = []
    for shading in ("flat", "gouraud", "phong"):
        img = to_png_bytes(render(demo_scene(shading), backend=backend), "linear")
        canvas = Image.new("RGB", (PANEL, PANEL + 28), (16, 16, 20))
        canvas.paste(Image.fromarray(img), (0, 0))
        draw = ImageDraw.Draw(canvas)
        label = {"flat": "flat", "gouraud": "Gouraud", "phong": "Phong"}[shading]
        try:
            font = ImageFont.load_default(size=18)
        except TypeError:   # Pillow < 10.1: the small bitmap font
            font = ImageFont.load_default()
        w = draw.textlength(label, font=font)
        draw.text(((PANEL - w) / 2, PANEL + 4), label, fill=(230, 230, 230), font=font)
        panels.append(np.asarray(canvas))
    return np.concatenate(panels, axis=1)


def write_demo(path: str, backend: str = "cpu") -> None:
    from .io.images import write_png
    write_png(path, demo_image(backend))


__all__ = ["demo_scene", "demo_image", "write_demo"]
