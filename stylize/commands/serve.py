"""``stylize serve``: the browser app (Starlette + uvicorn), on localhost by default."""

from __future__ import annotations

import sys

from ..errors import StylizeError

MIB = 1 << 20


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "serve", help="run the browser app",
        description="Serve the app: stylize photographs and edit textures live in a browser. "
                    "Prints the URL to open; Ctrl+C stops it.",
    )
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1: this machine only; "
                        "0.0.0.0 lets every machine that can reach this one use it)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0: any free)")
    p.add_argument("--max-upload-mb", type=float, default=32.0,
                   help="largest upload in MiB (default 32)")
    p.add_argument("--max-upload-mpx", type=float, default=25.0,
                   help="largest upload in megapixels (default 25)")
    p.add_argument("--open", action="store_true", help="open the page in the default browser")
    p.add_argument("--log-level", default="warning",
                   choices=("critical", "error", "warning", "info", "debug"))
    p.set_defaults(run=run)


def run(args) -> int:
    try:
        import uvicorn  # noqa: F401
        from starlette import __version__  # noqa: F401
    except ImportError as exc:
        raise StylizeError(f"the app needs its extras ({exc.name} is missing): "
                           "pip install -e '.[app]'") from None
    from ..server.app import create_app
    from ..server.background import bind_socket, url_of, uvicorn_server
    from ..server.config import LOOPBACK_HOSTS, ServerConfig

    if not 0 <= args.port <= 65535:
        raise StylizeError(f"--port {args.port}: expected 0 to 65535")
    if args.max_upload_mb <= 0 or args.max_upload_mpx <= 0:
        raise StylizeError("--max-upload-mb and --max-upload-mpx must be positive")
    loopback = args.host in LOOPBACK_HOSTS
    config = ServerConfig(
        max_upload_bytes=int(args.max_upload_mb * MIB),
        max_upload_pixels=int(args.max_upload_mpx * 1e6),
        # Bound to every interface, the server answers to whatever name reaches it.
        allowed_hosts=LOOPBACK_HOSTS if loopback else ("*",),
    )
    sock = bind_socket(args.host, args.port)
    url = url_of(sock)
    if args.host in ("0.0.0.0", "::"):
        url = url.replace(args.host if args.host != "::" else "[::]", "127.0.0.1")
    print(f"stylize: serving on {url} (Ctrl+C to stop)", flush=True)
    if not loopback:
        print("stylize: warning: listening beyond this machine; anyone who can reach "
              f"{args.host} can use the app", file=sys.stderr, flush=True)
    if args.open:
        import webbrowser

        webbrowser.open(url)
    uvicorn_server(create_app(config), log_level=args.log_level).run(sockets=[sock])
    return 0
