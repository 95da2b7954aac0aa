"""The co-articulation cost terms (DESIGN.md §4), checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from unitsel.select.costs import (
    DEFAULT_ALPHA,
    DEFAULT_GAMMA,
    CostWeights,
    ShapeRanges,
    are_consecutive,
    backoff_distance,
    build_cost_tables,
    duration_mismatch,
    shape_distance,
    transition_cost,
    unit_cost,
    visual_distance,
)
from unitsel.text.inventory import get_language
from unitsel.text.utterance import Utterance

# A five-label toy inventory for the VD hand checks: indices 0..4.
TOY_D = np.array([
    [0.0, 0.2, 1.0, 1.0, 0.6],
    [0.2, 0.0, 1.0, 1.0, 0.6],
    [1.0, 1.0, 0.0, 0.4, 1.0],
    [1.0, 1.0, 0.4, 0.0, 1.0],
    [0.6, 0.6, 1.0, 1.0, 0.0],
])


def toy_hardness(*values: float) -> np.ndarray:
    return np.array(values, dtype=np.float64)


# --- VD --------------------------------------------------------------------------------------


def test_identical_contexts_have_zero_visual_distance():
    H = toy_hardness(0.9, 0.1, 0.5, 1.0, 0.3)
    target = np.array([0, 2, 4, 1])
    assert visual_distance(target, target[None, :], TOY_D, H) == pytest.approx([0.0])


def test_visual_distance_hand_computed():
    # Seed's left figure: every H = 0.5, every D = 1 -> weights 0.25, 0.5, 0.5, 0.25.
    H = np.full(5, 0.5)
    target = np.array([0, 0, 0, 0])
    candidate = np.array([[2, 2, 2, 2]])
    assert visual_distance(target, candidate, TOY_D, H) == pytest.approx([1.5])
    # Only offset -1 differs (D(0, 1) = 0.2), H = max(0.5, 0.5): 0.5 * 0.2.
    assert visual_distance(target, np.array([[0, 1, 0, 0]]), TOY_D, H) == pytest.approx([0.1])
    # Mixed hardness, all four offsets differ:
    H = toy_hardness(0.2, 0.8, 0.1, 0.6, 0.4)
    target = np.array([0, 2, 4, 1])
    candidate = np.array([[1, 3, 0, 4]])
    h = [max(0.2, 0.8), max(0.1, 0.6), max(0.4, 0.2), max(0.8, 0.4)]
    d = [0.2, 0.4, 0.6, 0.6]
    expected = h[0] * (1 - h[1]) * d[0] + h[1] * d[1] + h[2] * d[2] + h[3] * (1 - h[2]) * d[3]
    assert visual_distance(target, candidate, TOY_D, H) == pytest.approx([expected])


def test_hard_neighbour_blocks_the_unit_beyond_it():
    H = toy_hardness(0.5, 0.5, 1.0, 0.5, 0.5)  # label 2 is fully hard
    target = np.array([0, 2, 2, 0])
    far_changed = np.array([[0, 2, 2, 0], [4, 2, 2, 0], [1, 2, 2, 4], [3, 2, 2, 3]])
    # Offsets -2 and +2 change, but H[-1] = H[+1] = 1 blocks them: VD stays 0.
    assert visual_distance(target, far_changed, TOY_D, H) == pytest.approx([0, 0, 0, 0])
    # A soft neighbour does not block: the same change at -2 now costs.
    soft = np.array([0, 0, 0, 0])
    assert visual_distance(soft, np.array([[4, 0, 0, 0]]), TOY_D, H)[0] == pytest.approx(
        0.5 * (1 - 0.5) * 0.6
    )


def test_hardness_is_the_max_of_target_and_candidate():
    # The target's -1 unit is soft (0), the candidate's hard (1): H[-1] = 1 blocks -2 and
    # weighs D[-1] fully.
    H = toy_hardness(0.0, 1.0, 0.5, 0.5, 0.5)
    target = np.array([2, 0, 0, 0])
    candidate = np.array([[3, 1, 0, 0]])
    assert visual_distance(target, candidate, TOY_D, H) == pytest.approx([1.0 * 0.2])
    # Symmetric in target and candidate.
    assert visual_distance(candidate[0], target[None, :], TOY_D, H) == pytest.approx([0.2])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 4), min_size=4, max_size=4),
       st.lists(st.lists(st.integers(0, 4), min_size=4, max_size=4), min_size=1, max_size=6),
       st.lists(st.floats(0, 1), min_size=5, max_size=5))
def test_vectorised_visual_distance_matches_the_formula_per_candidate(target, candidates, h):
    H = np.array(h)
    got = visual_distance(np.array(target), np.array(candidates), TOY_D, H)
    for k, cand in enumerate(candidates):
        hh = [max(H[target[t]], H[cand[t]]) for t in range(4)]
        dd = [TOY_D[target[t], cand[t]] for t in range(4)]
        vd = (hh[0] * (1 - hh[1]) * dd[0] + hh[1] * dd[1]
              + hh[2] * dd[2] + hh[3] * (1 - hh[2]) * dd[3])
        assert got[k] == pytest.approx(vd, abs=1e-12)
        assert 0.0 <= got[k] <= 2.0 + 1e-12


def test_visual_distance_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(4,\)"):
        visual_distance(np.array([0, 1, 2]), np.zeros((1, 4), int), TOY_D, np.zeros(5))
    with pytest.raises(ValueError, match=r"\(K, 4\)"):
        visual_distance(np.array([0, 1, 2, 3]), np.zeros((2, 3), int), TOY_D, np.zeros(5))


# --- SD --------------------------------------------------------------------------------------


def test_shape_distance_normalises_by_the_corpus_ranges():
    ranges = ShapeRanges(height_min=2.0, height_max=12.0, width_min=30.0, width_max=70.0)
    # |5 - 8| / 10 + |40 - 50| / 40
    assert shape_distance(5.0, 40.0, 8.0, 50.0, ranges) == pytest.approx(0.3 + 0.25)
    # Symmetric, zero for an identical join, at most 2 within the ranges.
    assert shape_distance(8.0, 50.0, 5.0, 40.0, ranges) == pytest.approx(0.55)
    assert shape_distance(5.0, 40.0, 5.0, 40.0, ranges) == pytest.approx(0.0)
    assert shape_distance(2.0, 30.0, 12.0, 70.0, ranges) == pytest.approx(2.0)


def test_shape_distance_is_zero_for_consecutive_clips():
    ranges = ShapeRanges(0.0, 1.0, 0.0, 1.0)
    consecutive = are_consecutive(np.array([3, 3, 3, 4]), np.array([7, 7, 7, 7]),
                                  np.array([3, 3, 4, 3]), np.array([8, 9, 8, 6]))
    assert consecutive.tolist() == [True, False, False, False]
    sd = shape_distance(np.zeros(4), np.zeros(4), np.ones(4), np.ones(4), ranges, consecutive)
    assert sd.tolist() == [0.0, 2.0, 2.0, 2.0]


def test_zero_span_contributes_nothing_and_bad_ranges_raise():
    ranges = ShapeRanges(5.0, 5.0, 0.0, 10.0)
    assert shape_distance(5.0, 0.0, 5.0, 5.0, ranges) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="max below min"):
        ShapeRanges(3.0, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        ShapeRanges(0.0, math.nan, 0.0, 1.0)
    got = ShapeRanges.from_values(np.array([3.0, 1.0, 2.0]), np.array([10.0, 30.0]))
    assert (got.height_min, got.height_max, got.width_min, got.width_max) == (1, 3, 10, 30)


# --- duration, backoff, weights --------------------------------------------------------------


def test_duration_mismatch_is_symmetric_in_log_ratio():
    got = duration_mismatch(np.array([0.1, 0.2, 0.05]), 0.1)
    assert got == pytest.approx([0.0, math.log(2), math.log(2)])
    with pytest.raises(ValueError, match="target duration"):
        duration_mismatch(np.array([0.1]), 0.0)
    with pytest.raises(ValueError, match="candidate 1"):
        duration_mismatch(np.array([0.1, 0.0]), 0.1)


def test_backoff_distance_is_the_tree_distance_to_the_target_label():
    assert backoff_distance(0, np.array([0, 1, 2, 4]), TOY_D) == pytest.approx([0, 0.2, 1, 0.6])


def test_unit_and_transition_costs_weigh_the_terms():
    weights = CostWeights(alpha=0.3, gamma=2.0, backoff_weight=0.5)
    got = unit_cost(np.array([1.0, 0.0]), weights, np.array([0.1, 0.2]), np.array([0.0, 1.0]))
    assert got == pytest.approx([0.3 + 0.2, 0.4 + 0.5])
    assert transition_cost(np.array([2.0]), weights) == pytest.approx([1.4])
    # gamma = 0 is the seed's cost: durations play no part.
    seed = CostWeights(alpha=0.3, backoff_weight=0.0)
    assert unit_cost(np.array([1.0]), seed, np.array([9.0])) == pytest.approx([0.3])


def test_default_weights():
    weights = CostWeights()
    assert weights.alpha == DEFAULT_ALPHA and 0 <= DEFAULT_ALPHA <= 1
    assert weights.gamma == DEFAULT_GAMMA == 0.0
    assert weights.join_weight == pytest.approx(1 - DEFAULT_ALPHA)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"alpha": -0.1}, "alpha"), ({"alpha": 1.5}, "alpha"), ({"alpha": math.nan}, "alpha"),
     ({"alpha": "high"}, "alpha"), ({"gamma": -1.0}, "gamma"), ({"gamma": math.inf}, "gamma"),
     ({"backoff_weight": -0.5}, "backoff_weight")],
)
def test_invalid_weights_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        CostWeights(**kwargs)


# --- tables over an inventory ----------------------------------------------------------------


class VisemeDistance:
    """0 for the same label, 0.5 within a static viseme class, 1 otherwise."""

    def __init__(self, language: str):
        self.inventory = get_language(language)

    def distance(self, a: str, b: str) -> float:
        if a == b:
            return 0.0
        same = self.inventory.info(a).viseme == self.inventory.info(b).viseme
        return 0.5 if same else 1.0


def test_build_cost_tables_over_the_inventory():
    tables = build_cost_tables(VisemeDistance("zh"), "zh", hardness={"b": 0.3})
    labels = get_language("zh").labels()
    assert tables.labels == tuple(labels)
    assert tables.distance_matrix.shape == (len(labels), len(labels))
    b, p, g = tables.index("b"), tables.index("p"), tables.index("g")
    assert tables.distance_matrix[b, p] == 0.5 and tables.distance_matrix[b, g] == 1.0
    assert np.all(np.diag(tables.distance_matrix) == 0)
    assert tables.hardness[b] == 0.3  # from the mapping
    assert tables.hardness[p] == get_language("zh").info("p").hardness  # inventory default
    assert "p" in tables.default_hardness_labels and "b" not in tables.default_hardness_labels
    with pytest.raises(KeyError, match="AH"):
        tables.index("AH")


def test_build_cost_tables_accepts_a_callable_and_checks_values():
    tables = build_cost_tables(lambda a, b: 0.0 if a == b else 1.0, "en")
    assert tables.distance_matrix.sum() == len(tables.labels) * (len(tables.labels) - 1)
    with pytest.raises(ValueError, match="outside"):
        build_cost_tables(lambda a, b: 2.0, "en")
    with pytest.raises(ValueError, match="must be 0"):
        build_cost_tables(lambda a, b: 0.5, "en")
    with pytest.raises(ValueError, match="hardness of 'B'"):
        build_cost_tables(lambda a, b: float(a != b), "en", hardness={"B": 1.2})


def test_context_indices_of_an_utterance_use_sil_past_the_edges():
    tables = build_cost_tables(VisemeDistance("zh"), "zh")
    utterance = Utterance.from_labels(
        "zh", [("n", 0.0, 0.1), ("i", 0.1, 0.2), ("h", 0.2, 0.3), ("ao", 0.3, 0.5)]
    )
    contexts = tables.utterance_contexts(utterance)
    assert contexts.shape == (4, 4)
    assert contexts[0].tolist() == tables.indices(["sil", "sil", "i", "h"]).tolist()
    assert contexts[2].tolist() == tables.indices(["n", "i", "ao", "sil"]).tolist()
    # A candidate recorded in exactly the target's context costs nothing.
    vd = visual_distance(contexts[1], contexts[1][None, :], tables.distance_matrix,
                         tables.hardness)
    assert vd == pytest.approx([0.0])
