"""espeak-ng speech with timed target units (unitsel.speech, DESIGN.md §3)."""

from __future__ import annotations

import itertools
import threading
import wave

import numpy as np
import pytest

from unitsel.errors import PronunciationError, TextError
from unitsel.speech import Speech, speak
from unitsel.speech.espeak import MIN_UNIT_SECONDS
from unitsel.speech.timing import MIN_PAUSE_SECONDS
from unitsel.text import text_to_utterance
from unitsel.text.durations import EDGE_PAUSE
from unitsel.text.english import GRID_LETTER_NAMES
from unitsel.text.inventory import SIL

ZH_TEXT = "你好，世界。银行行长在重庆！"
EN_TEXT = "Bin blue at F three soon. Place red, by Z nine again!"


def _check_timing(speech: Speech) -> None:
    """Units tile the waveform: first at 0, contiguous, monotonic, last at the wav's end."""
    units = speech.utterance.units
    assert units[0].start == 0.0
    assert units[-1].end == pytest.approx(speech.duration, abs=1e-9)
    for before, after in itertools.pairwise(units):
        assert after.start == pytest.approx(before.end, abs=1e-9)
    for unit in units:
        assert unit.duration >= MIN_UNIT_SECONDS - 1e-9, unit
    speech.utterance.validate()
    # espeak-ng's own phoneme events: monotonic and inside the waveform
    starts = [p.start for p in speech.phonemes]
    assert starts == sorted(starts)
    assert all(0.0 <= p.start <= p.end <= speech.duration + 1e-9 for p in speech.phonemes)


@pytest.mark.parametrize("text, lang", [(ZH_TEXT, "zh"), (EN_TEXT, "en")])
def test_one_timed_unit_per_target_unit(text, lang):
    speech = speak(text, lang)
    target = text_to_utterance(text, lang)
    # edges included: both start and end with sil, as text_to_utterance does
    assert speech.utterance.labels == target.labels
    assert [u.tone for u in speech.utterance.units] == [u.tone for u in target.units]
    assert [u.word for u in speech.utterance.units] == [u.word for u in target.units]
    assert [w.text for w in speech.utterance.words] == [w.text for w in target.words]
    assert speech.utterance.labels[0] == SIL and speech.utterance.labels[-1] == SIL
    _check_timing(speech)
    assert speech.sample_rate == 22050
    assert speech.samples.dtype == np.float32 and speech.samples.ndim == 1


def test_edges_and_pauses():
    speech = speak(ZH_TEXT, "zh")
    units = speech.utterance.units
    # the leading sil is exactly the added edge silence; the trailing one at least that
    assert units[0].duration == pytest.approx(EDGE_PAUSE, abs=1 / speech.sample_rate)
    assert units[-1].duration >= EDGE_PAUSE
    lead = round(EDGE_PAUSE * speech.sample_rate)
    assert not np.any(speech.samples[:lead])  # silence we added, nothing else
    inner = [u for u in units[1:-1] if u.label == SIL]
    assert len(inner) == 2  # ， and 。
    assert all(u.duration >= MIN_PAUSE_SECONDS for u in inner)
    # the audio is quiet where the pauses are and loud in the units around them
    for u in inner:
        a, b = (round(t * speech.sample_rate) for t in (u.start, u.end))
        middle = speech.samples[a + (b - a) // 4:b - (b - a) // 4]
        assert np.sqrt(np.mean(middle ** 2)) < 0.01
    words = speech.utterance.words
    assert [w.text for w in words][:2] == ["你好", "世界"]
    assert words[0].start == units[1].start


def test_no_leading_garbage_and_no_leftovers():
    first = speak("ni3 hao3", "zh")
    speak("The quick brown fox jumps over the lazy dog.", "en")
    second = speak("ni3 hao3", "zh")
    for speech in (first, second):
        onset = speech.phonemes[0].start
        before = speech.samples[:round(onset * speech.sample_rate)]
        assert np.max(np.abs(before), initial=0.0) < 1e-3  # silent up to the first phoneme
        loud = np.flatnonzero(np.abs(speech.samples) > 0.02)
        assert loud[0] / speech.sample_rate >= onset - 0.005
    # a synthesis carries nothing over from the one before it (espeak-ng varies by a few ms)
    assert abs(first.duration - second.duration) < 0.01
    assert first.utterance.labels == second.utterance.labels


def test_rate_changes_the_length():
    slow, normal, fast = (speak(EN_TEXT, "en", rate=r) for r in (0.6, 1.0, 2.0))
    for speech in (slow, normal, fast):
        _check_timing(speech)
        assert speech.utterance.labels == normal.utterance.labels
    assert slow.duration > normal.duration > fast.duration
    assert 0.35 < fast.duration / normal.duration < 0.65
    assert 1.3 < slow.duration / normal.duration < 2.0


def test_pitch_option():
    from corpus_tools.aligner import speaker_pitch

    low = speak("ni3 hao3 shi4 jie4", "zh", pitch=15)
    high = speak("ni3 hao3 shi4 jie4", "zh", pitch=85)
    f_low = speaker_pitch(low.samples, low.sample_rate)
    f_high = speaker_pitch(high.samples, high.sample_rate)
    assert f_low is not None and f_high is not None
    assert f_high > 1.3 * f_low
    assert low.utterance.labels == high.utterance.labels


def test_speech_like_wav(tmp_path):
    """Listen-proxy: the wav on disk is speech-like (level, length, voicing)."""
    speech = speak("今天天气很好，我们去公园散步吧。", "zh")
    path = tmp_path / "speech.wav"
    speech.save_wav(path)
    with wave.open(str(path)) as f:
        assert (f.getnchannels(), f.getsampwidth(), f.getframerate()) == (1, 2, 22050)
        pcm = np.frombuffer(f.readframes(f.getnframes()), "<i2").astype(np.float64) / 32768
    duration = len(pcm) / 22050
    assert 1.5 < duration < 6.0  # 14 syllables and a pause
    spoken = pcm[round(0.25 * 22050):-round(0.25 * 22050)]
    rms = np.sqrt(np.mean(spoken ** 2))
    assert 0.02 < rms < 0.5
    assert np.max(np.abs(pcm)) < 0.999  # not clipped
    frames = spoken[: len(spoken) // 441 * 441].reshape(-1, 441)  # 20 ms
    active = np.sqrt(np.mean(frames ** 2, axis=1)) > 0.1 * rms
    assert active.mean() > 0.6  # mostly sounding, with gaps
    crossings = np.mean(np.abs(np.diff(np.sign(spoken))) > 0) * 22050 / 2
    assert 80 < crossings < 3000  # voiced speech, not noise or DC


def test_mandarin_choices_hold():
    # sandhi (你好 ni2 hao3), polyphones (银行行长, 重庆), erhua, and the syllables espeak-ng's
    # pinyin dictionary lacks (xiong) all reach espeak-ng as our pinyin
    speech = speak("花儿很好看，熊猫。", "zh")
    assert speech.utterance.labels == text_to_utterance("花儿很好看，熊猫。", "zh").labels
    assert "hua1 er5" in speech.espeak_text and "[[S;j'ong35]]" in speech.espeak_text
    names = [p.name for p in speech.phonemes]
    assert "'ong" in names and "S;" in names
    assert speak("你好", "zh").espeak_text == "ni2 hao3"
    assert speak("银行行长", "zh").espeak_text == "yin2 hang2 hang2 zhang3"
    _check_timing(speech)


def test_letter_names_option():
    plain = speak("z", "en")
    grid = speak("z", "en", letter_names=GRID_LETTER_NAMES)
    assert plain.utterance.labels == ["sil", "Z", "IY", "sil"]
    assert grid.utterance.labels == ["sil", "Z", "EH", "D", "sil"]
    _check_timing(grid)


def test_numbers_are_spoken_as_the_front_end_reads_them():
    speech = speak("It is 2026.", "en")
    assert speech.utterance.labels == text_to_utterance("It is 2026.", "en").labels
    assert speech.utterance.words[-1].text == "2026"
    last = speech.utterance.words[-1]
    assert last.end - last.start > 0.4  # twenty twenty-six


def test_concurrent_calls_are_serialised():
    results: dict[int, Speech] = {}

    def work(i):
        results[i] = speak("ni3 hao3" if i % 2 else "hello world", "zh" if i % 2 else "en")

    threads = [threading.Thread(target=work, args=(i,)) for i in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(results) == list(range(6))
    for i, speech in results.items():
        _check_timing(speech)
        assert speech.utterance.labels == (["sil", "n", "i", "h", "ao", "sil"] if i % 2
                                           else ["sil", "HH", "AH", "L", "OW", "W", "ER", "L",
                                                 "D", "sil"])
        assert np.array_equal(speech.samples, results[i % 2].samples)  # whatever the order


@pytest.mark.parametrize("text, lang, others", [
    ("妈妈不怕宝宝慢慢吃饭", "zh", ["今天天气很好，我们去公园散步吧", "我们都爱读书"]),
    ("Place the red ball on the table.", "en", ["Bin blue at F three soon.", "hello world"]),
])
def test_the_same_text_is_spoken_the_same_whatever_was_spoken_before(text, lang, others):
    """espeak-ng keeps its wave generator's phase in static variables; the binding loads the
    library afresh for every synthesis, so speech depends on its arguments alone (without that,
    the second Mandarin speech here came out 225 samples longer)."""
    first = speak(text, lang)
    for other in others:
        speak(other, lang)
    again = speak(text, lang)
    assert np.array_equal(first.samples, again.samples)
    assert [u.start for u in first.utterance.units] == [u.start for u in again.utterance.units]


def test_a_voice_variant_is_spoken_the_same_in_another_process_and_another_second():
    """espeak-ng seeds the breath noise of variants such as f3 from the clock; the binding
    seeds it (binding.RANDOM_SEED), so a new process a second later speaks the same samples
    (without it the aligner's DTW against the speech moved its Mandarin figure 79-87 %)."""
    import hashlib
    import subprocess
    import sys
    import time

    code = ("import hashlib; from unitsel.speech import speak; print(hashlib.sha256("
            "speak('经广州日报报道后成为了社会热点', 'zh', rate=0.86, variant='f3')"
            ".samples.tobytes()).hexdigest())")
    digests = []
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              check=True)
        digests.append(done.stdout.strip())
        time.sleep(1.1)
    here = speak("经广州日报报道后成为了社会热点", "zh", rate=0.86, variant="f3")
    assert digests[0] == digests[1] == hashlib.sha256(here.samples.tobytes()).hexdigest()


@pytest.mark.parametrize(
    "kwargs, error, needle",
    [
        (dict(text="", lang="zh"), TextError, "empty"),
        (dict(text="你好😀", lang="zh"), TextError, "😀"),
        (dict(text="hello zzyzxq", lang="en"), PronunciationError, "zzyzxq"),
        (dict(text="你好", lang="fr"), ValueError, "fr"),
        (dict(text="你好", lang="zh", rate=0), ValueError, "rate"),
        (dict(text="你好", lang="zh", rate=5.0), ValueError, "0.46"),
        (dict(text="你好", lang="zh", pitch=150), ValueError, "pitch"),
    ],
)
def test_bad_input(kwargs, error, needle):
    with pytest.raises(error, match=needle):
        speak(**kwargs)


def test_splicing_silence_keeps_positions_consistent():
    from unitsel.speech.timing import splice

    samples = np.arange(10, dtype=np.float32) + 1
    spliced = splice(samples, [(4, 3)])
    assert spliced.samples.tolist() == [1, 2, 3, 4, 0, 0, 0, 5, 6, 7, 8, 9, 10]
    assert spliced(2) == 2 and spliced(4) == 7 and spliced(4, before_insertion=True) == 4
    assert spliced(9) == 12


def test_espeak_substitutions_are_assigned_to_our_units():
    from unitsel.speech.timing import assign_by_edit_distance

    # fed b l 'u: ; heard b l 'u: (same): one each
    assert assign_by_edit_distance(["b", "l", "u:"], ["b", "l", "'u:"]) == [0, 1, 2]
    # espeak-ng turned t into a flap and inserted a glide: the flap is the t, the glide joins
    # the vowel before it
    assert assign_by_edit_distance(["r", "aI", "t", "@"], ["r", "'aI", ";", "t#", "@"]) == [
        0, 1, 1, 2, 3]
