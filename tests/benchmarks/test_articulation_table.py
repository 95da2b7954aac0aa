"""The harness's articulation figures (benchmarks.articulation) on tracks of known values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.articulation import (
    articulation,
    articulation_tables,
    lip_figures,
    meets_targets,
    pool,
)
from unitsel.face.canonical import MEAN_SHAPE
from unitsel.text.utterance import Utterance

FPS = 25.0


def utterance(labels_and_frames: list[tuple[str, int]]) -> Utterance:
    """Units lasting whole frames, back to back from 0."""
    items, start = [], 0
    for label, n in labels_and_frames:
        items.append((label, start / FPS, (start + n) / FPS))
        start += n
    return Utterance.from_labels("zh", items)


UTTERANCE = [("sil", 4), ("m", 2), ("a", 3), ("b", 2), ("u", 3), ("i", 3), ("sil", 4)]


def tracks(closure: float = 0.0) -> tuple[np.ndarray, np.ndarray, Utterance]:
    utt = utterance(UTTERANCE)
    h = np.concatenate([[0.05] * 4, [0.05 + closure] * 2, [0.2, 0.35, 0.2], [0.05] * 2,
                        [0.1] * 3, [0.08] * 3, [0.05] * 4])
    w = np.concatenate([[0.9] * 4, [0.9] * 2, [0.95] * 3, [0.85] * 2, [0.7] * 3, [1.0] * 3,
                        [0.9] * 4])
    return h, w, utt


def test_figures_of_a_known_track():
    h, w, utt = tracks(closure=0.04)
    f = articulation(h, w, utt, FPS)
    assert f["rest"] == pytest.approx(0.05)
    # m: its two frames sit 0.04 above rest, but ±1 frame reaches the silence before it
    assert f["closures"] == pytest.approx([0.0, 0.0])
    assert f["opening"] == pytest.approx(0.35)
    # rounded u frames 0.7 over spread (a and i) frames: median of 0.95 x3, 1.0 x3 = 0.975
    assert f["rounding"] == pytest.approx(0.7 / 0.975)
    assert f["face_found"] == 1.0
    # classes at unit centres: a (class 8) is 0.35 high at its middle frame
    assert f["classes"]["8"]["height"] == pytest.approx(0.35)
    assert f["classes"]["17"]["width"] == pytest.approx(0.7)
    assert f["classes"]["1"]["units"] == 2


def test_an_unclosed_bilabial_is_reported():
    utt = utterance([("sil", 4), ("a", 3), ("m", 4), ("a", 3), ("sil", 4)])
    h = np.array([0.05] * 4 + [0.3] * 3 + [0.3, 0.15, 0.15, 0.3] + [0.3] * 3 + [0.05] * 4)
    w = np.full(len(h), 0.9)
    f = articulation(h, w, utt, FPS)
    assert f["closure"] == pytest.approx(0.10)
    assert not meets_targets(f)["closure"]
    lost = np.zeros(len(h), bool)
    lost[3] = True
    assert articulation(h, w, utt, FPS, lost)["face_found"] == pytest.approx(1 - 1 / len(h))


def test_pool_takes_the_worst_sentence():
    h, w, utt = tracks()
    good = articulation(h, w, utt, FPS)
    h2 = h.copy()
    h2[4:6] = 0.2  # the m does not close (nor does the silence before it reach it)
    h2[3] = 0.2
    bad = articulation(h2, w, utt, FPS)
    pooled = pool([good, bad])
    assert pooled["closure"] == pytest.approx(bad["closure"]) and bad["closure"] > 0.1
    assert pooled["opening"] == pytest.approx(0.35)
    assert pooled["classes"]["1"]["units"] == 4
    table = "\n".join(articulation_tables({"recording": pooled, "unitsel": good}))
    assert "worst bilabial closure" in table and "b p m" in table and "u" in table


def test_lip_figures_are_the_meters_definitions():
    points = np.array(MEAN_SHAPE, dtype=np.float64) * 50 + 100
    h, w = lip_figures(points[None])
    eyes = np.linalg.norm(points[36:42].mean(0) - points[42:48].mean(0))
    expected = np.mean([np.linalg.norm(points[a] - points[b]) for a, b in
                        ((61, 67), (62, 66), (63, 65))]) / eyes
    assert h[0] == pytest.approx(expected)
    assert w[0] == pytest.approx(np.linalg.norm(points[48] - points[54]) / eyes)
    h, w = lip_figures(np.full((1, 68, 2), np.nan))
    assert math.isnan(h[0]) and math.isnan(w[0])
    with pytest.raises(ValueError, match="same length"):
        articulation(np.zeros(3), np.zeros(4), utterance(UTTERANCE), FPS)
