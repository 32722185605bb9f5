"""SQLite storage of user paints and uploaded assets (stdlib ``sqlite3``).

Durability: WAL journal with ``synchronous=FULL``, one transaction per write, so a paint that was
acknowledged survives a restart and a crash (power loss included, as far as the disk honours
fsync). ``PRAGMA quick_check`` runs on open and refuses a damaged file rather than serving from it.
Concurrency: one connection per thread (``threading.local``), ``busy_timeout`` so that concurrent
writers wait instead of failing; ids are a PRIMARY KEY, so two writers of one id cannot both win.

Built-in paints are never stored: they are passed in, read-only, and share the id space.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from server.paint.schema import PaintFile, dump_paint, parse_paint

SCHEMA_VERSION = 1
#: How long a writer waits for another writer's lock before giving up (ms). Writes are single
#: small rows, so 10 s is orders of magnitude above any real wait.
BUSY_TIMEOUT_MS = 10_000

_SCHEMA = """
CREATE TABLE IF NOT EXISTS paints (
    id          TEXT PRIMARY KEY,
    name        TEXT NOT NULL,
    kind        TEXT NOT NULL,
    search_text TEXT NOT NULL,
    json        TEXT NOT NULL,
    created_at  REAL NOT NULL,
    updated_at  REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS paints_kind ON paints(kind);
CREATE TABLE IF NOT EXISTS assets (
    kind        TEXT NOT NULL,      -- 'mesh' | 'environment'
    id          TEXT NOT NULL,
    filename    TEXT NOT NULL,      -- the stored file, relative to the upload folder
    size_bytes  INTEGER NOT NULL,
    info        TEXT NOT NULL,      -- JSON: what validation found (triangles, resolution, ...)
    created_at  REAL NOT NULL,
    PRIMARY KEY (kind, id)
);
"""


class CatalogError(Exception):
    """A catalog operation was refused. ``status`` is the HTTP status it maps to."""

    def __init__(self, status: int, field: str, reason: str):
        self.status, self.field, self.reason = status, field, reason
        super().__init__(f"{field}: {reason}")


@dataclass(frozen=True)
class PaintRecord:
    paint: PaintFile
    builtin: bool
    updated_at: float | None = None


@dataclass(frozen=True)
class AssetRecord:
    kind: str
    id: str
    filename: str
    size_bytes: int
    info: str
    created_at: float


def _search_text(paint: PaintFile) -> str:
    parts = [paint.id, paint.name, paint.maker or "", paint.code or "", paint.kind, paint.description or ""]
    return " ".join(parts).lower()


def _matches(paint: PaintFile, kind: str | None, q: str | None) -> bool:
    if kind is not None and paint.kind != kind:
        return False
    return q is None or q.lower() in _search_text(paint)


class Catalog:
    """Built-in paints (read-only) plus user paints in SQLite at ``path``.

    Parameters
    ----------
    path : Path
        The database file; its folder is created. ``":memory:"`` is not supported (one
        connection per thread would see different databases).
    builtins : Mapping[str, PaintFile]
        The built-in catalog, id -> paint.
    """

    def __init__(self, path: str | Path, builtins: Mapping[str, PaintFile] | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.builtins: dict[str, PaintFile] = dict(builtins or {})
        self._local = threading.local()
        self._connections: list[sqlite3.Connection] = []
        self._connections_lock = threading.Lock()
        conn = self._conn()
        check = conn.execute("PRAGMA quick_check").fetchone()[0]
        if check != "ok":
            raise CatalogError(500, "database_path", f"{self.path} failed its integrity check: {check}")
        with conn:
            conn.executescript(_SCHEMA)
            conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    # --- connections ---------------------------------------------------------------------

    def _conn(self) -> sqlite3.Connection:
        conn = getattr(self._local, "conn", None)
        if conn is None:
            conn = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None, check_same_thread=False)
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=FULL")
            conn.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
            self._local.conn = conn
            with self._connections_lock:
                self._connections.append(conn)
        return conn

    def close(self) -> None:
        """Close every thread's connection (checkpoints the WAL into the main file)."""
        with self._connections_lock:
            for conn in self._connections:
                try:
                    conn.close()
                except sqlite3.Error:
                    pass
            self._connections.clear()
        self._local = threading.local()

    # --- paints --------------------------------------------------------------------------

    def get(self, paint_id: str) -> PaintRecord:
        """The paint ``paint_id``; :class:`CatalogError` 404 when there is none."""
        if paint_id in self.builtins:
            return PaintRecord(self.builtins[paint_id], builtin=True)
        row = self._conn().execute("SELECT json, updated_at FROM paints WHERE id = ?", (paint_id,)).fetchone()
        if row is None:
            raise CatalogError(404, "id", f"no paint '{paint_id}'")
        return PaintRecord(parse_paint(row[0], source=f"catalog:{paint_id}"), builtin=False, updated_at=row[1])

    def paint(self, paint_id: str) -> PaintFile:
        """The paint file alone (the renderer's lookup); KeyError when unknown."""
        try:
            return self.get(paint_id).paint
        except CatalogError:
            raise KeyError(paint_id) from None

    def exists(self, paint_id: str) -> bool:
        if paint_id in self.builtins:
            return True
        return self._conn().execute("SELECT 1 FROM paints WHERE id = ?", (paint_id,)).fetchone() is not None

    def list(
        self, kind: str | None = None, q: str | None = None, offset: int = 0, limit: int = 100
    ) -> tuple[list[PaintRecord], int]:
        """Paints matching ``kind`` and the case-insensitive substring ``q``, sorted by id.

        Returns the page ``[offset, offset + limit)`` and the total count of matches.
        """
        records = [PaintRecord(p, True) for p in self.builtins.values() if _matches(p, kind, q)]
        sql, args = "SELECT json, updated_at FROM paints WHERE 1=1", []
        if kind is not None:
            sql += " AND kind = ?"
            args.append(kind)
        if q:
            sql += " AND instr(search_text, ?) > 0"
            args.append(q.lower())
        for text, updated in self._conn().execute(sql, args):
            records.append(PaintRecord(parse_paint(text), False, updated))
        records.sort(key=lambda r: r.paint.id)
        return records[offset : offset + limit], len(records)

    def _refuse_builtin(self, paint_id: str, verb: str) -> None:
        if paint_id in self.builtins:
            raise CatalogError(409, "id", f"'{paint_id}' is a built-in paint and is read-only; {verb} a copy under a new id")

    def create(self, paint: PaintFile) -> PaintRecord:
        """Store a new user paint; 409 when the id is taken (built-in or user)."""
        self._refuse_builtin(paint.id, "save")
        now = time.time()
        try:
            with self._conn() as conn:
                conn.execute(
                    "INSERT INTO paints (id, name, kind, search_text, json, created_at, updated_at) VALUES (?,?,?,?,?,?,?)",
                    (paint.id, paint.name, paint.kind, _search_text(paint), dump_paint(paint), now, now),
                )
        except sqlite3.IntegrityError:
            raise CatalogError(409, "id", f"a paint '{paint.id}' already exists; PUT /api/paints/{paint.id} replaces it") from None
        return PaintRecord(paint, False, now)

    def update(self, paint_id: str, paint: PaintFile) -> PaintRecord:
        """Replace user paint ``paint_id``; the body's id must equal it."""
        self._refuse_builtin(paint_id, "save")
        if paint.id != paint_id:
            raise CatalogError(422, "id", f"'{paint.id}' does not match the paint in the URL '{paint_id}'")
        now = time.time()
        with self._conn() as conn:
            cur = conn.execute(
                "UPDATE paints SET name=?, kind=?, search_text=?, json=?, updated_at=? WHERE id=?",
                (paint.name, paint.kind, _search_text(paint), dump_paint(paint), now, paint_id),
            )
        if cur.rowcount == 0:
            raise CatalogError(404, "id", f"no user paint '{paint_id}'; POST /api/paints creates one")
        return PaintRecord(paint, False, now)

    def delete(self, paint_id: str) -> None:
        self._refuse_builtin(paint_id, "delete")
        with self._conn() as conn:
            cur = conn.execute("DELETE FROM paints WHERE id = ?", (paint_id,))
        if cur.rowcount == 0:
            raise CatalogError(404, "id", f"no paint '{paint_id}'")

    # --- uploaded assets -----------------------------------------------------------------

    def add_asset(self, kind: str, asset_id: str, filename: str, size_bytes: int, info: str) -> AssetRecord:
        now = time.time()
        try:
            with self._conn() as conn:
                conn.execute(
                    "INSERT INTO assets (kind, id, filename, size_bytes, info, created_at) VALUES (?,?,?,?,?,?)",
                    (kind, asset_id, filename, size_bytes, info, now),
                )
        except sqlite3.IntegrityError:
            raise CatalogError(409, "id", f"a {kind} '{asset_id}' already exists") from None
        return AssetRecord(kind, asset_id, filename, size_bytes, info, now)

    def assets(self, kind: str) -> list[AssetRecord]:
        rows = self._conn().execute(
            "SELECT kind, id, filename, size_bytes, info, created_at FROM assets WHERE kind = ? ORDER BY id", (kind,)
        )
        return [AssetRecord(*row) for row in rows]

    def asset(self, kind: str, asset_id: str) -> AssetRecord | None:
        row = self._conn().execute(
            "SELECT kind, id, filename, size_bytes, info, created_at FROM assets WHERE kind = ? AND id = ?",
            (kind, asset_id),
        ).fetchone()
        return AssetRecord(*row) if row else None

    def delete_asset(self, kind: str, asset_id: str) -> AssetRecord:
        record = self.asset(kind, asset_id)
        if record is None:
            raise CatalogError(404, "id", f"no uploaded {kind} '{asset_id}'")
        with self._conn() as conn:
            conn.execute("DELETE FROM assets WHERE kind = ? AND id = ?", (kind, asset_id))
        return record
