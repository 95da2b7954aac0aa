"""The benchmark harness (``python -m benchmarks``, DESIGN.md §8, §9): the baselines' selections
on a real GRID corpus, and a whole ``--tiny`` run end to end with all its files."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data"
GRID = DATA / "grid_s1"

if not GRID.is_dir():
    pytest.skip(f"GRID test data not found at {GRID} (see README.md: Getting the test data)",
                allow_module_level=True)

from benchmarks import baselines, quality  # noqa: E402

pytestmark = pytest.mark.data  # real recordings or a corpus build: integration tests

CORPUS_CLIPS = ["bbaf3s", "lgbm4p", "pbwp6n", "srab1s", "bwim5s", "lrik3s"]
HELD_OUT = "bgit5s"  # "bin green in t five soon": not in the corpus


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from corpus_tools.build import RecordingJob, build_corpus
    from unitsel.corpus import Corpus

    out = tmp_path_factory.mktemp("bench") / "CORPUS"
    jobs = [RecordingJob(GRID / "video" / f"{n}.mpg", GRID / "align" / f"{n}.align")
            for n in CORPUS_CLIPS]
    assert build_corpus(jobs, "en", out, show_progress=False).ok
    with Corpus.open(out) as opened:
        yield opened


@pytest.fixture(scope="module")
def lattice(corpus):
    from unitsel.alignment import read_alignment
    from unitsel.select.lattice import build_lattice

    return build_lattice(corpus, read_alignment(GRID / "align" / f"{HELD_OUT}.align", "en"))


def test_grid_split_holds_out_every_tenth_sentence_and_full_mode_every_sentence_once():
    names = quality.grid_names()
    for mode in ("tiny", "quick"):
        train, held = quality.grid_split(names, quality.SIZES[mode])
        assert not set(train) & set(held)
        assert set(held) <= set(names[::10])
    full = quality.SIZES["full"]
    assert full.folds == 5
    held_out = []
    for fold in range(full.folds):
        train, held = quality.grid_split(names, full, fold)
        assert not set(train) & set(held) and len(train) + len(held) == len(names)
        assert held == names[fold::full.folds]
        held_out += held
    assert sorted(held_out) == names  # every sentence held out exactly once


def test_random_clips_have_the_right_label_and_follow_the_seed(lattice, corpus):
    first = baselines.random_clips(lattice, np.random.default_rng([0, 1]))
    again = baselines.random_clips(lattice, np.random.default_rng([0, 1]))
    other = baselines.random_clips(lattice, np.random.default_rng([0, 2]))
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    offered = [set(labels) for labels in lattice.backoff_labels]
    for unit, clip, backoff in zip(lattice.utterance.units, first, offered, strict=True):
        assert corpus.units["label"][clip] in ({unit.label} | backoff)
    selection, best = lattice.evaluate(first), lattice.select()
    assert selection.n_joins > best.n_joins  # random clips rarely follow each other
    assert selection.total_cost >= best.total_cost  # the search's path is the cheapest


def test_static_visemes_use_one_clip_per_class(lattice, corpus):
    per_class = baselines.static_viseme_clips(corpus)
    for viseme, clip in per_class.items():
        assert corpus.units["viseme"][clip] == viseme and corpus.units["usable"][clip]
    clips = baselines.static_clips(lattice, per_class)
    by_class: dict[int, set[int]] = {}
    for unit, clip in zip(lattice.utterance.units, clips, strict=True):
        by_class.setdefault(unit.viseme, set()).add(int(clip))
        if unit.viseme in per_class:
            assert corpus.units["viseme"][clip] == unit.viseme
    assert all(len(c) == 1 for c in by_class.values())


def test_corpus_dvm_targets_are_the_corpus_medians(corpus):
    from unitsel.parametric.dvm import DynamicVisemeModel

    fitted = baselines.corpus_dvm(corpus)
    default = DynamicVisemeModel("en")
    ids = corpus.clips_of("IY")
    assert len(ids) >= 3
    inner = fitted.target("IY")[0][1]
    assert inner == pytest.approx(max(float(np.median(corpus.units["h_mean"][ids])), 0.0))
    assert fitted.target("AY").shape == default.target("AY").shape  # diphthongs keep sequences


def _sweep_record(lmd: dict[str, float], joins: dict[str, float]) -> dict:
    return {"sweep": {k: {"rendered": {"lmd": v}, "selection": {"joins": joins[k]}}
                      for k, v in lmd.items()}}


def test_alpha_choice_takes_the_fewest_joins_within_one_standard_error():
    joins = {"0": 2.0, "0.5": 3.0, "1": 6.0}
    # alpha = 1 is best in every sentence by a clear margin: it is chosen despite its joins
    clear = {f"s{k}": _sweep_record({"0": 0.06 + d, "0.5": 0.055 + d, "1": 0.04 + d}, joins)
             for k, d in enumerate((0.0, 0.01, 0.02, -0.005))}
    choice = quality.choose_alpha(clear)
    assert choice["alpha"] == 1.0 and choice["best"] == 1.0 and choice["candidates"] == [1.0]
    # differences that flip sign between sentences are noise: the fewest joins wins
    noisy = {f"s{k}": _sweep_record({"0": 0.050 + e, "0.5": 0.050 - e, "1": 0.049}, joins)
             for k, e in enumerate((0.004, -0.004, 0.003, -0.003))}
    choice = quality.choose_alpha(noisy)
    assert choice["best"] == 1.0 and choice["alpha"] == 0.0
    assert set(choice["candidates"]) == {0.0, 0.5, 1.0}
    assert quality.choose_alpha({})["alpha"] is None


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """``python -m benchmarks --tiny`` in a fresh process (as a user runs it)."""
    out = tmp_path_factory.mktemp("tiny") / "results"
    done = subprocess.run([sys.executable, "-m", "benchmarks", "--tiny", "-o", str(out), "-q"],
                          cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    return out


def test_tiny_run_writes_every_file(tiny_run):
    for name in ("results.md", "results.json", "README-results.md"):
        assert (tiny_run / name).stat().st_size > 500, name
    for name in ("contact_sheet.png", "lip_tracks.png", "methods.png", "alpha_tradeoff.png",
                 "alpha_quality.png", "search_speed.png"):
        image = cv2.imread(str(tiny_run / name))
        assert image is not None and min(image.shape[:2]) > 200, name


def test_tiny_run_reports_every_method_against_the_floor(tiny_run):
    results = json.loads((tiny_run / "results.json").read_text(encoding="utf-8"))
    grid = results["quality"]["grid"]
    methods = grid["methods"]
    assert set(baselines.RENDERED_METHODS) | {"dvm", "dvm_corpus", "floor"} <= set(methods)
    assert len(grid["held_out"]) == 2 and not set(grid["held_out"]) & set(
        grid["corpus_recordings"])
    floor = methods["floor"]["rendered"]
    for method in baselines.RENDERED_METHODS:
        rendered = methods[method]["rendered"]
        # the tracker's own noise is far below any synthesis's error
        assert rendered["lmd"]["mean"] > 1.5 * floor["lmd"]["mean"], method
        assert rendered["height_rmse"]["mean"] > floor["height_rmse"]["mean"], method
        # DESIGN.md §8 seams: the face is found in every frame, and outside the mask the
        # frame is the background
        assert rendered["face_found"]["mean"] == 1.0, method
        assert rendered["outside_changed"]["max"] == 0.0, method
        assert rendered["psnr_outside"]["mean"] > 30.0, method
        for key in ("height_r", "dtw", "join_speed", "lmd_centred"):
            assert math.isfinite(rendered[key]["mean"]), (method, key)
    for method in ("dvm", "dvm_corpus"):
        assert math.isfinite(methods[method]["planned"]["dtw"]["mean"])
    from unitsel.select.costs import DEFAULT_ALPHA

    alphas = sorted({*quality.SIZES["tiny"].alphas, DEFAULT_ALPHA})  # the default is always swept
    assert [entry["alpha"] for entry in grid["sweep"]] == alphas
    assert grid["alpha_choice"]["alpha"] in alphas


def test_tiny_run_speed_figures_come_with_their_floors(tiny_run):
    results = json.loads((tiny_run / "results.json").read_text(encoding="utf-8"))
    rows = {row["figure"]: row for row in results["speed"]["rows"]}
    measured = [r for r in rows.values() if r["floor"] is not None]
    assert {r["suite"] for r in measured} >= {"index", "search", "render", "memory", "cli",
                                              "batch"}
    for r in measured:
        assert r["value"] > 0 and r["floor"] > 0
        assert r["ratio"] == pytest.approx(r["value"] / r["floor"])


def test_tiny_run_markdown_names_methods_and_carries_the_attribution(tiny_run):
    text = (tiny_run / "results.md").read_text(encoding="utf-8")
    for label in baselines.METHODS.values():
        if "demo" not in label:
            assert label in text, label
    readme = (tiny_run / "README-results.md").read_text(encoding="utf-8")
    assert readme.startswith("## Results")
    for needed in ("Cooke", "CC BY 4.0", "docs/contact_sheet.png", "docs/lip_tracks.png"):
        assert needed in readme
