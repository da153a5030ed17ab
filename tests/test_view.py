"""shadelab view, server level: aiohttp's test client speaks to the app; the state <-> Scene mapping;
the export renders (through the command line's own code) to the same PNG bytes as the viewer's final
frame.  The browser end to end is tests/test_view_browser.py."""
from __future__ import annotations

import asyncio
import dataclasses
import importlib
import json
import os
import pathlib
import shlex
import struct
import urllib.request

import numpy as np
import pytest

pytest.importorskip("aiohttp", reason="shadelab view needs aiohttp (pip install 'shadelab[view]')")

import shadelab  # noqa: E402
from shadelab import cli  # noqa: E402
from shadelab.errors import ShadelabError  # noqa: E402
from shadelab.scene import Scene  # noqa: E402
from shadelab.view import state as S  # noqa: E402
from shadelab.view.server import ViewServer, encode  # noqa: E402

SCENE = """
[image]
width = 48
height = 40
[camera]
eye = [0.3, 0.4, 3.0]
[[lights]]
type = "point"
position = [2, 2, 2]
[[lights]]
type = "directional"
direction = [1, -1, -1]
diffuse = [0.3, 0.3, 0.5]
[[objects]]
primitive = "sphere"
rings = 12
segments = 24
[objects.material]
diffuse = [0.7, 0.3, 0.2]
specular = [0.5, 0.5, 0.5]
shininess = 30
[[objects]]
primitive = "cube"
translate = [1.2, 0, -1]
rotate = [10, 20, 0]
"""


@pytest.fixture
def scene_path(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(SCENE)
    return str(p)


def _write(path, text: str) -> str:
    path.write_text(text)
    return str(path)


def unpack(data: bytes) -> tuple[dict, bytes, bytes]:
    (n,) = struct.unpack(">I", data[:4])
    header = json.loads(data[4:4 + n])
    image = data[4 + n:4 + n + header["image_bytes"]]
    extra = data[4 + n + header["image_bytes"]:]
    return header, image, extra


def run(coro):
    return asyncio.run(coro)


async def with_client(server: ViewServer, body):
    from aiohttp.test_utils import TestClient, TestServer
    async with TestClient(TestServer(server.make_app())) as client:
        return await body(client)


def origin(client) -> str:
    return f"http://{client.server.host}:{client.server.port}"


async def connect(client, token, **headers):
    headers.setdefault("Origin", origin(client))
    headers.setdefault("Host", f"{client.server.host}:{client.server.port}")
    ws = await client.ws_connect(f"/t/{token}/ws", headers=headers)
    init = await ws.receive_json(timeout=30)
    assert init["type"] == "init"
    return ws, init


async def next_frame(ws, timeout=60):
    """The next binary frame (header, image, extra), or the next error message (dict)."""
    while True:
        msg = await ws.receive(timeout=timeout)
        if msg.data is None:
            raise AssertionError(f"connection closed: {msg}")
        if isinstance(msg.data, bytes):
            return unpack(msg.data)
        m = json.loads(msg.data)
        if m["type"] == "error":
            return m


def cli_png(args: list[str], out: str) -> bytes:
    """`shadelab render ARGS -o OUT` through the command line's main(), its bytes."""
    assert cli.main(["render", *args, "-o", out]) == 0
    with open(out, "rb") as f:
        return f.read()


# ---------------------------------------------------------------------------- state <-> scene

def test_initial_state_gives_the_scene_back(scene_path):
    base = Scene.load(scene_path)
    st = S.initial_state(base)
    json.dumps(st)                                   # plain JSON
    again = S.scene_from_state(base, json.loads(json.dumps(st)))
    assert again == base


def test_state_changes_map_onto_the_scene_fields(scene_path):
    base = Scene.load(scene_path)
    st = S.initial_state(base)
    st["render"].update(shading="gouraud", lighting="phong", two_sided=True, cull="back",
                        mistakes=["reflect-sign", "no-attenuation"])
    st["image"].update(width=20, height=10, samples=2)
    st["lights"][0]["position"] = [0, 3, 1]
    st["lights"][1] = dict(st["lights"][1], type="spot", position=[0, 0, 4], spot_cutoff=25.0, spot_exponent=3.0)
    st["materials"][1] = {"shininess": 77.0}         # partial: the rest from the shown material
    sc = S.scene_from_state(base, st)
    assert (sc.render.shading, sc.render.lighting, sc.render.two_sided, sc.render.cull) == ("gouraud", "phong", True, "back")
    assert sc.render.mistakes == ("reflect-sign", "no-attenuation")
    assert (sc.image.width, sc.image.height, sc.image.samples) == (20, 10, 2)
    assert sc.lights[0].position == (0.0, 3.0, 1.0)
    assert sc.lights[1].type == "spot" and sc.lights[1].spot_cutoff == 25.0
    assert sc.objects[1].material.shininess == 77.0
    assert sc.objects[1].material.diffuse == shadelab.Material().diffuse
    assert sc.objects[0] == base.objects[0]
    assert S.state_changes(base, S.initial_state(base)) == []      # nothing changed, nothing said
    assert ("lights.0.position", [0, 3, 1]) in S.state_changes(base, st)
    assert ("lights.1", {k: v for k, v in st["lights"][1].items() if v is not None}) in S.state_changes(base, st)
    st["b"] = {"render": {"shading": "flat"}}
    assert S.scene_from_state(base, st, "b").render.shading == "flat"
    assert S.scene_from_state(base, st, "a").render.shading == "gouraud"


@pytest.mark.parametrize("change, field", [
    (lambda st: st["image"].update(width=100000), "image.width"),
    (lambda st: st["image"].update(width=4096, height=4096, samples=2), "image"),
    (lambda st: st["image"].update(samples=0), "image.samples"),
    (lambda st: st["render"].update(shading="toon"), "render.shading"),
    (lambda st: st["render"].update(mistakes=["no-such-mistake"]), "render.mistakes"),
    (lambda st: st["lights"][1].update(type="spot"), "lights.1.position"),
    (lambda st: st["lights"][0].update(attenuation=[0, 0, 0]), "lights.0.attenuation"),
    (lambda st: st["lights"].append({"position": [1, 1, 1]}), "lights.2.type"),
    (lambda st: st["camera"].update(eye=[0, 0, 0], target=[0, 0, 0]), "camera.target"),
    (lambda st: st["camera"].update(fov_y="wide"), "camera.fov_y"),
    (lambda st: st["materials"].pop(), "materials"),
    (lambda st: st.__setitem__("materials", [{"shininess": -1}, None]), "objects.0.material.shininess"),
    (lambda st: st["render"].update(mesh="/etc/passwd"), "render.mesh"),
    (lambda st: st.__setitem__("objects", [{"mesh": "/etc/passwd"}]), "state.objects"),
])
def test_bad_states_are_refused_naming_the_field(scene_path, change, field):
    base = Scene.load(scene_path)
    st = S.initial_state(base)
    change(st)
    with pytest.raises(ShadelabError) as e:
        S.scene_from_state(base, st)
    assert str(e.value).startswith(f"{e.value.field}: ") and field in str(e.value), str(e.value)


def test_export_reads_back_as_the_same_scene(scene_path, tmp_path):
    base = Scene.load(scene_path)
    st = S.initial_state(base)
    st["render"]["shading"] = "flat"
    st["lights"][0]["position"] = [0.1 + 0.2, 1 / 3, 2.0]       # floats that need all their digits
    st["materials"][0] = dict(st["materials"][0], shininess=123.456789)
    sc = S.scene_from_state(base, st)
    out = tmp_path / "sub" / "export.toml"        # elsewhere: the paths in it are absolute
    out.parent.mkdir()
    out.write_text(S.export_toml(sc))
    again = Scene.load(str(out))
    assert again == sc


def test_export_of_a_mesh_file_scene(tmp_path):
    mesh = tmp_path / "tri.obj"
    mesh.write_text("v -1 -1 0\nv 1 -1 0\nv 0 1 0\nv 0 -1 1\nf 1 2 3\nf 1 4 2\n")
    base = Scene.load(str(mesh))
    st = S.initial_state(base)
    st["image"].update(width=24, height=20)
    st["render"]["shading"] = "gouraud"
    sc = S.scene_from_state(base, st)
    out = tmp_path / "e.toml"
    out.write_text(S.export_toml(sc))
    assert np.array_equal(shadelab.render(Scene.load(str(out))), shadelab.render(sc))
    # the command: the mesh file with the same changes (a framed camera re-framed for the new size)
    cmd = shlex.split(S.render_command(base, st))
    assert cmd == ["shadelab", "render", str(mesh), "--set", "image.width=24", "--set", "image.height=20",
                   "--set", 'render.shading="gouraud"']
    out_png = str(tmp_path / "m.png")
    from shadelab.conventions import to_png_bytes
    assert cli_png(cmd[2:], out_png) == encode(to_png_bytes(shadelab.render(sc), "linear"), True)
    # a camera moved in the viewer is given whole: the scene is not framed any more
    st["camera"]["eye"] = [0.5, 0.5, 4.0]
    sc2 = S.scene_from_state(base, st)
    assert not sc2.framed and sc2.camera.eye == (0.5, 0.5, 4.0)
    assert Scene.load(_write(tmp_path / "e2.toml", S.export_toml(sc2))) == sc2


def test_an_in_memory_mesh_is_viewed_but_not_exported():
    mesh = shadelab.Mesh(np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]]))
    base = Scene(objects=(shadelab.Object(mesh=mesh),), lights=(shadelab.Light(type="point", position=(0, 0, 3)),))
    sc = S.scene_from_state(base, S.initial_state(base))
    assert sc == base
    with pytest.raises(ShadelabError) as e:
        S.export_toml(sc)
    assert "objects.0.mesh" in str(e.value)
    assert S.render_command(base, S.initial_state(base)) == "shadelab render shadelab-view.toml"


# ---------------------------------------------------------------------------- http and websocket

def test_only_the_page_and_its_assets_are_served(scene_path):
    server = ViewServer(scene_path)

    async def body(client):
        t = server.token
        r = await client.get(f"/t/{t}/")
        page = await r.text()
        assert r.status == 200 and 'src="app.js"' in page
        assert "default-src 'none'" in r.headers["Content-Security-Policy"]
        for name, kind in (("app.js", "javascript"), ("app.css", "css")):
            r = await client.get(f"/t/{t}/{name}")
            assert r.status == 200 and kind in r.headers["Content-Type"]
        assert (await client.get("/t/wrong-token/")).status == 403
        assert (await client.get("/t/wrong-token/app.js")).status == 403
        for path in ("/", f"/t/{t}/scene.toml", f"/t/{t}/index.html", f"/t/{t}/..%2F..%2Fscene.toml",
                     f"/t/{t}/static/app.js", "/etc/passwd", f"/t/{t}/%2Fetc%2Fpasswd"):
            r = await client.get(path)
            assert r.status in (403, 404), path
            assert "[camera]" not in await r.text()
        # nothing in the page or its script names anything outside this server
        for name in ("", "app.js", "app.css"):
            text = await (await client.get(f"/t/{t}/{name}")).text()
            assert "http://" not in text and "https://" not in text and "//cdn" not in text
    run(with_client(server, body))


def test_websocket_refuses_a_wrong_token_or_a_foreign_origin(scene_path):
    from aiohttp import WSServerHandshakeError
    server = ViewServer(scene_path)

    async def body(client):
        host = f"{client.server.host}:{client.server.port}"
        for path, headers in ((f"/t/{server.token}x/ws", {"Origin": origin(client)}),
                              (f"/t/{server.token}/ws", {"Origin": "http://evil.example"}),
                              (f"/t/{server.token}/ws", {"Origin": "null"}),
                              (f"/t/{server.token}/ws", {}),
                              # DNS rebinding: a foreign name that resolves here, Origin and Host agreeing
                              (f"/t/{server.token}/ws", {"Origin": "http://evil.example:1", "Host": "evil.example:1"})):
            with pytest.raises(WSServerHandshakeError) as e:
                await client.ws_connect(path, headers={"Host": host, **headers})
            assert e.value.status == 403
        ws, init = await connect(client, server.token)
        assert init["state"] == json.loads(json.dumps(S.initial_state(server.base)))
        await ws.close()
    run(with_client(server, body))


def test_final_frame_is_the_png_of_shadelab_render_of_the_export(scene_path, tmp_path):
    server = ViewServer(scene_path)

    async def body(client):
        ws, init = await connect(client, server.token)
        st = init["state"]
        st["render"].update(shading="gouraud", lighting="phong")
        st["lights"][0]["position"] = [1.5, -0.5, 2.5]
        st["materials"][1] = {"diffuse": [0.2, 0.8, 0.3], "specular": [1, 1, 1], "shininess": 8.5}
        st["wire"] = True
        await ws.send_json({"type": "state", "seq": 7, "final": False, "state": st})
        h, jpeg, extra = await next_frame(ws)
        assert (h["seq"], h["format"], h["final"]) == (7, "jpeg", False) and jpeg[:2] == b"\xff\xd8"
        segs = np.frombuffer(extra, np.float32).reshape(-1, 4)
        assert len(segs) > 100                   # the wireframe: the two meshes' edges, in pixels
        assert 0 < np.median(segs[:, 0]) < h["width"] and 0 < np.median(segs[:, 1]) < h["height"]
        await ws.send_json({"type": "state", "seq": 7, "final": True, "state": st})
        h, png, _ = await next_frame(ws)
        assert (h["seq"], h["format"], h["final"]) == (7, "png", True)
        assert h["render_ms"] < 5                # the same state: the image was kept, only encoded
        await ws.send_json({"type": "export", "seq": 8, "state": st})
        exp = await ws.receive_json(timeout=30)
        await ws.close()
        return png, exp

    png, exp = run(with_client(server, body))
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "shadelab-view.toml").write_text(exp["toml"])
    assert cli_png([str(tmp_path / "shadelab-view.toml")], str(tmp_path / "cli.png")) == png
    args = shlex.split(exp["command"])       # the scene's own file with --set: the same bytes
    assert args[:3] == ["shadelab", "render", scene_path] and "--set" in args
    assert 'render.shading="gouraud"' in args and "lights.0.position=[1.5, -0.5, 2.5]" in args
    assert cli_png(args[2:], str(tmp_path / "cli2.png")) == png
    # and the pixels are render()'s
    sc = Scene.load(str(tmp_path / "shadelab-view.toml"))
    from shadelab.conventions import to_png_bytes
    assert encode(to_png_bytes(shadelab.render(sc), "linear"), True) == png


def test_command_with_options_when_options_say_it_all(scene_path, tmp_path):
    server = ViewServer(scene_path)

    async def body(client):
        ws, init = await connect(client, server.token)
        st = init["state"]
        st["render"].update(shading="flat", viewer="infinite", space="world")
        st["image"].update(width=30, height=20, samples=2)
        await ws.send_json({"type": "state", "seq": 1, "final": True, "state": st})
        h, png, _ = await next_frame(ws)
        await ws.send_json({"type": "export", "seq": 1, "state": st})
        exp = await ws.receive_json(timeout=30)
        return png, exp

    png, exp = run(with_client(server, body))
    args = shlex.split(exp["command"])
    assert args[:3] == ["shadelab", "render", scene_path]
    assert cli_png(args[2:], str(tmp_path / "opts.png")) == png


def test_bad_messages_are_answered_and_the_server_goes_on(scene_path):
    server = ViewServer(scene_path)

    async def body(client):
        ws, init = await connect(client, server.token)
        st = init["state"]
        bad = ["not json", "[]", "{}", '{"type": "state"}', '{"type": "state", "seq": "one", "state": {}}',
               '{"type": "state", "seq": 1, "state": 5}', '{"type": "rm -rf", "seq": 1, "state": {}}',
               "[" * 100000 + "]" * 100000, json.dumps({"type": "state", "seq": 1, "state": st, "pad": "x" * 300000})]
        for text in bad:
            await ws.send_str(text)
            m = await ws.receive_json(timeout=30)
            assert m["type"] == "error" and m["message"], text[:40]
        await ws.send_bytes(b"\x00\x01")
        assert (await ws.receive_json(timeout=30))["type"] == "error"
        # values the scene refuses: the error names the field, shown in the page; the next state renders
        for change, needle in ((lambda s: s["image"].update(width=10 ** 6), "image.width"),
                               (lambda s: s["image"].update(width=4096, height=4096, samples=16), "image"),
                               (lambda s: s["lights"][0].update(position=None), "lights.0.position"),
                               (lambda s: s["camera"].update(near=-1), "camera.near"),
                               (lambda s: s["render"].update(shading=["phong"] * 10), "render.shading"),
                               (lambda s: s.update(term="no-such-term"), "term")):
            bad_state = json.loads(json.dumps(st))
            change(bad_state)
            await ws.send_json({"type": "state", "seq": 3, "final": True, "state": bad_state})
            m = await next_frame(ws)
            assert isinstance(m, dict) and m["seq"] == 3 and needle in m["message"], m
        await ws.send_json({"type": "state", "seq": 4, "final": True, "state": st})
        h, png, _ = await next_frame(ws)
        assert h["seq"] == 4 and png[:4] == b"\x89PNG"
        # NaN (not JSON, but what a browser's JSON.parse would never send) is refused too
        await ws.send_str('{"type": "state", "seq": 5, "final": true, "state": {"camera": {"fov_y": NaN}}}')
        m = await next_frame(ws)
        assert isinstance(m, dict) and "camera.fov_y" in m["message"]
        # a second connection works meanwhile
        ws2, _ = await connect(client, server.token)
        await ws2.close()
        await ws.close()
    run(with_client(server, body))


def test_newest_state_wins_and_one_frame_is_in_flight(scene_path):
    server = ViewServer(scene_path)

    async def body(client):
        ws, init = await connect(client, server.token)
        st = init["state"]
        n = 40
        for i in range(n):               # a burst: no waiting for frames
            st["lights"][0]["position"] = [2 * np.cos(i / 5), 2, 2 * np.sin(i / 5)]
            await ws.send_json({"type": "state", "seq": i, "final": i == n - 1, "state": st})
        seqs = []
        while True:
            h, _, _ = await next_frame(ws)
            seqs.append(h["seq"])
            if h["seq"] == n - 1:
                break
        assert seqs == sorted(seqs)             # never an older state after a newer one
        assert len(seqs) < n / 2                # the states that came meanwhile were dropped, not queued
        assert h["final"] and h["server"]["in_flight_max"] == 1 and h["server"]["received"] == n
        await ws.close()
    run(with_client(server, body))
    assert server.stats["max_in_flight"] == 1


def test_ab_sides_and_terms(scene_path):
    server = ViewServer(scene_path)

    async def body(client):
        ws, init = await connect(client, server.token)
        st = init["state"]
        st["b"] = {"render": {"shading": "flat"}}
        await ws.send_json({"type": "state", "seq": 2, "final": True, "state": st})
        a = await next_frame(ws)
        b = await next_frame(ws)
        return init, a, b

    init, (ha, pa, _), (hb, pb, _) = run(with_client(server, body))
    assert (ha["side"], ha["last"], hb["side"], hb["last"]) == ("a", False, "b", True)
    base = Scene.load(scene_path)
    from shadelab.conventions import to_png_bytes
    flat = dataclasses.replace(base, render=dataclasses.replace(base.render, shading="flat"))
    assert pa == encode(to_png_bytes(shadelab.render(base), "linear"), True)
    assert pb == encode(to_png_bytes(shadelab.render(flat), "linear"), True)
    # the term selector is offered exactly when render(aovs=[...]) works here
    try:
        works = isinstance(shadelab.render(base, aovs=["diffuse"]), dict)
    except Exception:  # noqa: BLE001
        works = False
    assert bool(init["features"]["aovs"]) == works
    assert init["features"]["mistakes"] == list(shadelab.scene.MISTAKES)


def test_notebook_view_serves_from_a_background_thread(scene_path):
    pytest.importorskip("IPython", reason="the inline viewer needs IPython")
    v = shadelab.view(scene_path)          # shadelab.view: the package, callable
    try:
        assert "<iframe" in v._repr_html_() and v.url in v._repr_html_()
        with urllib.request.urlopen(v.url, timeout=30) as r:       # this thread is free meanwhile
            assert r.status == 200 and b"app.js" in r.read()
        bad = v.url.replace(v.server.token, "x" * len(v.server.token))
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(bad, timeout=30)
        assert e.value.code == 403
    finally:
        v.close()
    importlib.import_module("shadelab.view.server")    # the subpackage imported: still callable
    assert callable(shadelab.view)


def test_cli_bad_scene_is_one_line_error(tmp_path, capsys):
    assert cli.main(["view", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("shadelab: error:") and "missing.toml" in err[0]
    assert cli.main(["view", str(tmp_path / "missing.toml"), "--port", "70000"]) == 2


def test_in_a_notebook_the_viewer_shows_inline_and_the_kernel_stays_usable(scene_path):
    nbformat = pytest.importorskip("nbformat", reason="the notebook test needs nbformat")
    nbclient = pytest.importorskip("nbclient", reason="the notebook test needs nbclient")
    pytest.importorskip("ipykernel", reason="the notebook test needs ipykernel")
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(f"import shadelab\nv = shadelab.view({scene_path!r})\nv"),
                nbformat.v4.new_code_cell("import urllib.request\nurllib.request.urlopen(v.url, timeout=30).status, 6 * 7"),
                nbformat.v4.new_code_cell("v.close()")]
    env_path = os.pathsep.join(p for p in (os.path.join(os.path.dirname(shadelab.__file__), ".."),
                                           os.environ.get("PYTHONPATH")) if p)
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = env_path           # the kernel imports this shadelab
    try:
        nbclient.NotebookClient(nb, timeout=120, kernel_name="python3").execute()
    finally:
        if old is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = old
    html = nb.cells[0].outputs[0]["data"]["text/html"]
    assert "<iframe" in html and "/t/" in html
    assert nb.cells[1].outputs[0]["data"]["text/plain"] == "(200, 42)"


def test_numbers_as_the_page_writes_them_are_no_change(scene_path):
    base = Scene.load(scene_path)
    st = json.loads(json.dumps(S.initial_state(base)).replace(".0,", ",").replace(".0]", "]"))
    assert st["lights"][0]["ambient"] == [0, 0, 0]            # ints, as JSON.stringify writes 0.0
    assert S.state_changes(base, st) == []


def test_loopback_names():
    from shadelab.view.server import is_loopback
    assert all(is_loopback(h) for h in ("127.0.0.1", "127.0.0.2", "localhost", "::1", "[::1]"))
    assert not any(is_loopback(h) for h in ("0.0.0.0", "::", "192.168.1.2", "evil.example", "127.0.0.1.evil.example"))


def test_gl_backend_frames_are_shadelab_render_gl(scene_path, tmp_path):
    """`shadelab view --backend gl` in its own process (the GL context is the process's), its final
    frame against `shadelab render --backend gl` in another."""
    import subprocess
    import sys
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
    from _view import Server
    with Server(scene_path, ("--backend", "gl")) as server:
        async def body():
            import aiohttp
            host = server.url.split("/")[2]
            async with aiohttp.ClientSession() as s:
                async with s.ws_connect(server.url + "ws", headers={"Origin": f"http://{host}"}) as ws:
                    init = await ws.receive_json(timeout=60)
                    await ws.send_json({"type": "state", "seq": 1, "final": True, "state": init["state"]})
                    return await next_frame(ws)
        got = run(body())
    if isinstance(got, dict):
        if "no OpenGL context" in got["message"]:
            pytest.skip(f"no OpenGL context here: {got['message']}")
        raise AssertionError(got)
    header, png, _ = got
    out = tmp_path / "gl.png"
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(shadelab.__file__)))
    subprocess.run([sys.executable, "-m", "shadelab", "render", scene_path, "--backend", "gl", "-o", str(out), "-q"],
                   check=True, env=env, timeout=120)
    assert header["format"] == "png" and out.read_bytes() == png


def test_a_huge_message_closes_only_its_connection(scene_path):
    server = ViewServer(scene_path)

    async def body(client):
        ws, init = await connect(client, server.token)
        import aiohttp
        try:
            await ws.send_str("x" * (5 * 1024 * 1024))
            msg = await ws.receive(timeout=30)
            assert msg.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.ERROR), msg
        except (ConnectionError, aiohttp.ClientError):
            pass                                    # the server closed it while it was being sent
        ws2, init2 = await connect(client, server.token)            # the server goes on
        await ws2.send_json({"type": "state", "seq": 1, "final": True, "state": init2["state"]})
        h, png, _ = await next_frame(ws2)
        assert png[:4] == b"\x89PNG"
    run(with_client(server, body))
