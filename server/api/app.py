"""The FastAPI application: ``create_app(settings)`` wires storage, sessions, the GL lanes and routes.

Two GL lanes: the interactive one (every session's frames, swatches at background priority) and
the stills lane (snapshots), whose render process runs at a lower CPU priority (nice 10) so that a long render never
takes the CPU from an interactive session. Uploads are parsed in worker processes
(``server.api.workers``). OpenAPI is at ``/docs`` (Swagger UI served from this server, no CDN);
the review page (``webui/``) is served at ``/`` when it exists. Every request passes the edge
(``server.api.edge``: Host, Origin, content type, API key, rate) first.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import threading
import time
from collections.abc import AsyncIterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from server.api import errors, openapi
from server.api.assets import AssetError, AssetRegistry
from server.api.deps import Services
from server.api.docs import install as install_docs
from server.api.edge import EdgeMiddleware
from server.api.limits import BodyLimitMiddleware
from server.api.upload_jobs import JobRefused
from server.api.workers import UploadWorkers
from server.catalog.users import UserStore
from server.api.routes import ROUTERS
from server.api.routes.assets import UPLOAD_PATHS
from server.api.stream import router as stream_router
from server.api.swatches import SwatchCache
from server.catalog import Catalog
from server.catalog.watch import PaintChanges
from server.paint.catalog import load_builtin_paints
from server.paint.environment import load_environment
from server.plan.config import RenderConfig
from server.plan.contract import Renderer, RendererFactory
from server.settings import Settings
from server.scene import SceneState
from server.stream.baker import PaintBaker
from server.stream.metrics import Metrics
from server.stream.render_process import RendererProxy, build_renderer
from server.stream.scheduler import GLThread
from server.storage.sessions import SessionStore
from server.stream.sessions import Session
from server.stream.shared import SharedSessionManager

log = logging.getLogger(__name__)
WEBUI_DIR = Path(__file__).resolve().parents[2] / "webui"
#: Seconds between looks at the catalog for paints edited through another node (one indexed query).
PAINT_POLL_S = 1.0


def create_app(
    settings: Settings | None = None,
    make_renderer: RendererFactory | None = None,
    builtin_paints: dict | None = None,
) -> FastAPI:
    """Build the app.

    Parameters
    ----------
    settings : Settings, optional
        Defaults to the environment (``CLEARCOAT_*``).
    make_renderer : RendererFactory, optional
        ``make_renderer(config=, paints=, environments=)`` -> a :class:`server.plan.contract.Renderer`
        built on the GL thread; default: the class named by ``settings.renderer`` (the real
        :class:`server.render.renderer.Renderer`), in a render process when
        ``settings.renderer_process``.
    builtin_paints : dict, optional
        id -> PaintFile of the read-only catalog; default: ``server.paint.catalog``.
    """
    settings = settings or Settings.from_environment()
    catalog = Catalog(settings.resolved_database_url(), dict(load_builtin_paints()) if builtin_paints is None else builtin_paints)
    upload_dir = settings.resolved_upload_dir()
    upload_dir.mkdir(parents=True, exist_ok=True)
    child_env = settings.child_environment()
    workers = UploadWorkers(settings.upload_workers, settings.upload_memory_bytes, settings.upload_time_s, child_env)

    def validate(kind: str, path: Path, filename: str, options: dict | None = None, on_progress=None) -> dict:
        if kind == "mesh":
            args, budget = (str(path), filename, settings.max_mesh_triangles, options), settings.upload_mesh_time_s
        else:
            args, budget = (str(path), filename), None
        try:
            return workers.run_sync(kind, *args, on_progress=on_progress, time_s=budget)
        except JobRefused as exc:
            raise AssetError(exc.status, *exc.errors[0]) from None

    def inspect(path: Path, filename: str) -> dict:
        try:
            return workers.run_sync("inspect", str(path), filename)
        except JobRefused as exc:
            raise AssetError(exc.status, *exc.errors[0]) from None

    assets = AssetRegistry(catalog, upload_dir, validate, inspect)
    metrics = Metrics()
    config = RenderConfig.from_settings(settings)

    def factory() -> Renderer:
        if make_renderer is not None:
            return make_renderer(config=config, paints=catalog.paint, environments=load_environment)
        if settings.renderer_process:
            return RendererProxy(settings.renderer, config, catalog.paint, environment=child_env)
        return build_renderer(settings.renderer, config, catalog.paint)

    def stills_factory() -> Renderer:
        """The background lane's renderer: its own process at lower CPU priority, its own watchdog."""
        return RendererProxy(settings.renderer, config, catalog.paint, environment=child_env, background=True,
                             frame_timeout_s=settings.snapshot_timeout_s)  # fmt: skip

    baker = PaintBaker(catalog.paint)
    gl = GLThread(settings, metrics, factory, resolve=assets.resolve, warm_state=_warm_state(catalog) if settings.warm_up else None,
                  baker=baker)  # fmt: skip
    lane = make_renderer is None and settings.renderer_process
    stills = GLThread(settings, metrics, stills_factory, resolve=assets.resolve) if lane else None
    still_encoder = ThreadPoolExecutor(1, thread_name_prefix="clearcoat-still-encode", initializer=_lower_thread_priority)

    def sessions_changed() -> None:
        metrics.sessions.set(len(sessions))
        gl.wake()

    def dropped(session: Session, reason: str) -> None:
        """Another node serves ``session`` now: end its stream here (the client reconnects to it)."""
        gl.remove_session(session)
        sink = session.sink
        if sink is not None:
            sink.deliver(json.dumps({"type": "error", "field": "session_id", "reason": reason}))
            close = getattr(sink, "close", None)
            if close is not None:
                close()

    sessions = SharedSessionManager(
        settings.max_sessions, settings.session_idle_timeout_s, SessionStore(catalog.db), settings.resolved_node_name(),
        settings.session_lease_s, on_change=sessions_changed, on_drop=dropped, on_restore=gl.add_session,
    )  # fmt: skip
    swatches = SwatchCache(gl, settings.swatch_size_px, baker, settings.resolved_cache_dir() / "swatches")
    services = Services(
        settings, catalog, assets, sessions, gl, metrics, swatches, UserStore(catalog),
        workers=workers, stills=stills, still_encoder=still_encoder, baker=baker,
    )  # fmt: skip

    async def swatch_catalog() -> None:
        """After the warm-up, the built-in catalog's swatches (each paint baked on the way, off the
        GL thread; rendered at background priority), so that the page's catalog fills at once and a
        first pick finds its bake."""
        while not gl.warmup.ready:
            await asyncio.sleep(0.2)
        progress = services.catalog_warmup
        ids = sorted(catalog.builtins)
        progress.update(total=len(ids), done=0)
        for pid in ids:
            try:
                await services.swatches.get(catalog.paint(pid))
            except Exception:
                log.exception("swatch of %s", pid)
            progress["done"] += 1

    async def reap_idle_sessions() -> None:
        period_s = min(5.0, settings.session_idle_timeout_s / 4)
        while True:
            await asyncio.sleep(period_s)
            for session in await asyncio.to_thread(sessions.expire):
                gl.remove_session(session)
                metrics.sessions_expired.inc()

    async def follow_paint_edits() -> None:
        """Paints written through another node: free their GPU copies, re-render their sessions."""
        changes = PaintChanges(catalog, time.time())
        while True:
            await asyncio.sleep(PAINT_POLL_S)
            try:
                changed = await asyncio.to_thread(changes.poll)
            except Exception:  # the database is away for a moment: try again next time
                log.exception("polling the catalog for edited paints failed")
                continue
            if changed:
                gl.forget_paints(changed)
                if stills is not None:
                    stills.forget_paints(changed)
                for session in sessions.all():
                    if any(p in changed for p in session.state.paints):
                        session.invalidate()
                gl.wake()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        gl.start()
        if stills is not None:
            stills.start()
        # the upload workers start with the first upload (~1 s of imports then), not here: an idle
        # one held ~70 MiB PSS for the whole life of a server that may never see an upload
        # (issue 16, memory)
        sessions.start()
        reaper = asyncio.create_task(reap_idle_sessions())
        swatcher = asyncio.create_task(swatch_catalog()) if settings.warm_up else None
        follower = asyncio.create_task(follow_paint_edits())
        try:
            yield
        finally:
            reaper.cancel()
            if swatcher is not None:
                swatcher.cancel()
            baker.close()
            follower.cancel()
            await asyncio.to_thread(sessions.release_all)
            await asyncio.to_thread(gl.stop)
            if stills is not None:
                await asyncio.to_thread(stills.stop)
            workers.close()
            still_encoder.shutdown(wait=False, cancel_futures=True)
            catalog.close()

    app = FastAPI(
        title="Clearcoat",
        summary="Measured car paint rendered on the server and streamed as JPEG frames",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
        generate_unique_id_function=lambda route: route.name,
    )
    app.state.services = services
    app.state.webui = WEBUI_DIR.is_dir()
    errors.install(app)
    openapi.install(app)
    app.add_middleware(
        BodyLimitMiddleware,
        max_body_bytes=settings.max_body_bytes,
        max_upload_bytes=settings.max_upload_bytes,
        upload_paths=UPLOAD_PATHS,
    )
    app.add_middleware(EdgeMiddleware, upload_paths=UPLOAD_PATHS)
    for router in ROUTERS:
        app.include_router(router)
    app.include_router(stream_router)
    install_docs(app)
    if WEBUI_DIR.is_dir():
        app.mount("/", StaticFiles(directory=WEBUI_DIR, html=True), name="webui")
    return app


def _warm_state(catalog: Catalog) -> SceneState:
    """The state the warm-up prepares: a new session's (the page's first paint: the server's
    default when the catalog has it, else the catalog's first, as webui/js/main.js picks)."""
    state = SceneState()
    if not catalog.exists(state.paints[0]) and catalog.builtins:
        state = state.model_copy(update={"paints": [sorted(catalog.builtins)[0]]})
    return state


def _lower_thread_priority() -> None:
    """Lower this thread's CPU priority (Linux schedules threads apart, so nice is per thread)."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass
