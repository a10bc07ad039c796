"""Real-time interactive viewer in the browser (``mimic serve``, ``mimic demo``).

:mod:`mimic.viewer.messages` is the wire protocol, :mod:`mimic.viewer.server`
the starlette app, ``static/`` the page.  The synthesis per session lives in
:mod:`mimic.stream`.
"""
from .server import ServerOptions, ViewerServer, create_app, serve

__all__ = ["ServerOptions", "ViewerServer", "create_app", "serve"]
