"""Latency of `shadelab view`, measured in the browser: input to new pixels, and the final PNG.

    python benchmarks/bm_view.py [--drags 6] [--moves 60] [--size 512] [--scene SCENE]

The server (`python -m shadelab view`, this checkout's src/, CPU backend, warm kernel cache) serves
the 512x512 benchmark scene of _common.py (a 9680-triangle geodesic sphere, one point light,
Blinn-Phong, Phong shading).  Debian's chromium (Playwright) drags with the mouse at ~60 moves a
second: orbit drags in the view, and drags of the shininess slider.  The page stamps each input
with performance.now() when its handler runs; the latency of an input is the time until a frame
of that state (or a newer one) has been decoded and drawn (createImageBitmap + drawImage).  The
final-PNG latency runs from the mouse's release to the lossless frame drawn.

Goals (2 cores, CPU, 512x512, 10k triangles): input to pixels median <= 50 ms and 95th percentile
<= 100 ms; final PNG <= 150 ms after the input stops.  The first drag warms up and is not counted.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import env_line  # noqa: E402
from _view import CHROMIUM, CHROMIUM_ARGS, Server, open_page, percentile, write_scene  # noqa: E402

RESET = """() => { const s = window.__viewer.stats; s.latencies = []; s.finalLatencies = []; s.renderMs = [];
                   s.encodeMs = []; s.decodeMs = []; s.serverMs = []; s.roundTrips = []; s.sent = 0; s.framesShown = 0; }"""


def drag(page, x0, y0, dx, dy, moves: int, hz: float = 60.0) -> None:
    page.mouse.move(x0, y0)
    page.mouse.down()
    t = time.perf_counter()
    for i in range(1, moves + 1):
        page.mouse.move(x0 + dx * i / moves, y0 + dy * i / moves)
        t += 1 / hz
        time.sleep(max(0.0, t - time.perf_counter()))
    page.mouse.up()
    page.evaluate("window.__viewer.whenSettled(60000)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drags", type=int, default=6, help="measured drags (half orbit, half slider)")
    ap.add_argument("--moves", type=int, default=60, help="mouse moves per drag")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--scene", help="a scene or mesh file instead of the benchmark scene")
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright
    print(f"bm_view: {env_line()}")
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        scene = a.scene or write_scene(tmp, a.size)
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        with Server(scene) as server:
            page = open_page(browser, server.url, viewport=(max(1200, a.size + 500), max(900, a.size + 200)))
            view = page.locator("#view-a canvas.ovl").bounding_box()
            cx, cy = view["x"] + view["width"] / 2, view["y"] + view["height"] / 2
            page.locator("#c-materials-0-shininess").scroll_into_view_if_needed()
            slider = page.locator("#c-materials-0-shininess").bounding_box()
            sy = slider["y"] + slider["height"] / 2

            def one(i: int) -> None:
                if i % 2 == 0:
                    drag(page, cx - 100, cy, 200 * (1 if i % 4 == 0 else -1), 40, a.moves)
                else:
                    x_lo, x_hi = slider["x"] + 4, slider["x"] + slider["width"] - 4
                    x0, x1 = (x_lo, x_hi) if i % 4 == 1 else (x_hi, x_lo)
                    drag(page, x0, sy, x1 - x0, 0, a.moves)

            load0 = os.getloadavg()[0]
            one(0)                                   # warm-up (JPEG encoder, first frames), not counted
            page.evaluate(RESET)
            for i in range(a.drags):
                one(i)
            st = page.evaluate("window.__viewer.stats")
            load1 = os.getloadavg()[0]
            page.close()
        browser.close()
    lat, fin = st["latencies"], st["finalLatencies"]
    renders = [x for x in st["renderMs"] if x > 0.5]
    print(f"{a.drags} drags of {a.moves} moves at 60 Hz ({len(lat)} inputs, {st['sent']} states sent, "
          f"{st['framesShown']} frames shown), {a.size}x{a.size}; load average {load0:.1f} -> {load1:.1f}")
    print(f"input -> new pixels: median {statistics.median(lat):.1f} ms, p95 {percentile(lat, 0.95):.1f} ms, "
          f"max {max(lat):.1f} ms   (goals: median <= 50, p95 <= 100)")
    print(f"input stops -> final PNG drawn: median {statistics.median(fin):.1f} ms, max {max(fin):.1f} ms "
          f"over {len(fin)} stops   (goal <= 150)")
    if renders:
        print(f"server render per frame: median {statistics.median(renders):.1f} ms, p95 {percentile(renders, 0.95):.1f} ms; "
              f"encode median {statistics.median(st['encodeMs']):.1f} ms (JPEG drafts and PNGs)")
    print(f"per frame: server from the state's arrival to the frame built: median {statistics.median(st['serverMs']):.1f} ms; "
          f"page from sending to the frame's arrival: median {statistics.median(st['roundTrips']):.1f} ms; "
          f"decode + draw median {statistics.median(st['decodeMs']):.1f} ms")
    print(f"frames in flight at most: page {st['maxInFlight']}, server {(st['server'] or {}).get('in_flight_max')}")
    ok = statistics.median(lat) <= 50 and percentile(lat, 0.95) <= 100 and max(fin) <= 150
    print("goals met" if ok else "goals NOT met (on a loaded machine, compare with the load average above)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
