"""The demo speaker articulates (issue 12): on a rendered sentence, re-detected by the corpus
builder's tracker, bilabials close to the rest level, a opens wide, rounded vowels are
narrower than spread ones and the face is found in every frame — on the demo speaker's own
recording (the DVM's rendering) and on unit selection from a small demo corpus."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.articulation import TARGETS, lip_figures, measure_video, meets_targets
from corpus_tools import demo_corpus
from unitsel.alignment import read_alignment
from unitsel.parametric.demo_speaker import DemoSpeaker
from unitsel.parametric.photo import FRAME_SIZE

pytestmark = pytest.mark.data

#: The sentence of issue 12 (b p m, a, u o ou, i e): what a newcomer said first.
SENTENCE = "妈妈不怕，宝宝慢慢吃饭。我们都爱读书。"


def check(figures: dict, what: str) -> None:
    met = meets_targets(figures)
    summary = (f"{what}: closure {figures['closure']:.3f} (<= {TARGETS['closure']}), opening "
               f"{figures['opening']:.3f} (>= {TARGETS['opening']}), rounding "
               f"{figures['rounding']:.3f} (<= {TARGETS['rounding']}), face found "
               f"{figures['face_found']:.3f}")
    print(summary)
    assert all(met.values()), summary


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    folder = tmp_path_factory.mktemp("articulation")
    use_speech = demo_corpus.speech_available()
    return demo_corpus.render_recording(SENTENCE, folder / "sentence", "zh", 7, use_speech,
                                        DemoSpeaker(seed=7))


def test_demo_speaker_renders_at_the_photos_native_size():
    assert FRAME_SIZE == (512, 512)
    image, _ = DemoSpeaker().frame([0.0, 0.0, 0.23, 0.86, 0.0])
    assert image.shape == (512, 512, 3)


def test_the_demo_speakers_recording_articulates(recording):
    utterance = read_alignment(recording.alignment, "zh")
    figures = measure_video(recording.video, utterance)
    check(figures, "demo speaker recording")
    # per viseme class at unit centres: b p m near rest, a open, u narrower than i
    classes = figures["classes"]
    assert classes["1"]["height"] < figures["rest"] + 0.03
    assert classes["8"]["height"] > classes["1"]["height"] + 0.12
    assert classes["17"]["width"] < 0.92 * classes["12"]["width"]


@pytest.fixture(scope="module")
def unit_selection(demo, tmp_path_factory) -> dict:
    """``unitsel say``-style: the sentence by unit selection from the small demo corpus,
    saved as an mp4 and measured."""
    from unitsel.corpus import Corpus
    from unitsel.synthesizer import Synthesizer

    with Corpus.open(demo.output) as corpus:
        synthesizer = Synthesizer(corpus)
        try:
            result = synthesizer.synthesize(text=SENTENCE, no_audio=True)
            out = tmp_path_factory.mktemp("say") / "say.mp4"
            result.save(out)
        finally:
            synthesizer.close()
    return measure_video(out, result.utterance)


def test_unit_selection_on_the_demo_corpus_opens_and_rounds(unit_selection):
    f = unit_selection
    assert f["opening"] >= TARGETS["opening"], f["opening"]
    assert f["rounding"] <= TARGETS["rounding"], f["rounding"]
    assert f["face_found"] == 1.0
    # most bilabials close to rest; the worst one is the next test's
    assert np.median(f["closures"]) <= TARGETS["closure"], f["closures"]


def test_unit_selection_on_the_demo_corpus_closes_every_bilabial(unit_selection):
    check(unit_selection, "unit selection on the demo corpus")


def test_the_harness_figures_follow_the_renderers_exact_lips(recording):
    """Exact landmarks of the renderer through the harness's definitions: the closed lips
    measure 0, so the re-detected figures above are the tracker's view of real contact."""
    truth = demo_corpus.read_ground_truth(recording.ground_truth)
    assert truth["inner_height"].min() < 0.005
    speaker = DemoSpeaker(seed=7)
    closed = speaker.landmarks_for([0.04, 0.0, 0.2, 0.85, 0.05])
    height, _ = lip_figures(closed[None])
    assert height[0] == pytest.approx(0.0, abs=1e-9)
    rounded = speaker.landmarks_for([0.06, 0.07, 0.35, 0.62, 1.0])
    spread = speaker.landmarks_for([0.06, 0.08, 0.28, 1.04, 0.0])
    assert lip_figures(rounded[None])[1][0] < 0.65 * lip_figures(spread[None])[1][0]
    assert np.isfinite(height).all()
