"""The weight-blending dynamic viseme model (DESIGN.md §7)."""

from __future__ import annotations

import numpy as np
import pytest

from unitsel import Utterance, text_to_utterance
from unitsel.face import canonical
from unitsel.parametric.dvm import (
    INITIAL_SHARE,
    INNER,
    LIP_PARAMETERS,
    MANDARIN_TARGETS,
    OUTER,
    PARAMETERS,
    DynamicVisemeModel,
)
from unitsel.text.inventory import SIL, get_language


def isolated(lang: str, label: str, seconds: float = 1.0) -> Utterance:
    return Utterance.from_labels(lang, [(SIL, 0.0, 0.5), (label, 0.5, 0.5 + seconds),
                                        (SIL, 0.5 + seconds, 1.0 + seconds)])


def sequence(lang: str, items: list[tuple[str, float]]) -> Utterance:
    t, rows = 0.0, []
    for label, seconds in items:
        rows.append((label, t, t + seconds))
        t += seconds
    return Utterance.from_labels(lang, rows)


# --- targets --------------------------------------------------------------------------------


@pytest.mark.parametrize("lang", ["zh", "en"])
def test_isolated_visemes_reach_their_targets(lang):
    """A sustained viseme between silences reaches every one of its targets."""
    model = DynamicVisemeModel(lang)
    inventory = get_language(lang)
    checked = set()
    for label in inventory.labels():
        targets = model.target(label)
        if label == SIL or len(targets) != 1:
            continue
        utterance = isolated(lang, label)
        unit = utterance[1]
        if unit.kind == "initial":  # t_iip: INITIAL_SHARE of the way in
            centre = unit.start + INITIAL_SHARE * unit.duration
        else:  # t_ifp: an offset from the centre
            centre = 0.5 * (unit.start + unit.end) + model.visemes_of(label)[0].dominance.offset
        value = model.evaluate(utterance, [centre])[0]
        np.testing.assert_allclose(value, targets[0], atol=0.01, err_msg=label)
        checked.add(inventory.info(label).viseme)
    if lang == "zh":
        assert checked == set(range(1, 20))  # all 19 non-silent Mandarin classes


def test_compound_final_passes_through_each_target():
    model = DynamicVisemeModel("zh")
    utterance = isolated("zh", "iao", seconds=1.5)
    unit = utterance[1]
    targets = model.target("iao")  # i -> a -> o
    assert len(targets) == 3
    # medial i takes the first 30 %, a and o share the rest
    bounds = unit.start + unit.duration * np.array([0.0, 0.3, 0.65, 1.0])
    centres = 0.5 * (bounds[:-1] + bounds[1:]) + np.array([-0.01, -0.01, -0.01])
    values = model.evaluate(utterance, centres)
    np.testing.assert_allclose(values, targets, atol=0.03)
    inner = model.evaluate(utterance, np.linspace(unit.start, unit.end, 200))[:, INNER]
    assert inner.max() > 0.38  # opens to a
    assert inner[:20].mean() < 0.15  # starts near i


def test_english_diphthong_is_a_sequence():
    model = DynamicVisemeModel("en")
    aa, iy = model.target("AA")[0], model.target("IY")[0]
    np.testing.assert_allclose(model.target("AY"), [aa, iy])
    utterance = isolated("en", "AY", seconds=1.2)
    start, end = utterance[1].start, utterance[1].end
    values = model.evaluate(utterance, [start + 0.25 * (end - start), start + 0.75 * (end - start)])
    np.testing.assert_allclose(values, [aa, iy], atol=0.02)


def test_targets_lie_in_the_measured_ranges():
    """Targets sit inside GRID speaker 1's lip ranges (canonical units)."""
    for viseme in MANDARIN_TARGETS.values():
        _jaw, inner, outer, width, _protrusion = viseme.target
        assert 0 <= inner <= 0.5 and 0.6 <= width <= 1.05 and outer - inner >= 0.15


# --- co-articulation ------------------------------------------------------------------------


@pytest.mark.parametrize("lang, vowel, bilabial", [("zh", "a", "b"), ("zh", "ai", "m"),
                                                   ("en", "AA", "B"), ("en", "AE", "P")])
def test_bilabial_closes_between_open_vowels(lang, vowel, bilabial):
    model = DynamicVisemeModel(lang)
    utterance = sequence(lang, [(SIL, 0.3), (vowel, 0.2), (bilabial, 0.06), (vowel, 0.2),
                                (SIL, 0.3)])
    track = model.track(utterance, fps=25)
    b = utterance[2]
    inside = (track.times > b.start - 0.03) & (track.times < b.end + 0.03)
    assert track["inner_height"][inside].min() < 0.02
    # the vowels around it are open
    for unit in (utterance[1], utterance[3]):
        during = (track.times >= unit.start) & (track.times < unit.end)
        assert track["inner_height"][during].max() > 0.25


def test_closure_needs_the_special_rule():
    """Without the seed's special blending rule the same b does not close (the test can fail)."""
    utterance = sequence("zh", [(SIL, 0.3), ("a", 0.2), ("b", 0.06), ("a", 0.2), (SIL, 0.3)])
    times = np.linspace(0.5, 0.56, 61)
    with_rule = DynamicVisemeModel("zh").evaluate(utterance, times)[:, INNER].min()
    without = DynamicVisemeModel("zh", blend_constant=0.0).evaluate(utterance, times)[:, INNER]
    assert with_rule < 0.015 < 0.1 < without.min()


def test_ma_ma_closes_the_lips_twice():
    utterance = text_to_utterance("妈妈")
    assert utterance.labels == ["sil", "m", "a", "m", "a", "sil"]
    track = DynamicVisemeModel("zh").track(utterance, fps=25)
    inner = track["inner_height"]
    for k in (1, 3):
        m = utterance[k]
        inside = (track.times >= m.start - 0.02) & (track.times < m.end + 0.02)
        assert inner[inside].min() < 0.02, k
    a = utterance[2]
    assert inner[(track.times >= a.start) & (track.times < a.end)].max() > 0.25
    # outer height keeps the lips' thickness when closed
    closed = np.argmin(np.where(track.times < a.start, inner, np.inf))
    assert 0.15 < track["outer_height"][closed] < 0.25


def test_rounding_is_anticipated():
    """The lips start to round during s before u (slower anticipatory rate for rounding)."""
    model = DynamicVisemeModel("zh")
    utterance = sequence("zh", [(SIL, 0.4), ("s", 0.12), ("u", 0.25), (SIL, 0.4)])
    s = utterance[1]
    at_s = model.evaluate(utterance, [s.start + 0.03])[0]
    alone = model.evaluate(sequence("zh", [(SIL, 0.4), ("s", 0.12), ("a", 0.25), (SIL, 0.4)]),
                           [s.start + 0.03])[0]
    assert at_s[PARAMETERS.index("protrusion")] > 0.25 > alone[PARAMETERS.index("protrusion")]
    assert at_s[PARAMETERS.index("width")] < alone[PARAMETERS.index("width")] - 0.05


def test_track_is_continuous():
    """Steps shrink with the sampling interval: no jumps anywhere (weights are continuous).

    The special rule's linear ramp closes the lips fast at the edge of its window (a few
    hundredths per millisecond), but continuously.
    """
    model = DynamicVisemeModel("zh")
    utterance = text_to_utterance("我们今天去北京，看看博物馆。")
    coarse = model.evaluate(utterance, np.arange(0, utterance.end, 1e-3))
    fine = model.evaluate(utterance, np.arange(0, utterance.end, 1e-4))
    step_coarse = np.abs(np.diff(coarse, axis=0)).max(axis=0)
    step_fine = np.abs(np.diff(fine, axis=0)).max(axis=0)
    assert np.isfinite(fine).all()
    assert (step_coarse < 0.1).all()
    assert (step_fine < 0.2 * step_coarse).all()  # ~1/10 for a Lipschitz track


def test_pauses_return_to_neutral_by_their_length():
    model = DynamicVisemeModel("zh")

    def mid_pause(seconds: float) -> np.ndarray:
        utterance = sequence("zh", [(SIL, 0.3), ("a", 0.2), (SIL, seconds), ("a", 0.2),
                                    (SIL, 0.3)])
        return model.evaluate(utterance, [0.5 + seconds / 2])[0]

    long, short = mid_pause(0.6), mid_pause(0.1)
    np.testing.assert_allclose(long, model.neutral, atol=0.01)
    assert short[INNER] > 0.1  # a short pause does not close the mouth
    # edges are neutral
    utterance = isolated("zh", "a", 0.3)
    np.testing.assert_allclose(model.evaluate(utterance, [0.0, utterance.end])[[0, 1]],
                               [model.neutral, model.neutral], atol=0.01)


# --- the track ------------------------------------------------------------------------------


def test_track_frames_and_columns():
    utterance = text_to_utterance("你好")
    track = DynamicVisemeModel("zh").track(utterance, fps=25)
    assert track.n_frames == int(np.ceil(utterance.end * 25 - 1e-9))
    np.testing.assert_allclose(track.times, (np.arange(track.n_frames) + 0.5) / 25)
    assert track.values.shape == (track.n_frames, len(PARAMETERS))
    assert LIP_PARAMETERS == canonical.LIP_COLUMNS
    np.testing.assert_array_equal(track.lips()[:, 1], track["inner_height"])
    assert (track["outer_height"] >= track["inner_height"]).all()
    with pytest.raises(KeyError, match="inner_height"):
        track["mouth"]
    assert DynamicVisemeModel("zh").track(utterance, 25, n_frames=10).n_frames == 10


def test_silence_only_and_bad_input():
    model = DynamicVisemeModel("zh")
    silent = Utterance.from_labels("zh", [(SIL, 0.0, 0.5)])
    np.testing.assert_allclose(model.track(silent).values, np.tile(model.neutral, (13, 1)))
    with pytest.raises(ValueError, match="'en'"):
        model.evaluate(Utterance.from_labels("en", [("AA", 0, 0.2)]), [0.1])
    with pytest.raises(ValueError, match="fps"):
        model.track(silent, fps=0)
    with pytest.raises(ValueError, match="unknown language"):
        DynamicVisemeModel("fr")


def test_outer_tracks_inner_plus_thickness():
    track = DynamicVisemeModel("en").track(text_to_utterance("bin blue at f two now", "en"))
    thickness = track.values[:, OUTER] - track.values[:, INNER]
    assert thickness.min() > 0.14 and thickness.max() < 0.3
