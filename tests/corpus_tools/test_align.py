"""The built-in aligner (corpus_tools.aligner, corpus-tools align; DESIGN.md §3, §8)."""

from __future__ import annotations

import argparse
import itertools
import wave
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import resample_poly

from corpus_tools import aligner
from corpus_tools.aligner import dtw
from corpus_tools.cli.align import add_align_command
from unitsel.alignment import read_alignment
from unitsel.errors import AlignmentError, PronunciationError, TextError, UnitselError
from unitsel.speech import speak, target_units
from unitsel.text.english import GRID_LETTER_NAMES
from unitsel.text.pinyin import spell

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"
CHARSIU = DATA / "charsiu_zh"
GRID_CLIPS = ("bbaf3s", "lgaf5s", "pgbe3s", "sbaa5s", "bwim5s", "lriy3a")


def _need(path: Path) -> None:
    if not path.exists():
        pytest.skip(f"test data not found at {path} (the shared data folder is absent)")


def _grid_words(name: str) -> list[tuple[float, float, str]]:
    rows = [line.split() for line in (GRID / "align" / f"{name}.align").read_text().splitlines()
            if line.strip()]
    return [(int(a) / 25000, int(b) / 25000, w) for a, b, w in rows if w not in ("sil", "sp")]


def _joined_grid_clips(names: list[str]):
    """The GRID clips ``names`` as one recording: its audio, every word's (start, end) on the
    joined clock, and the transcript without punctuation."""
    pieces, truth, texts, offset = [], [], [], 0.0
    for name in names:
        audio = aligner.load_audio(GRID / "video" / f"{name}.mpg")
        words = _grid_words(name)
        truth += [(start + offset, end + offset) for start, end, _ in words]
        texts.append(" ".join(w for *_, w in words))
        pieces.append(audio.samples)
        offset += audio.duration
    joined = aligner.Audio(np.concatenate(pieces), audio.sample_rate, "joined GRID clips")
    return joined, truth, " ".join(texts)


def _write_wav(path: Path, samples: np.ndarray, rate: int = 16000) -> Path:
    pcm = np.clip(np.round(samples * 32767), -32768, 32767).astype("<i2")
    with wave.open(str(path), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(rate)
        out.writeframes(pcm.tobytes())
    return path


def _check_tiling(utterance, duration: float) -> None:
    units = utterance.units
    assert units[0].start == 0.0 and units[0].label == "sil" and units[-1].label == "sil"
    assert units[-1].end == pytest.approx(duration, abs=1e-6)
    for before, after in itertools.pairwise(units):
        assert after.start == pytest.approx(before.end, abs=1e-9)
        assert after.duration >= aligner.MIN_UNIT_SECONDS - 1e-9
    utterance.validate()


@pytest.fixture(scope="module")
def synthetic_recording(tmp_path_factory):
    """espeak-ng's own speech in noise, 0.4 s in: its true unit times are known."""
    text = "bin blue at f three soon, place red by z nine again"
    speech = speak(text, "en", rate=0.9)
    voice = resample_poly(speech.samples, 16000, speech.sample_rate)
    lead = 0.4
    samples = np.concatenate([np.zeros(round(lead * 16000)), voice, np.zeros(4000)])
    samples = samples + np.random.default_rng(0).normal(0, 0.002, len(samples))
    path = _write_wav(tmp_path_factory.mktemp("synthetic") / "speech.wav", samples)
    return path, text, speech.utterance.shifted(lead), len(samples) / 16000


# --- the pieces -------------------------------------------------------------------------------


def test_dtw_recovers_a_known_warp():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(80, 6))
    repeats = rng.integers(1, 4, size=80)  # y holds each x frame 1-3 times
    y = np.repeat(x, repeats, axis=0) + rng.normal(0, 0.01, (repeats.sum(), 6))
    path_i, path_j = aligner.dtw_path(x, y)
    assert (path_i[0], path_j[0]) == (0, 0) and (path_i[-1], path_j[-1]) == (79, len(y) - 1)
    assert np.all(np.diff(path_i) >= 0) and np.all(np.diff(path_j) >= 0)
    assert np.all(np.diff(path_i) + np.diff(path_j) >= 1)
    owner = np.repeat(np.arange(80), repeats)
    assert np.mean(owner[path_j] == path_i) > 0.95


def test_coarse_to_fine_dtw_matches_the_banded_one(monkeypatch):
    rng = np.random.default_rng(5)
    base = np.cumsum(rng.normal(size=(600, 4)), axis=0)
    x = base[::2]
    y = np.repeat(base, 1, axis=0)
    direct_i, direct_j = aligner.dtw_path(x, y)
    monkeypatch.setattr(dtw, "MAX_DIRECT_CELLS", 1000)  # force coarse to fine
    fine_i, fine_j = aligner.dtw_path(x, y)
    frame_direct = aligner.frame_map(direct_i, direct_j, len(x))
    frame_fine = aligner.frame_map(fine_i, fine_j, len(x))
    assert np.median(np.abs(frame_direct - frame_fine)) <= 1.0


def test_mfcc_and_speech_span_on_a_known_signal():
    rate = 16000
    t = np.arange(rate) / rate
    tone = 0.3 * np.sin(2 * np.pi * 220 * t) * (1 + 0.5 * np.sin(2 * np.pi * 3 * t))
    samples = np.concatenate([np.zeros(8000), tone, np.zeros(8000)])
    samples += np.random.default_rng(1).normal(0, 1e-3, len(samples))
    cepstra = aligner.mfcc(samples.astype(np.float32))
    assert cepstra.shape == (200, 13) and np.all(np.isfinite(cepstra))
    bank = aligner.mel_filterbank()
    assert bank.shape == (40, 257) and np.all(bank.sum(axis=1) > 0)
    start, end = aligner.voiced_span(samples.astype(np.float32))
    assert start == pytest.approx(0.5, abs=0.02) and end == pytest.approx(1.5, abs=0.02)
    assert aligner.speaker_pitch(samples) == pytest.approx(220, rel=0.03)


def test_read_transcript(tmp_path):
    file = tmp_path / "t.txt"
    file.write_text("ni3 hao3\n", encoding="utf-8")
    assert aligner.read_transcript(str(file)) == ("ni3 hao3\n", str(file))
    assert aligner.read_transcript(file)[0] == "ni3 hao3\n"
    assert aligner.read_transcript("bin blue at f two now") == ("bin blue at f two now", None)
    assert aligner.read_transcript("你好。") == ("你好。", None)
    with pytest.raises(TextError, match=r"missing\.txt: no such transcript file"):
        aligner.read_transcript("missing.txt")
    with pytest.raises(TextError, match="no such transcript file"):
        aligner.read_transcript(tmp_path / "nope")
    empty = tmp_path / "empty.txt"
    empty.write_text("  \n")
    with pytest.raises(TextError, match="empty"):
        aligner.read_transcript(str(empty))
    latin1 = tmp_path / "latin1.txt"
    latin1.write_bytes("café".encode("latin-1"))
    with pytest.raises(TextError, match="UTF-8"):
        aligner.read_transcript(str(latin1))


# --- the aligner ------------------------------------------------------------------------------


def test_aligns_synthetic_speech_to_its_own_times(synthetic_recording):
    """The DTW against espeak-ng (and its adaptation) on espeak-ng's own speech."""
    path, text, truth, duration = synthetic_recording
    for adapt, tolerance, share in ((False, 0.02, 1.0), (True, 0.03, 0.9)):
        result = aligner.align(path, text, "en", adapt=adapt, first_pass="dtw")
        assert result.labels == truth.labels
        _check_tiling(result, duration)
        errors = np.array([r.start - t.start for r, t in zip(result.units[1:], truth.units[1:],
                                                            strict=True)])
        assert np.mean(np.abs(errors) <= tolerance) >= share, (adapt, errors)
        assert result.source == str(path)


def test_grid_word_boundaries_beat_the_even_baseline():
    _need(GRID / "video")
    ours, naive = [], []
    for name in GRID_CLIPS:
        words = _grid_words(name)
        text = " ".join(w for *_, w in words)
        media = GRID / "video" / f"{name}.mpg"
        result = aligner.align(media, text, "en", letter_names=GRID_LETTER_NAMES)
        audio = aligner.load_audio(media)
        baseline = aligner.even_alignment(audio, text, "en", letter_names=GRID_LETTER_NAMES)
        spoken = [label for label in result.labels if label != "sil"]
        assert spoken == [label for label in target_units(
            text, "en", letter_names=GRID_LETTER_NAMES).labels if label != "sil"]
        _check_tiling(result, audio.duration)
        for (start, end, word), mine, even in zip(words, result.words, baseline.words,
                                                 strict=True):
            assert mine.text == even.text == word
            ours += [mine.start - start, mine.end - end]
            naive += [even.start - start, even.end - end]
    ours, naive = np.abs(ours), np.abs(naive)
    assert np.median(ours) < np.median(naive)
    assert np.mean(ours <= 0.04 + 1e-6) > np.mean(naive <= 0.04 + 1e-6) + 0.15
    assert np.mean(ours <= 0.04 + 1e-6) >= 0.5


def test_pocketsphinx_first_pass_beats_the_dtw_on_single_clips():
    """English single clips: PocketSphinx's en-us model (the default first pass) against the
    DTW against espeak-ng with its adaptation to the one clip."""
    _need(GRID / "video")
    pytest.importorskip("pocketsphinx")
    shares = {}
    for first_pass in ("sphinx", "dtw"):
        errors = []
        for name in GRID_CLIPS:
            words = _grid_words(name)
            text = " ".join(w for *_, w in words)
            result = aligner.align(GRID / "video" / f"{name}.mpg", text, "en",
                                   letter_names=GRID_LETTER_NAMES, first_pass=first_pass)
            _check_tiling(result, result.end)
            assert [w.text for w in result.words] == [w for *_, w in words]
            errors += [x for (start, end, _), word in zip(words, result.words, strict=True)
                       for x in (word.start - start, word.end - end)]
        shares[first_pass] = np.mean(np.abs(errors) <= 0.04 + 1e-6)
    assert shares["sphinx"] >= 0.75 and shares["sphinx"] > shares["dtw"] + 0.05, shares


def test_sphinx_align_returns_none_for_phones_it_cannot_align():
    """A template whose words have no phones gives None (the caller falls back to the DTW)."""
    from unitsel.text.utterance import Utterance, Word

    pytest.importorskip("pocketsphinx")
    empty = Utterance("en", (Utterance.make_unit("en", "sil", 0.0, 1.0),), (Word("x", 0, 1),))
    audio = aligner.Audio(np.zeros(16000, np.float32), 16000, "silence")
    assert aligner.sphinx_align(audio, empty) is None


def test_pause_edges_move_onto_the_speech():
    """A word after a pause starts at the first of the weak frames before PocketSphinx's start
    (not at a click further back), a word before a pause ends after its fading frames; a
    boundary next to a quiet frame, between two words, before a stop or in a pause with no
    quiet frame stays."""
    from unitsel.text.utterance import Utterance

    def unit(label: str, word: int | None = None):
        return Utterance.make_unit("en", label, 0.0, 0.0, word=word)

    units = [unit("sil"), unit("L", 0), unit("EY", 0), unit("N", 0), unit("sil"), unit("AH", 1),
             unit("sil")]
    bounds = np.array([0.0, 1.0, 1.2, 1.5, 2.0, 2.5, 2.8, 3.5])
    full = np.zeros(350)  # dB; the noise floor is 0 dB
    full[50:53] = 20.0  # a click, three quiet frames before the onset's weak frames
    full[56:100] = 5.0  # a weak onset (more than 3 dB) before PocketSphinx's start at 1.0 s
    full[100:200] = 30.0
    full[200:203] = 6.0  # the word's fading end (more than 5 dB), up to 40 ms
    full[203:210] = 4.0  # too weak to extend it
    full[250:280] = 30.0  # the second word: its boundaries lie next to quiet frames
    high = np.zeros(350)
    refined = aligner.refine_pause_edges(units, bounds, (full, high))
    # the onset walks back its 0.2 s (frames 80-99) and no further
    assert refined[1] == pytest.approx(0.795)
    assert refined[4] == pytest.approx(2.025)  # after frame 202
    np.testing.assert_allclose(refined[[0, 2, 3, 5, 6, 7]], bounds[[0, 2, 3, 5, 6, 7]])
    full[60:100] = 0.0  # quiet before the start: it stays
    full[95:100] = 5.0
    assert aligner.refine_pause_edges(units, bounds, (full, high))[1] == pytest.approx(0.945)
    # the high band counts too (an /s/), and a pause is never crossed
    full[:] = 0.0
    high[150:250] = 30.0
    refined = aligner.refine_pause_edges(units, bounds, (full, high))
    assert refined[1] == 1.0 and refined[4] == pytest.approx(2.035)  # at most 40 ms
    assert refined[5] == pytest.approx(2.295)  # 0.2 s back, still after the end before
    short = bounds.copy()
    short[5] = 2.03  # a 30 ms pause with speech through it: not a pause of the audio
    np.testing.assert_allclose(aligner.refine_pause_edges(units, short, (full, high)), short)
    full[100:200] = 30.0  # a stop after the pause: its closure is silent, the start stays
    full[80:100] = 5.0
    stop = [*units[:1], unit("B", 0), *units[2:]]
    assert aligner.refine_pause_edges(units, bounds, (full, high))[1] == pytest.approx(0.795)
    assert aligner.refine_pause_edges(stop, bounds, (full, high))[1] == 1.0
    # weak speech through a whole pause: the walk stops at its reach, not at a quiet frame,
    # and the pause keeps at least a pause's length (it is not shrunk to a few ms)
    gap = bounds.copy()
    gap[5] = 2.21
    full[:], high[:] = 0.0, 0.0
    full[100:200], full[200:221], full[221:280] = 30.0, 5.0, 30.0
    refined = aligner.refine_pause_edges(units, gap, (full, high))
    assert refined[5] - refined[4] >= aligner.SPHINX_MIN_PAUSE, refined


def test_a_word_after_a_pause_starts_before_its_first_sound():
    """speech_onset: ONSET_LEAD before the first sound of the speech (a lip smack 70 ms before
    it counts, a click 0.26 s before that does not; a stop starts at its burst), never before
    the pause's start, None without speech; refine_pause_edges uses it given the samples."""
    from unitsel.text.utterance import Utterance

    rng = np.random.default_rng(0)
    rate = aligner.SAMPLE_RATE
    samples = rng.normal(0.0, 1e-4, 2 * rate).astype(np.float32)
    for t0, t1, amplitude in ((0.45, 0.46, 3e-3), (0.72, 0.73, 1e-3)):  # click, lip smack
        samples[round(t0 * rate):round(t1 * rate)] += rng.normal(
            0.0, amplitude, round((t1 - t0) * rate)).astype(np.float32)
    t = np.arange(round(0.8 * rate), round(1.4 * rate)) / rate
    samples[round(0.8 * rate):round(1.4 * rate)] += 0.1 * (2 * (150 * t % 1.0) - 1)  # voice
    levels = aligner.band_levels(aligner.mel_energies(samples), rate)
    lead, window = aligner.ONSET_LEAD, aligner.WINDOW_SECONDS
    onset = aligner.speech_onset(samples, levels, 0.95, 0.3, 1.4, stop=False)
    assert 0.72 - lead - window / 2 - 0.003 <= onset <= 0.72 - lead
    burst = aligner.speech_onset(samples, levels, 0.95, 0.3, 1.4, stop=True)
    assert 0.80 - lead - window / 2 - 0.003 <= burst <= 0.80 - lead
    assert aligner.speech_onset(samples, levels, 0.95, 0.7, 1.4, stop=False) == 0.7
    assert aligner.speech_onset(samples, levels, 0.3, 0.1, 0.44, stop=False) is None

    def unit(label: str, word: int | None = None):
        return Utterance.make_unit("en", label, 0.0, 0.0, word=word)

    units = [unit("sil"), unit("L", 0), unit("EY", 0), unit("sil")]
    bounds = np.array([0.0, 0.95, 1.1, 1.4, 2.0])
    refined = aligner.refine_pause_edges(units, bounds, levels, samples)
    assert refined[1] == pytest.approx(onset)
    np.testing.assert_allclose(refined[[0, 2, 4]], bounds[[0, 2, 4]])
    # speech from the recording's first moment: its start is not pushed later
    start = np.array([0.0, 0.02, 0.3, 0.6, 2.0])
    voiced = np.roll(samples, -round(0.78 * rate))
    assert 0.0 <= aligner.refine_pause_edges(units, start, aligner.band_levels(
        aligner.mel_energies(voiced), rate), voiced)[1] <= 0.02


def test_word_boundaries_move_by_their_class():
    """shift_word_boundaries moves the boundaries between words and between a word and a
    pause by their class's shift, leaves those inside words, keeps every unit at least
    MIN_UNIT_SECONDS and leaves labels outside the English classes (Mandarin) alone; the
    fitted table holds classes of PHONE_CLASSES and shifts within MAX_SHIFT."""
    from corpus_tools.aligner import calibration
    from unitsel.text.utterance import Utterance

    def unit(label: str, word: int | None = None, lang: str = "en"):
        return Utterance.make_unit(lang, label, 0.0, 0.0, word=word)

    units = [unit("sil"), unit("S", 0), unit("IH", 0), unit("K", 0), unit("S", 0),
             unit("P", 1), unit("L", 1), unit("IY", 1), unit("Z", 1), unit("sil")]
    bounds = np.array([0.0, 0.5, 0.6, 0.7, 0.75, 0.85, 0.9, 0.95, 1.1, 1.2, 1.5])
    assert calibration.word_boundaries(units) == [1, 5, 9]
    shifts = {("pause", "sibilant"): -0.02, ("sibilant", "voiceless stop"): 0.03,
              ("sibilant", "pause"): 0.5, ("vowel", "liquid"): 0.01}
    out = calibration.shift_word_boundaries(units, bounds, shifts)
    assert out[1] == pytest.approx(0.48) and out[5] == pytest.approx(0.88)
    assert out[9] == pytest.approx(1.5 - aligner.MIN_UNIT_SECONDS)  # the pause keeps a unit
    np.testing.assert_allclose(out[[0, 2, 3, 4, 6, 7, 8, 10]], bounds[[0, 2, 3, 4, 6, 7, 8, 10]])
    np.testing.assert_allclose(calibration.shift_word_boundaries(units, bounds, {}), bounds)
    mandarin = [unit("sil", lang="zh"), unit("n", 0, "zh"), unit("i", 0, "zh"),
                unit("h", 1, "zh"), unit("ao", 1, "zh"), unit("sil", lang="zh")]
    assert calibration.boundary_class("i", "h") is None
    np.testing.assert_allclose(calibration.shift_word_boundaries(
        mandarin, bounds[:7], {("pause", "nasal"): 0.02}), bounds[:7])
    classes = set(calibration.PHONE_CLASSES.values())
    for (left, right), shift in calibration.BOUNDARY_SHIFTS.items():
        assert left in classes and right in classes
        assert abs(shift) <= calibration.MAX_SHIFT + 1e-9


def test_pauses_the_transcript_does_not_mark_are_found_in_the_audio():
    """Ten held-out GRID clips (every 10th in sorted order, README "Results") joined into one
    30 s recording, the transcript without punctuation: the pauses between the sentences are
    found from the audio, not swallowed by the sentences' last words (36.7 % of the word
    boundaries within 40 ms before; PocketSphinx's first pass 87.5 %, the DTW's 71.7 %)."""
    _need(GRID / "video")
    names = sorted(p.stem for p in (GRID / "align").glob("*.align"))[::10][:10]
    joined, truth, text = _joined_grid_clips(names)
    result = aligner.align_audio([joined], [text], "en",
                                 letter_names=GRID_LETTER_NAMES)[0]
    _check_tiling(result, joined.duration)
    errors = [x for (start, end), word in zip(truth, result.words, strict=True)
              for x in (word.start - start, word.end - end)]
    assert np.mean(np.abs(errors) <= 0.04 + 1e-6) >= 0.85
    inner_pauses = [u for u in result.units[1:-1] if u.label == "sil" and u.duration > 0.3]
    assert len(inner_pauses) >= len(names) - 1
    # the word boundaries' shifts, fitted on other clips, bring more of these within 40 ms
    unshifted = aligner.sphinx_align(joined, target_units(text, "en",
                                                          letter_names=GRID_LETTER_NAMES),
                                     boundary_shifts={})
    before = [x for (start, end), word in zip(truth, unshifted.words, strict=True)
              for x in (word.start - start, word.end - end)]
    assert np.mean(np.abs(errors) <= 0.04 + 1e-6) > np.mean(np.abs(before) <= 0.04 + 1e-6)


def test_grid_clips_aligned_together_adapt_better():
    _need(GRID / "video")
    pairs = []
    for name in GRID_CLIPS:
        pairs.append((GRID / "video" / f"{name}.mpg",
                      " ".join(w for *_, w in _grid_words(name))))
    alone = aligner.align_many(pairs, "en", letter_names=GRID_LETTER_NAMES, adapt=False,
                               first_pass="dtw")
    together = aligner.align_many(pairs, "en", letter_names=GRID_LETTER_NAMES,
                                  first_pass="dtw")

    def within(results):
        errors = []
        for name, result in zip(GRID_CLIPS, results, strict=True):
            for (start, end, _), word in zip(_grid_words(name), result.words, strict=True):
                errors += [word.start - start, word.end - end]
        return np.mean(np.abs(errors) <= 0.04 + 1e-6)

    assert within(together) > within(alone)


def test_mandarin_initial_final_boundaries():
    _need(CHARSIU)
    reference = read_alignment(CHARSIU / "SSB16240001.TextGrid", "zh")
    spoken = [u for u in reference.units if u.label != "sil"]
    syllables, i = [], 0
    while i < len(spoken):  # the phones tier in pinyin: initials + tone-numbered finals
        if spoken[i].kind.value == "initial":
            syllables.append(spell(spoken[i].label, spoken[i + 1].label, spoken[i + 1].tone))
            i += 2
        else:
            syllables.append(spell("", spoken[i].label, spoken[i].tone))
            i += 1
    text = " ".join(syllables)
    assert text == "zhe4 jue2 dui4 bu4 xing2"
    media = CHARSIU / "SSB16240001_16k.wav"
    result = aligner.align(media, text, "zh")
    baseline = aligner.even_alignment(aligner.load_audio(media), text, "zh")
    assert result.labels == reference.labels
    ours, naive = [], []
    for ref, mine, even in zip(reference.units, result.units, baseline.units, strict=True):
        if ref.label != "sil":
            ours += [mine.start - ref.start, mine.end - ref.end]
            naive += [even.start - ref.start, even.end - ref.end]
    assert np.median(np.abs(ours)) < np.median(np.abs(naive))
    assert np.mean(np.abs(ours) <= 0.04 + 1e-6) > np.mean(np.abs(naive) <= 0.04 + 1e-6)


# --- bad input --------------------------------------------------------------------------------


def test_unpronounceable_words_are_named(synthetic_recording, tmp_path):
    path, *_ = synthetic_recording
    with pytest.raises(PronunciationError, match="zzyzxq") as caught:
        aligner.align(path, "bin blue zzyzxq three soon", "en")
    assert caught.value.words == ["zzyzxq"]
    transcript = tmp_path / "words.txt"
    transcript.write_text("bin blue zzyzxq three soon")
    with pytest.raises(PronunciationError, match=r"words\.txt: .*zzyzxq"):
        aligner.align(path, str(transcript), "en")
    with pytest.raises(TextError, match="Latin letters"):
        aligner.align(path, "你好 hello", "zh")


def test_a_transcript_that_cannot_fit_the_audio(synthetic_recording):
    path, text, *_ = synthetic_recording
    with pytest.raises(AlignmentError, match=r"speech\.wav.*lasts about .* s, but the speech "
                                             r"in the audio lasts .* s"):
        aligner.align(path, " ".join([text] * 5), "en")
    with pytest.raises(AlignmentError, match="times shorter"):
        aligner.align(path, "hi", "en")


def test_silent_and_unreadable_audio(tmp_path):
    silent = _write_wav(tmp_path / "silent.wav", np.zeros(32000))
    with pytest.raises(AlignmentError, match=r"silent\.wav: the audio is silent"):
        aligner.align(silent, "hello world", "en")
    hum = _write_wav(tmp_path / "hum.wav", 0.1 * np.sin(np.arange(32000) * 0.1))
    with pytest.raises(AlignmentError, match=r"hum\.wav: .*without speech"):
        aligner.align(hum, "hello world", "en")
    fake = tmp_path / "fake.wav"
    fake.write_text("this is not audio")
    with pytest.raises(AlignmentError, match=r"fake\.wav: not a readable audio"):
        aligner.align(fake, "hello", "en")
    with pytest.raises(AlignmentError, match=r"nothere\.wav: no such audio or video file"):
        aligner.align(tmp_path / "nothere.wav", "hello", "en")


def test_video_without_audio_is_named(tmp_path):
    import av

    path = tmp_path / "mute.mp4"
    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=25)
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        for _ in range(10):
            frame = av.VideoFrame.from_ndarray(np.zeros((48, 64, 3), np.uint8), format="rgb24")
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
    with pytest.raises(AlignmentError, match=r"mute\.mp4: the file has no audio track"):
        aligner.align(path, "hello", "en")


# --- corpus-tools align -----------------------------------------------------------------------


def _cli(*argv: str) -> int:
    parser = argparse.ArgumentParser(prog="corpus-tools")
    add_align_command(parser.add_subparsers())
    args = parser.parse_args(["align", *argv])
    return args.run(args)


def test_cli_writes_a_textgrid_in_our_inventory(synthetic_recording, tmp_path, capsys):
    path, text, truth, _ = synthetic_recording
    transcript = tmp_path / "speech.txt"
    transcript.write_text(text)
    out = tmp_path / "speech.TextGrid"
    assert _cli(str(path), str(transcript), "--lang", "en", "-o", str(out)) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out}: ")
    back = read_alignment(out, "en")
    assert back.labels == truth.labels
    assert [w.text for w in back.words] == text.replace(",", "").split()
    # several pairs (one speaker) into a folder, the text given inline
    folder = tmp_path / "aligned"
    other = tmp_path / "other.wav"
    other.write_bytes(path.read_bytes())
    assert _cli(str(path), text, str(other), str(transcript), "--lang", "en", "-o",
                str(folder)) == 0
    assert sorted(p.name for p in folder.iterdir()) == ["other.TextGrid", "speech.TextGrid"]


def test_cli_refuses_bad_arguments(synthetic_recording, tmp_path):
    path, text, *_ = synthetic_recording
    with pytest.raises(UnitselError, match="no partner"):
        _cli(str(path), "--lang", "en", "-o", str(tmp_path / "x.TextGrid"))
    with pytest.raises(UnitselError, match="overwrite each other"):
        _cli(str(path), text, str(path), text, "--lang", "en", "-o", str(tmp_path / "d"))
    with pytest.raises(UnitselError, match="no such folder"):
        _cli(str(path), text, "--lang", "en", "-o", str(tmp_path / "no" / "x.TextGrid"))
    with pytest.raises(UnitselError, match="--zed"):
        _cli(str(path), "ni3 hao3", "--lang", "zh", "--zed", "-o", str(tmp_path / "x"))
    with pytest.raises(PronunciationError, match="zzyzxq"):
        _cli(str(path), "zzyzxq blue", "--lang", "en", "-o", str(tmp_path / "x.TextGrid"))
    with pytest.raises(UnitselError, match=r"e\.xyz: unknown alignment suffix '\.xyz'"):
        _cli(str(path), text, "--lang", "en", "-o", str(tmp_path / "e.xyz"))
    assert not list(tmp_path.glob("e.xyz*"))


def test_a_transcript_that_is_not_what_is_said_gets_a_note(tmp_path, capsys):
    """The alignment is written all the same (exit 0), with a note on stderr: PocketSphinx
    finds none (another sentence), or its words fit the speech poorly; the clip's own
    transcript and a near miss (one word wrong) get none."""
    from corpus_tools import cli

    _need(GRID)
    clip = str(GRID / "video" / "bbaf3s.mpg")
    for text, note in (("bin blue at f three soon", None), ("bin red at f three soon", None),
                       ("place red at x nine now", "finds no alignment"),
                       ("set green at c four please", "fits the speech poorly")):
        assert cli.main(["align", clip, text, "--lang", "en", "-o",
                         str(tmp_path / "x.TextGrid")]) == 0
        err = capsys.readouterr().err
        if note is None:
            assert "note" not in err, (text, err)
        else:
            assert err.count("\n") == 1 and note in err and "bbaf3s.mpg" in err, (text, err)


def test_registered_command_prints_one_line_and_exits_2(tmp_path, capsys):
    from corpus_tools import cli

    status = cli.main(["align", str(tmp_path / "nothere.wav"), "hello", "--lang", "en", "-o",
                       str(tmp_path / "x.TextGrid")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "nothere.wav" in err and "Traceback" not in err


def test_chunk_cuts_fall_in_long_pauses_once_a_chunk_is_long_enough():
    from corpus_tools.aligner.chunks import CUT_PAUSE_SECONDS, chunk_cuts
    from unitsel.text.utterance import Utterance

    labels, t = [("sil", 0.0, 0.5)], 0.5
    for k in range(12):  # 12 "sentences" of 4 s, pauses of 0.2 s and (every 3rd) 1 s
        labels.append(("AA", t, t + 4.0))
        t += 4.0
        pause = 1.0 if k % 3 == 2 else 0.2
        labels.append(("sil", t, t + pause))
        t += pause
    rough = Utterance.from_labels("en", labels)
    cuts = chunk_cuts(rough, chunk_seconds=10.0)
    assert cuts and all(rough.units[k].label == "sil"
                        and rough.units[k].duration >= CUT_PAUSE_SECONDS for k in cuts)
    starts = [0.0] + [rough.units[k].start for k in cuts]
    assert all(b - a >= 10.0 for a, b in itertools.pairwise(starts))


def test_a_long_recording_is_aligned_in_chunks(monkeypatch):
    """The 29 held-out GRID clips joined (87 s; chunked from 60 s here, from
    LONG_RECORDING_SECONDS by default), no punctuation: aligned chunk by chunk (30 s), cut at
    pauses the DTW found (83 % of the word boundaries within 40 ms; 87.5 % in one piece)."""
    from corpus_tools.aligner import api, chunks
    from corpus_tools.aligner.chunks import chunk_cuts

    monkeypatch.setattr(api, "LONG_RECORDING_SECONDS", 60.0)
    monkeypatch.setattr(chunks, "CHUNK_SECONDS", 30.0)

    _need(GRID / "video")
    pytest.importorskip("pocketsphinx")
    names = sorted(p.stem for p in (GRID / "align").glob("*.align"))[::10]
    joined, truth, text = _joined_grid_clips(names)
    rough = aligner.dtw_align(joined, text, "en", letter_names=GRID_LETTER_NAMES)
    assert len(chunk_cuts(rough, 30.0)) >= 2
    result = aligner.align_audio([joined], [text], "en", letter_names=GRID_LETTER_NAMES)[0]
    _check_tiling(result, joined.duration)
    errors = [x for (start, end), word in zip(truth, result.words, strict=True)
              for x in (word.start - start, word.end - end)]
    assert np.mean(np.abs(errors) <= 0.04 + 1e-6) >= 0.80
