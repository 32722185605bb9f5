"""The built-in catalog: coverage of kinds, provenance, truths rebuilt from the files alone."""

from __future__ import annotations

import re

import numpy as np
import pytest

from server.paint import colorimetry, goniometer
from server.paint.catalog import DEFAULT_PAINT_ID, builtin_dir, load_builtin_paints, truth_for
from server.scene import SceneState

PAINTS = load_builtin_paints()


def test_at_least_twelve_paints_with_the_default():
    assert len(PAINTS) >= 12
    assert DEFAULT_PAINT_ID in PAINTS and SceneState().paints == [DEFAULT_PAINT_ID]
    assert all(re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*", pid) and len(pid) <= 24 for pid in PAINTS)


def test_kinds_and_provenance_cover_the_issue():
    kinds = [p.kind for p in PAINTS.values()]
    assert kinds.count("solid") >= 3 and kinds.count("metallic") >= 3
    assert kinds.count("pearl") >= 1 and kinds.count("colour-shift") >= 2
    sources = {p.source.kind for p in PAINTS.values()}
    assert {"merl-fit", "layered-model"} <= sources
    fits = {p.source.truth["model"] for p in PAINTS.values() if p.source.kind == "merl-fit"}
    assert {"merl-abc", "merl-sgd"} <= fits
    for p in PAINTS.values():
        assert p.source.citation and p.maker and p.code
        if p.source.kind == "merl-fit":
            assert "MERL" in p.source.citation and "2012" in p.source.citation


def test_white_black_and_red_solids_look_like_their_names():
    face = {pid: _lab_at(p, 45.0) for pid, p in PAINTS.items()}  # 45as45, away from the gloss
    assert face["white-solid"][0] > 80 and face["black-solid"][0] < 10
    L, a, b = face["red-solid"]
    assert a > 30 and a > abs(b)


def _lab_at(paint, aspecular):
    s = next(x for x in paint.measurement.multi_angle[0].samples if x.incidence == 45 and x.aspecular == aspecular and x.azimuth == 0)
    return np.array([s.L, s.a, s.b])


def test_effect_paints_flop_and_colour_shift_paints_turn_hue():
    for pid, p in PAINTS.items():
        if p.kind == "metallic":
            assert _lab_at(p, 15.0)[0] > 2.0 * _lab_at(p, 110.0)[0], pid
        if p.kind == "colour-shift":
            h15 = np.degrees(np.arctan2(_lab_at(p, 15.0)[2], _lab_at(p, 15.0)[1]))
            hm15 = np.degrees(np.arctan2(_lab_at(p, -15.0)[2], _lab_at(p, -15.0)[1]))
            assert colorimetry.delta_E_2000(_lab_at(p, -15.0), _lab_at(p, 25.0)) > 10.0, pid
            assert abs((h15 - hm15 + 180) % 360 - 180) > 10.0, pid


def test_every_paint_has_dense_in_plane_and_out_of_plane_measurements():
    for pid, p in PAINTS.items():
        assert p.measurement.goniometric is not None and len(p.measurement.goniometric.samples) > 150, pid
        azimuths = [s.azimuth for block in p.measurement.multi_angle for s in block.samples]
        assert sum(a != 0 for a in azimuths) >= 8, pid
        assert p.flakes is not None or p.kind == "solid", pid


def test_clearcoat_range():
    gloss = [p.clearcoat.gloss_20_gu for p in PAINTS.values()]
    doi = [p.clearcoat.doi for p in PAINTS.values()]
    assert max(gloss) - min(gloss) > 30 and max(doi) - min(doi) > 30
    assert all(p.clearcoat.orange_peel is not None for p in PAINTS.values())
    peel_kinds = {type(p.clearcoat.orange_peel).__name__ for p in PAINTS.values()}
    assert peel_kinds == {"WaveScan", "LongShortWave"}


def test_files_are_small():
    for f in builtin_dir().glob("*.json"):
        assert f.stat().st_size < 200_000, f


@pytest.mark.parametrize("pid", sorted(PAINTS))
def test_truth_rebuilt_from_the_file_gives_back_its_measurement(pid):
    paint = PAINTS[pid]
    truth = truth_for(paint)
    assert truth is not None
    again = goniometer.measure(truth, "MA-T12")
    stored = paint.measurement.multi_angle[0]
    assert [s.name for s in again.samples] == [s.name for s in stored.samples]
    for a, b in zip(again.samples, stored.samples):
        assert abs(a.L - b.L) < 0.011 and abs(a.a - b.a) < 0.011 and abs(a.b - b.b) < 0.011, (pid, a.name)


def test_loading_is_cached():
    assert load_builtin_paints() is load_builtin_paints()
