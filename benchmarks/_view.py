"""Shared pieces of bm_view.py and soak_view.py: the benchmark scene as files, a `shadelab view`
server in its own process (its URL and its resident memory), and Debian's chromium via Playwright."""
from __future__ import annotations

import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def write_scene(folder: str, size: int = 512, freq: int = 22) -> str:
    """The benchmark scene of _common.py (geodesic sphere, 20 freq^2 triangles: 9680 for 22; one point
    light, Blinn-Phong, local viewer) as an OBJ and a scene file in `folder`; the scene file's path."""
    sys.path.insert(0, HERE)
    from _common import CAMERA, LIGHT, MATERIAL, geodesic_sphere, sphere_radius
    pos, faces, nrm = geodesic_sphere(freq, sphere_radius())
    obj = os.path.join(folder, "sphere.obj")
    with open(obj, "w") as f:
        f.writelines(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in pos)
        f.writelines(f"vn {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in nrm)
        f.writelines(f"f {a}//{a} {b}//{b} {c}//{c}\n" for a, b, c in faces + 1)

    def v(t):
        return "[" + ", ".join(repr(float(x)) for x in t) + "]"
    scene = os.path.join(folder, "scene.toml")
    with open(scene, "w") as f:
        f.write(f"[image]\nwidth = {size}\nheight = {size}\n\n[camera]\n"
                + "".join(f"{k} = {v(x) if isinstance(x, tuple) else repr(x)}\n" for k, x in CAMERA.items())
                + "\n[[lights]]\ntype = \"point\"\n" + "".join(f"{k} = {v(x)}\n" for k, x in LIGHT.items())
                + "\n[[objects]]\nmesh = \"sphere.obj\"\n\n[objects.material]\n"
                + "".join(f"{k} = {v(x) if isinstance(x, tuple) else repr(x)}\n" for k, x in MATERIAL.items()))
    return scene


class Server:
    """`python -m shadelab view SCENE` in a child process running this checkout's src/."""

    def __init__(self, scene: str, extra_args: tuple = ()):
        env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.proc = subprocess.Popen([sys.executable, "-m", "shadelab", "view", scene, *extra_args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        line = self.proc.stdout.readline()
        if not line.startswith("shadelab view: "):
            self.proc.kill()
            raise RuntimeError(f"the server did not start: {line}{self.proc.stderr.read()}")
        self.url = line.split(": ", 1)[1].strip()

    def rss_mb(self) -> float:
        with open(f"/proc/{self.proc.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
        return float("nan")

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_page(browser, url: str, viewport=(1400, 900)):
    page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
    page.goto(url)
    page.wait_for_function("() => window.__viewer && window.__viewer.ready", timeout=120000)
    page.evaluate("window.__viewer.whenSettled(120000)")
    return page


def percentile(xs, q: float) -> float:
    xs = sorted(xs)
    if not xs:
        return float("nan")
    k = (len(xs) - 1) * q
    lo = int(k)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def wait(seconds: float) -> None:
    time.sleep(seconds)
