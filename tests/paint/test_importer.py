"""CSV importer on the small instrument exports in tests/data, and on malformed ones."""

from __future__ import annotations

import json

import numpy as np
import pytest

from server.paint import colorimetry as C
from server.paint.flop import flop_report
from server.paint.importer import CsvImportError, import_file, parse_geometry, read_csv
from server.paint.schema import load_paint


@pytest.mark.parametrize(
    "name, expected",
    [("45as15", (45, 15, 0)), ("45as-15", (45, -15, 0)), ("15as80", (15, 80, 0)),
     ("45as25az90", (45, 25, 90)), ("15as46.9az-104.5", (15, 46.9, -104.5)), (" 45AS110 ", (45, 110, 0))],
)
def test_geometry_names(name, expected):
    assert parse_geometry(name) == expected


@pytest.mark.parametrize("name", ["45", "as15", "45as", "45deg15", "45as15az", "-45as15"])
def test_bad_geometry_names(name):
    with pytest.raises(ValueError, match="is not a geometry name"):
        parse_geometry(name)


def test_ma_t12_export_with_out_of_plane_geometries(data_dir):
    (paint,) = read_csv(data_dir / "blue_metallic_mat12.csv")
    assert paint.id == "blue-metallic-mat12" and paint.name == "Test Deep Blue Metallic"
    assert paint.maker == "Test Coatings" and paint.code == "TB-512"
    (block,) = paint.measurement.multi_angle
    assert block.instrument == "MA-T12" and len(block.samples) == 19
    by_name = {s.name: s for s in block.samples}
    s = by_name["15as46.9az-104.5"]
    assert (s.incidence, s.aspecular, s.azimuth, s.L) == (15.0, 46.9, -104.5, 11.79)
    # no '# kind:' line: a flop index of ~15 makes it an effect paint, and the file says so
    assert paint.kind == "metallic" and "inferred from the flop index" in paint.description
    assert paint.flakes.size_um == 16 and paint.flakes.coverage == 0.35 and paint.flakes.sparkle == 1.4
    assert paint.source.kind == "imported"


@pytest.mark.filterwarnings("ignore::colour.utilities.ColourRuntimeWarning")  # its shape alignment notes
def test_three_angle_export_with_spectra_is_consistent(data_dir):
    """The spectra and L*a*b* of the example file agree (colour-science, D65 / 10 deg), so the
    file is a real measurement shape, and the importer keeps both."""
    import colour

    (paint,) = read_csv(data_dir / "solid_red_3angle.csv")
    assert paint.id == "test-red-solid" and paint.kind == "solid" and paint.flakes is None
    shape = colour.SpectralShape(400, 700, 10)
    cmfs = colour.MSDS_CMFS["CIE 1964 10 Degree Standard Observer"].copy().align(shape)
    illuminant = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    for s in paint.measurement.multi_angle[0].samples:
        assert len(s.spectrum) == 31
        sd = colour.SpectralDistribution(dict(zip(range(400, 701, 10), np.asarray(s.spectrum) / 100.0)))
        XYZ = colour.sd_to_XYZ(sd, cmfs, illuminant) / 100.0
        assert C.delta_E_2000(colour.XYZ_to_Lab(XYZ, C.D65_10), [s.L, s.a, s.b]) < 0.05
    assert flop_report(paint).flop_index < 3.0  # a solid


def test_sample_column_gives_one_paint_per_panel(data_dir):
    paints = read_csv(data_dir / "two_samples.csv")
    assert [p.id for p in paints] == ["two-samples-standard", "two-samples-batch-7"]
    assert [p.name for p in paints] == ["Test Silver standard", "Test Silver batch 7"]
    assert all(len(p.measurement.multi_angle[0].samples) == 6 and p.kind == "metallic" for p in paints)
    assert "defaults, not measured" in paints[0].description  # metallic with no flake lines
    prefixed = read_csv(data_dir / "two_samples.csv", paint_id="silver")
    assert [p.id for p in prefixed] == ["silver-standard", "silver-batch-7"]


def test_import_file_writes_loadable_paints(data_dir, tmp_path):
    written = import_file(data_dir / "blue_metallic_mat12.csv", tmp_path, paint_id="deep-blue")
    assert [p.name for p in written] == ["deep-blue.json"]
    paint = load_paint(written[0])
    assert paint.id == "deep-blue"
    json.loads(written[0].read_text())  # plain JSON
    with pytest.raises(CsvImportError, match="exists"):
        import_file(data_dir / "blue_metallic_mat12.csv", tmp_path, paint_id="deep-blue")
    assert import_file(data_dir / "blue_metallic_mat12.csv", tmp_path, paint_id="deep-blue", overwrite=True)


@pytest.mark.parametrize(
    "file, line, field, reason",
    [
        ("malformed_lab.csv", 6, "a", "'n/a' is not a number"),
        ("malformed_geometry.csv", 5, "geometry", "'45deg45' is not a geometry name"),
        ("malformed_range.csv", 5, "geometry", "below the surface"),
    ],
)
def test_malformed_files_name_file_line_and_field(data_dir, file, line, field, reason):
    with pytest.raises(CsvImportError) as info:
        read_csv(data_dir / file)
    err = info.value
    assert (err.line, err.field) == (line, field)
    assert str(err).startswith(f"{data_dir / file}:{line}: {field}: ")
    assert reason in str(err)


def _refused(text: str, line, field, reason):
    with pytest.raises(CsvImportError) as info:
        read_csv("mem.csv", text=text)
    assert (info.value.line, info.value.field) == (line, field), str(info.value)
    assert reason in info.value.reason


def test_structural_errors():
    _refused("", None, "(file)", "no header row")
    _refused("geometry,L,a\n45as15,1,2\n", 1, "b", "missing column")
    _refused("L,a,b\n1,2,3\n", 1, "geometry", "needs a 'geometry' column")
    _refused("geometry,L,a,b\n45as15,40,1\n", 2, "(row)", "3 fields, the header has 4")
    _refused("geometry,L,a,b,R400,R410\n45as15,40,1,2,5,5\n", 1, "R420", "need all of R400..R700")
    _refused("# colour: red\ngeometry,L,a,b\n45as15,40,1,2\n", 1, "colour", "unknown metadata key")
    _refused("geometry,L,a,b\n", 1, "(file)", "no data rows")


def test_values_out_of_range_map_back_to_their_line():
    _refused("# kind: solid\ngeometry,L,a,b\n45as15,40,1,2\n45as45,40,1,900\n", 4, "b", "less than or equal to 300")
    _refused("# kind: solid\ngeometry,L,a,b\n45as15,nan,1,2\n", 3, "L", "not a finite number")
    _refused("# kind: glitter\ngeometry,L,a,b\n45as15,40,1,2\n", 1, "# kind", "'solid', 'metallic'")
    _refused("# kind: solid\n# illuminant: D99\ngeometry,L,a,b\n45as15,40,1,2\n", 2, "# illuminant", "'D65'")
    _refused("# kind: metallic\n# flake_size_um: -3\ngeometry,L,a,b\n45as15,40,1,2\n", 2, "# flake_size_um", "greater than 0")


def test_angle_columns_tabs_and_aliases():
    text = "# kind: solid\n# id: tabbed\nincidence\taspecular\tazimuth\tL*\ta*\tb*\n45\t15\t\t40\t1\t2\n45\t25\t90\t35\t1\t2\n"
    (paint,) = read_csv("tabbed.csv", text=text)
    samples = paint.measurement.multi_angle[0].samples
    assert [(s.incidence, s.aspecular, s.azimuth) for s in samples] == [(45, 15, 0), (45, 25, 90)]


def test_spectra_without_lab_columns_are_converted_with_colour_science(data_dir):
    """Lab computed from R400..R700 (ASTM E308 10 nm weights, D65 / 10 deg) matches the Lab
    the three-angle file states for the same spectra (computed there by 1 nm integration)."""
    (spectral,) = read_csv(data_dir / "solid_red_spectral_only.csv")
    (stated,) = read_csv(data_dir / "solid_red_3angle.csv")
    for s, t in zip(spectral.measurement.multi_angle[0].samples, stated.measurement.multi_angle[0].samples):
        assert s.name == t.name and s.spectrum == t.spectrum
        assert C.delta_E_2000([s.L, s.a, s.b], [t.L, t.a, t.b]) < 0.2
    white = "# kind: solid\ngeometry," + ",".join(f"R{nm}" for nm in range(400, 701, 10)) + "\n45as45," + ",".join(["100"] * 31) + "\n"
    for illuminant in ("D65", "D50", "A", "F2", "F11"):
        (paint,) = read_csv("white.csv", text=f"# illuminant: {illuminant}\n" + white)
        s = paint.measurement.multi_angle[0].samples[0]
        assert abs(s.L - 100.0) < 0.01 and abs(s.a) < 0.5 and abs(s.b) < 0.5  # the white is white
    _refused("# illuminant: D99\n" + white, 1, "# illuminant", "is not one of")
