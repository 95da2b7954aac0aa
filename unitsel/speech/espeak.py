"""Speech synthesis with espeak-ng: audio plus the timed target units (DESIGN.md §3).

"With espeak-ng wired in, its own timings are used and the audio comes with them": :func:`speak`
turns a text into a :class:`Speech` — the waveform and an :class:`~unitsel.Utterance` with one
timed unit per target unit of *our* front end, times taken from espeak-ng's phoneme events.
Options: speaking rate, base pitch, and a voice variant (``variant="f3"``, a female voice; the
aligner picks it for high-pitched speakers).

The steps, one module each
    - :mod:`unitsel.speech.feed`: what espeak-ng is fed — our pronunciation as espeak-ng input
      (tone-numbered pinyin for Mandarin, espeak phonemes translated from our ARPAbet for
      English) with punctuation where the plan pauses.
    - :mod:`unitsel.speech.binding`: the libespeak-ng library through ctypes (from the
      ``espeakng-loader`` wheel, loaded afresh for every synthesis): samples and phoneme
      events.
    - :mod:`unitsel.speech.timing`: espeak-ng's phoneme events → the times of our units
      (an edit-distance alignment where espeak-ng changed or inserted a phoneme, silence
      spliced in where it did not pause as planned).

The timed units
    The unit labels are exactly those of :func:`~unitsel.text.text_to_utterance` for the
    same text and rate, edges included: the utterance starts and ends with ``sil``. The leading
    ``sil`` is silence added in front of espeak-ng's output (the duration model's edge pause);
    the trailing one covers espeak-ng's final pause plus the same added silence. Units tile the
    waveform: the first starts at 0, each ends where the next starts, the last ends at the
    waveform's end; every unit lasts at least :data:`MIN_UNIT_SECONDS`. A pause espeak-ng makes
    where the plan has none belongs to the word after it (between syllables it is the closure of
    the stop that follows, which aligners count as part of the stop).

Determinism: the same text, language, rate, pitch and variant give the same samples and times
in any process and order (espeak-ng carries state from one synthesis to the next, so
:mod:`unitsel.speech.binding` loads it afresh every time).
"""

from __future__ import annotations

import math
import wave
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unitsel.speech.binding import synthesize
from unitsel.speech.feed import espeak_input, espeak_plan
from unitsel.speech.timing import (
    enforce_min_durations,
    phoneme_spans,
    place_pauses,
    splice,
    unit_starts,
)
from unitsel.text.durations import EDGE_PAUSE, DurationModel, time_plan
from unitsel.text.inventory import SIL, get_language
from unitsel.text.utterance import TimedUnit, Utterance, Word

#: espeak-ng's voices for our languages.
VOICES = {"zh": "cmn-latn-pinyin", "en": "en-us"}
#: espeak-ng's speaking rate (words per minute) at ``rate=1`` and the range it accepts.
DEFAULT_WPM = 175
MIN_WPM, MAX_WPM = 80, 450
#: espeak-ng's base pitch at ``pitch=None`` (its scale is 0–100).
DEFAULT_PITCH = 50
#: Shortest unit in a synthesised utterance (s).
MIN_UNIT_SECONDS = 0.005

# --- the result -----------------------------------------------------------------------------


@dataclass(frozen=True)
class SpokenPhoneme:
    """One phoneme espeak-ng reported: its mnemonic and times in :attr:`Speech.samples`."""

    name: str
    start: float
    end: float


@dataclass(frozen=True)
class Speech:
    """Synthesised speech with its timed target units.

    Attributes
    ----------
    samples : ndarray, shape (N,), float32
        Mono waveform in [-1, 1].
    sample_rate : int
        Samples per second (espeak-ng's, 22050).
    utterance : Utterance
        One timed unit per target unit (see the module docstring), tiling the waveform.
    phonemes : tuple of SpokenPhoneme
        espeak-ng's own phonemes (pauses ``_`` included) on the same clock.
    espeak_text : str
        What espeak-ng was given.
    voice : str
    """

    samples: np.ndarray
    sample_rate: int
    utterance: Utterance
    phonemes: tuple[SpokenPhoneme, ...]
    espeak_text: str
    voice: str

    @property
    def duration(self) -> float:
        """Length of the waveform in seconds."""
        return len(self.samples) / self.sample_rate

    def save_wav(self, path: str | Path) -> None:
        """Write the waveform as a 16-bit PCM mono wav file."""
        pcm = np.clip(np.round(self.samples * 32767.0), -32768, 32767).astype("<i2")
        with wave.open(str(path), "wb") as out:
            out.setnchannels(1)
            out.setsampwidth(2)
            out.setframerate(self.sample_rate)
            out.writeframes(pcm.tobytes())


# --- speaking -------------------------------------------------------------------------------


def _check_rate(rate: float) -> int:
    if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
        raise ValueError(f"speaking rate must be a positive number, got {rate!r}")
    wpm = round(DEFAULT_WPM * rate)
    if not MIN_WPM <= wpm <= MAX_WPM:
        raise ValueError(f"speaking rate {rate:g} is outside what espeak-ng can do: use "
                         f"{MIN_WPM / DEFAULT_WPM:.2f}–{MAX_WPM / DEFAULT_WPM:.2f}")
    return wpm


def _check_pitch(pitch: float | None) -> int:
    if pitch is None:
        return DEFAULT_PITCH
    if not (isinstance(pitch, int | float) and math.isfinite(pitch) and 0 <= pitch <= 100):
        raise ValueError(f"pitch must be a number 0–100 (espeak-ng's scale, default "
                         f"{DEFAULT_PITCH}), got {pitch!r}")
    return round(pitch)


def speak(
    text: str,
    lang: str = "zh",
    rate: float = 1.0,
    pitch: float | None = None,
    *,
    letter_names: Mapping[str, Sequence[str]] | None = None,
    model: DurationModel | None = None,
    variant: str | None = None,
) -> Speech:
    """Synthesise ``text`` with espeak-ng; the audio and its timed target units.

    Parameters
    ----------
    text : str
        Mandarin (Hanzi, numbers, tone-numbered pinyin) or English text, as for
        :func:`~unitsel.text.text_to_utterance`.
    lang : {"zh", "en"}
    rate : float
        Speaking-rate factor: 1 is espeak-ng's 175 words per minute, 2 twice as fast
        (0.46–2.57, the range espeak-ng speaks).
    pitch : float, optional
        espeak-ng's base pitch, 0–100 (default 50, the voice's own).
    letter_names : mapping, optional
        English: pronunciations of one-letter words
        (:data:`~unitsel.text.english.GRID_LETTER_NAMES` for GRID's "zed").
    model : DurationModel, optional
        Gives the edge and spliced pause lengths and the split of a unit espeak-ng gave no
        phoneme of (the defaults if not given).
    variant : str, optional
        An espeak-ng voice variant (``"f3"``: a female voice, ``"m3"``, ``"klatt"``; the
        files in ``espeak-ng-data/voices/!v``); the language's plain voice if not given.

    Returns
    -------
    Speech

    Raises
    ------
    TextError, PronunciationError
        From the front end, for text it cannot read or words it cannot pronounce.
    ValueError
        For a rate or pitch outside the ranges above.
    """
    wpm = _check_rate(rate)
    base_pitch = _check_pitch(pitch)
    inventory = get_language(lang)
    model = (model or DurationModel(inventory.code)).with_rate(rate)
    plan, words, items, trailing_marks = espeak_plan(text, inventory.code, letter_names)
    target = time_plan(inventory.code, plan, words, model)
    units = list(target.units)
    espeak_text, tokens = espeak_input(items, trailing_marks, units, model)
    voice = VOICES[inventory.code] + (f"+{variant}" if variant else "")
    raw, events, sample_rate = synthesize(espeak_text, voice, wpm, base_pitch)
    spans = phoneme_spans(events, tokens, len(raw))
    starts, speech_ends = unit_starts(tokens, spans, units, model)
    insertions = place_pauses(units, starts, speech_ends, sample_rate)

    spliced = splice(raw.astype(np.float32) / 32768.0, insertions)
    lead = tail = round(EDGE_PAUSE / model.rate * sample_rate)
    samples = np.concatenate([np.zeros(lead, np.float32), spliced.samples,
                              np.zeros(tail, np.float32)])

    def clock(sample: float, before_insertion: bool = False) -> float:
        """Seconds in the final waveform of a sample position in espeak-ng's output."""
        return (spliced(sample, before_insertion) + lead) / sample_rate

    bounds = np.array([0.0] + [clock(starts[k], before_insertion=units[k].label == SIL)
                               for k in range(1, len(units))] + [len(samples) / sample_rate])
    bounds = enforce_min_durations(np.maximum.accumulate(bounds), MIN_UNIT_SECONDS)
    timed = [TimedUnit(u.label, u.kind, u.viseme, float(a), float(b), u.tone, u.word)
             for u, a, b in zip(units, bounds[:-1], bounds[1:], strict=True)]
    timed_words = []
    for w, word in enumerate(target.words):
        mine = [u for u in timed if u.word == w]
        start, end = (mine[0].start, mine[-1].end) if mine else (0.0, 0.0)
        timed_words.append(Word(word.text, start, end, word.pronunciation))
    utterance = Utterance(inventory.code, tuple(timed), tuple(timed_words), source=None)
    spoken = tuple(SpokenPhoneme(name, clock(a), clock(b)) for name, a, b, _ in spans)
    return Speech(samples, int(sample_rate), utterance, spoken, espeak_text, voice)


def target_units(
    text: str,
    lang: str = "zh",
    *,
    letter_names: Mapping[str, Sequence[str]] | None = None,
    model: DurationModel | None = None,
) -> Utterance:
    """The target units :func:`speak` times, with the duration model's times instead:
    :func:`~unitsel.text.text_to_utterance`, plus the ``letter_names`` option."""
    inventory = get_language(lang)
    plan, words, _, _ = espeak_plan(text, inventory.code, letter_names)
    return time_plan(inventory.code, plan, words, model or DurationModel(inventory.code))


__all__ = [
    "DEFAULT_PITCH",
    "DEFAULT_WPM",
    "MAX_WPM",
    "MIN_UNIT_SECONDS",
    "MIN_WPM",
    "VOICES",
    "Speech",
    "SpokenPhoneme",
    "speak",
    "target_units",
]
