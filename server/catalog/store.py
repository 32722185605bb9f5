"""The catalog: user paints and uploaded assets in the database (:mod:`server.storage`).

Durability and concurrency are the backend's (:mod:`server.storage.sqlite`: WAL, ``synchronous=FULL``;
:mod:`server.storage.postgres`); every write here is one transaction, and ids are a PRIMARY KEY,
so two writers of one id cannot both win.

Built-in paints are never stored: they are passed in, read-only, and share the id space.

Versions: every paint has an ETag, the SHA-256 of its canonical JSON (``dump_paint``); ``update``
and ``delete`` take the ETag the writer last read and refuse (412) when the stored paint has
another, in the same SQL statement as the write, so two editors cannot overwrite each other.
Listing pages in SQL over summary columns (built-ins sit in a per-connection TEMP table beside the
user rows), so a page costs the same with ten paints or ten thousand; no paint file is parsed
unless the page asks for whole paints.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from server.storage import Database, IntegrityError, StorageError, open_database
from server.paint.schema import PaintFile, dump_paint, parse_paint

#: The summary columns a listing reads, in this order (PaintSummary's fields after ``builtin``).
_SUMMARY = "id, name, kind, maker, code, description, source_kind, updated_at, etag"
#: User paints :meth:`Catalog.paint` keeps parsed: a 4-paint comparison in each of 16 sessions
PARSED_PAINTS = 64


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
    etag: str = ""
    owner: str = ""


@dataclass(frozen=True)
class PaintSummary:
    """One row of a listing: what the catalog knows of a paint without reading its file."""

    builtin: bool
    id: str
    name: str
    kind: str
    maker: str | None
    code: str | None
    description: str | None
    source_kind: str
    updated_at: float | None
    etag: str
    paint: PaintFile | None = None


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


def paint_etag(paint: PaintFile) -> str:
    """The paint's version: a quoted strong ETag of its canonical JSON."""
    return '"' + hashlib.sha256(dump_paint(paint).encode()).hexdigest()[:32] + '"'


def _summary_values(paint: PaintFile) -> tuple:
    return (paint.id, paint.name, paint.kind, paint.maker, paint.code, paint.description, paint.source.kind)


class Catalog:
    """Built-in paints (read-only) plus user paints in a database.

    Parameters
    ----------
    database : Database or str or Path
        An open :class:`server.storage.Database`, or what :func:`server.storage.open_database`
        takes: a SQLite file path or a ``postgresql://`` URL.
    builtins : Mapping[str, PaintFile]
        The built-in catalog, id -> paint.
    """

    def __init__(self, database: Database | str | Path, builtins: Mapping[str, PaintFile] | None = None):
        try:
            self.db = database if isinstance(database, Database) else open_database(database)
        except StorageError as exc:
            raise CatalogError(500, "database", str(exc)) from None
        self.builtins: dict[str, PaintFile] = dict(builtins or {})
        self._builtin_etags = {p.id: paint_etag(p) for p in self.builtins.values()}
        self._builtin_rows = [
            (*_summary_values(p), None, self._builtin_etags[p.id], _search_text(p))
            for p in sorted(self.builtins.values(), key=lambda p: p.id)
        ]
        #: user paints parsed, id -> (ETag, PaintFile), most recent last: the renderer asks for a
        #: frame's paints on every frame (:meth:`paint`), a parse only when the stored ETag moved
        self._parsed: OrderedDict[str, tuple[str, PaintFile]] = OrderedDict()
        self._parsed_lock = threading.Lock()
        self.db.on_connect(self._builtin_table)
        #: id -> ETag of the paints written through this catalog (this node): what
        #: :class:`server.catalog.watch.PaintChanges` need not report (the route acted on them)
        self.written: dict[str, str] = {}

    def _builtin_table(self, db: Database) -> None:
        """The built-ins as rows of this connection's own TEMP table, so one SQL query pages both."""
        real = "DOUBLE PRECISION" if db.backend == "postgresql" else "REAL"
        db.execute(
            "CREATE TEMP TABLE IF NOT EXISTS builtin_paints (id TEXT PRIMARY KEY, name TEXT, kind TEXT, maker TEXT, code TEXT, "
            f"description TEXT, source_kind TEXT, updated_at {real}, etag TEXT, search_text TEXT)"
        )
        db.execute("DELETE FROM builtin_paints")
        if self._builtin_rows:
            db.executemany("INSERT INTO builtin_paints VALUES (?,?,?,?,?,?,?,?,?,?)", self._builtin_rows)

    def close(self) -> None:
        """Close every thread's connection (on SQLite this checkpoints the WAL into the main file)."""
        self.db.close()

    # --- paints --------------------------------------------------------------------------

    def get(self, paint_id: str) -> PaintRecord:
        """The paint ``paint_id``; :class:`CatalogError` 404 when there is none."""
        if paint_id in self.builtins:
            return PaintRecord(self.builtins[paint_id], builtin=True, etag=self._builtin_etags[paint_id])
        row = self.db.execute("SELECT json, updated_at, etag, owner FROM paints WHERE id = ?", (paint_id,)).fetchone()
        if row is None:
            raise CatalogError(404, "id", f"no paint '{paint_id}'")
        return PaintRecord(parse_paint(row[0], source=f"catalog:{paint_id}"), False, row[1], row[2], row[3])

    def paint(self, paint_id: str) -> PaintFile:
        """The paint file alone (the renderer's lookup, once a frame per paint); KeyError when unknown.

        A user paint is parsed again only when its stored ETag changed (an update here or on
        another node): the lookup is then one indexed read of the ETag. Before, every frame
        serialised the paint to hash its ETag (built-ins) or parsed its JSON (user paints): a third
        of the serving process's CPU during a drag (py-spy, ``bench page``)."""
        builtin = self.builtins.get(paint_id)
        if builtin is not None:
            return builtin
        row = self.db.execute("SELECT etag FROM paints WHERE id = ?", (paint_id,)).fetchone()
        if row is None:
            raise KeyError(paint_id)
        with self._parsed_lock:
            cached = self._parsed.get(paint_id)
            if cached is not None and cached[0] == row[0]:
                self._parsed.move_to_end(paint_id)
                return cached[1]
        try:
            record = self.get(paint_id)
        except CatalogError:
            raise KeyError(paint_id) from None
        with self._parsed_lock:
            self._parsed[paint_id] = (record.etag, record.paint)
            self._parsed.move_to_end(paint_id)
            while len(self._parsed) > PARSED_PAINTS:
                self._parsed.popitem(last=False)
        return record.paint

    def exists(self, paint_id: str) -> bool:
        if paint_id in self.builtins:
            return True
        return self.db.execute("SELECT 1 FROM paints WHERE id = ?", (paint_id,)).fetchone() is not None

    def list(
        self, kind: str | None = None, q: str | None = None, offset: int = 0, limit: int = 100, full: bool = False
    ) -> tuple[list[PaintSummary], int]:
        """Paints matching ``kind`` and the case-insensitive substring ``q``, sorted by id.

        Returns the page ``[offset, offset + limit)`` and the total count of matches; with
        ``full`` each summary carries its paint file (parsed for that page only).
        """
        where, args = "WHERE 1=1", []
        if kind is not None:
            where += " AND kind = ?"
            args.append(kind)
        if q:
            where += " AND " + self.db.contains("search_text")
            args.append(q.lower())
        union = (
            f"SELECT 1 AS builtin, {_SUMMARY} FROM builtin_paints {where} "
            f"UNION ALL SELECT 0 AS builtin, {_SUMMARY} FROM paints {where}"
        )
        count = self.db.one(f"SELECT count(*) FROM ({union}) AS matches", args + args)[0]
        rows = self.db.all(f"{union} ORDER BY id LIMIT ? OFFSET ?", args + args + [limit, offset])
        out = [PaintSummary(bool(r[0]), *r[1:]) for r in rows]
        if full:
            out = [PaintSummary(**{**s.__dict__, "paint": self.get(s.id).paint}) for s in out]
        return out, count

    def count_owned(self, owner: str) -> int:
        return self.db.execute("SELECT count(*) FROM paints WHERE owner = ?", (owner,)).fetchone()[0]

    def count_user_paints(self) -> int:
        return self.db.execute("SELECT count(*) FROM paints").fetchone()[0]

    def _refuse_builtin(self, paint_id: str, verb: str) -> None:
        if paint_id in self.builtins:
            raise CatalogError(409, "id", f"'{paint_id}' is a built-in paint and is read-only; {verb} a copy under a new id")

    def create(self, paint: PaintFile, owner: str = "") -> PaintRecord:
        """Store a new user paint; 409 when the id is taken (built-in or user)."""
        return self.create_many([paint], owner)[0]

    def create_many(self, paints: list[PaintFile], owner: str = "") -> list[PaintRecord]:
        """Store new user paints in one transaction: all or none (409 naming the first taken id)."""
        for paint in paints:
            self._refuse_builtin(paint.id, "save")
        now = time.time()
        records = [PaintRecord(p, False, now, paint_etag(p), owner) for p in paints]
        try:
            with self.db.transaction() as db:
                db.executemany(
                    "INSERT INTO paints (id, name, kind, maker, code, description, source_kind, search_text, json, "
                    "created_at, updated_at, etag, owner) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                    [(*_summary_values(r.paint), _search_text(r.paint), dump_paint(r.paint), now, now, r.etag, owner)
                     for r in records],
                )  # fmt: skip
        except IntegrityError:
            taken = next((p.id for p in paints if self.exists(p.id)), paints[0].id)
            raise CatalogError(409, "id", f"a paint '{taken}' already exists; PUT /api/paints/{taken} replaces it") from None
        self.written.update((r.paint.id, r.etag) for r in records)
        return records

    def update(self, paint_id: str, paint: PaintFile, if_match: str | None = None) -> PaintRecord:
        """Replace user paint ``paint_id``; the body's id must equal it. With ``if_match`` (an
        ETag, or ``*``) the stored paint must still have it, else 412 and nothing changes."""
        self._refuse_builtin(paint_id, "save")
        if paint.id != paint_id:
            raise CatalogError(422, "id", f"'{paint.id}' does not match the paint in the URL '{paint_id}'")
        now = time.time()
        etag = paint_etag(paint)
        sql = ("UPDATE paints SET name=?, kind=?, maker=?, code=?, description=?, source_kind=?, search_text=?, json=?, updated_at=?, etag=? "
               "WHERE id=?")
        args = [*_summary_values(paint)[1:], _search_text(paint), dump_paint(paint), now, etag, paint_id]
        if if_match is not None and if_match != "*":
            sql += " AND etag = ?"
            args.append(if_match)
        with self.db.transaction() as db:
            cur = db.execute(sql, args)
            owner = db.one("SELECT owner FROM paints WHERE id = ?", (paint_id,))
        if cur.rowcount == 0:
            if owner is None:
                raise CatalogError(404, "id", f"no user paint '{paint_id}'; POST /api/paints creates one")
            self._precondition_failed(paint_id)
        self.written[paint_id] = etag
        return PaintRecord(paint, False, now, etag, owner[0])

    def delete(self, paint_id: str, if_match: str | None = None) -> None:
        self._refuse_builtin(paint_id, "delete")
        sql, args = "DELETE FROM paints WHERE id = ?", [paint_id]
        if if_match is not None and if_match != "*":
            sql += " AND etag = ?"
            args.append(if_match)
        with self.db.transaction() as db:
            cur = db.execute(sql, args)
        if cur.rowcount == 0:
            if self.exists(paint_id):
                self._precondition_failed(paint_id)
            raise CatalogError(404, "id", f"no paint '{paint_id}'")

    def _precondition_failed(self, paint_id: str) -> None:
        row = self.db.execute("SELECT etag FROM paints WHERE id = ?", (paint_id,)).fetchone()
        now = row[0] if row else "(gone)"
        raise CatalogError(
            412, "If-Match", f"paint '{paint_id}' changed since it was read (its ETag is now {now}); GET it, merge, retry"
        )

    # --- uploaded assets -----------------------------------------------------------------

    def add_asset(self, kind: str, asset_id: str, filename: str, size_bytes: int, info: str) -> AssetRecord:
        now = time.time()
        try:
            with self.db.transaction() as db:
                db.execute(
                    "INSERT INTO assets (kind, id, filename, size_bytes, info, created_at) VALUES (?,?,?,?,?,?)",
                    (kind, asset_id, filename, size_bytes, info, now),
                )
        except IntegrityError:
            raise CatalogError(409, "id", f"a {kind} '{asset_id}' already exists") from None
        return AssetRecord(kind, asset_id, filename, size_bytes, info, now)

    def assets(self, kind: str) -> list[AssetRecord]:
        rows = self.db.execute(
            "SELECT kind, id, filename, size_bytes, info, created_at FROM assets WHERE kind = ? ORDER BY id", (kind,)
        )
        return [AssetRecord(*row) for row in rows]

    def asset(self, kind: str, asset_id: str) -> AssetRecord | None:
        row = self.db.execute(
            "SELECT kind, id, filename, size_bytes, info, created_at FROM assets WHERE kind = ? AND id = ?",
            (kind, asset_id),
        ).fetchone()
        return AssetRecord(*row) if row else None

    def delete_asset(self, kind: str, asset_id: str) -> AssetRecord:
        record = self.asset(kind, asset_id)
        if record is None:
            raise CatalogError(404, "id", f"no uploaded {kind} '{asset_id}'")
        with self.db.transaction() as db:
            db.execute("DELETE FROM assets WHERE kind = ? AND id = ?", (kind, asset_id))
        return record
