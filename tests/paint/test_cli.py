"""python -m server paint list | show | bake | import, through the real top-level parser."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from server.cli import main
from server.paint.schema import dump_paint, load_paint
from tests.paint.conftest import CATALOG_FILES, DATA


@pytest.fixture(autouse=True)
def _private_bake_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CLEARCOAT_CACHE_DIR", str(tmp_path / "cache"))


@pytest.fixture
def catalog(tmp_path, synthetic):
    directory = tmp_path / "paints"
    directory.mkdir()
    for pid in ("syn-silver-mat12", "syn-red-astm3"):
        (directory / f"{pid}.json").write_text(dump_paint(synthetic[pid]))
    return directory


def test_list(catalog, capsys):
    assert main(["paint", "list", "--dir", str(catalog)]) == 0
    out = capsys.readouterr().out
    assert "syn-silver-mat12" in out and "metallic" in out and "2 paints" in out
    assert main(["paint", "list", "--dir", str(catalog), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert {p["id"] for p in listed} == {"syn-silver-mat12", "syn-red-astm3"}


@pytest.mark.skipif(not CATALOG_FILES, reason="no built-in paints in this checkout")
def test_list_builtin(capsys):
    assert main(["paint", "list"]) == 0
    out = capsys.readouterr().out
    assert all(path.stem in out for path in CATALOG_FILES)


def test_show_json(catalog, capsys):
    assert main(["paint", "show", "syn-silver-mat12", "--dir", str(catalog), "--json", "--no-textures"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [g["name"] for g in info["flop"]["geometries"]][:2] == ["45as-15", "45as15"]
    assert info["flop"]["flop_index"] > 8.0
    assert {t["parametrisation"] for t in info["tables"]} == {"hd", "ta"}
    assert all(t["delta_E_max"] <= 1.0 for t in info["tables"])


def test_show_text_with_texture_sizes(catalog, capsys):
    assert main(["paint", "show", str(catalog / "syn-red-astm3.json")]) == 0
    out = capsys.readouterr().out
    assert "flop index" in out and "45as110" in out and "colour_table" in out and "256x256x3" in out


def test_unknown_id_and_bad_file(catalog, tmp_path, capsys):
    assert main(["paint", "show", "no-such-paint", "--dir", str(catalog)]) == 2
    assert "no paint 'no-such-paint'" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('{"id": "bad"}')
    assert main(["paint", "show", str(bad)]) == 1
    assert "bad.json: name: Field required" in capsys.readouterr().err


def test_bake_writes_png_and_npy(catalog, tmp_path, capsys):
    out = tmp_path / "baked"
    assert main(["paint", "bake", "syn-silver-mat12", "--dir", str(catalog), "--out", str(out)]) == 0
    pngs = {p.stem for p in out.glob("*.png")}
    npys = {p.stem for p in out.glob("*.npy")}
    table = next(name for name in npys if "table" in name or "colour" in name)
    assert table in pngs
    data = np.load(out / f"{table}.npy")
    assert data.dtype == np.float16 and data.shape[-1] == 3 and np.all(np.isfinite(data))
    image = np.asarray(Image.open(out / f"{table}.png"))
    assert image.shape[:2] == data.shape[:2] and image.dtype == np.uint8
    assert image.std() > 1.0  # a metallic's flop shows in the picture
    ta = tmp_path / "baked-ta"
    assert main(["paint", "bake", "syn-silver-mat12", "--dir", str(catalog), "--out", str(ta), "--parametrisation", "ta", "--resolution", "64"]) == 0
    assert np.load(ta / "colour_table_ta.npy").shape == (64, 64, 3)
    assert main(["paint", "bake", "syn-silver-mat12", "--dir", str(catalog), "--out", str(ta), "--resolution", "2000"]) == 1
    assert "resolution: 2000 is outside 32..1024" in capsys.readouterr().err


def test_import(tmp_path, capsys):
    out = tmp_path / "imported"
    assert main(["paint", "import", str(DATA / "blue_metallic_mat12.csv"), "--out", str(out), "--id", "deep-blue"]) == 0
    assert "deep-blue.json" in capsys.readouterr().out
    assert load_paint(out / "deep-blue.json").kind == "metallic"
    assert main(["paint", "import", str(DATA / "blue_metallic_mat12.csv"), "--out", str(out), "--id", "deep-blue"]) == 1
    assert "exists" in capsys.readouterr().err
    assert main(["paint", "import", str(DATA / "malformed_lab.csv"), "--out", str(out)]) == 1
    assert "malformed_lab.csv:6: a: 'n/a' is not a number" in capsys.readouterr().err


def test_tables_study_prints_and_writes_json(catalog, tmp_path, capsys):
    out = tmp_path / "study.json"
    argv = ["paint", "tables", "syn-red-astm3", "--dir", str(catalog), "--resolutions", "32,64", "--json", str(out)]
    assert main(argv) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["parametrisation"], r["resolution"]) for r in rows] == [("hd", 32), ("hd", 64), ("ta", 32), ("ta", 64)]
    assert all(r["samples"] == 3 and r["delta_E_max"] < 1.0 and r["build_s_median"] > 0 for r in rows)
    assert main(["paint", "tables", "nope", "--dir", str(catalog)]) == 2
