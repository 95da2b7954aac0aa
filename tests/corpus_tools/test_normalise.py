"""Per-recording mouth normalisation (corpus_tools.normalise, DESIGN.md §4): the estimator on
synthetic recordings with known offsets, and a GRID corpus of 20 recordings whose rest mouths
agree after the build."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from corpus_tools.normalise import (
    MIN_REST_FRAMES,
    mouth_offset,
    mouth_reference,
    recording_mouth,
    rest_frame_mask,
    rest_spread,
)
from unitsel.corpus import UnitClip
from unitsel.face.canonical import MEAN_SHAPE

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"


def clip(position: int, label: str, first: int, n: int) -> UnitClip:
    return UnitClip(position, label, "sil" if label == "sil" else "consonant", 0, None,
                    ("sil",) * 4, first / 25, (first + n) / 25, first, n, False,
                    *(0.0,) * 9)


def recording(offset: np.ndarray, rng, n_rest: int = 8, n_speech: int = 30,
              opening: float = 0.15) -> tuple[np.ndarray, list[UnitClip], np.ndarray]:
    """Canonical landmarks of a synthetic recording: ``n_rest`` silent frames at the rest shape
    + ``offset``, then ``n_speech`` frames with the mouth opening, then ``n_rest`` silent ones;
    tracker noise on every frame. Returns (canonical, clips, lost)."""
    n = 2 * n_rest + n_speech
    canonical = np.repeat(MEAN_SHAPE[None].astype(np.float64), n, axis=0)
    canonical[:, 48:68] += offset
    jaw = np.zeros(n)
    jaw[n_rest:n_rest + n_speech] = opening * np.sin(np.linspace(0, 3 * np.pi, n_speech)) ** 2
    canonical[:, 57:60, 1] += jaw[:, None]  # the lower lip drops while speaking
    canonical[:, 65:68, 1] += jaw[:, None]
    canonical += rng.normal(0, 0.002, canonical.shape)
    clips = [clip(0, "sil", 0, n_rest), clip(1, "B", n_rest, n_speech),
             clip(2, "sil", n_rest + n_speech, n_rest)]
    return canonical, clips, np.zeros(n, bool)


def test_rest_frames_are_the_good_frames_of_silent_units():
    clips = [clip(0, "sil", 0, 3), clip(1, "B", 3, 4), clip(2, "sil", 7, 2)]
    good = np.ones(9, bool)
    good[1] = False
    assert rest_frame_mask(clips, 9, good).tolist() == [True, False, True, False, False, False,
                                                        False, True, True]


def test_offsets_recover_known_recording_offsets():
    """Five recordings whose rest mouths differ by known offsets: each offset comes back as
    its difference from the median one, and the normalised rest mouths agree."""
    rng = np.random.default_rng(0)
    true = [rng.normal(0, 0.02, (20, 2)) for _ in range(5)]
    mouths = []
    for offset in true:
        canonical, clips, lost = recording(offset, rng)
        mouths.append(recording_mouth(canonical, clips, lost, np.zeros_like(lost)))
    reference = mouth_reference(mouths)
    assert reference.recordings == 5
    np.testing.assert_allclose(reference.rest, MEAN_SHAPE[48:68] + np.median(true, axis=0),
                               atol=0.006)
    estimated = [mouth_offset(m, reference, vertical_shape=True) for m in mouths]
    assert {(e.source, e.n_frames) for e in estimated} == {("silence", 16)}
    for i in range(1, 5):  # the reference cancels: differences are the true ones
        np.testing.assert_allclose(estimated[i].offset - estimated[0].offset,
                                   true[i] - true[0], atol=0.004)
    before = rest_spread([m.rest for m in mouths])
    after = rest_spread([m.rest - e.offset for m, e in zip(mouths, estimated, strict=True)])
    assert all(after[k] < 1e-9 < before[k] for k in before), (before, after)
    # the default offset leaves the lip openings: only position and width agree then
    after = rest_spread([m.rest - mouth_offset(m, reference).offset for m in mouths])
    assert after["centre_x"] < 1e-9 and after["centre_y"] < 1e-9
    assert after["width"] < 0.01 * before["width"]  # (the corners keep their height difference)
    assert after["inner_height"] == pytest.approx(before["inner_height"])
    # the speech frames (the mouth opening) do not move the rest estimate
    opened = [recording(true[0], np.random.default_rng(1), opening=o)[0] for o in (0.05, 0.3)]
    _, clips, lost = recording(true[0], rng)
    a, b = (recording_mouth(c, clips, lost, np.zeros_like(lost)).rest for c in opened)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_vertical_shape_can_be_left_as_measured():
    rng = np.random.default_rng(2)
    mouths = [recording_mouth(*recording(rng.normal(0, 0.02, (20, 2)), rng)[:2],
                              np.zeros(46, bool), np.zeros(46, bool)) for _ in range(3)]
    reference = mouth_reference(mouths)
    full = mouth_offset(mouths[0], reference, vertical_shape=True).offset
    flat = mouth_offset(mouths[0], reference, vertical_shape=False).offset
    np.testing.assert_array_equal(flat[:, 0], full[:, 0])
    np.testing.assert_allclose(flat[:, 1], full[:, 1].mean())
    assert np.ptp(full[:, 1]) > 0.01


def test_too_few_silent_frames_fall_back_to_all_frames():
    """A recording with fewer than MIN_REST_FRAMES silent frames is compared with the other
    recordings' all-frame medians (not with their rest mouths); bad frames never count."""
    rng = np.random.default_rng(3)
    shift = np.zeros((20, 2))
    shift[:, 0] = 0.03  # 3/100 of the inter-ocular distance to the subject's left
    normal = [recording(np.zeros((20, 2)), rng) for _ in range(4)]
    short = recording(shift, rng, n_rest=MIN_REST_FRAMES // 2)
    mouths = [recording_mouth(c, k, lost, np.zeros_like(lost)) for c, k, lost in
              [*normal, short]]
    assert mouths[-1].rest is None and mouths[-1].rest_frames == 2 * (MIN_REST_FRAMES // 2)
    reference = mouth_reference(mouths)
    fallback = mouth_offset(mouths[-1], reference)
    assert fallback.source == "all frames" and fallback.n_frames == mouths[-1].overall_frames
    np.testing.assert_allclose(fallback.offset[:, 0], 0.03, atol=0.006)
    # unreliable or lost frames are left out; with no good frame at all the offset is zero
    canonical, clips, lost = recording(shift, rng)
    unreliable = np.zeros_like(lost)
    unreliable[:8] = True
    assert recording_mouth(canonical, clips, lost, unreliable).rest_frames == 8
    nothing = recording_mouth(canonical, clips, np.ones_like(lost), unreliable)
    assert nothing.rest is None and nothing.overall is None
    zero = mouth_offset(nothing, reference)
    assert zero.source == "none" and not zero.offset.any()


# --- a GRID corpus of 20 recordings ----------------------------------------------------------

#: Every 14th shared GRID sentence in sorted order (20 recordings, days and sessions apart).
SPREAD_CLIPS = ["bbaf3s", "bbir8p", "bgbozp", "bras8p", "brwt6p", "bwwuzn", "lbij6n", "lgbm5a",
                "lrid9s", "lwafzp", "lwwm1s", "pbiv1a", "pgid6p", "pric4p", "pwaj7s", "sbat7s",
                "sbwu5s", "sgii4p", "srah7a", "srwi2n"]


@pytest.fixture(scope="module")
def grid20(tmp_path_factory) -> Path:
    if not GRID.is_dir():
        pytest.skip(f"GRID test data not found at {GRID} (see ../shared/data/README.md)")
    from corpus_tools.build import RecordingJob, build_corpus

    jobs = [RecordingJob(GRID / "video" / f"{n}.mpg", GRID / "align" / f"{n}.align")
            for n in SPREAD_CLIPS]
    out = tmp_path_factory.mktemp("grid20") / "CORPUS"
    result = build_corpus(jobs, "en", out, workers=2, show_progress=False)
    assert result.ok and result.recordings == 20
    return out


def recording_summaries(corpus, landmarks) -> tuple[np.ndarray, np.ndarray]:
    """Per recording: the median mouth of its ``sil`` frames and the mean mouth of its other
    frames (good frames only), from ``landmarks`` (measured or normalised), each (R, 20, 2)."""
    units, table = corpus.units, corpus.frame_table
    rest_mouths, speech_mouths = [], []
    for r in corpus.recordings:
        rest = np.zeros(r.n_frames, bool)
        for i in corpus.units_of(r.id):
            if units["label"][i] == "sil":
                rest[units["first_frame"][i]:units["first_frame"][i] + units["n_frames"][i]] = 1
        rows = np.arange(r.first_row, r.first_row + r.n_frames)
        good = ~table["lost"][rows] & ~table["unreliable"][rows]
        mouth = np.asarray(landmarks[rows, 48:68], dtype=np.float64)
        rest_mouths.append(np.median(mouth[rest & good], axis=0))
        speech_mouths.append(mouth[~rest & good].mean(axis=0))
    return np.array(rest_mouths), np.array(speech_mouths)


@pytest.mark.data
def test_rest_mouths_of_grid_recordings_agree_after_normalisation(grid20):
    """The between-recording spread of rest-frame mouth centres and rest width shrinks; so does
    that of the speech frames' mean centre and width, which the offsets were not fitted on (the
    offset is a property of the recording, not of its silences)."""
    from unitsel.corpus import Corpus
    from unitsel.face.canonical import lip_measurements

    with Corpus.open(grid20) as corpus:
        assert {r.rest_source for r in corpus.recordings} == {"silence"}
        assert corpus.mouth_reference.recordings == 20
        raw_rest, raw_speech = recording_summaries(corpus, corpus.raw_landmarks)
        rest, speech = recording_summaries(corpus, corpus.landmarks)
        before, after = rest_spread(raw_rest), rest_spread(rest)
        for key in ("centre_x", "centre_y", "width"):
            assert before[key] > 0.008, before  # the recordings do differ (canonical units)
            assert after[key] < 0.2 * before[key], (key, before, after)
        before, after = rest_spread(raw_speech), rest_spread(speech)
        for key in ("centre_x", "centre_y", "width"):
            assert after[key] < 0.8 * before[key], (key, before, after)
        # the stored lips are those of the stored landmarks; the measured ones are kept
        np.testing.assert_allclose(corpus.lips, lip_measurements(corpus.landmarks), atol=1e-6)
        np.testing.assert_allclose(corpus.raw_lips, lip_measurements(corpus.raw_landmarks),
                                   atol=1e-6)
        assert np.nanmax(np.abs(corpus.lips[:, 2] - corpus.raw_lips[:, 2])) > 0.01
        u = corpus.units
        np.testing.assert_allclose(u["w_first"], corpus.lips[u["row"], 2], atol=1e-6)
        # only the mouth moves
        np.testing.assert_array_equal(corpus.landmarks[:, :48], corpus.raw_landmarks[:, :48])
