"""The web app's server (``stylize serve``): Starlette + uvicorn, one render thread.

:func:`create_app` builds the ASGI app (routes in :mod:`.app`, the live stream in
:mod:`.stream`); :class:`RenderWorker` (:mod:`.worker`) is the thread that owns the GL
context; :class:`BackgroundServer` runs the app on a local port in a thread.
"""

from .app import ServerConfig, create_app
from .background import BackgroundServer
from .worker import RenderWorker, Superseded

__all__ = ["BackgroundServer", "RenderWorker", "ServerConfig", "Superseded", "create_app"]
