"""Server settings: one pydantic ``Settings`` read from ``CLEARCOAT_*`` environment variables.

Flags of ``python -m server serve`` override the environment (see ``server/api/cli.py``). Every
field carries its unit in its name. Everything the server writes lives under one data directory
(``CLEARCOAT_DATA_DIR``, :func:`server.paths.data_dir`): the database, uploads and caches.
:meth:`Settings.from_environment` refuses a ``CLEARCOAT_*`` variable that is neither a setting nor
one of :data:`OTHER_VARIABLES`, so a mistyped name is an error at start, never silently ignored.
"""

from __future__ import annotations

import ipaddress
import os
import socket
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from server import paths

ENV_PREFIX = "CLEARCOAT_"
#: ``CLEARCOAT_*`` variables that are not settings of the server, and who reads them.
OTHER_VARIABLES = {
    "CLEARCOAT_SHARED_DIR": "tests and tools: the shared assets folder beside the checkout",
    "CLEARCOAT_SETUP_BROWSER": "scripts/setup.sh: 0 skips installing Chromium",
    "CLEARCOAT_SETUP_CLUSTER": "scripts/setup.sh: 0 skips installing PostgreSQL and HAProxy (default: as CLEARCOAT_SETUP_BROWSER)",
    "CLEARCOAT_CHROMIUM": "tests/webui: the Chromium executable",
}


class UnknownVariableError(ValueError):
    """A ``CLEARCOAT_*`` environment variable that nothing reads (a typo, most likely)."""


class Settings(BaseSettings):
    """Everything an operator may tune. Defaults serve one workstation on 127.0.0.1:8000."""

    model_config = SettingsConfigDict(env_prefix=ENV_PREFIX, extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)

    # where data lives
    data_dir: Path = Field(
        default_factory=paths.data_dir,
        description="database, uploads and caches; default: the platform's user data folder (platformdirs)",
    )
    database_path: Path | None = Field(None, description="SQLite catalog of user paints; default: data_dir/clearcoat.db")
    database_url: str | None = Field(
        None, description="postgresql://user:password@host/db that render nodes share (catalog, keys, sessions); "
        "default: the SQLite file database_path",
    )
    upload_dir: Path | None = Field(
        None, description="where uploaded meshes and environments are kept; default: data_dir/uploads"
    )
    cache_dir: Path | None = Field(None, description="baked paint textures; default: data_dir/cache/textures")
    lod_cache_dir: Path | None = Field(None, description="measured LOD level errors; default: data_dir/cache/lod")
    stage_cache_dir: Path | None = Field(
        None, description="baked floor occlusion of meshes (server/stage/bake.py); default: data_dir/cache/stage"
    )
    bake_cache_max_bytes: int = Field(
        paths.BAKE_CACHE_MAX_BYTES, ge=0, description="bake cache size; least recently used bakes go first"
    )
    lod_cache_max_bytes: int = Field(
        paths.LOD_CACHE_MAX_BYTES, ge=0, description="LOD error cache size; least recently used entries go first"
    )
    stage_cache_max_bytes: int = Field(
        paths.STAGE_CACHE_MAX_BYTES, ge=0, description="floor bake cache size; least recently used bakes go first"
    )

    # access
    allowed_hosts: list[str] = Field(
        default_factory=list,
        description="Host names the server answers to; default: the bound address and localhost "
        "(any name when bound to a wildcard address)",
    )
    allow_anonymous_read: bool = Field(True, description="GET without a key; writes always need one when keys exist")

    # sessions
    max_sessions: int = Field(16, ge=1, le=1024, description="beyond this POST /api/sessions answers 503")
    session_idle_timeout_s: float = Field(
        300.0, gt=0.0, description="a session with no request, message or socket for this long ends"
    )

    # cluster (docs/deploy.md)
    node_name: str = Field("", description="this node's name in session leases; default: host name:port")
    session_lease_s: float = Field(
        3.0, ge=0.5, le=600.0,
        description="a node holds a session this long past its last renewal (every third); a dead node's sessions move after it",
    )

    # frames
    frame_quality_interactive: int = Field(70, ge=1, le=100, description="JPEG quality while the user drags")
    frame_quality_still: int = Field(95, ge=1, le=100, description="JPEG quality of the still frame")
    #: Half the pixels per side is a quarter of the fill, which is where llvmpipe spends its time;
    #: a dragged car at half resolution is sharp enough to aim the view.
    interactive_scale: float = Field(0.5, gt=0.0, le=1.0, description="frame side scale of the interactive tier")
    interactive_frame_ms: float = Field(
        20.0, ge=0.0,
        description="render time an interactive frame aims at; slower frames lower that session's interactive scale "
        "(server/stream/scale.py; 0: the scale stays interactive_scale)",
    )
    interactive_scale_min: float = Field(
        0.25, gt=0.0, le=1.0, description="the lowest frame side scale the interactive tier goes to when frames are slow"
    )
    #: 4 is the most llvmpipe offers (GL_MAX_SAMPLES = 4) and the usual quality/cost point on GPUs.
    still_samples: int = Field(4, ge=1, le=16, description="MSAA samples of the still frame (capped by the GPU's limit)")
    #: Saves the full-screen display pass (13-24 ms at 720p on llvmpipe) and the RGBA16F round trip.
    fold_display: bool = Field(
        True, description="single-sample single-pass frames write display sRGB from the surface shaders"
    )
    #: Measured against the full mesh in the same tier (2-core CPU, llvmpipe; docs/renderer.md, LOD):
    #: 1 px gives 26,236 of 104,946 triangles at the default camera (1280x720 and 500x500
    #: viewports, 12 m, grid of 2) at car-pixel mean ΔE00 0.9-1.1, where vertex clustering at 3 px
    #: had 34,792-65,426 triangles at 2.4-3.4; 0.5 px doubles the triangles near the car (52,472;
    #: mean 0.35), 2-3 px quarters them at mean 2-4.
    interactive_max_error_px: float = Field(
        1.0, ge=0.0, le=100.0,
        description="pixels the geometric error of the interactive tier's coarse car may span (0: the full mesh)",
    )
    still_delay_ms: float = Field(
        60.0, ge=0.0, description="idle time after the last input before the still frame (60: bench stream, N = 1)"
    )
    max_frames_in_flight: int = Field(2, ge=1, le=8, description="unacknowledged frames per stream")
    frame_trace_path: Path | None = Field(
        None, description="append a JSON line per state message and frame sent, with its timings (server/stream/trace.py; "
        "python -m server bench page sets it); default: off",
    )
    encoder_threads: int = Field(2, ge=1, le=32, description="JPEG encoder pool (the GL thread never encodes)")
    snapshot_max_side_px: int = Field(4096, ge=16, le=4096, description="largest snapshot.png side")
    snapshot_max_pixels: int = Field(
        3840 * 2160, ge=256, description="largest snapshot.png area: 4K UHD; a still this size takes seconds on llvmpipe"
    )
    max_frame_pixels: int = Field(
        2560 * 1600,
        ge=256,
        description="largest streamed frame (viewport x devicePixelRatio squared); one huge session would slow all",
    )
    swatch_size_px: int = Field(128, ge=16, le=1024, description="side of the square paint swatch")

    # input limits
    max_body_bytes: int = Field(
        5 * 1024 * 1024, ge=1024, description="request body cap; a paint file is at most 4 MiB (schema.py)"
    )
    max_upload_bytes: int = Field(64 * 1024 * 1024, ge=1024, description="mesh / environment / CSV upload cap")
    max_ws_message_bytes: int = Field(256 * 1024, ge=1024, description="largest websocket text message")
    state_messages_per_s: float = Field(
        240.0, gt=0.0, description="state messages accepted per second per stream (burst: one second's worth)"
    )
    invalid_messages_per_s: float = Field(
        50.0, gt=0.0, description="invalid websocket messages answered per second (burst: one second's worth); beyond it one summary a second"
    )
    invalid_messages_close_after: int = Field(
        2000, ge=1, description="invalid websocket messages in all after which the socket is closed (1008)"
    )
    ws_max_queued_messages: int = Field(
        64, ge=4, description="unsent messages per socket; a client that stops reading is disconnected (1008)"
    )
    max_json_depth: int = Field(32, ge=4, le=200, description="deepest nesting of objects and arrays in any JSON input")

    # quotas (per client: an API key, else the client's address)
    writes_per_s: float = Field(20.0, gt=0.0, description="write requests per second per client (burst: 5 s worth)")
    max_sessions_per_client: int = Field(8, ge=1, description="open sessions per client; beyond it 429")
    max_user_paints_per_client: int = Field(500, ge=1, description="user paints one client may own; beyond it 429")
    max_user_paints: int = Field(10_000, ge=1, description="user paints in all; beyond it 507")
    max_paints_per_import: int = Field(100, ge=1, description="paints one CSV may create")
    max_csv_rows: int = Field(100_000, ge=1, description="data rows of one CSV import")

    # isolation of heavy work
    upload_workers: int = Field(1, ge=1, le=16, description="processes that parse and validate uploads")
    upload_memory_bytes: int = Field(
        2 * 1024**3, ge=64 * 1024**2, description="address-space budget of one upload's parse (RLIMIT_AS)"
    )
    upload_time_s: float = Field(30.0, gt=0.0, description="wall-time budget of one upload's parse")
    upload_mesh_time_s: float = Field(
        600.0, gt=0.0, description="wall-time budget of one mesh upload: load, repair and LOD chain (5 M triangles: docs/meshes.md)"
    )
    max_mesh_triangles: int = Field(
        5_000_000, ge=1000,
        description="triangles of a mesh, every instance counted (a CAD car is 1-5 M); the interactive tier draws its LOD levels",
    )
    snapshot_timeout_s: float = Field(120.0, gt=0.0, description="longest one snapshot may render")

    # rendering
    renderer_idle_release_s: float = Field(
        60.0, ge=0.0, description="with no session open this long, the renderer and its GPU memory are released"
    )
    warm_up: bool = Field(
        True,
        description="at start, bake the default paint, build the default mesh's LOD chain and compile every shader "
        "variant the page can reach, before /healthz says ready (server/render/warmup.py)",
    )
    renderer_process: bool = Field(
        True, description="render in a child process (moderngl holds the GIL while it draws; see stream/render_process.py)"
    )
    renderer: str = Field(
        "server.render.renderer:Renderer",
        description="'module:Class' of the renderer (server.plan.contract.RendererFactory) the GL thread builds",
    )

    def resolved_database_path(self) -> Path:
        return self.database_path if self.database_path is not None else self.data_dir / "clearcoat.db"

    def resolved_database_url(self) -> str:
        """What :func:`server.storage.open_database` opens: ``database_url``, else the SQLite file."""
        return self.database_url or str(self.resolved_database_path())

    def resolved_node_name(self) -> str:
        return self.node_name or f"{socket.gethostname()}:{self.port or f'pid{os.getpid()}'}"

    def resolved_upload_dir(self) -> Path:
        """Folder of uploaded assets (created on demand)."""
        return self.upload_dir if self.upload_dir is not None else self.data_dir / "uploads"

    def resolved_cache_dir(self) -> Path:
        return self.cache_dir if self.cache_dir is not None else self.data_dir / "cache" / "textures"

    def resolved_lod_cache_dir(self) -> Path:
        return self.lod_cache_dir if self.lod_cache_dir is not None else self.data_dir / "cache" / "lod"

    def resolved_stage_cache_dir(self) -> Path:
        return self.stage_cache_dir if self.stage_cache_dir is not None else self.data_dir / "cache" / "stage"

    def child_environment(self) -> dict[str, str]:
        """The variables a render or upload process needs so that its caches follow these settings."""
        return {
            "CLEARCOAT_DATA_DIR": str(self.data_dir),
            "CLEARCOAT_CACHE_DIR": str(self.resolved_cache_dir()),
            "CLEARCOAT_LOD_CACHE_DIR": str(self.resolved_lod_cache_dir()),
            "CLEARCOAT_BAKE_CACHE_MAX_BYTES": str(self.bake_cache_max_bytes),
            "CLEARCOAT_LOD_CACHE_MAX_BYTES": str(self.lod_cache_max_bytes),
            "CLEARCOAT_STAGE_CACHE_DIR": str(self.resolved_stage_cache_dir()),
            "CLEARCOAT_STAGE_CACHE_MAX_BYTES": str(self.stage_cache_max_bytes),
        }

    @property
    def loopback(self) -> bool:
        """Bound to a loopback address only (127.0.0.0/8, ::1, 'localhost')."""
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host.strip("[]")).is_loopback
        except ValueError:
            return False

    def host_allow_list(self) -> frozenset[str] | None:
        """Host names (no port, lower case) requests may name; None: any (a wildcard bind, not configured)."""
        if self.allowed_hosts:
            return None if "*" in self.allowed_hosts else frozenset(h.lower().strip("[]") for h in self.allowed_hosts)
        host = self.host.lower().strip("[]")
        if host in ("0.0.0.0", "::", ""):
            return None
        return frozenset({host, "localhost", "127.0.0.1", "::1"})

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] | None = None, **overrides) -> "Settings":
        """Settings from the environment and ``overrides``; :class:`UnknownVariableError` for a
        ``CLEARCOAT_*`` variable that is neither a setting nor in :data:`OTHER_VARIABLES`."""
        check_environment(os.environ if environ is None else environ)
        return cls(**overrides)


def known_variables() -> dict[str, str]:
    """Every ``CLEARCOAT_*`` variable the project reads, with what it means."""
    known = {ENV_PREFIX + name.upper(): (field.description or name) for name, field in Settings.model_fields.items()}
    known.update(OTHER_VARIABLES)
    return dict(sorted(known.items()))


def check_environment(environ: Mapping[str, str]) -> None:
    known = known_variables()
    unknown = sorted(k for k in environ if k.upper().startswith(ENV_PREFIX) and k.upper() not in known)
    if unknown:
        raise UnknownVariableError(
            f"unknown environment variable(s) {', '.join(unknown)}; the known ones are: " + ", ".join(known)
        )


@lru_cache
def get_settings() -> Settings:
    """Settings from the environment, read once per process."""
    return Settings.from_environment()
