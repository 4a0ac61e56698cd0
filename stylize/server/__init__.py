"""The web app's server (``stylize serve``): Starlette + uvicorn, one render thread.

:func:`create_app` (:mod:`.app`) builds the ASGI app (handlers in :mod:`.routes`, the live
stream in :mod:`.stream`, its settings a :class:`ServerConfig`); :class:`RenderWorker`
(:mod:`.worker`) is the thread that owns the GL context; :class:`BackgroundServer` runs the
app on a local port in a thread.
"""

from .app import create_app
from .background import BackgroundServer
from .config import ServerConfig
from .worker import RenderWorker

__all__ = ["BackgroundServer", "RenderWorker", "ServerConfig", "create_app"]
