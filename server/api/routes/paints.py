"""``/api/paints``: the catalog (built-in, read-only, plus user paints), swatches, flop, textures."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Query, Request, UploadFile
from fastapi.responses import Response

from server.api import paint_views
from server.api.deps import ServicesDep
from server.api.errors import ApiError
from server.api.schemas import FlopPublic, PaintCreate, PaintPublic, PaintsPublic
from server.catalog import PaintRecord
from server.paint.schema import PaintKind, parse_paint

router = APIRouter(prefix="/api/paints", tags=["paints"])

#: OpenAPI: the request body is a paint file, read raw so that NaN/Infinity are refused before parsing.
PAINT_BODY = {"requestBody": {"required": True, "content": {"application/json": {"schema": PaintCreate.model_json_schema()}}}}


def public(record: PaintRecord, full: bool = False) -> PaintPublic:
    p = record.paint
    return PaintPublic(
        id=p.id, name=p.name, kind=p.kind, maker=p.maker, code=p.code, description=p.description,
        source_kind=p.source.kind, builtin=record.builtin, updated_at=record.updated_at,
        swatch_url=f"/api/paints/{p.id}/swatch.png", flop_url=f"/api/paints/{p.id}/flop",
        paint=p if full else None,
    )  # fmt: skip


async def read_paint(request: Request):
    raw = await request.body()
    if not raw:
        raise ApiError(422, "(body)", "empty; send a paint file as JSON")
    return parse_paint(raw)


@router.get("", response_model=PaintsPublic, response_model_exclude_none=True)
def list_paints(
    services: ServicesDep,
    kind: PaintKind | None = None,
    q: str | None = Query(None, max_length=200, description="case-insensitive text in id, name, maker, code"),
    offset: int = Query(0, ge=0),
    limit: int = Query(100, ge=1, le=500),
    full: bool = Query(False, description="include each whole paint file"),
) -> PaintsPublic:
    records, count = services.catalog.list(kind, q, offset, limit)
    return PaintsPublic(data=[public(r, full) for r in records], count=count)


@router.post("", status_code=201, response_model=PaintPublic, response_model_exclude_none=True, openapi_extra=PAINT_BODY)
async def create_paint(request: Request, services: ServicesDep) -> PaintPublic:
    paint = await read_paint(request)
    record = await asyncio.to_thread(services.catalog.create, paint)
    return public(record, full=True)


@router.post("/import", status_code=201, response_model=PaintsPublic, response_model_exclude_none=True)
async def import_paints(file: UploadFile, services: ServicesDep) -> PaintsPublic:
    """A multi-angle instrument CSV export (``docs/paint-format.md``), stored as user paints
    (one per ``sample`` column value). All or none: a clash with an existing id stores nothing."""
    data = await file.read()
    paints = await asyncio.to_thread(paint_views.import_csv, data, file.filename or "upload.csv")
    taken = [p.id for p in paints if services.catalog.exists(p.id)]
    if taken:
        raise ApiError(409, "id", f"paint id(s) {', '.join(taken)} already exist; add an '# id:' line to the CSV")
    records = [await asyncio.to_thread(services.catalog.create, p) for p in paints]
    return PaintsPublic(data=[public(r, full=True) for r in records], count=len(records))


@router.get("/{paint_id}", response_model=PaintPublic, response_model_exclude_none=True)
def get_paint(paint_id: str, services: ServicesDep) -> PaintPublic:
    return public(services.catalog.get(paint_id), full=True)


@router.put("/{paint_id}", response_model=PaintPublic, response_model_exclude_none=True, openapi_extra=PAINT_BODY)
async def replace_paint(paint_id: str, request: Request, services: ServicesDep) -> PaintPublic:
    paint = await read_paint(request)
    record = await asyncio.to_thread(services.catalog.update, paint_id, paint)
    services.gl.forget_paints([paint_id])
    for session in services.sessions.all():
        if paint_id in session.state.paints:
            session.invalidate()  # its stream shows the edited paint without waiting for input
    services.gl.wake()
    return public(record, full=True)


@router.delete("/{paint_id}", status_code=204)
async def delete_paint(paint_id: str, services: ServicesDep) -> Response:
    in_use = [s.id for s in services.sessions.all() if paint_id in s.state.paints]
    if in_use:
        raise ApiError(409, "id", f"'{paint_id}' is shown in {len(in_use)} open session(s); change their paints first")
    await asyncio.to_thread(services.catalog.delete, paint_id)
    services.gl.forget_paints([paint_id])
    return Response(status_code=204)


@router.get("/{paint_id}/swatch.png", response_class=Response, responses={200: {"content": {"image/png": {}}}})
async def swatch(paint_id: str, request: Request, services: ServicesDep) -> Response:
    paint = services.catalog.get(paint_id).paint
    png, etag = await services.swatches.get(paint)
    if request.headers.get("if-none-match") == etag:
        return Response(status_code=304, headers={"ETag": etag})
    return Response(png, media_type="image/png", headers={"ETag": etag, "Cache-Control": "no-cache"})


@router.get("/{paint_id}/flop", response_model=FlopPublic)
async def flop(paint_id: str, services: ServicesDep) -> dict:
    paint = services.catalog.get(paint_id).paint
    return await asyncio.to_thread(paint_views.flop, paint)


@router.get("/{paint_id}/textures/{kind}.png", response_class=Response, responses={200: {"content": {"image/png": {}}}})
async def texture(paint_id: str, kind: str, services: ServicesDep) -> Response:
    paint = services.catalog.get(paint_id).paint
    png = await asyncio.to_thread(paint_views.texture_png, paint, kind)
    return Response(png, media_type="image/png")
