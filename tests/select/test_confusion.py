"""Confusion trees and hardness (DESIGN.md §4)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from unitsel.select.confusion import (
    ConfusionTree,
    ConfusionTrees,
    cophenetic_matrix,
    default_trees,
    is_valid_linkage,
    trees_from_samples,
)
from unitsel.select.hardness import Hardness, default_hardness, estimate_hardness
from unitsel.select.viseme_tables import MOUTH_FEATURES, SEQUENCE_POSITIONS, default_features
from unitsel.text.inventory import get_language

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def zh():
    return default_trees("zh")


@pytest.fixture(scope="module")
def en():
    return default_trees("en")


# --- default trees ---------------------------------------------------------------------------


@pytest.mark.parametrize("language", ["zh", "en"])
def test_default_trees_cover_the_inventory_and_are_distances(language):
    trees = default_trees(language)
    inventory = get_language(language)
    assert set(trees.trees) == set(inventory.trees)
    for name, tree in trees.trees.items():
        assert list(tree.labels) == inventory.labels(name)
        m = tree.matrix
        assert np.all(np.diag(m) == 0)
        assert np.array_equal(m, m.T)
        assert m.min() >= 0 and m.max() == 1.0  # the root merge is at D = 1
    for label in inventory.units:
        assert trees.distance(label, label) == 0.0


def test_default_features_resample_class_sequences():
    features = default_features("zh")
    width = len(MOUTH_FEATURES)
    assert all(f.shape == (SEQUENCE_POSITIONS * width,) for f in features.values())
    ia = features["ia"].reshape(SEQUENCE_POSITIONS, width)
    i = features["i"].reshape(SEQUENCE_POSITIONS, width)
    a = features["a"].reshape(SEQUENCE_POSITIONS, width)
    np.testing.assert_allclose(ia[0], i[0])  # starts as i
    np.testing.assert_allclose(ia[-1], a[0])  # ends as a
    np.testing.assert_allclose(ia[1], (i[0] + a[0]) / 2)  # passes half-way
    assert np.all((features["iao"] >= 0) & (features["iao"] <= 1))


def test_mandarin_default_distances(zh):
    d = zh.distance
    assert d("b", "p") < d("b", "g")
    assert d("a", "ang") < d("a", "u")
    assert d("b", "p") == 0 == d("a", "ang")  # one viseme class merges first
    assert d("d", "g") < d("d", "b")  # tongue-only consonants are alike, bilabials apart
    assert d("z", "j") < d("z", "b")
    assert d("u", "v") < d("u", "a")  # rounded vowels together
    assert d("o", "ou") < d("o", "i")
    assert d("ii", "i") == 0  # the -i after z/c/s is in the class of i (DESIGN.md §3)


def test_english_default_distances(en):
    d = en.distance
    assert d("P", "B") < d("P", "K")
    assert d("T", "K") < d("P", "K")
    assert d("F", "V") == 0 < d("F", "P")


@pytest.mark.parametrize(
    ("language", "compound", "first", "last"),
    [("zh", "ia", "i", "a"), ("zh", "uang", "u", "a"), ("zh", "iou", "i", "ou"),
     ("en", "AW", "AA", "UW")],
)
def test_compound_sits_between_its_components(language, compound, first, last):
    d = default_trees(language).distance
    # In an ultrametric "between" means: the compound joins inside the subtree where the two
    # components meet, and is identical to neither.
    assert max(d(compound, first), d(compound, last)) <= d(first, last)
    assert min(d(compound, first), d(compound, last)) < d(first, last)
    assert d(compound, first) > 0 and d(compound, last) > 0


def test_units_of_different_trees_and_unknown_labels(zh, en):
    assert "sil" in zh.trees["finals"] and "sil" in en.trees["vowels"]
    assert zh.tree_of("sil") is zh.trees["finals"]
    assert zh.distance("b", "a") == 1.0
    assert zh.distance("sil", "b") == 1.0
    assert zh.distance("sil", "a") <= 1.0
    assert zh.distance("xyz", "a") == 1.0 == zh.distance("a", "xyz")
    assert zh.distance("xyz", "xyz") == 0.0
    assert en.distance("P", "AA") == 1.0


def test_vectorised_distances_agree_with_scalar(zh):
    others = ["a", "b", "ang", "sil", "xyz", "i", "ia", "zh", "a"]
    for a in ["a", "b", "sil", "xyz"]:
        expected = [zh.distance(a, o) for o in others]
        np.testing.assert_array_equal(zh.distances(a, others), expected)
        tree = zh.tree_of(a)
        if tree is not None:
            np.testing.assert_array_equal(tree.distances(a, others), expected)
    assert zh.distances("a", []).shape == (0,)
    m = zh.distance_matrix(others)
    assert m.shape == (len(others), len(others))
    assert m[0, 1] == zh.distance("a", "b")


def test_matrix_labels_and_index(zh):
    finals = zh.trees["finals"]
    i, j = finals.index("ia"), finals.index("a")
    assert finals.labels[i] == "ia"
    assert finals.matrix[i, j] == finals.distance("ia", "a")
    with pytest.raises(KeyError, match="'b'"):
        finals.index("b")
    with pytest.raises(ValueError):
        finals.matrix[0, 0] = 1.0  # read-only: shared by every caller


# --- degenerate input ------------------------------------------------------------------------


def test_one_label_tree():
    tree = ConfusionTree.from_features("t", {"a": [1.0, 2.0]})
    assert tree.root_height == 0
    assert tree.distance("a", "a") == 0.0
    assert tree.distance("a", "b") == 1.0
    np.testing.assert_array_equal(tree.matrix, [[0.0]])


def test_identical_features_are_fully_confusable():
    tree = ConfusionTree.from_features("t", {"a": [1, 1], "b": [1, 1], "c": [1, 1]})
    assert tree.root_height == 0
    assert tree.distance("a", "b") == 0.0 == tree.distance("b", "c")
    assert tree.distance("a", "z") == 1.0


def test_empty_tree():
    tree = ConfusionTree.from_features("t", {})
    assert len(tree) == 0
    assert tree.distance("a", "b") == 1.0
    np.testing.assert_array_equal(tree.distances("a", ["a", "b"]), [0.0, 1.0])
    assert ConfusionTree.from_json(tree.to_json()).matrix.shape == (0, 0)


def test_bad_features_name_the_label():
    with pytest.raises(ValueError, match="'b'"):
        ConfusionTree.from_features("t", {"a": [0.0, 1.0], "b": [math.nan, 1.0]})
    with pytest.raises(ValueError, match="'b'"):
        ConfusionTree.from_features("t", {"a": [0.0, 1.0], "b": [0.0, math.inf]})
    with pytest.raises(ValueError, match=r"'b'.*3 values"):
        ConfusionTree.from_features("t", {"a": [0.0, 1.0], "b": [0.0, 1.0, 2.0]})
    with pytest.raises(ValueError, match="'a'"):
        ConfusionTree.from_features("t", {"a": [[0.0, 1.0]]})


def test_trees_reject_labels_of_another_tree():
    wrong = ConfusionTree.from_features("initials", {"b": [0.0], "a": [1.0]})
    with pytest.raises(ValueError, match="'a' belongs to the 'finals' tree"):
        ConfusionTrees("zh", {"initials": wrong})
    with pytest.raises(ValueError, match="vowels"):
        ConfusionTrees("zh", {"vowels": ConfusionTree.from_features("vowels", {})})
    # a tree not given is empty
    only = ConfusionTrees("zh", {"finals": ConfusionTree.from_features("finals", {"a": [0]})})
    assert len(only.trees["initials"]) == 0 and only.distance("b", "p") == 1.0


# --- JSON ------------------------------------------------------------------------------------


@pytest.mark.parametrize("language", ["zh", "en"])
def test_json_round_trip_gives_identical_distances(language):
    trees = default_trees(language)
    text = trees.to_json()
    back = ConfusionTrees.from_json(text)
    assert back.language == language and back.source == "default"
    for name, tree in trees.trees.items():
        again = back.trees[name]
        assert again.labels == tree.labels
        assert np.array_equal(again.matrix, tree.matrix)
        assert np.array_equal(again.linkage, tree.linkage)
        assert np.array_equal(again.features, tree.features)
        single = ConfusionTree.from_json(tree.to_json())
        assert np.array_equal(single.matrix, tree.matrix)
    doc = json.loads(text)
    assert set(doc["trees"]["finals" if language == "zh" else "vowels"]) >= {
        "name", "labels", "linkage", "features"
    }


def test_json_rejects_broken_documents(zh):
    doc = zh.trees["initials"].to_dict()
    doc["linkage"] = [list(row) for row in doc["linkage"]]
    doc["linkage"][0][2], doc["linkage"][-1][2] = doc["linkage"][-1][2], 0.0  # not monotonic
    with pytest.raises(ValueError, match="monotonic"):
        ConfusionTree.from_dict(doc)
    with pytest.raises(ValueError, match="linkage"):
        ConfusionTree.from_dict({k: v for k, v in zh.trees["initials"].to_dict().items()
                                 if k != "linkage"})
    with pytest.raises(ValueError, match="version"):
        ConfusionTree.from_dict({**zh.trees["initials"].to_dict(), "version": 99})


# --- plots -----------------------------------------------------------------------------------


def test_dendrogram_png_is_written(zh, tmp_path):
    path = zh.trees["finals"].plot(tmp_path / "dendro_finals.png")
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 10_000
    both = zh.plot(tmp_path / "zh_trees.png")
    assert both.read_bytes().startswith(PNG_MAGIC)
    tiny = ConfusionTree.from_features("one", {"sil": [0.0]}).plot(tmp_path / "one.png")
    assert tiny.read_bytes().startswith(PNG_MAGIC)


# --- hardness --------------------------------------------------------------------------------


def test_default_hardness_is_the_inventory_one():
    hardness = default_hardness("zh")
    assert hardness["b"] == get_language("zh").info("b").hardness
    assert hardness["b"] > hardness["g"]
    assert set(hardness) == set(get_language("zh").units)
    h = Hardness.default("en")
    assert h.source == "default" and not h.estimated and h["P"] > h["K"]


def test_hardness_formula_on_a_small_example():
    samples = {"a": [[0.0], [2.0]], "b": [[10.0], [10.0], [10.0]]}
    h = estimate_hardness(samples, min_count=2)
    everything = np.array([0.0, 2.0, 10.0, 10.0, 10.0])
    total = np.mean((everything - everything.mean()) ** 2)
    assert h["a"] == pytest.approx(1 - 1.0 / total)
    assert h["b"] == 1.0
    assert h.estimated == {"a", "b"} and h.source == "corpus"
    assert h.counts == {"a": 2, "b": 3}


def test_hardness_tight_unit_is_hard_and_spread_unit_is_soft():
    rng = np.random.default_rng(0)
    centres = rng.normal(size=(20, 3)) * 3
    samples = {f"u{k}": c + rng.normal(size=(30, 3)) for k, c in enumerate(centres)}
    samples["tight"] = centres[0] + 0.01 * rng.normal(size=(30, 3))
    # A unit that spreads over the whole space like all instances together.
    everything = np.concatenate(list(samples.values()))
    samples["everywhere"] = everything[rng.permutation(len(everything))[:400]]
    h = estimate_hardness(samples)
    assert h["tight"] > 0.99
    assert h["everywhere"] < 0.15
    assert 0.5 < h["u1"] < 1.0


def test_hardness_clips_to_zero_and_one():
    rng = np.random.default_rng(1)
    samples = {
        "still": np.zeros((200, 2)),  # the same shape every time
        "wild": 5.0 * rng.normal(size=(20, 2)),  # spreads more than all instances pooled
    }
    h = estimate_hardness(samples)
    assert h["still"] == 1.0
    assert h["wild"] == 0.0


def test_hardness_keeps_defaults_below_min_count():
    samples = {"b": [[0.0], [0.1], [0.0]], "g": [[1.0], [3.0], [2.0]], "m": [[5.0], [5.0]],
               "x": [[9.0]]}
    defaults = {"b": 0.95, "g": 0.1, "m": 0.9, "f": 0.85}
    h = estimate_hardness(samples, defaults=defaults, min_count=3)
    assert h.estimated == {"b", "g"}
    assert h["m"] == 0.9 and h["f"] == 0.85  # too few instances / none: default kept
    assert "x" not in h  # no default, too few instances
    assert h.defaults == defaults and h.counts["m"] == 2
    # all instances identical: nothing can be estimated
    same = estimate_hardness({"b": np.ones((5, 2)), "g": np.ones((4, 2))}, defaults=defaults)
    assert same.estimated == set() and same.source == "default" and same.values == defaults


def test_hardness_bad_samples_and_json():
    with pytest.raises(ValueError, match=r"'g'.*instance 1"):
        estimate_hardness({"b": np.zeros((3, 2)), "g": [[0.0, 0.0], [math.nan, 1.0]]})
    with pytest.raises(ValueError, match="'g'"):
        estimate_hardness({"b": np.zeros((3, 2)), "g": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="'g'"):
        estimate_hardness({"g": [1.0, 2.0, 3.0]})
    h = estimate_hardness({"b": [[0.0], [0.2], [0.1]], "g": [[1.0], [3.0], [2.0]]},
                          defaults={"b": 0.9, "m": 0.9})
    back = Hardness.from_json(h.to_json())
    assert back == h


# --- corpus trees ----------------------------------------------------------------------------


def test_trees_from_samples():
    rng = np.random.default_rng(2)
    features = default_features("en")
    skipped = {"NG", "ZH", "sil"}  # no instances
    few = {"G": 2}  # fewer than min_count
    samples = {}
    for label, f in features.items():
        if label in skipped:
            continue
        # a corpus measures another scale than the prototypes: scale and shift them
        samples[label] = 40.0 * f + 3.0 + rng.normal(scale=0.05, size=(few.get(label, 12), f.size))
    trees = trees_from_samples("en", samples)
    assert trees.source == "corpus"
    assert set(trees.imputed) == {"NG", "ZH", "G"}
    assert sorted(trees.imputed["G"]) == ["HH", "K"]  # measured members of its class
    assert trees.distance("G", "K") <= trees.distance("HH", "K") < 0.01  # placed between them
    assert "sil" not in trees.trees["vowels"]  # nothing to place it at: D = 1 to the rest
    assert trees.distance("sil", "AA") == 1.0 and trees.distance("sil", "sil") == 0.0
    d = trees.distance
    assert d("P", "B") < d("P", "K")
    assert d("P", "B") > 0  # measured leaves differ a little
    back = ConfusionTrees.from_json(trees.to_json())
    assert back.imputed == trees.imputed
    assert np.array_equal(back.trees["consonants"].matrix, trees.trees["consonants"].matrix)


def test_trees_from_samples_uses_same_shape_first():
    features = default_features("zh")
    rng = np.random.default_rng(3)
    samples = {u: features[u] + rng.normal(scale=0.01, size=(5, features[u].size))
               for u in ["a", "ia", "i", "b", "g"]}
    trees = trees_from_samples("zh", samples)
    assert trees.imputed["iang"] == ["ia"]  # same class sequence (14, 8)
    assert trees.imputed["ang"] == ["a"]
    assert trees.imputed["p"] == ["b"]
    assert "f" not in trees.trees["initials"]  # no measured member of its class
    with pytest.raises(ValueError, match="'AA'"):
        trees_from_samples("zh", {"AA": np.zeros((3, 2))})


# --- properties of any tree ------------------------------------------------------------------


@st.composite
def feature_sets(draw):
    n = draw(st.integers(1, 9))
    d = draw(st.integers(1, 4))
    # a few distinct values so that ties and identical vectors happen too
    value = st.one_of(st.sampled_from([0.0, 1.0, 2.5]),
                      st.floats(-100, 100, allow_nan=False, allow_infinity=False))
    return {f"u{k}": draw(st.lists(value, min_size=d, max_size=d)) for k in range(n)}


@settings(max_examples=150, deadline=None)
@given(feature_sets())
def test_any_tree_is_an_ultrametric_in_unit_range(features):
    tree = ConfusionTree.from_features("t", features)
    m = tree.matrix
    assert np.all((m >= 0) & (m <= 1))
    assert np.array_equal(m, m.T)
    assert np.all(np.diag(m) == 0)
    # D(a, c) <= max(D(a, b), D(b, c)) for every triple (a, b, c)
    bound = np.maximum(m[:, :, None], m[None, :, :])  # [a, b, c]
    assert np.all(m[:, None, :] <= bound)
    labels = list(features)
    for a in labels[:3]:
        np.testing.assert_array_equal(tree.distances(a, labels), [tree.distance(a, b)
                                                                  for b in labels])
    again = ConfusionTree.from_json(tree.to_json())
    assert np.array_equal(again.matrix, m)


# --- stored linkages without SciPy's clustering ----------------------------------------------


@settings(max_examples=100, deadline=None)
@given(feature_sets())
def test_cophenetic_matrix_and_validity_agree_with_scipy(features):
    from scipy.cluster import hierarchy
    from scipy.spatial.distance import squareform

    tree = ConfusionTree.from_features("t", features)
    z = np.array(tree.linkage)
    if len(tree) < 2:
        return
    assert np.array_equal(cophenetic_matrix(z), squareform(hierarchy.cophenet(z)))
    assert is_valid_linkage(z) == hierarchy.is_valid_linkage(z) == True  # noqa: E712
    reused = [(-1, 0, z[0, 0])] if len(z) > 1 else []  # a cluster merged twice
    for row, column, value in [(0, 0, -1.0), (0, 2, -0.5), (0, 3, len(z) + 2.0),
                               (0, 1, float(len(z) + 1)), *reused]:
        broken = z.copy()
        broken[row, column] = value
        assert is_valid_linkage(broken) == hierarchy.is_valid_linkage(broken), (row, column)


def test_stored_trees_are_read_without_scipy_clustering(tmp_path):
    stored = tmp_path / "trees.json"
    stored.write_text(default_trees("zh").to_json(), encoding="utf-8")
    code = ("import sys\n"
            "from unitsel.select.confusion import ConfusionTrees\n"
            f"trees = ConfusionTrees.from_json(open({str(stored)!r}, encoding='utf-8').read())\n"
            "assert trees.distance('b', 'p') == 0.0 and trees.distance('b', 'a') == 1.0\n"
            "print('scipy.cluster' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_hardness_of_few_clips_is_shrunk_toward_the_default():
    rng = np.random.default_rng(3)
    spread = {"a": rng.normal(0, 1.0, (400, 3)), "b": rng.normal(0, 1.0, (400, 3))}
    # three clips that happen to sit close together look hard without shrinkage
    few = {**spread, "p": rng.normal(0, 0.2, (3, 3))}
    many = {**spread, "p": rng.normal(0, 0.2, (300, 3))}
    defaults = {"a": 0.5, "b": 0.5, "p": 0.2}
    raw = estimate_hardness(few, defaults=defaults).values["p"]
    shrunk = estimate_hardness(few, defaults=defaults, prior_clips=10).values["p"]
    assert raw > 0.9
    assert abs(shrunk - 0.2) < abs(raw - 0.2)
    n, k = 3, 10  # the formula: (n * own + k * default) / (n + k), own from the unbiased spread
    own = float(np.clip(1 - np.mean(np.sum((few["p"] - few["p"].mean(0)) ** 2, 1)) * n / (n - 1)
                        / np.mean(np.sum((np.concatenate(list(few.values()))
                                          - np.concatenate(list(few.values())).mean(0)) ** 2, 1)),
                        0, 1))
    assert shrunk == pytest.approx((n * own + k * 0.2) / (n + k))
    # with hundreds of clips the estimate is the label's own
    plenty = estimate_hardness(many, defaults=defaults, prior_clips=10).values["p"]
    assert plenty == pytest.approx(estimate_hardness(many, defaults=defaults).values["p"],
                                   abs=0.03)
    with pytest.raises(ValueError, match="prior_clips"):
        estimate_hardness(few, defaults=defaults, prior_clips=-1)
