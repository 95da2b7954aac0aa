"""Unit selection over a real corpus (unitsel.select.lattice, ``unitsel select``): one clip per
unit,
natural runs, cost parts, backoff, the one-frame floor and bad input (DESIGN.md §4)."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from unitsel import text_to_utterance
from unitsel.alignment import read_alignment
from unitsel.corpus import Corpus
from unitsel.errors import UnitselError
from unitsel.select.confusion import corpus_trees, default_trees
from unitsel.select.costs import DEFAULT_BETA
from unitsel.select.hardness import corpus_hardness
from unitsel.select.lattice import build_lattice, nearest_labels, select_units
from unitsel.select.selection import Selection
from unitsel.text import get_language
from unitsel.text.utterance import CONTEXT_OFFSETS, Utterance

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"

if not GRID.is_dir():
    pytest.skip(f"GRID test data not found at {GRID} (see README.md: Getting the test data)",
                allow_module_level=True)

HELD_OUT = "bgit5s"        # "bin green in t five soon": not in the corpus
HELD_OUT_AA = "lrbr4n"     # "lay red by r four now": the letter r (AA R) has no AA clip here
IN_CORPUS = "pgid5s"       # "place green in d five soon"
CONTEXT_FIELDS = ("ctx_m2", "ctx_m1", "ctx_p1", "ctx_p2")


@pytest.fixture(scope="module")
def corpus_path(small_grid_corpus) -> Path:
    return small_grid_corpus


@pytest.fixture(scope="module")
def corpus(corpus_path):
    with Corpus.open(corpus_path) as opened:
        yield opened


def grid_utterance(name: str) -> Utterance:
    return read_alignment(GRID / "align" / f"{name}.align", "en")


# --- an independent cost, straight from DESIGN.md §4 -----------------------------------------


def formula_vd(corpus, utterance: Utterance, n: int, clip: int, trees, hardness) -> float:
    """VD(i, j) = H[-2](1 - H[-1])D[-2] + H[-1]D[-1] + H[+1]D[+1] + H[+2](1 - H[+1])D[+2]."""
    unit = corpus.units[clip]
    h, d = {}, {}
    for t, field_name in zip(CONTEXT_OFFSETS, CONTEXT_FIELDS, strict=True):
        mine, theirs = utterance.context(n, t), str(unit[field_name])
        h[t] = max(hardness[mine], hardness[theirs])
        d[t] = trees.distance(mine, theirs)
    return (h[-2] * (1 - h[-1]) * d[-2] + h[-1] * d[-1] + h[1] * d[1]
            + h[2] * (1 - h[1]) * d[2])


def formula_sd(corpus, a: int, b: int) -> float:
    """SD(a, b) = |Ha - Hb| / (max H - min H) + |Wa - Wb| / (max W - min W), 0 if consecutive."""
    if corpus.consecutive(a, b):
        return 0.0
    r = corpus.shape_ranges
    ua, ub = corpus.units[a], corpus.units[b]
    return (abs(float(ua["h_last"]) - float(ub["h_first"])) / (r.h_max - r.h_min)
            + abs(float(ua["w_last"]) - float(ub["w_first"])) / (r.w_max - r.w_min))


def path_cost(corpus, utterance, clips, alpha, backoff_weight, trees, hardness) -> float:
    total = 0.0
    for n, clip in enumerate(clips):
        label, clip_label = utterance.units[n].label, str(corpus.units[clip]["label"])
        total += alpha * formula_vd(corpus, utterance, n, clip, trees, hardness)
        total += backoff_weight * trees.distance(label, clip_label)
        if n:
            total += (1 - alpha) * formula_sd(corpus, clips[n - 1], clip)
    return total


def check_runs(corpus, selection: Selection) -> None:
    """Runs tile the units; clips inside a run follow each other in one recording."""
    assert selection.runs[0].start == 0 and selection.runs[-1].stop == len(selection)
    for r, run in enumerate(selection.runs):
        assert run.id == r and run.length >= 1
        if r:
            assert run.start == selection.runs[r - 1].stop
        clips = [u.clip for u in selection.units[run.start:run.stop]]
        assert run.first_clip == clips[0]
        assert all(corpus.consecutive(a, b) for a, b in itertools.pairwise(clips))
        assert all(selection.units[k].run == r for k in range(run.start, run.stop))
        if r:
            assert not corpus.consecutive(selection.units[run.start - 1].clip, clips[0])
    assert selection.n_joins == len(selection.runs) - 1


# --- the tests -------------------------------------------------------------------------------


def test_held_out_sentence_gets_one_clip_per_unit(corpus):
    utterance = grid_utterance(HELD_OUT)
    assert HELD_OUT not in {Path(r.path).stem for r in corpus.recordings}
    selection = select_units(corpus, utterance)
    assert len(selection) == len(utterance)
    units = corpus.units
    for target, chosen in zip(utterance.units, selection.units, strict=True):
        assert bool(units["usable"][chosen.clip])
        assert str(units["label"][chosen.clip]) == chosen.clip_label
        if chosen.backoff:
            assert corpus.clips_of(target.label).size == 0
            assert chosen.clip_label in selection.backoff_offers[target.label]
        else:
            assert chosen.clip_label == target.label and chosen.backoff_label is None
        assert chosen.recording_name == Path(corpus.recording_of(chosen.clip).path).stem
        assert chosen.position == int(units["position"][chosen.clip])
    check_runs(corpus, selection)
    # What GRID gives: every label of this sentence has clips, and the search strings the
    # sentence together from a few natural runs rather than single clips.
    assert not selection.backoffs
    assert 2 <= len(selection.runs) <= len(utterance) // 2
    assert selection.hardness == "corpus" and selection.trees == "corpus"


def test_total_is_the_sum_of_the_parts_and_matches_the_formulas(corpus):
    utterance = grid_utterance(HELD_OUT_AA)
    trees, hardness = corpus_trees(corpus), corpus_hardness(corpus)
    for alpha in (0.0, 0.3, 1.0):
        selection = select_units(corpus, utterance, alpha=alpha)
        assert selection.total_cost == pytest.approx(selection.parts_total(), abs=1e-9)
        weights = selection.weights
        assert weights.alpha == alpha
        for n, u in enumerate(selection.units):
            vd = formula_vd(corpus, utterance, n, u.clip, trees, hardness)
            assert u.visual_distance == pytest.approx(vd, abs=1e-6)
            assert u.context_cost == pytest.approx(alpha * vd, abs=1e-6)
            sd = formula_sd(corpus, selection.units[n - 1].clip, u.clip) if n else 0.0
            assert u.shape_distance == pytest.approx(sd, abs=1e-5)
            assert u.join_cost == pytest.approx((1 - alpha) * sd, abs=1e-5)
            assert u.natural_join == (n > 0 and corpus.consecutive(selection.units[n - 1].clip,
                                                                   u.clip))
            assert u.backoff_cost == pytest.approx(
                weights.backoff_weight * trees.distance(u.label, u.clip_label), abs=1e-9)
            assert u.duration_cost == 0.0  # gamma = 0: the seed's cost
            # beta·TG, TG itself checked against its formula in test_guide.py
            assert u.guide_cost == pytest.approx(weights.beta * u.guide_distance, abs=1e-12)
        cost = path_cost(corpus, utterance, list(selection.clips), alpha,
                         weights.backoff_weight, trees, hardness)
        cost += sum(u.guide_cost for u in selection.units)
        assert selection.total_cost == pytest.approx(cost, abs=1e-5)


def test_no_random_path_is_cheaper(corpus):
    utterance = grid_utterance(HELD_OUT)
    lattice = build_lattice(corpus, utterance)
    selection = lattice.select(alpha=0.5)
    trees, hardness = corpus_trees(corpus), corpus_hardness(corpus)
    rng = np.random.default_rng(7)
    offsets = lattice.lattice.offsets
    for _ in range(100):
        choice = [int(rng.integers(offsets[n], offsets[n + 1])) for n in range(len(utterance))]
        clips = [int(lattice.unit_ids[k]) for k in choice]
        cost = path_cost(corpus, utterance, clips, 0.5, selection.weights.backoff_weight,
                         trees, hardness)
        assert cost >= selection.total_cost - 1e-6


# --- given clips (SelectionLattice.evaluate) -------------------------------------------------


@pytest.mark.parametrize(("alpha", "gamma"), [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (0.2, 0.3)])
def test_evaluating_the_searched_clips_gives_the_searched_selection(corpus, alpha, gamma):
    lattice = build_lattice(corpus, grid_utterance(HELD_OUT_AA))  # with a backoff
    searched = lattice.select(alpha=alpha, gamma=gamma)
    evaluated = lattice.evaluate(searched.clips, alpha=alpha, gamma=gamma)
    assert evaluated.total_cost == searched.total_cost
    mine, theirs = evaluated.to_dict(), searched.to_dict()
    assert [u.pop("candidates") for u in mine["units"]] == [1] * len(searched)
    for u in theirs["units"]:
        del u["candidates"]
    assert mine == theirs  # every cost part, run and report field
    assert evaluated.backoffs and evaluated.backoff_offers == searched.backoff_offers


def test_other_clips_cost_at_least_as_much_as_the_searched_ones(corpus):
    utterance = grid_utterance(HELD_OUT)
    lattice = build_lattice(corpus, utterance)
    best = lattice.select(alpha=0.5)
    trees, hardness = corpus_trees(corpus), corpus_hardness(corpus)
    rng = np.random.default_rng(11)
    offsets = lattice.lattice.offsets
    for _ in range(30):
        clips = [int(lattice.unit_ids[rng.integers(offsets[n], offsets[n + 1])])
                 for n in range(len(utterance))]
        evaluated = lattice.evaluate(clips, alpha=0.5)
        assert list(evaluated.clips) == clips
        assert evaluated.total_cost >= best.total_cost
        assert evaluated.total_cost == pytest.approx(evaluated.parts_total(), abs=1e-9)
        cost = path_cost(corpus, utterance, clips, 0.5, best.weights.backoff_weight, trees,
                         hardness) + sum(u.guide_cost for u in evaluated.units)
        assert evaluated.total_cost == pytest.approx(cost, abs=1e-5)
        check_runs(corpus, evaluated)


def test_a_clip_of_another_label_pays_the_backoff_term(corpus):
    utterance = grid_utterance(HELD_OUT)
    lattice = build_lattice(corpus, utterance)
    clips = list(lattice.select().clips)
    trees, hardness = corpus_trees(corpus), corpus_hardness(corpus)
    n = next(k for k, u in enumerate(utterance.units) if u.label == "B")
    clips[n] = int(corpus.clips_of("M")[0])  # not a candidate of its column
    evaluated = lattice.evaluate(clips, alpha=0.5)
    unit = evaluated.units[n]
    assert unit.clip == clips[n] and unit.clip_label == "M" and unit.backoff
    assert unit.backoff_distance == pytest.approx(trees.distance("B", "M"))
    assert unit.backoff_cost == pytest.approx(evaluated.weights.backoff_weight
                                              * trees.distance("B", "M"))
    cost = path_cost(corpus, utterance, clips, 0.5, evaluated.weights.backoff_weight, trees,
                     hardness) + sum(u.guide_cost for u in evaluated.units)
    assert evaluated.total_cost == pytest.approx(cost, abs=1e-5)


def test_evaluate_refuses_clips_it_cannot_join(corpus):
    lattice = build_lattice(corpus, grid_utterance(HELD_OUT))
    clips = lattice.select().clips
    with pytest.raises(ValueError, match=f"{len(clips) - 1} clips for {len(clips)} target units"):
        lattice.evaluate(clips[:-1])
    for bad_clip in (-1, corpus.n_units):
        bad = clips.copy()
        bad[0] = bad_clip
        with pytest.raises(ValueError, match=rf"clips \[{bad_clip}\] .* cannot be joined"):
            lattice.evaluate(bad)


def test_selected_contexts_beat_random_same_label_choices(corpus):
    """Over several held-out sentences, the search's VD sum (at alpha = 1, context only, and at
    the default alpha) is below the average VD sum of random clips of the same labels."""
    corpus_names = {Path(r.path).stem for r in corpus.recordings}
    held_out = [p.stem for p in sorted((GRID / "align").glob("*.align"))[::40]
                if p.stem not in corpus_names][:6]
    trees, hardness = corpus_trees(corpus), corpus_hardness(corpus)
    rng = np.random.default_rng(3)
    for alpha in (1.0, 0.5):
        chosen_sums, random_sums = [], []
        for name in held_out:
            utterance = grid_utterance(name)
            lattice = build_lattice(corpus, utterance)
            selection = lattice.select(alpha=alpha)
            if selection.backoffs:
                continue
            chosen_sums.append(sum(formula_vd(corpus, utterance, n, u.clip, trees, hardness)
                                   for n, u in enumerate(selection.units)))
            offsets = lattice.lattice.offsets
            draws = []
            for _ in range(20):
                clips = [int(lattice.unit_ids[rng.integers(offsets[n], offsets[n + 1])])
                         for n in range(len(utterance))]
                draws.append(sum(formula_vd(corpus, utterance, n, c, trees, hardness)
                                 for n, c in enumerate(clips)))
            random_sums.append(np.mean(draws))
        assert len(chosen_sums) >= 3
        assert np.mean(chosen_sums) < 0.8 * np.mean(random_sums), alpha


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_a_corpus_sentence_with_its_own_alignment_is_its_own_recording(corpus, alpha):
    recording = next(r for r in corpus.recordings if Path(r.path).stem == IN_CORPUS)
    # (A clip the build marked unusable, e.g. a lost face, would break the run there.)
    assert corpus.units["usable"][corpus.units_of(recording.id)].all()
    utterance = grid_utterance(IN_CORPUS)
    selection = select_units(corpus, utterance, alpha=alpha, beta=0.0)
    # With the seed's cost (beta = 0): the recording's own clips in order: one run, every join
    # natural (SD = 0), and the same contexts (VD = 0) and durations, so the whole cost is 0.
    # (The trajectory guide is an average over similar contexts, so with beta > 0 other clips
    # can come closer to it than the recording's own: README, "Trajectory guide".)
    assert len(selection.runs) == 1 and selection.n_joins == 0
    assert selection.runs[0].recording_name == IN_CORPUS
    assert list(selection.clips) == list(corpus.units_of(recording.id))
    assert all(u.natural_join for u in selection.units[1:])
    assert all(u.shape_distance == 0.0 and u.visual_distance == 0.0 for u in selection.units)
    assert [u.duration_ratio for u in selection.units] == pytest.approx([1.0] * len(utterance))
    assert selection.total_cost == 0.0


def test_backoff_when_a_label_is_excluded(corpus):
    utterance = grid_utterance(HELD_OUT)
    assert "IY" in utterance.labels
    selection = select_units(corpus, utterance, exclude_labels=["IY"])
    available = [x for x in get_language("en").labels()
                 if x != "IY" and corpus.clips_of(x).size]
    offered, distance = nearest_labels("IY", available, corpus_trees(corpus))
    assert selection.backoff_offers == {"IY": offered}
    assert selection.excluded == ("IY",)
    iy = [u for u in selection.units if u.label == "IY"]
    assert iy and all(u.backoff and u.clip_label in offered for u in iy)
    assert {u.index for u in selection.backoffs} == {u.index for u in iy}
    for u in iy:
        assert u.backoff_distance == pytest.approx(distance)
        assert u.backoff_cost == pytest.approx(selection.weights.backoff_weight * distance)
    # The offered labels are the nearest vowels in the corpus tree: no other vowel is closer.
    vowels = [x for x in available if get_language("en").info(x).tree == "vowels"]
    assert distance == pytest.approx(min(corpus_trees(corpus).distance("IY", x) for x in vowels))
    assert "IY->" in selection.summary() and "IY->" in selection.explain()
    assert selection.total_cost == pytest.approx(selection.parts_total(), abs=1e-9)
    # A free backoff is still reported.
    free = select_units(corpus, utterance, exclude_labels=["IY"], backoff_weight=0.0)
    assert len(free.backoffs) == len(iy) and all(u.backoff_cost == 0.0 for u in free.backoffs)


def test_backoff_for_labels_the_small_corpus_lacks(corpus):
    # GRID's letter r is AA R; none of the ten sentences has an AA.
    assert corpus.clips_of("AA").size == 0
    utterance = grid_utterance(HELD_OUT_AA)
    selection = select_units(corpus, utterance)
    aa = [u for u in selection.units if u.label == "AA"]
    assert aa and all(u.backoff and u.clip_label != "AA" for u in aa)
    assert set(selection.backoff_offers) == {"AA"}
    assert len(selection.backoffs) == len(aa)
    # CH is not in the corpus's consonant tree (no clip of its viseme class): the nearest
    # labels then come from the default trees and the penalty is the full w_b * 1.
    assert "CH" not in corpus_trees(corpus).trees["consonants"] and corpus.clips_of("CH").size == 0
    target = Utterance.from_labels("en", [("sil", 0.0, 0.2), ("CH", 0.2, 0.3), ("IY", 0.3, 0.5),
                                          ("sil", 0.5, 0.8)])
    selection = select_units(corpus, target)
    ch = selection.units[1]
    assert ch.backoff and ch.backoff_distance == 1.0
    consonants = [x for x in get_language("en").labels("consonants") if corpus.clips_of(x).size]
    by_default = default_trees("en")
    nearest = min(by_default.distance("CH", x) for x in consonants)
    assert by_default.distance("CH", ch.clip_label) == pytest.approx(nearest)
    assert get_language("en").info(ch.clip_label).tree == "consonants"


def test_durations_floor_at_one_frame_and_gamma_weighs_them(corpus):
    utterance = Utterance.from_labels("en", [("sil", 0.0, 0.3), ("B", 0.3, 0.3),
                                             ("UW", 0.3, 0.5), ("sil", 0.5, 0.9)])
    selection = select_units(corpus, utterance, gamma=1.0)
    assert selection.fps == 25.0
    b = selection.units[1]
    clip_duration = max(float(corpus.units[b.clip]["duration"]), 1 / 25)
    assert b.duration_ratio == pytest.approx(clip_duration / (1 / 25))
    for u in selection.units:
        assert u.duration_cost == pytest.approx(abs(math.log(u.duration_ratio)), abs=1e-9)
    assert selection.total_cost == pytest.approx(selection.parts_total(), abs=1e-9)
    # A strong duration weight picks clips closer to the target durations.
    seed = select_units(corpus, utterance, gamma=0.0)
    assert sum(abs(math.log(u.duration_ratio)) for u in selection.units) <= sum(
        abs(math.log(u.duration_ratio)) for u in seed.units) + 1e-9


def test_pruning_and_sources_are_reported(corpus):
    utterance = grid_utterance(HELD_OUT)
    lattice = build_lattice(corpus, utterance, hardness="default", trees="default")
    exact = lattice.select()
    pruned = lattice.select(prune_to=1)
    assert exact.hardness == "default" and exact.trees == "default"
    assert exact.search.pruned_to is None and pruned.search.pruned_to == 1
    assert pruned.total_cost >= exact.total_cost - 1e-12
    # Pruned to one candidate per column: each column's lowest target cost (first on ties).
    target = lattice.lattice.target_costs(pruned.weights)
    for n, u in enumerate(pruned.units):
        column = target[lattice.lattice.offsets[n]:lattice.lattice.offsets[n + 1]]
        assert u.clip == int(lattice.unit_ids[lattice.lattice.offsets[n] + np.argmin(column)])
        assert u.candidates == 1
    assert "pruned to 1" in pruned.summary()
    data = pruned.to_dict()
    assert data["pruned_to"] == 1 and data["hardness"] == "default"
    json.dumps(data, allow_nan=False)


def test_bad_input(corpus, corpus_path, tmp_path):
    english = grid_utterance(HELD_OUT)
    with pytest.raises(UnitselError, match=r"Mandarin.*English") as caught:
        select_units(corpus, text_to_utterance("你好", "zh"))
    assert str(corpus_path) in str(caught.value)
    vowels = get_language("en").labels("vowels")
    with pytest.raises(UnitselError, match="nothing to back off to") as caught:
        select_units(corpus, english, exclude_labels=vowels)
    message = str(caught.value)
    assert str(corpus_path) in message and "sil" in message and "IY" in message
    assert "B," not in message  # consonants have clips and are not named
    for kwargs in ({"alpha": 1.5}, {"alpha": -0.1}, {"gamma": -1.0}, {"alpha": math.nan},
                   {"backoff_weight": -1.0}, {"prune_to": 0}, {"hardness": "estimated"},
                   {"trees": "mine"}, {"exclude_labels": ["QQ"]}):
        with pytest.raises(ValueError):
            select_units(corpus, english, **kwargs)
    with pytest.raises(UnitselError, match="no units"):
        select_units(corpus, Utterance("en", ()))
    # A corpus with no clips at all names the labels it cannot serve and its path.
    from corpus_tools import stats
    from unitsel.corpus import CorpusWriter

    empty = tmp_path / "EMPTY"
    with CorpusWriter(empty, "en", (8, 8)) as writer:
        partial = writer.open_partial()
        writer.write_stats(stats.corpus_statistics(partial))
        partial.close()
        writer.commit()
    with Corpus.open(empty) as nothing, pytest.raises(UnitselError) as caught:
        select_units(nothing, english)
    message = str(caught.value)
    assert str(empty) in message and "no clips at all" in message
    assert all(label in message for label in ("sil", "B", "IH", "G", "IY"))


# --- the command line --------------------------------------------------------------------------


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "unitsel", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_cli_select_explain_and_json(corpus, corpus_path, capsys):
    from unitsel.cli.main import main

    align = GRID / "align" / f"{HELD_OUT}.align"
    result = run_cli("select", "--alignment", align, "-c", corpus_path, "--explain")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    expected = select_units(corpus, grid_utterance(HELD_OUT))
    assert lines[0].split()[:6] == ["#", "unit", "start", "end", "clip", "label"]
    rows = lines[1:1 + len(expected)]
    assert [row.split()[1] for row in rows] == grid_utterance(HELD_OUT).labels
    assert [row.split()[4] for row in rows] == [f"{u.recording_name}:{u.position}"
                                                for u in expected.units]
    assert lines[-1] == expected.summary()

    assert main(["select", "--alignment", str(align), "-c", str(corpus_path), "--json",
                 "--alpha", "0.2", "--gamma", "0.5", "--prune", "5"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["weights"] == {"alpha": 0.2, "beta": DEFAULT_BETA, "gamma": 0.5,
                               "backoff_weight": 0.5}
    assert data["pruned_to"] == 5 and data["n_units"] == len(data["units"])
    assert [u["label"] for u in data["units"]] == grid_utterance(HELD_OUT).labels
    assert data["total_cost"] == pytest.approx(sum(
        u["context_cost"] + u["guide_cost"] + u["join_cost"] + u["duration_cost"]
        + u["backoff_cost"] for u in data["units"]), abs=1e-9)

    # Text in the corpus's language (English by default), timed by its duration model.
    assert main(["select", "bin green in t five soon", "-c", str(corpus_path)]) == 0
    summary = capsys.readouterr().out.strip().splitlines()
    assert len(summary) == 1 and summary[0].startswith("19 units from")


@pytest.mark.parametrize(
    "args, needle",
    [
        (("bin blue", "--alpha", "2"), "--alpha 2.0 is invalid"),
        (("bin blue", "--gamma", "-1"), "--gamma -1.0 is invalid"),
        (("bin blue", "--prune", "0"), "--prune 0"),
        (("你好", "--lang", "zh"), "Mandarin"),
        (("bin blue", "--alignment", "x.align"), "not both"),
        ((), "give a TEXT"),
    ],
)
def test_cli_select_errors_are_one_line_with_status_2(corpus_path, capsys, args, needle):
    from unitsel.cli.main import main

    assert main(["select", *args, "-c", str(corpus_path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("unitsel select: error: ")
    assert needle in err


def test_cli_select_without_a_corpus(tmp_path):
    result = run_cli("select", "bin blue", "-c", tmp_path / "nowhere")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert str(tmp_path / "nowhere") in result.stderr
