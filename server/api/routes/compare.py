"""``/api/compare``: ΔE00 between 2-4 paints at each standard geometry, for review tables."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Query

from server.api import paint_views
from server.api.deps import ServicesDep
from server.api.errors import ApiError
from server.api.schemas import ComparePublic
from server.scene import MAX_VIEWPORTS

router = APIRouter(prefix="/api/compare", tags=["compare"])


@router.get("", response_model=ComparePublic)
async def compare(services: ServicesDep, paints: str = Query(..., max_length=400, description="2-4 paint ids, comma-separated")) -> dict:
    ids = [p.strip() for p in paints.split(",") if p.strip()]
    if not 2 <= len(ids) <= MAX_VIEWPORTS:
        raise ApiError(422, "paints", f"give 2 to {MAX_VIEWPORTS} paint ids separated by commas, got {len(ids)}")
    if len(set(ids)) != len(ids):
        raise ApiError(422, "paints", "a paint is listed twice")
    files = [services.catalog.get(pid).paint for pid in ids]
    return await asyncio.to_thread(paint_views.compare, files)
