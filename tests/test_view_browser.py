"""shadelab view end to end in a real headless browser: Playwright driving Debian's chromium
(/usr/bin/chromium; Playwright's own browser downloads are not used).  The server runs as
shadelab.view() runs it in a notebook: on a background thread of this process."""
from __future__ import annotations

import base64
import importlib.util
import io
import json
import os
import pathlib
import shlex
import time

import numpy as np
import pytest

pytest.importorskip("aiohttp", reason="shadelab view needs aiohttp (pip install 'shadelab[view]')")
pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright (pip install playwright)")
CHROMIUM = "/usr/bin/chromium"
if not os.path.exists(CHROMIUM):
    pytest.skip(f"the browser tests need Debian's chromium at {CHROMIUM} (apt-get install chromium)",
                allow_module_level=True)

from playwright.sync_api import sync_playwright  # noqa: E402

import shadelab  # noqa: E402
from shadelab import cli  # noqa: E402
from shadelab.conventions import to_png_bytes  # noqa: E402
from shadelab.scene import Scene  # noqa: E402
from shadelab.view import state as S  # noqa: E402
from shadelab.view.server import encode  # noqa: E402

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]
ROOT = pathlib.Path(__file__).resolve().parents[1]

SCENE = """
[image]
width = 96
height = 80
[camera]
eye = [0.3, 0.4, 3.0]
[[lights]]
type = "point"
position = [0.8, 0.7, 1.6]
[[lights]]
type = "directional"
direction = [1, -1, -1]
diffuse = [0.3, 0.3, 0.5]
[[objects]]
primitive = "sphere"
rings = 16
segments = 32
[objects.material]
diffuse = [0.7, 0.3, 0.2]
specular = [0.5, 0.5, 0.5]
shininess = 30
[[objects]]
primitive = "torus"
translate = [0.9, -0.4, -0.8]
rotate = [60, 20, 0]
"""


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("view") / "scene.toml"
    p.write_text(SCENE)
    return str(p)


@pytest.fixture(scope="module")
def viewer(scene_path):
    v = shadelab.view(scene_path)
    yield v
    v.close()


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 1200, "height": 900})
    pg = ctx.new_page()
    problems: list[str] = []
    pg.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    pg.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    pg.problems = problems
    yield pg
    ctx.close()


def open_view(page, url: str) -> None:
    page.goto(url)
    page.wait_for_function("() => window.__viewer && window.__viewer.ready", timeout=60000)
    settle(page)


def settle(page) -> None:
    page.evaluate("window.__viewer.whenSettled(60000)")


def shown_png(page, side="a") -> bytes:
    return base64.b64decode(page.evaluate(f"window.__viewer.pngBase64('{side}')"))


def expected_png(base: Scene, st: dict, side="a") -> bytes:
    sc = S.scene_from_state(base, st, side)
    from shadelab.conventions import output_transfer
    return encode(to_png_bytes(shadelab.render(sc), output_transfer(sc)), True)


def export_and_render(page, tmp_path) -> bytes:
    """The page's export, rendered by the command line (its own code), as PNG bytes."""
    exp = page.evaluate("window.__viewer.requestExport()")
    (tmp_path / "shadelab-view.toml").write_text(exp["toml"])
    args = shlex.split(exp["command"])
    assert args[:2] == ["shadelab", "render"]
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert cli.main(["render", *args[2:], "-o", "out.png"]) == 0
    finally:
        os.chdir(cwd)
    return (tmp_path / "out.png").read_bytes()


def test_page_loads_and_shows_shadelabs_pixels(page, viewer, scene_path):
    open_view(page, viewer.url)
    st = page.evaluate("window.__viewer.state")
    png = shown_png(page)
    assert png == expected_png(Scene.load(scene_path), st)
    # the canvas shows those bytes' pixels (no colour management on the way)
    from PIL import Image
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    rgba = np.frombuffer(base64.b64decode(page.evaluate("window.__viewer.canvasBase64('a')")), np.uint8)
    assert np.array_equal(rgba.reshape(rgb.shape[0], rgb.shape[1], 4)[..., :3], rgb)
    assert page.problems == []


def test_every_control_then_the_export_renders_the_same_bytes(page, viewer, scene_path, tmp_path):
    open_view(page, viewer.url)
    page.click("#c-ab")                 # the B side's controls too
    settle(page)
    # two by the mouse, the way a user does it ...
    before = page.evaluate("window.__viewer.stats.framesShown")
    page.select_option("#c-render-shading", "flat")
    page.click("#c-render-two_sided")
    settle(page)
    assert page.evaluate("window.__viewer.stats.framesShown") > before
    # ... then every option of every select and every checkbox through the same DOM events, in the
    # page (a mouse round trip per control would take the test's time); each must bring a new frame
    missed = page.evaluate("""async () => {
        const v = window.__viewer, missed = [], ids = (q) => [...document.querySelectorAll(q)].map((e) => e.id);
        const step = async (id, act) => {
            const n = v.stats.framesShown; act(document.getElementById(id)); await v.whenSettled(60000);
            if (v.stats.framesShown <= n) missed.push(id);
        };
        for (const id of ids('#controls select')) {
            const values = [...document.getElementById(id).options].map((o) => o.value);
            for (const value of values.slice(1).concat(values.slice(0, 1))) {
                const el = document.getElementById(id);     // the panel may have been rebuilt
                if (!el || el.value === value) continue;
                await step(id, (e) => { e.value = value; e.dispatchEvent(new Event('change')); });
            }
        }
        for (const id of ids('#controls input[type=checkbox]')) {
            if (id === 'c-ab' || id === 'c-gizmo') continue;
            // the B side's mistakes are the same controls as A's: one of them stands for all
            if (id.startsWith('c-b-render-mistakes-') && id !== 'c-b-render-mistakes-reflect-sign') continue;
            const twice = id.includes('mistakes');          // mistakes on and off again (one at a time)
            for (let k = 0; k < (twice ? 2 : 1); k++) await step(id, (e) => e.click());
        }
        return missed;
    }""")
    assert missed == [], missed
    seen = page.evaluate("window.__viewer.stats.framesShown")
    # sliders and number boxes: through their number fields; colours through their pickers
    for sid, value in (("c-materials-0-shininess-n", "250"), ("c-lights-0-spot_cutoff-n", "40"),
                       ("c-camera-fov_y-n", "35"), ("c-image-samples", "2"), ("c-image-width", "64")):
        if page.locator(f"#{sid}").count():
            page.fill(f"#{sid}", value)
            page.dispatch_event(f"#{sid}", "change")
            settle(page)
    for cid in ("c-materials-1-diffuse", "c-lights-1-specular", "c-render-global_ambient"):
        page.eval_on_selector(f"#{cid}", "e => { e.value = '#3366cc'; e.dispatchEvent(new Event('input')); "
                                         "e.dispatchEvent(new Event('change')); }")
        settle(page)
    assert seen > 50
    st = page.evaluate("window.__viewer.state")
    assert st["materials"][1]["diffuse"] == [0x33 / 255, 0x66 / 255, 0xcc / 255]
    assert st["materials"][0]["shininess"] == 250 and st["image"]["samples"] == 2 and st["b"] is not None
    errors = page.evaluate("window.__viewer.stats.errors")
    assert errors == [], errors
    png = shown_png(page)
    assert png == export_and_render(page, tmp_path)
    base = Scene.load(scene_path)
    assert shown_png(page, "b") == expected_png(base, st, "b")
    assert page.problems == []


def test_drag_the_light_and_the_camera(page, viewer, scene_path, tmp_path):
    open_view(page, viewer.url)
    h = [x for x in page.evaluate("window.__viewer.handles('a')") if x["i"] == 0][0]
    box = page.locator("#view-a canvas.ovl").bounding_box()
    w = page.evaluate("window.__viewer.state.image.width")
    k = box["width"] / w
    x0, y0 = box["x"] + h["x"] * k, box["y"] + h["y"] * k
    before = page.evaluate("window.__viewer.state.lights[0].position")
    page.mouse.move(x0, y0)
    page.mouse.down()
    for i in range(1, 16):
        page.mouse.move(x0 - 2 * i * k, y0 + 1.5 * i * k)
    page.mouse.up()
    settle(page)
    after = page.evaluate("window.__viewer.state.lights[0].position")
    assert after != before
    # the handle followed the pointer: the light now projects where the pointer let go
    h2 = [x for x in page.evaluate("window.__viewer.handles('a')") if x["i"] == 0][0]
    assert abs(h2["x"] - (h["x"] - 30)) < 1.5 and abs(h2["y"] - (h["y"] + 22.5)) < 1.5
    # orbit: drag elsewhere
    eye = page.evaluate("window.__viewer.state.camera.eye")
    page.mouse.move(box["x"] + 5, box["y"] + 5)
    page.mouse.down()
    page.mouse.move(box["x"] + 40, box["y"] + 15, steps=8)
    page.mouse.up()
    page.mouse.wheel(0, -120)
    settle(page)
    assert page.evaluate("window.__viewer.state.camera.eye") != eye
    assert page.evaluate("window.__viewer.stats.lastFormat") == "png"
    assert shown_png(page) == export_and_render(page, tmp_path)
    assert page.problems == []


def test_the_url_reopens_the_same_view(page, viewer, browser):
    open_view(page, viewer.url)
    page.evaluate("""() => { const v = window.__viewer, s = v.state;
        s.render.shading = 'gouraud'; s.lights[0].position = [0.25, -0.5, 2]; s.camera.eye = [1, 1, 2.5];
        s.materials[1] = {ambient: [0, 0, 0], diffuse: [0.1, 0.9, 0.2], specular: [1, 1, 1],
                          emission: [0, 0, 0], shininess: 12.5};
        s.wire = true; v.setState(s, true); }""")
    settle(page)
    page.wait_for_timeout(300)           # the address bar follows the state (after a short delay)
    link = page.url
    assert "#s=" in link and link == page.evaluate("window.__viewer.link()")
    st, png = page.evaluate("window.__viewer.state"), shown_png(page)
    other = browser.new_context().new_page()
    open_view(other, link)
    assert other.evaluate("window.__viewer.state") == st
    assert shown_png(other) == png
    other.context.close()


def test_another_origin_or_a_wrong_token_cannot_drive_it(page, viewer):
    ws_url = viewer.url.replace("http://", "ws://") + "ws"
    probe = """async (url) => await new Promise((resolve) => {
        const ws = new WebSocket(url); let opened = false, got = null;
        ws.onopen = () => { opened = true; };
        ws.onmessage = (e) => { got = typeof e.data === 'string' ? e.data.slice(0, 20) : 'binary'; };
        ws.onclose = () => resolve({opened, got});
        setTimeout(() => { resolve({opened, got, timeout: true}); ws.close(); }, 5000);
    })"""
    # a page from another origin, in the same browser, knowing even the token
    page.route("http://evil.test/**", lambda route: route.fulfill(status=200, content_type="text/html",
                                                                   body="<html><body>evil</body></html>"))
    page.goto("http://evil.test/")
    r = page.evaluate(probe, ws_url)
    assert r["opened"] is False and r["got"] is None, r
    # the viewer's own origin with a wrong token: neither the page nor the socket
    open_view(page, viewer.url)
    bad = viewer.url.replace(viewer.server.token, "A" * len(viewer.server.token))
    r = page.evaluate(probe, bad.replace("http://", "ws://") + "ws")
    assert r["opened"] is False, r
    resp = page.goto(bad)
    assert resp.status == 403


def test_a_malformed_message_is_answered_and_the_server_goes_on(page, viewer):
    open_view(page, viewer.url)
    ws_url = viewer.url.replace("http://", "ws://") + "ws"
    r = page.evaluate("""async (url) => await new Promise((resolve) => {
        const ws = new WebSocket(url); ws.binaryType = 'arraybuffer'; const got = [];
        ws.onmessage = (e) => {
            if (typeof e.data !== 'string') { got.push('frame'); ws.close(); resolve(got); return; }
            const m = JSON.parse(e.data); got.push(m.type + ':' + (m.message || '').slice(0, 60));
            if (m.type === 'init') {
                window.__good = m.state;
                ws.send('{"type": "state", "seq": 1, "state": {"image": {"width": 1e9}}}');
            } else if (m.seq === 1) ws.send('this is not json');
            else ws.send('{"type": "state", "seq": 2, "final": true, "state": ' + JSON.stringify(window.__good) + '}');
        };
        setTimeout(() => resolve(got), 20000);
    })""", ws_url)
    assert r[0].startswith("init") and r[-1] == "frame", r
    assert any(x.startswith("error:malformed") for x in r) and any("image.width" in x for x in r), r
    # a render error shows in the page, and the page goes on
    page.evaluate("window.__viewer.change(['lights', 0, 'attenuation'], [0, 0, 0], true)")
    page.wait_for_function("() => !document.getElementById('error').hidden")
    assert "lights.0.attenuation" in page.inner_text("#error")
    page.evaluate("window.__viewer.change(['lights', 0, 'attenuation'], [1, 0, 0], true)")
    settle(page)
    assert page.is_hidden("#error")


def test_rapid_input_keeps_one_frame_in_flight(page, viewer, tmp_path):
    open_view(page, viewer.url)
    n = page.evaluate("""async () => { const v = window.__viewer; let n = 0;
        for (let i = 0; i < 300; i++) { v.orbit(2, 0.3); n++; if (i % 10 === 0) await new Promise(r => setTimeout(r, 1)); }
        v.finish(); await v.whenSettled(); return n; }""")
    stats = page.evaluate("window.__viewer.stats")
    assert stats["maxInFlight"] == 1 and stats["server"]["in_flight_max"] == 1
    assert stats["sent"] < n / 2                   # the states in between were replaced, never queued
    assert shown_png(page) == export_and_render(page, tmp_path)


def _soak_module():
    spec = importlib.util.spec_from_file_location("soak_view", ROOT / "benchmarks" / "soak_view.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.soak
def test_soak(browser, scene_path):
    """Random input for SHADELAB_SOAK_SECONDS (default 3; CI sets 60): no error, memory flat (at most
    50 MB growth after the warm-up), never more than one frame in flight."""
    seconds = float(os.environ.get("SHADELAB_SOAK_SECONDS", "3"))
    r = _soak_module().soak(scene_path, seconds, browser=browser)
    assert r["errors"] == [], r["errors"][:5]
    assert r["max_in_flight"] == 1 and r["server_in_flight_max"] == 1
    assert r["growth_mb"] <= 50, r
    assert r["frames"] > 0


def test_probe_and_terms_when_this_shadelab_has_them(page, viewer, scene_path):
    open_view(page, viewer.url)
    features = page.evaluate("window.__viewer.features")
    base = Scene.load(scene_path)
    if features["probe"]:
        w, h = page.evaluate("[window.__viewer.state.image.width, window.__viewer.state.image.height]")
        r = page.evaluate(f"window.__viewer.probe({w // 2}, {h // 2})")
        from shadelab.probe import probe
        assert r["result"] == json.loads(json.dumps(probe(base, w // 2, h // 2)))
        assert page.is_visible("#probe-out") and "n.l" in page.inner_text("#probe-out")
    else:
        assert page.is_hidden("#probe-hint")
    if features["aovs"]:
        page.select_option("#c-term", "diffuse")
        settle(page)
        img = shadelab.render(base, aovs=["diffuse"])["diffuse"]
        assert shown_png(page) == encode(to_png_bytes(img, "linear"), True)
    else:
        assert page.locator("#c-term").count() == 0
