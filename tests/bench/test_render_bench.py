"""``bench render``'s ablation rows: one row per feature variant, against the still frame, and the
renderer left as the product runs it (a tiny frame; the benchmark measures 1280 x 720)."""

from __future__ import annotations

from server.bench import render as bench_render


def test_ablation_times_each_variant_and_restores_the_renderer(renderer):
    rows = bench_render.run_ablation(renderer, repeats=1, budget_s=0.1, log=lambda row: None, size=(64, 36))
    timed, ratios = rows[: len(bench_render.ABLATION)], rows[len(bench_render.ABLATION):]
    assert [r["variant"] for r in timed] == [label for label, *_ in bench_render.ABLATION]
    assert timed[0]["ratio_to_still"] == 1.0 and all(r["frames"] >= 3 and r["ms_median"] > 0 for r in timed)
    # then the stage's cost in each tier, after / before (stage off, glass opaque), the stage with
    # the car in the floor against none, and the reflection alone, in one run
    assert [r["variant"] for r in ratios] == [label for label, *_ in bench_render.ABLATION_RATIOS]
    assert all(r["ratio"] > 0 for r in ratios)
    assert renderer.surface.split_unpainted and renderer.surface.glass_apart and renderer.stage.car_reflection


def test_the_reflection_rows_toggle_the_car_in_the_floor(renderer, monkeypatch):
    seen = []
    render_at = renderer.render_at

    def spy(state, size, samples=1, **kwargs):
        seen.append((state.stage.kind, renderer.stage.car_reflection))
        return render_at(state, size, samples, **kwargs)

    monkeypatch.setattr(renderer, "render_at", spy)
    bench_render.run_ablation(renderer, repeats=1, budget_s=0.1, log=lambda row: None, size=(64, 36))
    labels = [label for label, samples, *_ in bench_render.ABLATION if samples > 0]
    by_label = dict(zip(labels, seen[: len(labels)]))  # the first (untimed) round, in order
    assert by_label[bench_render.STILL] == ("environment", True)
    assert by_label[bench_render.NO_REFLECTION] == ("environment", False)
    assert by_label[bench_render.STAGE_OFF][0] == "off"
