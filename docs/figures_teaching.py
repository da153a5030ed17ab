"""Regenerate docs/img/terms.png and docs/img/mistakes.png (README, "Seeing the terms"):
python docs/figures_teaching.py (from the repository root; needs ../shared/assets for the bunny)."""
from __future__ import annotations

import dataclasses
import os

import numpy as np
from PIL import Image, ImageDraw, ImageFont

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
from shadelab.conventions import to_png_bytes

HERE = os.path.dirname(os.path.abspath(__file__))
SIZE = 200


def labelled(images: list[np.ndarray], labels: list[str]) -> Image.Image:
    font = ImageFont.load_default(size=15)
    strip = Image.new("RGB", (SIZE * len(images), SIZE + 24), "white")
    draw = ImageDraw.Draw(strip)
    for i, (img, label) in enumerate(zip(images, labels)):
        strip.paste(Image.fromarray(to_png_bytes(np.clip(img, 0, 1), "linear")), (i * SIZE, 24))
        w = draw.textlength(label, font=font)
        draw.text((i * SIZE + (SIZE - w) / 2, 4), label, fill="black", font=font)
    return strip


def sphere_scene(**render) -> Scene:
    mat = Material(ambient=(0.3, 0.2, 0.2), diffuse=(0.7, 0.35, 0.3), specular=(0.8, 0.8, 0.8), shininess=24.0)
    lights = (Light(type="point", position=(2.5, 2.0, 3.0), ambient=(0.15, 0.15, 0.15)),
              Light(type="directional", direction=(1.0, 0.3, -0.6), diffuse=(0.2, 0.3, 0.6), specular=(0.3, 0.3, 0.5)))
    obj = Object(primitive="sphere", params=(("segments", 24), ("rings", 12)), scale=(1.0, 1.4, 1.0), material=mat)
    return Scene(objects=(obj,), lights=lights, camera=Camera(eye=(0.0, 0.3, 4.2), fov_y=45.0),
                 image=ImageSettings(width=SIZE, height=SIZE), render=RenderSettings(**render))


def main() -> None:
    sc = sphere_scene(space="world")
    names = ["ambient", "diffuse", "specular", "light0", "light1", "color"]
    aovs = shadelab.render(sc, aovs=names)
    labelled([aovs[n] for n in names], names).save(os.path.join(HERE, "img", "terms.png"), optimize=True)
    mistakes = ["normals-by-model-matrix", "reflect-sign", "no-specular-guard", "unnormalized-half",
                "viewer-at-origin"]
    base = sphere_scene(space="world", lighting="phong")
    imgs = [shadelab.render(base)] + [
        shadelab.render(dataclasses.replace(base, render=dataclasses.replace(
            base.render, mistakes=(m,), lighting="blinn-phong" if m == "unnormalized-half" else "phong")))
        for m in mistakes]
    labelled(imgs, ["correct (Phong)"] + [m + (" (Blinn)" if m == "unnormalized-half" else "") for m in mistakes]).save(os.path.join(HERE, "img", "mistakes.png"), optimize=True)


if __name__ == "__main__":
    main()
