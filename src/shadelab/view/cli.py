"""The ``shadelab view`` subcommand: add_parser(subparsers) and run(args)."""
from __future__ import annotations

import argparse
import sys


def add_parser(subparsers) -> argparse.ArgumentParser:
    from ..cli import whole_number
    p = subparsers.add_parser("view", help="an interactive viewer in the browser (shadelab's own pixels)")
    p.add_argument("scene", help="a .toml/.json scene or a mesh file")
    p.add_argument("--port", type=whole_number(0, 65535, "a port number"), default=0, help="port to listen on (default: any free one)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1; any other is reachable from elsewhere)")
    p.add_argument("--backend", choices=("cpu", "gl"), default="cpu")
    p.add_argument("--open", action="store_true", help="open the page in the default browser")
    p.set_defaults(run=run)
    return p


def run(a: argparse.Namespace) -> int:
    import asyncio
    from ..errors import ShadelabError
    from ..scene import Scene
    try:
        import aiohttp  # noqa: F401
    except ImportError:
        raise ShadelabError("needs aiohttp: pip install 'shadelab[view]'", field="view") from None
    scene = Scene.load(a.scene)
    from .server import ViewServer, is_loopback
    server = ViewServer(scene, backend=a.backend, host=a.host, port=a.port)
    if not is_loopback(a.host):
        print(f"shadelab: warning: listening on {a.host}: other machines can reach this viewer "
              "(the token in its URL is all that keeps them out)", file=sys.stderr)

    async def main() -> None:
        try:
            url = await server.start()
        except OSError as e:
            raise ShadelabError(f"cannot listen on {a.host}:{a.port}: {e.strerror or e}", field="port") from None
        print(f"shadelab view: {url}", flush=True)
        if a.open:
            import webbrowser
            webbrowser.open(url)
        try:
            await asyncio.Event().wait()
        finally:
            await server.stop()

    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
    return 0
