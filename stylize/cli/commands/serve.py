"""``stylize serve``: the browser app (Starlette + uvicorn), on localhost by default."""

from __future__ import annotations

import sys

from ...base.errors import StylizeError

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
    p.add_argument("--max-queued-mpx", type=float, default=50.0,
                   help="megapixels of work in flight at once; beyond it requests get 503 "
                        "with Retry-After (default 50)")
    p.add_argument("--max-video-frames", type=int, default=600,
                   help="longest clip the Video tab takes, in frames (default 600: 25 s at "
                        "24 fps)")
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="a Host name the server answers to, besides this machine's names and "
                        "addresses (repeatable; '*' for any, which lets other sites' pages "
                        "reach the server through DNS rebinding)")
    p.add_argument("--bake-cache-mb", type=float, default=256.0,
                   help="memory for the mesh tab's mipmap bakes, MiB (default 256; a bake is "
                        "about 85)")
    p.add_argument("--live-cache-mb", type=float, default=192.0,
                   help="memory for the live tab's post-processors, MiB (default 192; 84 "
                        "bytes a pixel of each frame size in use)")
    p.add_argument("--header-timeout", type=float, default=10.0,
                   help="seconds a client may take to send a request's headers (default 10)")
    p.add_argument("--body-timeout", type=float, default=60.0,
                   help="seconds a client may take to send a request's body (default 60)")
    p.add_argument("--max-connections", type=int, default=128,
                   help="open connections beyond which new ones get 503 (default 128)")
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
    from ...server.app import create_app
    from ...server.background import bind_socket, url_of, uvicorn_server
    from ...server.config import LOOPBACK_HOSTS, ServerConfig, machine_hosts

    if not 0 <= args.port <= 65535:
        raise StylizeError(f"--port {args.port}: expected 0 to 65535")
    positive = {"--max-upload-mb": args.max_upload_mb, "--max-upload-mpx": args.max_upload_mpx,
                "--max-queued-mpx": args.max_queued_mpx, "--bake-cache-mb": args.bake_cache_mb,
                "--live-cache-mb": args.live_cache_mb, "--header-timeout": args.header_timeout,
                "--body-timeout": args.body_timeout, "--max-connections": args.max_connections,
                "--max-video-frames": args.max_video_frames}
    for flag, value in positive.items():
        if not value > 0 or value == float("inf"):
            raise StylizeError(f"{flag} {value}: expected a positive number")
    loopback = args.host in LOOPBACK_HOSTS
    # Beyond loopback the server still checks Host (a page elsewhere could otherwise point
    # a name of its own at this machine), against every name it can be reached by here.
    hosts = [*(LOOPBACK_HOSTS if loopback else machine_hosts(args.host)),
             *(name.strip().lower() for name in args.allow_host if name.strip())]
    config = ServerConfig(
        max_upload_bytes=int(args.max_upload_mb * MIB),
        max_upload_pixels=int(args.max_upload_mpx * 1e6),
        max_queued_pixels=int(args.max_queued_mpx * 1e6),
        allowed_hosts=("*",) if "*" in hosts else tuple(dict.fromkeys(hosts)),
        bake_cache_bytes=int(args.bake_cache_mb * MIB),
        live_cache_bytes=int(args.live_cache_mb * MIB),
        header_timeout=args.header_timeout,
        body_timeout=args.body_timeout,
        max_connections=args.max_connections,
        max_video_frames=args.max_video_frames,
    )
    sock = bind_socket(args.host, args.port)
    url = url_of(sock)
    if args.host in ("0.0.0.0", "::"):
        url = url.replace(args.host if args.host != "::" else "[::]", "127.0.0.1")
    print(f"stylize: serving on {url} (Ctrl+C to stop)", flush=True)
    if not loopback:
        print("stylize: warning: listening beyond this machine; anyone who can reach "
              f"{args.host} can use the app", file=sys.stderr, flush=True)
        answered = ("any name" if config.allowed_hosts == ("*",)
                    else ", ".join(config.allowed_hosts))
        print(f"stylize: answering to Host: {answered} (more with --allow-host NAME)",
              file=sys.stderr, flush=True)
    if args.open:
        import webbrowser

        webbrowser.open(url)
    uvicorn_server(create_app(config), log_level=args.log_level).run(sockets=[sock])
    return 0
