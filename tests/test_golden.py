"""Golden images, one set per backend: tests/data/golden/<backend>/<scene>.png (the PNG bytes, after the
transfer curve), for a few small scenes that together use every mode: flat (face and provoking),
Gouraud, Phong; both lighting models and "matched"; point, directional and spot lights; diffuse and
normal maps; every space; two-sided lighting and culling; samples = 2; sRGB.

A golden image is never rendered by the backend under test while testing: it was made earlier (the
CPU set by the CPU engine, the GL set by the GL backend) and only read here, so an error in the shared
prepare() that both backends go through still moves the image off its golden.  The comparison is the
conformance tolerance: at most 0.2 % of the pixels with a channel more than 2/255 off.  The two sets
are also compared with each other (no rendering).

Regenerate (after a deliberate change, for one backend or both; then look at the images and commit):

    SHADELAB_REGEN_GOLDEN=1 pytest tests/test_golden.py -k cpu     # or -k gl, or neither for both

The maps the scenes use are under tests/data/golden/maps/ (written by the same run when missing).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene

from contract_numpy import BACKENDS, fraction_off, normalize, require_backend, to_bytes

GOLDEN = Path(__file__).resolve().parent / "data" / "golden"
MAPS = GOLDEN / "maps"
REGEN = os.environ.get("SHADELAB_REGEN_GOLDEN", "") not in ("", "0")
MAX_FRAC_GT2 = 0.002          # the conformance tolerance (check.py)


def write_maps() -> None:
    """The golden scenes' maps: a 6 x 4 sRGB-ish diffuse map and a 12 x 7 tangent-space normal map."""
    from PIL import Image
    MAPS.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(24)
    if not (MAPS / "diffuse.png").exists():
        Image.fromarray(rng.integers(30, 256, size=(4, 6, 3), dtype=np.uint8), "RGB").save(MAPS / "diffuse.png")
    if not (MAPS / "normal.png").exists():
        h = rng.normal(size=(7, 12))
        gy, gx = np.gradient(h)
        n = normalize(np.stack([-gx, -gy, np.full_like(gx, 1.2)], -1))
        Image.fromarray(np.round((n + 1) / 2 * 255).astype(np.uint8), "RGB").save(MAPS / "normal.png")


def _mat(**kw) -> Material:
    return Material(**kw)


def golden_scenes() -> dict[str, Scene]:
    """The golden scenes, 64 x 64 (maps from MAPS)."""
    diffuse, normal = str(MAPS / "diffuse.png"), str(MAPS / "normal.png")
    shiny = dict(specular=(0.6, 0.6, 0.6), shininess=24.0)
    spot = Light(type="spot", position=(0.6, 1.8, 2.2), direction=(-0.6, -1.8, -2.2), spot_cutoff=28.0,
                 spot_exponent=4.0, attenuation=(1.0, 0.1, 0.02), ambient=(0.05, 0.04, 0.03))
    point = Light(type="point", position=(-1.5, 1.0, 2.0), diffuse=(0.7, 0.8, 1.0), attenuation=(1.0, 0.05, 0.05))
    back_point = Light(type="point", position=(0.3, -0.4, -2.5), diffuse=(1.0, 0.7, 0.5))
    sun = Light(type="directional", direction=(0.4, -0.5, -1.0), diffuse=(0.8, 0.8, 0.7), specular=(0.9, 0.9, 0.9))
    bg = (0.1, 0.15, 0.2)
    img = ImageSettings(width=64, height=64, background=bg)
    # shows its back to the camera (the plane primitive faces +y; rotated -62 degrees about x)
    plane_back = Object(primitive="plane", params={"segments": 3}, rotate=(-62, 25, 0), translate=(-0.55, 0.35, 0),
                        scale=(0.8, 0.8, 0.8), material=_mat(diffuse=(0.8, 0.5, 0.3), **shiny))
    torus = Object(primitive="torus", params={"rings": 14, "segments": 20}, rotate=(65, 10, 0),
                   translate=(0.45, -0.35, 0.1), scale=(0.7, 0.7, 0.7),
                   material=_mat(diffuse=(0.3, 0.6, 0.8), emission=(0.02, 0.0, 0.03), **shiny))
    sphere = Object(primitive="sphere", params={"rings": 10, "segments": 16}, rotate=(20, 30, 0),
                    material=_mat(ambient=(0.3, 0.2, 0.2), diffuse=(0.7, 0.4, 0.4), specular=(0.8, 0.8, 0.8),
                                  shininess=10.0))
    cube_tex = Object(primitive="cube", rotate=(25, 35, 0), translate=(0.45, 0.1, 0), scale=(0.9, 0.9, 0.9),
                      material=_mat(ambient=(0.4, 0.4, 0.4), diffuse=(0.9, 0.9, 0.9), diffuse_map=diffuse, **shiny))
    plane_tex = Object(primitive="plane", params={"segments": 2}, rotate=(62, 0, 15), translate=(-0.4, -0.3, -0.3),
                       material=_mat(diffuse=(0.9, 0.9, 0.9), diffuse_map=diffuse, normal_map=normal, **shiny))
    sphere_maps = Object(primitive="sphere", params={"rings": 12, "segments": 18}, rotate=(10, -40, 0),
                         translate=(0.4, 0.3, 0), scale=(0.65, 0.65, 0.65),
                         material=_mat(ambient=(0.2, 0.2, 0.2), diffuse=(0.9, 0.9, 0.9), specular=(0.5, 0.5, 0.5),
                                       shininess=40.0, diffuse_map=diffuse, normal_map=normal))
    cam = Camera(eye=(0.0, 0.4, 3.2), fov_y=45.0)
    return {
        "flat-face-spot-two-sided": Scene(
            objects=(plane_back, torus), lights=(spot, point, back_point), camera=cam, image=img,
            render=RenderSettings(shading="flat", flat_normal="face", lighting="phong", two_sided=True,
                                  space="world")),
        "flat-provoking-matched": Scene(
            objects=(sphere,), lights=(sun, point), camera=Camera(eye=(0.5, 0.8, 3.0), fov_y=40.0), image=img,
            render=RenderSettings(shading="flat", flat_normal="provoking", lighting="blinn-phong",
                                  blinn_exponent="matched", viewer="infinite", global_ambient=(0.1, 0.1, 0.1),
                                  space="object")),
        "gouraud-texture-spot-srgb": Scene(
            objects=(cube_tex, plane_tex), lights=(spot, sun), camera=cam,
            image=ImageSettings(width=64, height=64, background=bg, transfer="srgb"),
            render=RenderSettings(shading="gouraud", lighting="blinn-phong", attenuate_ambient=True,
                                  global_ambient=(0.05, 0.05, 0.05))),
        "phong-maps-tangent-samples2": Scene(
            objects=(plane_tex, sphere_maps), lights=(point, sun), camera=cam,
            image=ImageSettings(width=64, height=64, background=bg, samples=2),
            render=RenderSettings(shading="phong", lighting="phong", space="tangent")),
        "phong-two-sided-cull-srgb-samples2": Scene(
            objects=(plane_back, torus, sphere_maps), lights=(spot, back_point), camera=cam,
            image=ImageSettings(width=64, height=64, background=bg, samples=2, transfer="srgb"),
            render=RenderSettings(shading="phong", lighting="blinn-phong", two_sided=True, cull="front",
                                  viewer="local", global_ambient=(0.03, 0.03, 0.03))),
    }


NAMES = sorted(golden_scenes())


def golden_path(backend: str, name: str) -> Path:
    return GOLDEN / backend / f"{name}.png"


def read_golden(backend: str, name: str) -> np.ndarray:
    from PIL import Image
    path = golden_path(backend, name)
    if not path.exists():
        pytest.fail(f"no golden image {path}; make it with SHADELAB_REGEN_GOLDEN=1 pytest tests/test_golden.py "
                    f"-k {backend}")
    return np.asarray(Image.open(path).convert("RGB"), np.int64)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", NAMES)
def test_matches_golden(backend, name):
    require_backend(backend)
    if REGEN:
        write_maps()
    sc = golden_scenes()[name]
    got = to_bytes(shadelab.render(sc, backend=backend), sc.image.transfer)
    if REGEN:
        from PIL import Image
        golden_path(backend, name).parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(got.astype(np.uint8), "RGB").save(golden_path(backend, name))
        pytest.skip(f"regenerated {golden_path(backend, name)}")
    golden = read_golden(backend, name)
    assert golden.shape == got.shape
    frac = fraction_off(got, golden)
    assert frac <= MAX_FRAC_GT2, f"{frac:.2%} of the pixels more than 2/255 off {golden_path(backend, name)}"


@pytest.mark.parametrize("name", NAMES)
def test_golden_sets_agree(name):
    """The CPU and GL goldens of a scene are within the conformance tolerance of each other, and the
    scene draws something and is not one flat colour."""
    cpu, gl = read_golden("cpu", name), read_golden("gl", name)
    assert fraction_off(cpu, gl) <= MAX_FRAC_GT2
    assert len(np.unique(cpu.reshape(-1, 3), axis=0)) > 20
