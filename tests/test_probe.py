"""The probe (../shared/spec/teaching.md): its numbers against an independent float64 evaluation of
the contract's equations, the coplanar angle identity, its colour against the image, and the CLI."""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
from shadelab.cli import main
from shadelab.probe import probe

MAT = Material(ambient=(0.2, 0.1, 0.3), diffuse=(0.6, 0.5, 0.4), specular=(0.7, 0.7, 0.7), shininess=24.0,
               emission=(0.01, 0.02, 0.03))
LIGHTS = (Light(type="point", position=(2.0, 1.5, 3.0), ambient=(0.1, 0.1, 0.1), attenuation=(1.0, 0.2, 0.05)),
          Light(type="spot", position=(-2.0, 2.0, 2.0), direction=(1.0, -1.0, -1.0), spot_cutoff=40.0,
                spot_exponent=3.0, diffuse=(0.5, 0.8, 1.0)),
          Light(type="directional", direction=(0.0, -1.0, -1.0), specular=(0.3, 0.3, 0.3)))


def scene(shading="phong", space="eye", lighting="blinn-phong", viewer="local", **kw) -> Scene:
    obj = Object(primitive="sphere", params=(("segments", 32), ("rings", 16)), rotate=(10, 30, 0),
                 scale=(1.0, 1.0, 1.0), translate=(0.1, -0.1, 0.0), material=MAT)
    return Scene(objects=(obj,), lights=LIGHTS, camera=Camera(eye=(0.5, 0.8, 4.0), fov_y=40.0),
                 image=ImageSettings(width=64, height=64),
                 render=RenderSettings(shading=shading, space=space, lighting=lighting, viewer=viewer,
                                       global_ambient=(0.05, 0.05, 0.05), **kw))


def contract(sc: Scene, p, n, lighting: str):
    """The contract's lighting at world point p with unit world normal n, in float64, from the
    scene's own numbers only: per light (l, d, A, spot, r, h, ambient, diffuse, specular)."""
    eye = np.array(sc.camera.eye)
    v = eye - p
    v /= np.linalg.norm(v)
    m = sc.objects[0].material
    ka, kd, ks = (np.array(x) for x in (m.ambient, m.diffuse, m.specular))
    out = []
    for lt in sc.lights:
        if lt.type == "directional":
            dirn = np.array(lt.direction) / np.linalg.norm(lt.direction)
            l, d, A, s = -dirn, None, 1.0, 1.0
        else:
            l = np.array(lt.position) - p
            d = float(np.linalg.norm(l))
            l /= d
            a, b, c = lt.attenuation
            A = 1.0 / (a + b * d + c * d * d)
            s = 1.0
            if lt.type == "spot":
                dirn = np.array(lt.direction) / np.linalg.norm(lt.direction)
                cosang = float(-l @ dirn)
                s = 0.0 if math.degrees(math.acos(min(1, max(-1, cosang)))) > lt.spot_cutoff else \
                    max(cosang, 0.0) ** lt.spot_exponent
        nl = float(n @ l)
        r = 2 * nl * n - l
        h = (l + v) / np.linalg.norm(l + v)
        base = max(float(r @ v), 0.0) if lighting == "phong" else max(float(n @ h), 0.0)
        S = 0.0 if nl <= 0 else base ** m.shininess
        out.append(dict(l=l, d=d, A=A, spot=s, r=r, h=h, nl=nl, ambient=ka * np.array(lt.ambient),
                        diffuse=A * s * kd * np.array(lt.diffuse) * max(nl, 0.0),
                        specular=A * s * ks * np.array(lt.specular) * S))
    return v, out


@pytest.mark.parametrize("space", ["eye", "world", "object", "tangent"])
@pytest.mark.parametrize("lighting", ["phong", "blinn-phong"])
def test_numbers_match_an_independent_float64_evaluation(space, lighting):
    sc = scene(space=space, lighting=lighting)
    for x, y in ((32, 30), (25, 40), (40, 22)):
        r = probe(sc, x, y)
        assert r["covered"] and r["space"] == space
        p, n = np.array(r["world"]["p"]), np.array(r["world"]["n"])
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-6)
        v, want = contract(sc, p, n, lighting)
        assert r["world"]["v"] == pytest.approx(list(v), abs=1e-5)
        for got, w in zip(r["lights"], want):
            assert got["world"]["l"] == pytest.approx(list(w["l"]), abs=1e-5)
            if w["d"] is None:
                assert got["d"] is None and got["attenuation"] is None
            else:
                assert got["d"] == pytest.approx(w["d"], rel=1e-5)
                assert got["attenuation"] == pytest.approx(w["A"], rel=1e-5)
            assert got["spot"] == pytest.approx(w["spot"], abs=1e-5)
            assert got["n.l"] == pytest.approx(w["nl"], abs=1e-5)
            for k in ("ambient", "diffuse", "specular"):
                assert got[k] == pytest.approx(list(w[k]), abs=1e-5), k
        # the colour is the sum the contract says
        total = np.array(r["emission"]) + np.array(r["global_ambient"]) + sum(
            np.array(lt["ambient"]) + lt["diffuse"] + np.array(lt["specular"]) for lt in r["lights"])
        assert r["color"] == pytest.approx(list(total), abs=1e-5)
        assert r["global_ambient"] == pytest.approx(list(0.05 * np.array(MAT.ambient)), abs=1e-6)
        assert r["emission"] == pytest.approx(list(MAT.emission), abs=1e-7)


def test_coplanar_l_n_v_angle_rv_is_twice_angle_nh():
    """A directional light in the plane of n and v (here the yz plane, at the sphere's front seen
    along z): angle(r, v) = 2 angle(n, h) to 1e-4 degrees."""
    light = Light(type="directional", direction=(0.0, -0.6, -1.0))
    sc = Scene(objects=(Object(primitive="sphere", material=MAT),), lights=(light,),
               camera=Camera(eye=(0.0, 0.0, 4.0)), image=ImageSettings(width=65, height=65),
               render=RenderSettings(viewer="infinite"))
    for y in (20, 32, 40):
        r = probe(sc, 32, y)                     # x = 32: the centre column, the plane x = 0
        lt = r["lights"][0]
        assert abs(r["n"][0]) < 1e-2
        n, v, l = np.array(r["n"]), np.array(r["v"]), np.array(lt["l"])
        if abs(float(np.cross(n, v) @ l)) > 1e-9:  # coplanar only where the mesh's normal lies in x = 0
            continue
        assert lt["angle_rv"] == pytest.approx(2 * lt["angle_nh"], abs=1e-4)
    # exactly coplanar: a plane facing the viewer
    plane = Object(primitive="plane", rotate=(90.0, 0.0, 0.0), material=MAT)
    sc = dataclasses.replace(sc, objects=(plane,))
    for y in (26, 32, 38):
        lt = probe(sc, 32, y)["lights"][0]
        assert lt["angle_rv"] == pytest.approx(2 * lt["angle_nh"], abs=1e-4)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_colour_is_the_pixel_the_renderer_writes(shading):
    sc = scene(shading=shading)
    image = shadelab.render(sc)
    for x, y in ((32, 30), (25, 40)):
        r = probe(sc, x, y)
        assert np.clip(r["color"], 0, 1) == pytest.approx(list(image[y, x]), abs=1e-6)
        if shading != "phong":
            pts = r["lit_points"]
            assert len(pts) == (1 if shading == "flat" else 3)
            assert sum(q["weight"] for q in pts) == pytest.approx(1.0, abs=1e-6)
            mixed = sum(np.array(q["color"]) * q["weight"] for q in pts)
            assert list(mixed) == pytest.approx(r["color"], abs=1e-5)


def test_uncovered_pixel():
    r = probe(scene(), 0, 0)
    assert r == {"pixel": [0, 0], "covered": False}


def test_probe_follows_the_mistakes():
    base = scene(lighting="phong")
    wrong = dataclasses.replace(base, render=dataclasses.replace(base.render, mistakes=("reflect-sign",)))
    a, b = probe(base, 32, 30), probe(wrong, 32, 30)
    assert b["lights"][0]["r"] == pytest.approx([-c for c in a["lights"][0]["r"]], abs=1e-9)


def test_cli_table_json_svg_and_errors(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('[image]\nwidth = 32\nheight = 32\n[[lights]]\ntype = "point"\nposition = [1, 2, 3]\n'
                    '[[objects]]\nprimitive = "sphere"\n[objects.material]\nspecular = [0.5, 0.5, 0.5]\n'
                    'shininess = 16\n')
    assert main(["probe", str(path), "--pixel", "16,16", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert set(r) >= {"pixel", "covered", "object", "face", "bary", "space", "p", "n", "v", "world", "lights",
                      "emission", "global_ambient", "color"}
    assert set(r["lights"][0]) >= {"l", "d", "attenuation", "spot", "r", "h", "n.l", "r.v", "n.h", "angle_rv",
                                   "angle_nh", "ambient", "diffuse", "specular", "world"}
    svg = tmp_path / "v.svg"
    assert main(["probe", str(path), "--pixel", "16,16", "--svg", str(svg)]) == 0
    assert "angle(r,v)" in capsys.readouterr().out and svg.read_text().lstrip().startswith("<?xml")
    assert main(["probe", str(path), "--pixel", "99,1"]) == 2
    assert "--pixel" in capsys.readouterr().err
    assert main(["probe", str(path), "--pixel", "a,b"]) == 2


def test_cli_takes_the_scene_options_of_render(tmp_path, capsys):
    """--shading, --set, --mistake: the same options (cli.add_scene_args) as shadelab render."""
    path = tmp_path / "s.toml"
    path.write_text('[image]\nwidth = 32\nheight = 32\n[[lights]]\ntype = "point"\nposition = [1, 2, 3]\n'
                    '[[objects]]\nprimitive = "sphere"\n[objects.material]\nspecular = [0.5, 0.5, 0.5]\n'
                    'shininess = 16\n')
    assert main(["probe", str(path), "--pixel", "16,16", "--json", "--shading", "gouraud",
                 "--set", "objects.0.material.shininess=4", "--mistake", "reflect-sign"]) == 0
    r = json.loads(capsys.readouterr().out)
    sc = Scene.load(str(path))
    sc = dataclasses.replace(sc, render=dataclasses.replace(sc.render, shading="gouraud", mistakes=("reflect-sign",)),
                             objects=(dataclasses.replace(sc.objects[0], material=dataclasses.replace(
                                 sc.objects[0].material, shininess=4.0)),))
    assert r == json.loads(json.dumps(probe(sc, 16, 16)))
    assert main(["probe", str(path), "--pixel", "16,16", "--set", "objects.0.material.shininess=abc"]) == 2
    assert "--set objects.0.material.shininess" in capsys.readouterr().err
