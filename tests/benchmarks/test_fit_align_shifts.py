"""The fit of the aligner's word-boundary shifts (benchmarks/fit_align_shifts.py)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.fit_align_shifts import boundary_errors, fit, scores
from corpus_tools.aligner.calibration import MIN_GAIN
from unitsel.text.utterance import Utterance, Word


def test_the_fit_keeps_the_smallest_shift_that_brings_a_class_within_40_ms():
    late = ("nasal", "front vowel")
    early = ("sibilant", "voiceless stop")
    rare = ("h", "glide")
    boundaries = ([("alone", 1, late, e) for e in (0.05, 0.055, 0.06, 0.0)]
                  + [("joined", 2, early, -0.045) for _ in range(MIN_GAIN)]
                  + [("alone", 1, rare, 0.07) for _ in range(MIN_GAIN - 1)]
                  + [("alone", 1, None, 0.2)])
    table = fit(boundaries)
    # -20 ms brings all four of the late class within 40 ms (-15 ms leaves 0.06 out)
    assert table[late] == pytest.approx(-0.02)
    assert table[early] == pytest.approx(0.005)
    assert rare not in table and None not in table  # too few to gain MIN_GAIN
    after = scores(boundaries, table)
    assert after["joined"] == 100.0
    assert after["alone"] > scores(boundaries, {})["alone"]


def test_boundary_errors_count_each_word_start_and_end():
    def unit(label: str, start: float, end: float, word: int | None = None):
        return Utterance.make_unit("en", label, start, end, word=word)

    units = (unit("sil", 0.0, 0.5), unit("S", 0.5, 0.6, 0), unit("IH", 0.6, 0.9, 0),
             unit("P", 0.9, 1.0, 1), unit("IY", 1.0, 1.2, 1), unit("sil", 1.2, 2.0))
    utterance = Utterance("en", units, (Word("si", 0.5, 0.9), Word("pea", 0.9, 1.2)))
    errors = boundary_errors(utterance, [(0.48, 0.92, "si"), (0.92, 1.25, "pea")], "alone", 3)
    assert [(cls, round(e, 3)) for *_, cls, e in errors] == [
        (("pause", "sibilant"), 0.02), (("front vowel", "voiceless stop"), -0.02),
        (("front vowel", "voiceless stop"), -0.02), (("front vowel", "pause"), -0.05)]
    assert {(s, g) for s, g, *_ in errors} == {("alone", 3)}
    assert np.isclose(scores(errors, {})["alone"], 75.0)
