"""The trajectory guide and its cost TG (DESIGN.md §4, "Trajectory guide"): beta = 0 is the
seed's search exactly, TG is what its formula says, and the guide predicts held-out GRID
sentences better than the DVM with default targets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from unitsel.alignment import read_alignment
from unitsel.corpus import Corpus
from unitsel.corpus.clips import ClipTimes, nearest_source_frames, output_frame_count
from unitsel.select.lattice import build_lattice, select_units

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "grid_s1"
GOLDEN = Path(__file__).resolve().parents[1] / "golden.json"
HELD_OUT = ("bbal8p", "bgit5s", "lrbr4n", "pwad2n", "sbwb5a")  # not in the small corpus


def utterance_of(name: str):
    return read_alignment(DATA / "align" / f"{name}.align", "en")


@pytest.fixture(scope="module")
def corpus(small_grid_corpus):
    with Corpus.open(small_grid_corpus) as opened:
        yield opened


def _rendered_units(corpus, units, n_frames: int, fps: float) -> np.ndarray:
    """The target unit each output frame shows, as the renderer's time-warp maps them."""
    from unitsel.render.timewarp import time_warp
    from unitsel.select.hardness import corpus_hardness

    hardness = corpus_hardness(corpus)
    return time_warp([u.start for u in units], [u.end for u in units],
                     ClipTimes.from_corpus(corpus, np.zeros(len(units), dtype=np.int64)),
                     np.arange(len(units)), n_frames, fps, morph_frames=2,
                     hardness=np.array([hardness.get(u.label, 0.5) for u in units])).units


def test_beta_zero_is_the_seeds_selection(corpus):
    """The clips recorded before the guide existed (the golden GRID sentence, seed cost)."""
    seed = json.loads(GOLDEN.read_text(encoding="utf-8"))["grid_seed"]
    selection = select_units(corpus, utterance_of(seed["sentence"]), beta=0.0)
    assert [int(c) for c in selection.clips] == seed["clips"]
    assert all(u.guide_cost == 0.0 for u in selection.units)
    # and the guide's term is there, just unweighted
    assert any(u.guide_distance > 0 for u in selection.units)


def test_tg_is_the_mean_normalised_distance_to_the_guide(corpus):
    lattice = build_lattice(corpus, utterance_of("bgit5s"))
    track = lattice.guide_track
    ranges = lattice.guide.ranges
    height_span = ranges.height_max - ranges.height_min
    width_span = ranges.width_max - ranges.width_min
    lips = corpus.lips
    checked = 0
    for n in range(len(lattice.utterance.units)):
        frames = np.flatnonzero(track.units == n)
        lo, hi = lattice.lattice.offsets[n], lattice.lattice.offsets[n + 1]
        ids = lattice.unit_ids[lo:hi]
        tg = lattice.lattice.guide[lo:hi]
        if not frames.size:
            assert np.all(tg == 0.0)
            continue
        for k in (0, len(ids) // 2, len(ids) - 1):
            clips = ClipTimes.from_corpus(corpus, ids[k:k + 1])
            within = nearest_source_frames(track.times[frames], track.starts[n:n + 1],
                                           track.ends[n:n + 1], clips,
                                           np.zeros(frames.size, dtype=np.int64))
            rows = clips.rows[0] + within
            expected = np.nanmean(
                np.abs(lips[rows, 1] - track.height[frames]) / height_span
                + np.abs(lips[rows, 2] - track.width[frames]) / width_span)
            assert tg[k] == pytest.approx(expected, rel=1e-9, abs=1e-12)
            checked += 1
    assert checked > 10


def test_a_hard_unit_shorter_than_a_frame_is_guided_on_the_frame_the_renderer_gives_it(corpus):
    """A bilabial squeezed to 29 ms between two frame centres takes a frame in the picture
    (unitsel.corpus.clips.visible_times); the guide maps the frames the same way, so TG judges
    the frame that will show the closure."""
    from dataclasses import replace

    utterance = utterance_of("bgit5s")
    units = list(utterance.units)
    k = next(i for i, u in enumerate(units) if u.label in ("B", "P", "M") and i > 0)
    start = (np.floor(units[k].start * 25) + 0.5) / 25 + 0.005
    units[k - 1] = replace(units[k - 1], end=start)
    units[k] = replace(units[k], start=start, end=start + 0.029)
    units[k + 1] = replace(units[k + 1], start=start + 0.029)
    squeezed = replace(utterance, units=tuple(units))
    lattice = build_lattice(corpus, squeezed)
    track = lattice.guide_track
    assert np.count_nonzero(track.units == k) == 1
    np.testing.assert_array_equal(_rendered_units(corpus, units, len(track.times), 25),
                                  track.units)
    column = lattice.lattice.guide[lattice.lattice.offsets[k]:lattice.lattice.offsets[k + 1]]
    assert column.max() > 0  # judged, not TG = 0 for every candidate


def test_a_large_beta_follows_the_guide(corpus):
    utterance = utterance_of("lrbr4n")
    lattice = build_lattice(corpus, utterance)
    seed = lattice.select(beta=0.0)
    guided = lattice.select(beta=50.0)
    assert sum(u.guide_distance for u in guided.units) < sum(u.guide_distance
                                                             for u in seed.units)
    assert guided.total_cost == pytest.approx(guided.parts_total(), abs=1e-9)
    assert "TG" in guided.explain().splitlines()[0]


def _r(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    ok = np.isfinite(a[:n]) & np.isfinite(b[:n])
    return float(np.corrcoef(a[:n][ok], b[:n][ok])[0, 1])


def test_guide_predicts_held_out_sentences_better_than_the_default_dvm(corpus):
    from corpus_tools.measure import measure_recording
    from unitsel.parametric.dvm import DynamicVisemeModel

    dvm = DynamicVisemeModel("en")
    fps = float(corpus.recordings[0].fps)
    guide_r, dvm_r = [], []
    for name in HELD_OUT:
        real = measure_recording(DATA / "video" / f"{name}.mpg").lips
        utterance = utterance_of(name)
        track = build_lattice(corpus, utterance).guide_track
        n = output_frame_count(utterance.end, fps)
        dvm_lips = dvm.track(utterance, fps, n).lips()
        guide_r.append(_r(track.height, real[:, 1].astype(float)))
        dvm_r.append(_r(dvm_lips[:, 1], real[:, 1].astype(float)))
    assert np.mean(guide_r) > np.mean(dvm_r) + 0.02, (guide_r, dvm_r)
    assert np.mean(guide_r) > 0.7


def test_contrast_scales_the_guide_about_its_mean_and_durations_weigh(corpus):
    """unitsel.select.guide's contrast, H_g = mean + c (H_avg - mean); a duration weight moves
    the prediction (and leaving both out is the plain context-weighted mean)."""
    utterance = utterance_of("pwad2n")
    plain = build_lattice(corpus, utterance, guide_contrast=1.0).guide_track
    stretched = build_lattice(corpus, utterance, guide_contrast=2.0).guide_track
    for a, b in ((plain.height, stretched.height), (plain.width, stretched.width)):
        known = np.isfinite(a)
        mean = a[known].mean()
        np.testing.assert_allclose(b[known], mean + 2.0 * (a[known] - mean), atol=1e-12)
    unweighted = build_lattice(corpus, utterance, guide_contrast=1.0,
                               guide_duration_scale=None).guide_track
    assert np.nanmax(np.abs(unweighted.height - plain.height)) > 1e-3
    with pytest.raises(ValueError, match="contrast"):
        build_lattice(corpus, utterance, guide_contrast=0.0)


def test_a_given_track_replaces_the_guide(corpus):
    """``with_guide_track`` (the benchmarks' oracle): the guide's own track gives the same TG;
    a held-out recording's own lips as the guide, followed at a large beta, bring the planned
    heights closer to that recording than the prediction does."""
    from corpus_tools.measure import measure_recording

    name = "bgit5s"
    lattice = build_lattice(corpus, utterance_of(name))
    own = lattice.guide_track
    same = lattice.with_guide_track(own.height, own.width)
    assert np.array_equal(same.lattice.guide, lattice.lattice.guide)
    real = measure_recording(DATA / "video" / f"{name}.mpg").lips.astype(np.float64)
    n = len(own.height)
    height = np.full(n, np.nan)
    width = np.full(n, np.nan)
    height[:min(n, len(real))] = real[:n, 1]
    width[:min(n, len(real))] = real[:n, 2]
    oracle = lattice.with_guide_track(height, width)
    assert np.isfinite(oracle.guide_track.height).all()
    assert not np.array_equal(oracle.lattice.guide, lattice.lattice.guide)

    def mean_tg_to_real(selection) -> float:  # TG of the chosen clips against the recording
        column = [np.flatnonzero(oracle.unit_ids[oracle.lattice.offsets[k]:
                                                 oracle.lattice.offsets[k + 1]] == clip)[0]
                  + oracle.lattice.offsets[k] for k, clip in enumerate(selection.clips)]
        return float(np.mean(oracle.lattice.guide[column]))

    assert mean_tg_to_real(oracle.select(beta=50.0)) < 0.8 * mean_tg_to_real(
        lattice.select(beta=50.0))
    with pytest.raises(ValueError, match="frames"):
        lattice.with_guide_track(height[:-1], width)


def test_the_guide_judges_the_frames_of_the_output_frame_rate(corpus):
    """At 50 fps from a 25 fps corpus the guide maps the 50 fps frames as the renderer does,
    and the synthesiser selects with that guide."""
    from unitsel import Synthesizer

    utterance = utterance_of("bgit5s")
    units = utterance.units
    track = build_lattice(corpus, utterance, output_fps=50).guide_track
    assert len(track.times) == output_frame_count(utterance.end, 50)
    np.testing.assert_allclose(np.diff(track.times), 1 / 50)
    np.testing.assert_array_equal(_rendered_units(corpus, units, len(track.times), 50),
                                  track.units)
    at_50 = select_units(corpus, utterance, output_fps=50)
    at_25 = select_units(corpus, utterance)
    assert [u.guide_distance for u in at_50.units] != [u.guide_distance for u in at_25.units]
    result = Synthesizer(corpus, fps=50).synthesize(utterance=utterance, no_audio=True)
    assert [u.guide_distance for u in result.selection.units] == pytest.approx(
        [u.guide_distance for u in at_50.units])
    with pytest.raises(ValueError, match="fps"):
        build_lattice(corpus, utterance, output_fps=0)
