"""The catalog, on SQLite and on PostgreSQL (``database_url``): durability, concurrency, read-only
built-ins, search and paging. The crash and corruption tests are SQLite's own (its file)."""

from __future__ import annotations

import sqlite3
import threading

import pytest

from server.catalog import Catalog, CatalogError
from server.catalog.store import paint_etag
from tests.api.conftest import BLUE, BUILTINS, GREY, RED, solid_paint


@pytest.fixture
def catalog(database_url):
    c = Catalog(database_url, BUILTINS)
    yield c
    c.close()


def test_user_paint_survives_reopen(database_url):
    first = Catalog(database_url, BUILTINS)
    first.create(GREY)
    first.close()
    second = Catalog(database_url, BUILTINS)
    assert second.get("test-grey").paint == GREY
    assert not second.get("test-grey").builtin
    second.close()


def test_acknowledged_write_survives_a_crash(tmp_path):
    """A writer that never closes (killed process) still leaves the row in the WAL."""
    crashed = Catalog(tmp_path / "cat.db", BUILTINS)
    crashed.create(GREY)  # no close(): the WAL is not checkpointed
    reader = Catalog(tmp_path / "cat.db", BUILTINS)
    assert reader.exists("test-grey")
    reader.close()


def test_builtins_are_read_only(catalog):
    for op in (lambda: catalog.create(RED), lambda: catalog.update("test-red", RED), lambda: catalog.delete("test-red")):
        with pytest.raises(CatalogError) as err:
            op()
        assert err.value.status == 409 and "built-in" in err.value.reason


def test_ids_unique(catalog):
    catalog.create(GREY)
    with pytest.raises(CatalogError) as err:
        catalog.create(GREY)
    assert err.value.status == 409 and err.value.field == "id"


def test_update_and_delete(catalog):
    catalog.create(GREY)
    renamed = GREY.model_copy(update={"name": "Renamed grey"})
    catalog.update("test-grey", renamed)
    assert catalog.get("test-grey").paint.name == "Renamed grey"
    with pytest.raises(CatalogError) as err:
        catalog.update("test-grey", BLUE)
    assert err.value.status == 422
    catalog.delete("test-grey")
    with pytest.raises(CatalogError) as err:
        catalog.get("test-grey")
    assert err.value.status == 404


def test_the_renderers_lookup_parses_a_paint_once_per_version(database_url):
    """Catalog.paint runs once a frame per paint: the same version is the same parsed object; an
    update here or through another node's catalog (the same database) is seen at the next lookup."""
    here, there = Catalog(database_url, BUILTINS), Catalog(database_url, BUILTINS)
    try:
        here.create(GREY)
        first = here.paint("test-grey")
        assert here.paint("test-grey") is first and first == GREY
        there.update("test-grey", GREY.model_copy(update={"name": "Renamed on another node"}))
        assert here.paint("test-grey").name == "Renamed on another node"
        there.delete("test-grey")
        with pytest.raises(KeyError):
            here.paint("test-grey")
        # built-ins: the file itself, and the ETag of its canonical JSON as before
        assert here.paint("test-red") is BUILTINS["test-red"]
        assert here.get("test-red").etag == paint_etag(BUILTINS["test-red"])
    finally:
        here.close()
        there.close()


def test_filter_search_and_paging(catalog):
    for i in range(7):
        catalog.create(solid_paint(f"user-{i}", (50.0, 0.0, float(i)), name=f"Batch {i}"))
    catalog.create(solid_paint("user-metal", (60.0, 0.0, 0.0), name="Shiny", kind="metallic"))
    page, count = catalog.list(offset=2, limit=3)
    assert count == 2 + 8 and len(page) == 3
    ids = [r.id for r in catalog.list(limit=100)[0]]
    assert ids == sorted(ids)
    assert [r.id for r in catalog.list(kind="metallic")[0]] == ["user-metal"]
    found, n = catalog.list(q="BATCH 3")
    assert n == 1 and found[0].id == "user-3"
    found, n = catalog.list(q="test red")  # built-ins are searched too
    assert n == 1 and found[0].builtin


def test_concurrent_writers_all_land(catalog):
    paints = [solid_paint(f"conc-{i}", (40.0 + i, 1.0, 1.0)) for i in range(20)]
    errors = []

    def write(p):
        try:
            catalog.create(p)
        except Exception as exc:  # noqa: BLE001 - collected and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(p,)) for p in paints]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert catalog.list(q="conc-")[1] == 20


def test_corrupt_database_is_refused(tmp_path):
    path = tmp_path / "bad.db"
    Catalog(path).close()
    with open(path, "r+b") as f:  # overwrite the first page after the header with garbage
        f.seek(100)
        f.write(b"\xff" * 3000)
    with pytest.raises((CatalogError, sqlite3.DatabaseError)):
        Catalog(path)
