"""A viewer server in a background thread, for tests, benchmarks and screenshots."""
from __future__ import annotations

import threading
import time

from ..errors import MimicError
from .server import ServerOptions, ViewerServer, bind_socket, is_loopback

__all__ = ["BackgroundServer"]


class BackgroundServer:
    """A viewer server on a loopback port in a background thread (tests, benchmarks, screenshots).

    Use as a context manager; ``url`` is the page's address.
    """

    def __init__(self, model, host: str = "127.0.0.1", port: int = 0, **options):
        import uvicorn

        if not is_loopback(host):
            raise MimicError("a background viewer server listens on loopback addresses only")
        self.sock = bind_socket(host, port)
        self.port = self.sock.getsockname()[1]
        self.url = f"http://{host}:{self.port}/"
        self.viewer = ViewerServer(model, ServerOptions(**options))
        self._server = uvicorn.Server(uvicorn.Config(self.viewer.app, log_level="warning", ws_max_size=1 << 20,
                                                     lifespan="off"))
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [self.sock]}, daemon=True)

    def __enter__(self) -> "BackgroundServer":
        self._thread.start()
        t0 = time.monotonic()
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() - t0 > 10:
                raise RuntimeError("the viewer server did not start")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=10)
        self.sock.close()
        self.viewer.close()
