"""Exact Viterbi search (DESIGN.md §4, "Search"): against brute force, numpy, and by hand."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import unitsel.select.viterbi as viterbi_module
from unitsel.select.costs import (
    CostWeights,
    ShapeRanges,
    are_consecutive,
    build_cost_tables,
    shape_distance,
    transition_cost,
    unit_cost,
    visual_distance,
)
from unitsel.select.viterbi import Lattice, LatticeColumn, viterbi, viterbi_numpy, warm_up
from unitsel.text.utterance import Utterance

UNIT_RANGES = ShapeRanges(0.0, 1.0, 0.0, 1.0)


@pytest.fixture(scope="module", autouse=True)
def compiled_search():
    """Compile (or load) the numba kernel once, outside every timed hypothesis example."""
    warm_up()


def column(visual, h_first=None, w_first=None, h_last=None, w_last=None, recording=None,
           position=None, duration=None, backoff=None) -> LatticeColumn:
    k = len(visual)
    zeros = np.zeros(k)
    return LatticeColumn(
        visual=np.asarray(visual, float),
        h_first=zeros if h_first is None else np.asarray(h_first, float),
        w_first=zeros if w_first is None else np.asarray(w_first, float),
        h_last=zeros if h_last is None else np.asarray(h_last, float),
        w_last=zeros if w_last is None else np.asarray(w_last, float),
        recording=np.arange(k) if recording is None else np.asarray(recording),
        position=np.full(k, 100) if position is None else np.asarray(position),
        duration=None if duration is None else np.asarray(duration, float),
        backoff=None if backoff is None else np.asarray(backoff, float),
    )


def path_costs(lattice: Lattice, ranges: ShapeRanges, weights: CostWeights):
    """Every path of a small lattice with its total cost, by enumeration."""
    target = unit_cost(lattice.visual, weights, lattice.duration, lattice.backoff)
    results = []
    for path in itertools.product(*(range(k) for k in lattice.sizes)):
        g = lattice.offsets[:-1] + np.array(path)
        total = sum(target[g])
        for a, b in itertools.pairwise(g):
            consecutive = are_consecutive(lattice.recording[a], lattice.position[a],
                                          lattice.recording[b], lattice.position[b])
            sd = shape_distance(lattice.h_last[a], lattice.w_last[a], lattice.h_first[b],
                                lattice.w_first[b], ranges, consecutive)
            total += float(transition_cost(sd, weights))
        results.append((total, path))
    return results


# --- hypothesis: random small lattices -------------------------------------------------------

values = st.floats(0.0, 1.0, allow_nan=False).map(lambda x: round(x, 3))


@st.composite
def lattices(draw):
    n_columns = draw(st.integers(2, 5))
    columns = []
    for _ in range(n_columns):
        k = draw(st.integers(1, 5))
        floats = st.lists(values, min_size=k, max_size=k)
        # Few recordings and positions: consecutive pairs (same recording, position + 1) occur.
        columns.append(LatticeColumn(
            visual=np.array(draw(floats)) * 2,
            h_first=np.array(draw(floats)) * 10,
            w_first=np.array(draw(floats)) * 40 + 20,
            h_last=np.array(draw(floats)) * 10,
            w_last=np.array(draw(floats)) * 40 + 20,
            recording=np.array(draw(st.lists(st.integers(0, 1), min_size=k, max_size=k))),
            position=np.array(draw(st.lists(st.integers(0, 4), min_size=k, max_size=k))),
            duration=np.array(draw(floats)),
            backoff=np.array(draw(floats)),
        ))
    lattice = Lattice.from_columns(columns)
    weights = CostWeights(alpha=draw(values), gamma=draw(st.sampled_from([0.0, 0.5, 2.0])),
                          backoff_weight=draw(st.sampled_from([0.0, 0.5])))
    ranges = ShapeRanges(0.0, 10.0, 20.0, 60.0)
    return lattice, ranges, weights


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(lattices())
def test_viterbi_finds_the_brute_force_minimum(case):
    lattice, ranges, weights = case
    result = viterbi(lattice, ranges, weights)
    costs = sorted(path_costs(lattice, ranges, weights))
    best_cost, best_path = costs[0]
    assert result.total_cost == pytest.approx(best_cost, abs=1e-9)
    chosen_cost = dict((path, cost) for cost, path in costs)[tuple(result.choice)]
    assert chosen_cost == pytest.approx(best_cost, abs=1e-9)
    if len(costs) == 1 or costs[1][0] > best_cost + 1e-9:  # a unique minimum
        assert tuple(result.choice) == best_path
    # The total is the sum of its parts, and the parts are the chosen path's terms.
    assert result.parts_total() == pytest.approx(result.total_cost, abs=1e-9)
    assert result.pruned_to is None and result.candidates.tolist() == lattice.sizes.tolist()
    assert result.join_cost[0] == 0.0 and not result.consecutive[0]
    assert np.all(result.join_cost[result.consecutive] == 0.0)
    # The numpy reference agrees, ties included.
    reference = viterbi_numpy(lattice, ranges, weights)
    assert reference.choice.tolist() == result.choice.tolist()
    assert reference.total_cost == pytest.approx(result.total_cost, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(lattices(), st.integers(1, 4))
def test_pruned_search_is_the_best_path_among_the_kept_candidates(case, prune_to):
    lattice, ranges, weights = case
    result = viterbi(lattice, ranges, weights, prune_to=prune_to)
    assert result.pruned_to == prune_to
    assert result.candidates.tolist() == np.minimum(lattice.sizes, prune_to).tolist()
    target = lattice.target_costs(weights)
    kept = []
    for n in range(lattice.n_columns):
        col = target[lattice.offsets[n]:lattice.offsets[n + 1]]
        kept.append(np.sort(np.argsort(col, kind="stable")[:prune_to]))
        assert result.choice[n] in kept[-1]
    costs = [(c, p) for c, p in path_costs(lattice, ranges, weights)
             if all(p[n] in kept[n] for n in range(len(p)))]
    assert result.total_cost == pytest.approx(min(costs)[0], abs=1e-9)
    assert result.parts_total() == pytest.approx(result.total_cost, abs=1e-9)
    reference = viterbi_numpy(lattice, ranges, weights, prune_to=prune_to)
    assert reference.choice.tolist() == result.choice.tolist()


# --- by hand ---------------------------------------------------------------------------------


def test_ties_break_to_the_lowest_candidate_index():
    flat = Lattice.from_columns([column([0.5, 0.5, 0.5]) for _ in range(4)])
    for search in (viterbi, viterbi_numpy):
        assert search(flat, UNIT_RANGES).choice.tolist() == [0, 0, 0, 0]
    # Two equally good ends: the lower index is chosen, and its predecessor the lowest.
    lattice = Lattice.from_columns([column([0.2, 0.2]), column([0.9, 0.3, 0.3])])
    for search in (viterbi, viterbi_numpy):
        assert search(lattice, UNIT_RANGES).choice.tolist() == [0, 1]


def test_consecutive_clips_join_for_free_and_win_a_natural_run():
    # Candidate 1 of every column is the next clip of recording 7: no join cost. Candidate 0
    # has a slightly better context but a bad join.
    heights = ([0.0, 0.5], [1.0, 0.9], [0.0, 0.1])
    columns = [column([0.0, 0.05], h_first=h, h_last=h, recording=[0, 7], position=[0, 10 + n])
               for n, h in enumerate(heights)]
    lattice = Lattice.from_columns(columns)
    weights = CostWeights(alpha=0.5)
    result = viterbi(lattice, UNIT_RANGES, weights)
    assert result.choice.tolist() == [1, 1, 1]
    assert result.consecutive.tolist() == [False, True, True]
    assert result.join_cost.tolist() == [0.0, 0.0, 0.0]
    assert result.total_cost == pytest.approx(3 * 0.5 * 0.05)
    # Break the run (position 12 -> 13): the shape joins now count and path 0-0-0 is no better.
    columns[2] = column([0.0, 0.05], h_first=heights[2], h_last=heights[2], recording=[0, 7],
                        position=[0, 13])
    broken = viterbi(Lattice.from_columns(columns), UNIT_RANGES, weights)
    assert broken.consecutive.tolist() == [False, True, False]
    assert broken.total_cost > result.total_cost


def test_alpha_one_is_context_only_and_alpha_zero_is_joins_only():
    columns = [column([0.9, 0.1], h_first=[0.0, 1.0], h_last=[0.0, 1.0]),
               column([0.1, 0.9], h_first=[1.0, 0.0], h_last=[1.0, 0.0])]
    lattice = Lattice.from_columns(columns)
    context_only = viterbi(lattice, UNIT_RANGES, CostWeights(alpha=1.0, backoff_weight=0.0))
    assert context_only.choice.tolist() == [1, 0]
    assert context_only.join_cost.tolist() == [0.0, 0.0]
    joins_only = viterbi(lattice, UNIT_RANGES, CostWeights(alpha=0.0, backoff_weight=0.0))
    assert joins_only.total_cost == pytest.approx(0.0)  # 0 -> 1 and 1 -> 0 both join perfectly
    # Two free paths, 0-1 and 1-0: the lowest end index wins (column 1's candidate 0), then
    # its best predecessor.
    assert joins_only.choice.tolist() == [1, 0]


def test_pruning_keeps_original_indices_and_says_so():
    lattice = Lattice.from_columns([column([0.9, 0.8, 0.7, 0.1]), column([0.3, 0.2, 0.6])])
    result = viterbi(lattice, UNIT_RANGES, CostWeights(alpha=1.0), prune_to=1)
    assert result.choice.tolist() == [3, 1]
    assert result.pruned_to == 1 and result.candidates.tolist() == [1, 1]
    assert "pruned to the 1 lowest" in result.describe()
    assert "exact search" in viterbi(lattice, UNIT_RANGES).describe()
    assert viterbi(lattice, UNIT_RANGES, prune_to=np.int64(2)).pruned_to == 2
    for bad in (0, -2, 1.5, True, "3"):
        with pytest.raises(ValueError, match="prune_to"):
            viterbi(lattice, UNIT_RANGES, prune_to=bad)


def test_single_column_and_larger_lattices_match_numpy(monkeypatch):
    single = Lattice.from_columns([column([0.4, 0.1, 0.1, 0.3])])
    assert viterbi(single, UNIT_RANGES).choice.tolist() == [1]
    rng = np.random.default_rng(7)
    columns = []
    for n in range(6):
        k = int(rng.integers(150, 300))
        columns.append(LatticeColumn(
            visual=rng.random(k) * 2, h_first=rng.random(k), w_first=rng.random(k),
            h_last=rng.random(k), w_last=rng.random(k), recording=rng.integers(0, 3, k),
            position=np.where(rng.random(k) < 0.3, n, rng.integers(0, 50, k)),
            duration=rng.random(k), backoff=rng.random(k),
        ))
    lattice = Lattice.from_columns(columns)
    weights = CostWeights(alpha=0.4, gamma=0.3)
    result = viterbi(lattice, UNIT_RANGES, weights)
    monkeypatch.setattr(viterbi_module, "NUMPY_BLOCK_ELEMENTS", 1000)  # exercise the blocks
    reference = viterbi_numpy(lattice, UNIT_RANGES, weights)
    assert reference.choice.tolist() == result.choice.tolist()
    assert reference.total_cost == pytest.approx(result.total_cost, abs=1e-12)
    assert result.parts_total() == pytest.approx(result.total_cost, abs=1e-9)


def test_lattice_validation_names_the_fault():
    good = column([0.1, 0.2])
    with pytest.raises(ValueError, match="at least one column"):
        Lattice.from_columns([])
    with pytest.raises(ValueError, match="column 1 has no candidates"):
        Lattice.from_columns([good, column([])])
    bad_shape = LatticeColumn(np.zeros(2), np.zeros(3), np.zeros(2), np.zeros(2), np.zeros(2),
                              np.zeros(2, int), np.zeros(2, int))
    with pytest.raises(ValueError, match="column 1: 'h_first'"):
        Lattice.from_columns([good, bad_shape])
    with pytest.raises(ValueError, match="'visual' of candidate 1 in column 1"):
        Lattice.from_columns([good, column([0.1, math.nan])])
    lattice = Lattice.from_columns([good, column([0.3, 0.4, 0.5])])
    assert lattice.sizes.tolist() == [2, 3] and lattice.n_columns == 2
    assert lattice.column(1).visual.tolist() == [0.3, 0.4, 0.5]


def test_search_over_an_utterance_prefers_the_candidate_recorded_in_the_same_context():
    tables = build_cost_tables(lambda a, b: 0.0 if a == b else 1.0, "zh")
    utterance = Utterance.from_labels(
        "zh", [("b", 0.0, 0.1), ("a", 0.1, 0.3), ("m", 0.3, 0.4), ("a", 0.4, 0.6)]
    )
    contexts = tables.utterance_contexts(utterance)
    # Three candidate clips per unit: recorded in contexts sil-sil|x-x, the target's own, and
    # one that differs only at the far side.
    columns = []
    for n, ctx in enumerate(contexts):
        other = tables.indices(["sil", "sil", "sil", "sil"])
        far = ctx.copy()
        far[0] = far[3] = tables.index("u")
        candidates = np.stack([other, ctx, far])
        vd = visual_distance(ctx, candidates, tables.distance_matrix, tables.hardness)
        columns.append(column(vd, recording=[0, 1, 2], position=[n, 50 + n, 80]))
    result = viterbi(Lattice.from_columns(columns), UNIT_RANGES, CostWeights(alpha=0.5))
    assert result.choice.tolist() == [1, 1, 1, 1]
    assert result.total_cost == pytest.approx(0.0)


def test_join_ids_must_be_int32_integers():
    with pytest.raises(ValueError, match="'position' must hold integers"):
        Lattice.from_columns([column([0.1], position=[1.5])])
    with pytest.raises(ValueError, match="fit in int32"):
        Lattice.from_columns([column([0.1], recording=[2**40])])
