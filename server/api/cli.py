"""``python -m server serve``: run the app with uvicorn (flags override ``CLEARCOAT_*``)."""

from __future__ import annotations

import argparse

#: flag -> Settings field, for the flags that override settings
FLAGS = {
    "host": ("--host", str, "interface to bind"),
    "port": ("--port", int, "TCP port (0: any free port)"),
    "data_dir": ("--data-dir", str, "folder of the database, uploads and caches"),
    "database_path": ("--database", str, "SQLite catalog file (default: in the data folder)"),
    "database_url": ("--database-url", str, "postgresql://... that render nodes share (default: the SQLite file)"),
    "node_name": ("--node-name", str, "this node's name in session leases (default: host name:port)"),
    "max_sessions": ("--max-sessions", int, "sessions beyond this get 503"),
    "session_idle_timeout_s": ("--session-idle-timeout", float, "seconds before an idle session ends"),
    "frame_quality_interactive": ("--quality-interactive", int, "JPEG quality while dragging (1-100)"),
    "frame_quality_still": ("--quality-still", int, "JPEG quality of the still frame (1-100)"),
    "interactive_scale": ("--interactive-scale", float, "frame scale while dragging (0-1]"),
    "still_delay_ms": ("--still-delay-ms", float, "idle ms before the still frame"),
    "renderer": ("--renderer", str, "'module:Class' of the renderer"),
}


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("serve", help="serve the review page, REST API and frame stream")
    for field, (flag, kind, help_text) in FLAGS.items():
        parser.add_argument(flag, dest=field, type=kind, default=None, help=f"{help_text} (CLEARCOAT_{field.upper()})")
    parser.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    parser.set_defaults(handler=run)


def settings_from_args(args: argparse.Namespace):
    """Settings from the environment (an unknown ``CLEARCOAT_*`` variable is refused) and the flags."""
    from server.settings import Settings

    overrides = {field: getattr(args, field) for field in FLAGS if getattr(args, field, None) is not None}
    return Settings.from_environment(**overrides)


def serve(settings, log_level: str = "info") -> None:
    """Run uvicorn in this process until interrupted."""
    import os

    import uvicorn

    from server import malloc
    from server.api.app import create_app

    malloc.tune()  # before the threads (server/malloc.py)

    # the render and upload processes read the data folder from the environment
    os.environ.update(settings.child_environment())
    from server.storage.postgres import redact_url

    where = redact_url(settings.database_url) if settings.database_url else settings.resolved_database_path()
    print(f"clearcoat: data in {settings.data_dir} (CLEARCOAT_DATA_DIR); database {where}; node {settings.resolved_node_name()}", flush=True)
    app = create_app(settings)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=log_level, **uvicorn_options(settings))


def uvicorn_options(settings) -> dict:
    """The uvicorn options the frame socket needs (tests run their server with the same)."""
    return {
        # per-message deflate off: on JPEG it costs as much CPU as the encode and saves nothing (DESIGN 6)
        "ws_per_message_deflate": False,
        # frames of a message up to 4x the cap reach the handler, which answers with an error
        # naming the limit; beyond that the protocol layer closes the socket (1009) before
        # buffering it
        "ws_max_size": 4 * settings.max_ws_message_bytes,
    }


def run(args: argparse.Namespace) -> int:
    import sys

    from server.settings import UnknownVariableError

    try:
        settings = settings_from_args(args)
    except UnknownVariableError as exc:
        print(f"clearcoat: {exc}", file=sys.stderr)
        return 2
    serve(settings, args.log_level)
    return 0
