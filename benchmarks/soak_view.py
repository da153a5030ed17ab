"""Soak of `shadelab view`: random input from a real browser for a while; the server's memory must
stay flat (at most 50 MB growth after the warm-up), with no error and never more than one frame
in flight.

    python benchmarks/soak_view.py                    # 10 minutes, the 512x512 benchmark scene
    python benchmarks/soak_view.py --seconds 60 [--scene SCENE]

The server runs in its own process (`python -m shadelab view`), so its resident memory is measured
alone; chromium (Debian's, through Playwright) sends the input: orbits, light drags, shading and
lighting switches, shininess, size and samples, the wireframe, A/B on and off, pauses (final PNGs).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _view import CHROMIUM, CHROMIUM_ARGS, Server, open_page, write_scene  # noqa: E402

RANDOM_INPUT = """(seed) => {
  const v = window.__viewer;
  let x = seed >>> 0;
  const rnd = () => { x ^= x << 13; x >>>= 0; x ^= x >>> 17; x ^= x << 5; x >>>= 0; return x / 4294967296; };
  const pick = (a) => a[Math.floor(rnd() * a.length)];
  window.__soak = { stop: false, actions: 0 };
  (async () => {
    while (!window.__soak.stop) {
      const s = v.state, r = rnd();
      if (r < 0.45) v.orbit((rnd() - 0.5) * 30, (rnd() - 0.5) * 10, false);
      else if (r < 0.65 && s.lights.length) {
        const lt = s.lights[0];
        if (lt.position) lt.position = lt.position.map((c) => c + (rnd() - 0.5) * 0.3);
        if (lt.direction) lt.direction = lt.direction.map((c) => c + (rnd() - 0.5) * 0.3);
        v.setState(s, false);
      }
      else if (r < 0.72) { s.render.shading = pick(["flat", "gouraud", "phong"]); v.setState(s, true); }
      else if (r < 0.76) { s.render.lighting = pick(["phong", "blinn-phong"]); v.setState(s, true); }
      else if (r < 0.82) { s.materials[0] = Object.assign({}, v.scene.objects[0].material, s.materials[0] || {},
                                                          { shininess: Math.exp(rnd() * 7) }); v.setState(s, false); }
      else if (r < 0.85) { const w = pick([128, 256, 384, v.initial.image.width]);
                           s.image.width = w; s.image.height = w; s.image.samples = pick([1, 1, 2]); v.setState(s, true); }
      else if (r < 0.87) { s.wire = !s.wire; v.setState(s, true); }
      else if (r < 0.89) { s.b = s.b ? null : { render: JSON.parse(JSON.stringify(s.render)), term: "color" };
                           v.setState(s, true); }
      else if (r < 0.92) { s.render.two_sided = !s.render.two_sided; v.setState(s, true); }
      else { v.finish(); await new Promise((res) => setTimeout(res, 50 + rnd() * 250)); }
      window.__soak.actions++;
      await new Promise((res) => setTimeout(res, 16));
    }
  })();
}"""


def soak(scene: str, seconds: float, browser=None, seed: int = 12345, warmup: float | None = None) -> dict:
    """Run the soak; returns errors, max_in_flight (page), server_in_flight_max, growth_mb, frames, ..."""
    own = None
    if browser is None:
        from playwright.sync_api import sync_playwright
        own = sync_playwright().start()
        browser = own.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
    try:
        with Server(scene) as server:
            page = open_page(browser, server.url)
            problems: list[str] = []
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.evaluate(RANDOM_INPUT, seed)
            warmup = min(10.0, seconds * 0.2) if warmup is None else warmup
            start = time.perf_counter()
            samples = []
            base_rss = None
            while (t := time.perf_counter() - start) < seconds:
                time.sleep(min(1.0, max(0.05, seconds - t)))
                rss = server.rss_mb()
                samples.append((time.perf_counter() - start, rss))
                if base_rss is None and samples[-1][0] >= warmup:
                    base_rss = rss
                if server.proc.poll() is not None:
                    problems.append(f"the server exited with status {server.proc.returncode}")
                    break
            page.evaluate("window.__soak.stop = true")
            page.evaluate("window.__viewer.finish(); window.__viewer.whenSettled(120000)")
            stats = page.evaluate("""() => { const s = window.__viewer.stats;
                return {errors: s.errors, maxInFlight: s.maxInFlight, server: s.server, frames: s.framesShown,
                        sent: s.sent, actions: window.__soak.actions}; }""")
            page.close()
            end_rss = server.rss_mb()
            peak = max(r for _, r in samples) if samples else end_rss
            base_rss = base_rss if base_rss is not None else (samples[0][1] if samples else end_rss)
            return {"seconds": seconds, "errors": problems + stats["errors"], "max_in_flight": stats["maxInFlight"],
                    "server_in_flight_max": (stats["server"] or {}).get("in_flight_max"),
                    "frames": stats["frames"], "sent": stats["sent"], "actions": stats["actions"],
                    "rss_start_mb": base_rss, "rss_end_mb": end_rss, "rss_peak_mb": peak,
                    "growth_mb": max(end_rss, peak) - base_rss, "samples": samples}
    finally:
        if own is not None:
            browser.close()
            own.stop()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--scene", help="a scene or mesh file (default: the 512x512 10k-triangle benchmark scene)")
    ap.add_argument("--seed", type=int, default=12345)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        scene = a.scene or write_scene(tmp)
        r = soak(scene, a.seconds, seed=a.seed)
    print(f"soak of shadelab view: {r['seconds']:.0f} s, {r['actions']} random inputs, {r['sent']} states sent, "
          f"{r['frames']} frames shown; load average {os.getloadavg()[0]:.1f}")
    print(f"server RSS: {r['rss_start_mb']:.1f} MB after the warm-up, peak {r['rss_peak_mb']:.1f} MB, "
          f"end {r['rss_end_mb']:.1f} MB: growth {r['growth_mb']:.1f} MB (goal <= 50)")
    print(f"frames in flight at most: page {r['max_in_flight']}, server {r['server_in_flight_max']} (goal 1)")
    print(f"errors: {len(r['errors'])}" + "".join(f"\n  {e}" for e in r["errors"][:10]))
    ok = not r["errors"] and r["max_in_flight"] == 1 and r["server_in_flight_max"] == 1 and r["growth_mb"] <= 50
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
