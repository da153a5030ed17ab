"""``shadelab view``: an interactive viewer in the browser whose pixels are shadelab's own.

    shadelab view SCENE|MESH [--port N] [--host 127.0.0.1] [--backend cpu|gl] [--open]

In Python (Jupyter): ``shadelab.view(scene)`` starts the server on a background thread and
shows the page inline (an IFrame); the kernel stays usable.  The server: server.py; the
state <-> Scene mapping and the export: state.py; the page: static/.
"""
from __future__ import annotations

import sys
import types

from .cli import add_parser  # noqa: F401


class Viewer:
    """A running viewer (server on its own thread): ``url``, ``close()``; shows itself as an IFrame."""

    def __init__(self, scene, backend: str = "cpu", host: str = "127.0.0.1", port: int = 0,
                 width: int | str = "100%", height: int = 720):
        import asyncio
        import threading
        try:
            import aiohttp  # noqa: F401
        except ImportError:
            from ..errors import ShadelabError
            raise ShadelabError("needs aiohttp: pip install 'shadelab[view]'", field="view") from None
        from .server import ViewServer
        self.server = ViewServer(scene, backend=backend, host=host, port=port)
        self.width, self.height = width, height
        self._loop = asyncio.new_event_loop()
        started = threading.Event()
        failure: list[BaseException] = []

        def serve() -> None:
            asyncio.set_event_loop(self._loop)
            try:
                self._loop.run_until_complete(self.server.start())
            except BaseException as e:  # noqa: BLE001 - handed to the caller
                failure.append(e)
                started.set()
                return
            started.set()
            self._loop.run_forever()
            self._loop.run_until_complete(self.server.stop())
            self._loop.close()

        self._thread = threading.Thread(target=serve, name="shadelab-view-server", daemon=True)
        self._thread.start()
        started.wait()
        if failure:
            raise failure[0]
        self.url = self.server.url

    def close(self) -> None:
        """Stop the server (its thread ends)."""
        if self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(10)

    def iframe(self):
        from IPython.display import IFrame
        return IFrame(self.url, width=self.width, height=self.height)

    def _repr_html_(self) -> str:
        try:
            return self.iframe()._repr_html_()
        except ImportError:             # no IPython: the same element
            import html
            return (f'<iframe src="{html.escape(self.url)}" width="{html.escape(str(self.width))}" '
                    f'height="{html.escape(str(self.height))}" frameborder="0"></iframe>')

    def __repr__(self) -> str:
        return f"<shadelab viewer at {self.url}>"


def view(scene, backend: str = "cpu", host: str = "127.0.0.1", port: int = 0, width: int | str = "100%",
         height: int = 720) -> Viewer:
    """Serve `scene` (a Scene or a scene/mesh path) to the browser from a background thread and return
    the Viewer; as a notebook cell's value it shows the page inline (IPython.display.IFrame)."""
    return Viewer(scene, backend=backend, host=host, port=port, width=width, height=height)


class _CallableModule(types.ModuleType):
    """``shadelab.view`` is this package; calling it calls view() (so ``shadelab.view(scene)`` works
    whether or not the package was imported first)."""

    def __call__(self, *args, **kwargs):
        return view(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
