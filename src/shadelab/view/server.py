"""The viewer's web server (aiohttp): one page, its two assets and a websocket for frames.

URLs (TOKEN: random, made at start-up; a wrong one is refused with 403):
    /t/TOKEN/          the page          /t/TOKEN/app.js, /t/TOKEN/app.css   its assets
    /t/TOKEN/ws        the websocket (its Origin must be this server's own)
Nothing else is served: no file is ever looked up by a name from the client.

Websocket messages, client -> server (JSON text, at most MAX_MESSAGE bytes):
    {"type": "state", "seq": n, "final": bool, "state": {...}}   the whole state (state.py)
    {"type": "export", "seq": n, "state": {...}}                  -> {"type": "export", toml, command, ...}
    {"type": "probe", "seq": n, "state": {...}, "x": px, "y": py} (only when shadelab.probe exists)
server -> client:
    {"type": "init", state, features, scene, limits}              on connecting
    {"type": "error", "seq": n, "message": "..."}                 a bad message or a render error
    binary frames: uint32 (big-endian) header length, the JSON header, the image bytes (JPEG while
    the state is a draft, the PNG of `shadelab render` when it is final), then, when the state asks
    for the wireframe, float32 segments (x0, y0, x1, y1 in image pixels, row 0 at the top).

Each connection has one slot for the newest state: a state that arrives while a frame is being made
replaces the one waiting, so at most one frame is in flight and no queue grows.  Frames are made
on one worker thread (the CPU kernels release the GIL), so the event loop keeps answering.
"""
from __future__ import annotations

import asyncio
import dataclasses
import hmac
import importlib.util
import io
import json
import os
import secrets
import struct
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from ..conventions import output_transfer
from ..errors import ShadelabError
from ..scene import Scene
from . import state as S

#: a message longer than this is answered with an error (the connection stays)
MAX_MESSAGE = 256 * 1024
#: aiohttp closes a connection whose message is longer than this
HARD_MAX_MESSAGE = 4 * MAX_MESSAGE
#: most wireframe segments sent with a frame
MAX_EDGES = 400_000
STATIC = os.path.join(os.path.dirname(__file__), "static")
ASSETS = {"app.js": "text/javascript", "app.css": "text/css"}
def is_loopback(host: str) -> bool:
    """Whether a host name or address (IPv6 with or without brackets) is this machine's loopback."""
    import ipaddress
    host = host.strip("[]")
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
JPEG_QUALITY = 85


def _read_static(name: str) -> bytes:
    with open(os.path.join(STATIC, name), "rb") as f:
        return f.read()


def scene_bounds(scene: Scene) -> tuple[list[float], list[float]]:
    """(lo, hi) world-space box of the objects (framing.scene_box), a unit box when there are none."""
    from ..framing import scene_box
    try:
        box = scene_box(scene.objects, scene.base_dir)
    except ShadelabError:
        box = None
    if box is None:
        return [-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]
    return [float(x) for x in box[0]], [float(x) for x in box[1]]


def object_mesh(scene: Scene, obj):
    """The Mesh of an object, as the renderer resolves it (cached there)."""
    from ..prepare import resolve_mesh
    return resolve_mesh(obj, scene.base_dir)


def _edges(mesh) -> np.ndarray:
    """(E, 2) int64 unique undirected edges of a mesh's faces, as vertex rows (vertices split by uv or
    normal share a position: one edge, at the first vertex of each position), cached on the mesh when
    it allows."""
    cache = getattr(mesh, "_cache", None)
    if isinstance(cache, dict) and "view.edges" in cache:
        return cache["view.edges"]
    f = np.asarray(mesh.faces, np.int64)
    pid = getattr(mesh, "position_id", None)
    if pid is not None:          # vertices split by uv/normal share a position: one edge, not two
        f = np.asarray(pid, np.int64)[f]
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    e = np.unique(e, axis=0)
    if pid is not None:          # the first vertex of each position id stands for it
        pid = np.asarray(pid, np.int64)
        first = np.full(int(pid.max()) + 1 if len(pid) else 0, -1, np.int64)
        first[pid[::-1]] = np.arange(len(pid))[::-1]
        e = first[e]
    if isinstance(cache, dict):
        cache["view.edges"] = e
    return e


def clip_from_world(scene: Scene) -> np.ndarray:
    """(4, 4) clip_from_world of the scene's camera for its image's aspect (column vectors; the page
    projects world points with it: NDC = clip.xy / clip.w, pixel x = (ndc.x + 1) W / 2,
    y = (1 - ndc.y) H / 2)."""
    from ..transforms import clip_from_view, view_from_world
    return clip_from_view(scene.camera, scene.image.width / scene.image.height) @ view_from_world(scene.camera)


def wire_segments(scene: Scene) -> np.ndarray:
    """(E, 4) float32 screen segments of every object's mesh edges whose ends are in front of the
    near plane (screen pixels of the image, row 0 at the top)."""
    from ..transforms import world_from_object
    m = clip_from_world(scene)
    W, H = scene.image.width, scene.image.height
    out = []
    total = 0
    for obj in scene.objects:
        mesh = object_mesh(scene, obj)
        p = np.asarray(mesh.positions, np.float64)
        e = _edges(mesh)
        mc = m @ world_from_object(obj)
        c = p @ mc[:3, :3].T + mc[:3, 3]
        w = p @ mc[3, :3] + mc[3, 3]
        ok = w > 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            sx = (c[:, 0] / w + 1) * (W / 2)
            sy = (1 - c[:, 1] / w) * (H / 2)
        keep = ok[e[:, 0]] & ok[e[:, 1]]
        e = e[keep][: MAX_EDGES - total]
        seg = np.stack([sx[e[:, 0]], sy[e[:, 0]], sx[e[:, 1]], sy[e[:, 1]]], 1).astype(np.float32)
        out.append(seg)
        total += len(seg)
        if total >= MAX_EDGES:
            break
    return np.concatenate(out) if out else np.zeros((0, 4), np.float32)


def display_bytes(image: np.ndarray, term: str, transfer: str) -> np.ndarray:
    """(H, W, 3) uint8 of a rendered image or AOV: colour terms as PNG bytes (transfer, round half
    up), normals as (n + 1) / 2, other geometry terms stretched over their finite range."""
    from ..conventions import to_png_bytes
    from ..terms import is_color_term
    if term == "color" or is_color_term(term):
        return to_png_bytes(image, transfer)
    a = np.asarray(image, np.float64)
    if term == "normal":
        a = (a + 1) / 2
    else:
        fin = a[np.isfinite(a)]
        lo, hi = (float(fin.min()), float(fin.max())) if fin.size else (0.0, 1.0)
        a = np.where(np.isfinite(a), (a - lo) / (hi - lo if hi > lo else 1.0), 0.0)
    if a.shape[-1] == 1:
        a = np.repeat(a, 3, axis=-1)
    elif a.shape[-1] == 2:
        a = np.concatenate([a, np.zeros(a.shape[:-1] + (1,))], -1)
    return to_png_bytes(a, "linear")


def encode(rgb8: np.ndarray, final: bool, quality: int = JPEG_QUALITY) -> bytes:
    """PNG exactly as `shadelab render` writes it (io.images.write_png, fast), or a JPEG draft."""
    from PIL import Image
    buf = io.BytesIO()
    img = Image.fromarray(rgb8, "RGB")
    if final:
        img.save(buf, format="PNG", compress_level=1)
    else:
        img.save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def frame_message(header: dict, image: bytes, extra: bytes = b"") -> bytes:
    header = dict(header, image_bytes=len(image), extra_bytes=len(extra))
    h = json.dumps(header, separators=(",", ":")).encode()
    return struct.pack(">I", len(h)) + h + image + extra


class ViewServer:
    """One scene, served to any number of pages (each its own connection and state)."""

    def __init__(self, scene: Scene | str, backend: str = "cpu", host: str = "127.0.0.1", port: int = 0,
                 token: str | None = None, jpeg_quality: int = JPEG_QUALITY):
        self.base = scene if isinstance(scene, Scene) else Scene.load(os.fspath(scene))
        self.backend = backend
        self.host, self.port = host, port
        self.token = token or secrets.token_urlsafe(18)
        self.jpeg_quality = jpeg_quality
        self.executor = ThreadPoolExecutor(1, thread_name_prefix="shadelab-view")
        self.features: dict | None = None
        self.stats = {"connections": 0, "frames": 0, "errors": 0, "max_in_flight": 0, "received": 0}
        self._assets = {name: _read_static(name) for name in ASSETS}
        self._page = _read_static("index.html")
        self._runner = None
        self.bounds = scene_bounds(self.base)

    # ------------------------------------------------------------------ app
    def make_app(self):
        from aiohttp import web
        app = web.Application(client_max_size=MAX_MESSAGE)
        app.router.add_get("/t/{token}/", self._page_handler)
        app.router.add_get("/t/{token}/ws", self._ws_handler)
        app.router.add_get("/t/{token}/{asset}", self._asset_handler)
        app.on_startup.append(self._on_startup)
        app.on_cleanup.append(self._on_cleanup)
        return app

    @property
    def url(self) -> str:
        host = self.host if self.host not in ("0.0.0.0", "::", "") else "127.0.0.1"
        host = f"[{host}]" if ":" in host and not host.startswith("[") else host
        return f"http://{host}:{self.port}/t/{self.token}/"

    async def start(self) -> str:
        """Listen (port 0: any free port); returns the page's URL."""
        from aiohttp import web
        self._runner = web.AppRunner(self.make_app(), access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        await site.start()
        if self.port == 0:
            self.port = int(self._runner.addresses[0][1])
        return self.url

    async def stop(self) -> None:
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    async def _on_startup(self, app) -> None:
        loop = asyncio.get_running_loop()
        self.features = await loop.run_in_executor(self.executor, self._detect)

    async def _on_cleanup(self, app) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)

    def _detect(self) -> dict:
        """What this shadelab can do, found by trying (and the kernels loaded on the way)."""
        from .. import render
        from ..scene import Camera, ImageSettings, Light, Object
        from ..terms import COLOR_TERMS, GEOMETRY_TERMS
        tiny = Scene(objects=(Object(primitive="cube"),), lights=(Light(type="point", position=(2, 2, 2)),),
                     camera=Camera(eye=(0, 0, 3)), image=ImageSettings(width=4, height=4))
        try:
            render(tiny, backend=self.backend)
        except Exception:  # noqa: BLE001 - reported on the first frame instead
            pass
        aovs: list[str] = []
        try:
            out = render(tiny, backend=self.backend, aovs=["diffuse"])
            if isinstance(out, dict) and "diffuse" in out:
                aovs = ["color", *[t for t in COLOR_TERMS if t != "color"],
                        *[f"light{i}" for i in range(len(self.base.lights))], *GEOMETRY_TERMS]
        except Exception:  # noqa: BLE001 - no AOVs in this version: the selector is hidden
            aovs = []
        probe = importlib.util.find_spec("shadelab.probe") is not None
        from ..scene import MISTAKES
        return {"aovs": aovs, "probe": probe, "mistakes": list(MISTAKES), "backend": self.backend}

    def init_message(self) -> dict:
        objects = []
        for i, obj in enumerate(self.base.objects):
            name = obj.primitive or os.path.basename(obj.mesh if isinstance(obj.mesh, str)
                                                     else (getattr(obj.mesh, "source", None) or f"mesh {i}"))
            objects.append({"name": name, "material": S.material_fields(S.shown_material(self.base, i)),
                            "own": obj.material is not None})
        lo, hi = self.bounds
        center = [(a + b) / 2 for a, b in zip(lo, hi)]
        radius = max(float(np.linalg.norm(np.subtract(hi, lo)) / 2), 1e-6)
        return {"type": "init", "state": S.initial_state(self.base), "features": self.features or {},
                "scene": {"name": os.path.basename(self.base.source or "scene"), "objects": objects,
                          "lo": lo, "hi": hi, "center": center, "radius": radius, "framed": self.base.framed},
                "limits": {"max_side": S.MAX_SIDE, "max_samples_total": S.MAX_SAMPLES_TOTAL,
                           "max_message": MAX_MESSAGE, "max_lights": S.MAX_LIGHTS}}

    # ------------------------------------------------------------------ http
    def _token_ok(self, request) -> bool:
        return hmac.compare_digest(request.match_info.get("token", "").encode(), self.token.encode())

    def _headers(self, request) -> dict:
        return {"Cache-Control": "no-store", "Referrer-Policy": "no-referrer", "X-Content-Type-Options": "nosniff",
                "Content-Security-Policy": f"default-src 'none'; script-src 'self'; style-src 'self'; "
                                           f"img-src 'self' blob: data:; connect-src 'self' ws://{request.host}; "
                                           "base-uri 'none'; form-action 'none'"}

    async def _page_handler(self, request):
        from aiohttp import web
        if not self._token_ok(request):
            raise web.HTTPForbidden(text="shadelab view: wrong token (open the URL it printed)")
        return web.Response(body=self._page, content_type="text/html", charset="utf-8",
                            headers=self._headers(request))

    async def _asset_handler(self, request):
        from aiohttp import web
        if not self._token_ok(request):
            raise web.HTTPForbidden(text="shadelab view: wrong token")
        name = request.match_info["asset"]
        if name not in ASSETS:
            raise web.HTTPNotFound(text="not found")
        return web.Response(body=self._assets[name], content_type=ASSETS[name], charset="utf-8",
                            headers=self._headers(request))

    def origin_ok(self, request) -> bool:
        """The websocket's Origin is this server's own (http://HOST:PORT as the page was loaded), and
        on a loopback address the Host is a loopback name (no DNS rebinding)."""
        origin = request.headers.get("Origin")
        host = request.headers.get("Host", "")
        if not origin or origin != f"http://{host}":
            return False
        if is_loopback(self.host):
            name = host.split("]")[0] + "]" if host.startswith("[") else host.rsplit(":", 1)[0]
            return is_loopback(name)
        return True

    async def _ws_handler(self, request):
        from aiohttp import WSMsgType, web
        if not self._token_ok(request):
            raise web.HTTPForbidden(text="shadelab view: wrong token")
        if not self.origin_ok(request):
            raise web.HTTPForbidden(text="shadelab view: refused: the websocket's Origin is not this server's")
        ws = web.WebSocketResponse(max_msg_size=HARD_MAX_MESSAGE, compress=False)
        await ws.prepare(request)
        self.stats["connections"] += 1
        session = Session(self, ws)
        await ws.send_json(self.init_message())
        worker = asyncio.create_task(session.run())
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    await session.on_text(msg.data)
                elif msg.type == WSMsgType.BINARY:
                    await session.error(None, "binary messages are not accepted; send JSON text")
                elif msg.type == WSMsgType.ERROR:
                    break
        finally:
            session.closed = True
            session.wake.set()
            worker.cancel()
        return ws


@dataclasses.dataclass
class Request:
    kind: str           # "state" | "export" | "probe"
    seq: int
    state: dict
    final: bool = False
    x: float = 0.0
    y: float = 0.0
    received: float = 0.0       # time.perf_counter() when it arrived


class Session:
    """One page's connection: the newest request waiting, at most one being made."""

    def __init__(self, server: ViewServer, ws):
        self.server, self.ws = server, ws
        self.pending: Request | None = None
        self.side_requests: list[Request] = []     # export / probe: answered in order, not dropped
        self.wake = asyncio.Event()
        self.closed = False
        self.in_flight = 0
        self.max_in_flight = 0
        self.received = 0
        self.rendered = 0
        self._cache_key: str | None = None
        self._cache: dict = {}

    async def error(self, seq: Any, message: str) -> None:
        self.server.stats["errors"] += 1
        if not self.ws.closed:
            await self.ws.send_json({"type": "error", "seq": seq, "message": message})

    async def on_text(self, data: str) -> None:
        if len(data) > MAX_MESSAGE:
            await self.error(None, f"message of {len(data)} bytes refused (at most {MAX_MESSAGE})")
            return
        try:
            msg = json.loads(data, parse_constant=lambda c: None)
        except (ValueError, RecursionError) as e:
            await self.error(None, f"malformed message: {str(e)[:200]}")
            return
        if not isinstance(msg, dict) or msg.get("type") not in ("state", "export", "probe"):
            await self.error(None, "malformed message: expected {\"type\": \"state\" | \"export\" | \"probe\", ...}")
            return
        seq = msg.get("seq", 0)
        if isinstance(seq, bool) or not isinstance(seq, int):
            await self.error(None, "malformed message: seq must be a whole number")
            return
        st = msg.get("state")
        if not isinstance(st, dict):
            await self.error(seq, "malformed message: state must be an object")
            return
        final = msg.get("final", False)
        if not isinstance(final, bool):
            await self.error(seq, "malformed message: final must be true or false")
            return
        self.received += 1
        self.server.stats["received"] += 1
        if msg["type"] == "state":
            self.pending = Request("state", seq, st, final, received=time.perf_counter())  # the newest wins
        else:
            x, y = msg.get("x", 0), msg.get("y", 0)
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (x, y)):
                await self.error(seq, "malformed message: x and y must be numbers")
                return
            if len(self.side_requests) >= 4:
                await self.error(seq, "too many export/probe requests at once")
                return
            self.side_requests.append(Request(msg["type"], seq, st, final, float(x), float(y)))
        self.wake.set()

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        while not self.closed:
            await self.wake.wait()
            self.wake.clear()
            while not self.closed and (self.side_requests or self.pending):
                req = self.side_requests.pop(0) if self.side_requests else self.pending
                if req is self.pending:
                    self.pending = None
                self.in_flight += 1
                self.max_in_flight = max(self.max_in_flight, self.in_flight)
                self.server.stats["max_in_flight"] = max(self.server.stats["max_in_flight"], self.in_flight)
                try:
                    out = await loop.run_in_executor(self.server.executor, self.produce, req)
                except RuntimeError:      # the executor is shut down: the server is stopping
                    return
                finally:
                    self.in_flight -= 1
                for m in out:
                    if self.ws.closed:
                        return
                    try:
                        if isinstance(m, bytes):
                            await self.ws.send_bytes(m)
                        else:
                            await self.ws.send_str(m)
                    except (ConnectionError, RuntimeError):
                        return

    # ------------------------------------------------------------------ in the worker thread
    def produce(self, req: Request) -> list:
        """The messages answering one request (runs on the worker thread)."""
        try:
            if req.kind == "export":
                return [self._export(req)]
            if req.kind == "probe":
                return [self._probe(req)]
            return self._frames(req)
        except ShadelabError as e:
            self.server.stats["errors"] += 1
            return [json.dumps({"type": "error", "seq": req.seq, "message": str(e)})]
        except MemoryError:
            self.server.stats["errors"] += 1
            return [json.dumps({"type": "error", "seq": req.seq, "message": "out of memory: try a smaller size"})]
        except Exception as e:  # noqa: BLE001 - a bug: shown in the page, the server goes on
            self.server.stats["errors"] += 1
            return [json.dumps({"type": "error", "seq": req.seq,
                                "message": f"internal error: {type(e).__name__}: {str(e)[:300]}"})]

    def _render_side(self, st: dict, side: str):
        from .. import render
        scene = S.scene_from_state(self.server.base, st, side)
        term = S.term_of(st, side)
        if term == "color":
            img = render(scene, backend=self.server.backend)
        else:
            if term not in (self.server.features or {}).get("aovs", []):
                raise ShadelabError(f"no such term {term!r} here", field="term")
            img = render(scene, backend=self.server.backend, aovs=[term])[term]
        return scene, display_bytes(img, term, output_transfer(scene))

    def _frames(self, req: Request) -> list:
        st = S.check_state(req.state)
        key_state = {k: v for k, v in st.items() if k not in S.OVERLAY_KEYS}
        key = json.dumps(key_state, sort_keys=True)
        t0 = time.perf_counter()
        if key != self._cache_key:
            self._cache_key, self._cache = None, {}
            sides = ("a", "b") if st.get("b") else ("a",)
            self._cache = {side: self._render_side(st, side) for side in sides}
            self._cache_key = key
            self.rendered += 1
        t1 = time.perf_counter()
        out = []
        sides = list(self._cache)
        for i, side in enumerate(sides):
            scene, rgb8 = self._cache[side]
            t2 = time.perf_counter()
            data = encode(rgb8, req.final, self.server.jpeg_quality)
            t3 = time.perf_counter()
            extra = wire_segments(scene).tobytes() if st.get("wire") is True else b""
            header = {"type": "frame", "seq": req.seq, "side": side, "last": i == len(sides) - 1,
                      "format": "png" if req.final else "jpeg", "final": req.final,
                      "width": scene.image.width, "height": scene.image.height,
                      "render_ms": round((t1 - t0) * 1e3, 2), "encode_ms": round((t3 - t2) * 1e3, 2),
                      "clip_from_world": [float(x) for x in clip_from_world(scene).ravel()],
                      "server": {"in_flight_max": self.max_in_flight, "received": self.received,
                                 "rendered": self.rendered}}
            header["server_ms"] = round((time.perf_counter() - req.received) * 1e3, 2)
            out.append(frame_message(header, data, extra))
        self.server.stats["frames"] += 1
        return out

    def _export(self, req: Request) -> str:
        st = S.check_state(req.state)
        base, backend = self.server.base, self.server.backend
        msg = {"type": "export", "seq": req.seq}
        for side, suffix in (("a", ""), ("b", "_b")):
            if side == "b" and not st.get("b"):
                break
            scene = S.scene_from_state(base, st, side)
            msg["toml" + suffix] = S.export_toml(scene)
            msg["command" + suffix] = S.render_command(base, st, side, backend,
                                                       "shadelab-view.toml" if side == "a" else "shadelab-view-b.toml")
        return json.dumps(msg)

    def _probe(self, req: Request) -> str:
        if not (self.server.features or {}).get("probe"):
            raise ShadelabError("this shadelab has no probe", field="probe")
        from .. import probe as P
        scene = S.scene_from_state(self.server.base, S.check_state(req.state))
        x, y = int(req.x), int(req.y)
        result = P.probe(scene, x, y)
        table = P.format_table(result) if hasattr(P, "format_table") else json.dumps(result, indent=1)
        return json.dumps({"type": "probe", "seq": req.seq, "x": x, "y": y, "result": result, "text": table})
