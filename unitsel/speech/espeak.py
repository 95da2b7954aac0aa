"""Speech synthesis with espeak-ng: audio plus the timed target units (DESIGN.md §3).

"With espeak-ng wired in, its own timings are used and the audio comes with them": :func:`speak`
turns a text into a :class:`Speech` — the waveform and an :class:`~unitsel.Utterance` with one
timed unit per target unit of *our* front end, times taken from espeak-ng's phoneme events.

The library
    libespeak-ng and its data come from the ``espeakng-loader`` wheel (no system package),
    loaded with ctypes, initialised once per process in synchronous mode with
    ``espeakINITIALIZE_PHONEME_EVENTS``; the synth callback collects the samples and the WORD and
    PHONEME events (positions in samples). espeak-ng keeps global state (voice, parameters,
    callback), so every synthesis holds one module-wide lock. Options: speaking rate, base
    pitch, and a voice variant (``variant="f3"``, a female voice; the aligner picks it for
    high-pitched speakers).

What espeak-ng is fed
    Our front end decides the pronunciation, espeak-ng only speaks it.

    - **Mandarin** (voice ``cmn-latn-pinyin``): one token per syllable, the tone-numbered pinyin
      of our units (``spell(initial, final, tone)``, so our polyphone, sandhi and syllabic-nasal
      choices hold; the plain ``cmn`` voice misreads Hanzi). An r-coloured syllable is its base
      syllable followed by ``er5`` (the voice has no erhua spellings). The four syllables the
      voice's dictionary lacks (jiong, qiong, xiong and ê) are given as espeak phonemes
      (``[[S;j'ong35]]``). espeak-ng's first phoneme of a syllable with an initial is the
      initial (``ts.h`` for ch, one phoneme each); the rest is the final.
    - **English** (voice ``en-us``): each word as espeak phonemes (``[[b|l|'u:]]``) translated
      from our ARPAbet, stressed as in CMUdict when the word is there (else on the first vowel;
      the function words of :data:`UNSTRESSED_WORDS` unstressed, as in running speech), so
      numbers, letter names (GRID's "zed") and dictionary choices are spoken exactly as the
      units say. espeak-ng may still change a phoneme (``t`` → flap) or insert one; a small
      edit-distance alignment of the phonemes espeak-ng reports against the ones we fed assigns
      each to one of our units, and units left without one share their neighbour's time in
      proportion to the duration model's means.
    - **Pauses**: at each ``sil`` of the plan (after :func:`~unitsel.text.durations.time_plan`
      merged
      the marks) espeak-ng gets a punctuation mark that makes it pause (``?`` ``!`` keep their
      intonation, long pauses become ``.``, others ``,``); should it still not pause, the planned
      pause length of silence is spliced into the audio there.

The timed units
    The unit labels are exactly those of :func:`~unitsel.text.text_to_utterance` for the
    same text and rate, edges included: the utterance starts and ends with ``sil``. The leading
    ``sil`` is silence added in front of espeak-ng's output (the duration model's edge pause);
    the trailing one covers espeak-ng's final pause plus the same added silence. Units tile the
    waveform: the first starts at 0, each ends where the next starts, the last ends at the
    waveform's end; every unit lasts at least :data:`MIN_UNIT_SECONDS`. A pause espeak-ng makes
    where the plan has none belongs to the word after it (between syllables it is the closure of
    the stop that follows, which aligners count as part of the stop).

Determinism: espeak-ng carries a little state from one synthesis to the next (its voice source's
phase), so two syntheses of one text can differ by a few samples and a few milliseconds.
"""

from __future__ import annotations

import ctypes
import math
import threading
import wave
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unitsel.text.durations import EDGE_PAUSE, DurationModel, PlannedUnit, time_plan
from unitsel.text.inventory import SIL, get_language
from unitsel.text.pinyin import Syllable, spell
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
#: A planned pause shorter than this in espeak-ng's output gets silence spliced in (s).
MIN_PAUSE_SECONDS = 0.03

# --- espeak-ng's C interface (speak_lib.h) ---------------------------------------------------

_AUDIO_OUTPUT_SYNCHRONOUS = 2
_INITIALIZE_PHONEME_EVENTS = 0x0001
_INITIALIZE_DONT_EXIT = 0x8000
_CHARS_UTF8 = 1
_PHONEMES_INPUT = 0x100  # [[...]] in the text is phoneme input
_POS_CHARACTER = 1
_PARAM_RATE, _PARAM_PITCH = 1, 3
_EVENT_LIST_TERMINATED, _EVENT_WORD, _EVENT_PHONEME = 0, 1, 7


class _EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p),
                ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint),
                ("text_position", ctypes.c_int), ("length", ctypes.c_int),
                ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", _EventId)]


_SynthCallback = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                                  ctypes.POINTER(_Event))


@dataclass(frozen=True)
class _RawEvent:
    kind: int  # _EVENT_WORD or _EVENT_PHONEME
    text_position: int  # 1-based character position in the input
    sample: int  # position in the output, in samples
    name: str  # phoneme mnemonic ("" for words)


class _Espeak:
    """The loaded library: one per process (see :func:`_engine`); call under :data:`_LOCK`."""

    def __init__(self) -> None:
        import espeakng_loader

        lib = ctypes.CDLL(espeakng_loader.get_library_path())
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p,
                                          ctypes.c_int]
        lib.espeak_Initialize.restype = ctypes.c_int
        lib.espeak_SetSynthCallback.argtypes = [_SynthCallback]
        lib.espeak_SetSynthCallback.restype = None
        lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        lib.espeak_SetVoiceByName.restype = ctypes.c_int
        lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.espeak_SetParameter.restype = ctypes.c_int
        lib.espeak_Synth.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint,
                                     ctypes.c_int, ctypes.c_uint, ctypes.c_uint,
                                     ctypes.c_void_p, ctypes.c_void_p]
        lib.espeak_Synth.restype = ctypes.c_int
        data = espeakng_loader.get_data_path().encode()
        rate = lib.espeak_Initialize(_AUDIO_OUTPUT_SYNCHRONOUS, 0, data,
                                     _INITIALIZE_PHONEME_EVENTS | _INITIALIZE_DONT_EXIT)
        if rate <= 0:
            raise RuntimeError(f"espeak-ng failed to initialise (data at {data.decode()!r})")
        self.lib = lib
        self.sample_rate = int(rate)
        self._chunks: list[np.ndarray] = []
        self._events: list[_RawEvent] = []
        self._callback = _SynthCallback(self._collect)  # kept alive as long as the library
        lib.espeak_SetSynthCallback(self._callback)

    def _collect(self, wav, n_samples: int, events) -> int:
        if n_samples > 0 and wav:
            self._chunks.append(np.ctypeslib.as_array(wav, shape=(n_samples,)).copy())
        i = 0
        while events[i].type != _EVENT_LIST_TERMINATED:
            event = events[i]
            if event.type == _EVENT_WORD:
                self._events.append(_RawEvent(_EVENT_WORD, event.text_position, event.sample, ""))
            elif event.type == _EVENT_PHONEME:
                name = event.id.string.decode("utf-8", errors="replace")
                self._events.append(_RawEvent(_EVENT_PHONEME, event.text_position,
                                              event.sample, name))
            i += 1
        return 0  # continue synthesis

    def synthesize(self, voice: str, text: str, wpm: int,
                   pitch: int) -> tuple[np.ndarray, list[_RawEvent]]:
        """int16 samples and the WORD/PHONEME events of ``text`` spoken by ``voice``."""
        if self.lib.espeak_SetVoiceByName(voice.encode()) != 0:
            raise RuntimeError(f"espeak-ng has no voice {voice!r}")
        self.lib.espeak_SetParameter(_PARAM_RATE, int(wpm), 0)
        self.lib.espeak_SetParameter(_PARAM_PITCH, int(pitch), 0)
        self._chunks, self._events = [], []
        data = text.encode("utf-8")
        status = self.lib.espeak_Synth(data, len(data) + 1, 0, _POS_CHARACTER, 0,
                                       _CHARS_UTF8 | _PHONEMES_INPUT, None, None)
        if status != 0:
            raise RuntimeError(f"espeak-ng failed to synthesise {text!r} (error {status})")
        chunks, events = self._chunks, self._events
        self._chunks, self._events = [], []
        samples = np.concatenate(chunks) if chunks else np.zeros(0, np.int16)
        return samples, events


_LOCK = threading.Lock()
_ENGINE: _Espeak | None = None


def _engine() -> _Espeak:
    """The process's espeak-ng, initialised on first use (call under :data:`_LOCK`)."""
    global _ENGINE
    if _ENGINE is None:
        _ENGINE = _Espeak()
    return _ENGINE


# --- what espeak-ng is fed ------------------------------------------------------------------

#: espeak-ng's tone numbers for phoneme input (cmn), by our tone.
_ESPEAK_TONES = {1: "55", 2: "35", 3: "214", 4: "51", 5: "11"}
#: espeak-ng's phoneme of each Mandarin initial (one phoneme each).
_ESPEAK_INITIALS = {
    "b": "p", "p": "ph", "m": "m", "f": "f", "d": "t", "t": "th", "n": "n", "l": "l",
    "g": "k", "k": "kh", "h": "X", "j": "tS;", "q": "tS;h", "x": "S;", "zh": "ts.",
    "ch": "ts.h", "sh": "s.", "r": "z.", "z": "ts", "c": "tsh", "s": "s",
}
#: Finals the cmn-latn-pinyin dictionary does not know, as espeak phonemes (tone appended).
_ESPEAK_FINALS = {"iong": "j'ong", "eh": "'E"}

#: Our ARPAbet → espeak-ng en-us phoneme (vowels: stressed, unstressed).
_ARPABET_CONSONANTS = {
    "B": "b", "CH": "tS", "D": "d", "DH": "D", "F": "f", "G": "g", "HH": "h", "JH": "dZ",
    "K": "k", "L": "l", "M": "m", "N": "n", "NG": "N", "P": "p", "R": "r", "S": "s", "SH": "S",
    "T": "t", "TH": "T", "V": "v", "W": "w", "Y": "j", "Z": "z", "ZH": "Z",
}
_ARPABET_VOWELS = {
    "AA": ("A:", "A:"), "AE": ("a", "a"), "AH": ("V", "@"), "AO": ("O:", "O:"),
    "AW": ("aU", "aU"), "AY": ("aI", "aI"), "EH": ("E", "E"), "ER": ("3:", "3"),
    "EY": ("eI", "eI"), "IH": ("I", "I"), "IY": ("i:", "i"), "OW": ("oU", "oU"),
    "OY": ("OI", "OI"), "UH": ("U", "U"), "UW": ("u:", "u:"),
}
_STRESS_MARKS = {1: "'", 2: ","}
#: Function words spoken unstressed, as in running speech (CMUdict stresses them in isolation).
UNSTRESSED_WORDS = frozenset((
    "a", "an", "the", "at", "by", "in", "into", "on", "onto", "of", "off", "to", "for", "from",
    "with", "as", "than", "and", "or", "nor", "but", "if", "so", "is", "am", "are", "was", "were",
    "be", "been", "being", "has", "have", "had", "do", "does", "did", "can", "could", "will",
    "would", "shall", "should", "may", "might", "must", "it", "its", "i", "me", "my", "we", "us",
    "our", "you", "your", "he", "him", "his", "she", "her", "they", "them", "their", "there",
    "that", "this", "these", "those", "which", "who", "whom", "whose", "what",
))


def _pause_mark(marks: Sequence[str], model: DurationModel) -> str:
    """The punctuation that makes espeak-ng pause like the plan's marks."""
    if any(m in "?？" for m in marks):
        return "?"
    if any(m in "!！" for m in marks):
        return "!"
    if max((model.pause(m) * model.rate for m in marks), default=0.0) >= 0.4:
        return "."
    return ","


@dataclass
class _Token:
    """One espeak-ng word: its input text, our units (indices into the utterance) and, for
    English, the phoneme mnemonic fed for each unit."""

    text: str
    units: list[int]
    fed: list[str] | None = None
    span: tuple[int, int] = (0, 0)  # character span in espeak-ng's input


def _mandarin_tokens(syllables: Sequence[Syllable]) -> list[tuple[str, int, list[str] | None]]:
    """(espeak text, number of our units, None) per espeak word of a run of syllables."""
    out: list[tuple[str, int, list[str] | None]] = []
    for s in syllables:
        n_base = 2 if s.initial else 1
        if s.final in _ESPEAK_FINALS:
            initial = _ESPEAK_INITIALS[s.initial] if s.initial else ""
            out.append((f"[[{initial}{_ESPEAK_FINALS[s.final]}{_ESPEAK_TONES[s.tone]}]]",
                        n_base, None))
        else:
            out.append((spell(s.initial, s.final, s.tone), n_base, None))
        if s.erhua:
            out.append(("er5", 1, None))
    return out


def _cmu_stress(word: str, phones: Sequence[str]) -> list[int | None]:
    """Per phone: the stress (0, 1, 2) of each vowel, None for consonants: none for the
    :data:`UNSTRESSED_WORDS`, else CMUdict's when the dictionary has ``word`` with exactly these
    phones, else primary stress on the first vowel."""
    from unitsel.text.english import _dictionary, _fold

    key = _fold(word.strip())
    if key in UNSTRESSED_WORDS and len(key) > 1:
        return [0 if p in _ARPABET_VOWELS else None for p in phones]
    for entry in _dictionary().get(key, []):
        if [p.rstrip("012") for p in entry] == list(phones):
            return [int(p[-1]) if p[-1].isdigit() else None for p in entry]
    stresses: list[int | None] = []
    seen_vowel = False
    for p in phones:
        if p in _ARPABET_VOWELS:
            stresses.append(0 if seen_vowel else 1)
            seen_vowel = True
        else:
            stresses.append(None)
    return stresses


def _english_token(word: str, phones: Sequence[str]) -> tuple[str, list[str]]:
    """espeak phoneme input for one English word and the mnemonic fed per phone."""
    fed: list[str] = []
    marked: list[str] = []
    for phone, stress in zip(phones, _cmu_stress(word, phones), strict=True):
        if phone in _ARPABET_VOWELS:
            name = _ARPABET_VOWELS[phone][0 if stress in (1, 2) else 1]
            marked.append(_STRESS_MARKS.get(stress or 0, "") + name)
        else:
            name = _ARPABET_CONSONANTS[phone]
            marked.append(name)
        fed.append(name)
    return f"[[{'|'.join(marked)}]]", fed


def _english_plan(text: str, letter_names: Mapping[str, Sequence[str]] | None
                  ) -> tuple[list[PlannedUnit], list[tuple[str, str]]]:
    """:func:`~unitsel.text.english.english_plan`, one-letter words said with
    ``letter_names`` (GRID's "zed") when given."""
    from unitsel.text.english import LETTER_NAMES, english_plan

    plan, words = english_plan(text)
    if not letter_names:
        return plan, words
    changed: dict[int, list[str]] = {}
    for w, (written, pron) in enumerate(words):
        key = written.strip().lower()
        if len(key) == 1 and key in letter_names and pron == " ".join(LETTER_NAMES.get(key, ())):
            changed[w] = list(letter_names[key])
    if not changed:
        return plan, words
    new_plan: list[PlannedUnit] = []
    done: set[int] = set()
    for item in plan:
        if item.word in changed:
            if item.word not in done:
                new_plan.extend(PlannedUnit(label, word=item.word) for label in changed[item.word])
                done.add(item.word)
            continue
        new_plan.append(item)
    new_words = [(written, " ".join(changed[w]) if w in changed else pron)
                 for w, (written, pron) in enumerate(words)]
    return new_plan, new_words


def _plan(text: str, lang: str, letter_names: Mapping[str, Sequence[str]] | None):
    """The plan, its words and the espeak words (text, unit count, fed names) with the
    pause marks before each of them; the trailing marks last."""
    if lang == "zh":
        from unitsel.text.mandarin import mandarin_plan, mandarin_syllables

        plan, words = mandarin_plan(text)
        items: list = []
        pending: list[str] = []
        run: list[Syllable] = []
        for item in mandarin_syllables(text):
            if isinstance(item, str):
                for token in _mandarin_tokens(run):
                    items.append((pending, token))
                    pending = []
                run = []
                pending.append(item)
            else:
                run.append(item)
        for token in _mandarin_tokens(run):
            items.append((pending, token))
            pending = []
        return plan, words, items, pending
    if lang == "en":
        plan, words = _english_plan(text, letter_names)
        items = []
        pending = []
        previous_word: int | None = None
        for unit in plan:
            if unit.label == SIL:
                pending.append(unit.mark or "")
                previous_word = None
                continue
            if unit.word != previous_word:
                written, pron = words[unit.word]
                espeak_text, fed = _english_token(written, pron.split())
                items.append((pending, (espeak_text, len(fed), fed)))
                pending = []
                previous_word = unit.word
        return plan, words, items, pending
    get_language(lang)  # raises the clear error
    raise AssertionError("unreachable")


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
    plan, words, _, _ = _plan(text, inventory.code, letter_names)
    return time_plan(inventory.code, plan, words, model or DurationModel(inventory.code))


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


# --- event times → unit times ---------------------------------------------------------------


def _assign_by_edit_distance(fed: Sequence[str], heard: Sequence[str]) -> list[int]:
    """For each heard phoneme, the index of the fed phoneme (our unit) it belongs to.

    Levenshtein alignment; a substitution of a phoneme that keeps its first letter (``t`` →
    ``t#``) costs less than another. Heard phonemes espeak-ng inserted join the unit before
    them (the first unit if at the start).
    """
    def bare(name: str) -> str:
        return name.lstrip("',")

    n, m = len(fed), len(heard)
    cost = np.zeros((n + 1, m + 1))
    cost[:, 0] = np.arange(n + 1)
    cost[0, :] = np.arange(m + 1)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            a, b = bare(fed[i - 1]), bare(heard[j - 1])
            sub = 0.0 if a == b else (0.5 if a[:1] == b[:1] else 1.0)
            cost[i, j] = min(cost[i - 1, j - 1] + sub, cost[i - 1, j] + 1, cost[i, j - 1] + 1)
    owner = [-1] * m
    i, j = n, m
    while i > 0 and j > 0:
        a, b = bare(fed[i - 1]), bare(heard[j - 1])
        sub = 0.0 if a == b else (0.5 if a[:1] == b[:1] else 1.0)
        if cost[i, j] == cost[i - 1, j - 1] + sub:
            owner[j - 1] = i - 1
            i, j = i - 1, j - 1
        elif cost[i, j] == cost[i, j - 1] + 1:
            j -= 1
        else:
            i -= 1
    last = 0
    for k in range(m):  # insertions join the unit before them
        if owner[k] < 0:
            owner[k] = last
        last = owner[k]
    return owner


def enforce_min_durations(bounds: np.ndarray, minimum: float) -> np.ndarray:
    """Boundaries (first and last fixed) moved as little as needed so that every interval lasts
    at least ``minimum`` (evenly spread if the total is too short for that)."""
    b = np.asarray(bounds, dtype=float).copy()
    n = len(b) - 1
    if n <= 0:
        return b
    total = b[-1] - b[0]
    if total < n * minimum:
        return np.linspace(b[0], b[-1], n + 1)
    for k in range(1, n):
        b[k] = max(b[k], b[k - 1] + minimum)
    for k in range(n - 1, 0, -1):
        b[k] = min(b[k], b[k + 1] - minimum)
    return b


def _speak_locked(espeak_text: str, voice: str, wpm: int, pitch: int):
    with _LOCK:
        engine = _engine()
        samples, events = engine.synthesize(voice, espeak_text, wpm, pitch)
        return samples, events, engine.sample_rate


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
    plan, words, items, trailing_marks = _plan(text, inventory.code, letter_names)
    target = time_plan(inventory.code, plan, words, model)
    units = list(target.units)
    espeak_input, tokens = _espeak_input(items, trailing_marks, units, model)
    voice = VOICES[inventory.code] + (f"+{variant}" if variant else "")
    raw, events, sample_rate = _speak_locked(espeak_input, voice, wpm, base_pitch)
    spans = _phoneme_spans(events, tokens, len(raw))
    starts, speech_ends = _unit_starts(tokens, spans, units, model)
    insertions = _place_pauses(units, starts, speech_ends, sample_rate)

    spliced = _splice(raw.astype(np.float32) / 32768.0, insertions)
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
    return Speech(samples, int(sample_rate), utterance, spoken, espeak_input, voice)


def _espeak_input(items, trailing_marks: Sequence[str], units: Sequence[TimedUnit],
                  model: DurationModel) -> tuple[str, list[_Token]]:
    """espeak-ng's input text and its tokens (words), a pause mark wherever the target has a
    ``sil`` between two of them."""
    speech_index = [k for k, u in enumerate(units) if u.label != SIL]
    tokens: list[_Token] = []
    pieces: list[str] = []
    position = cursor = 0
    for n, (marks, (espeak_text, count, fed)) in enumerate(items):
        owned = speech_index[cursor:cursor + count]
        cursor += count
        if n and marks and units[owned[0] - 1].label == SIL:
            mark = _pause_mark(marks, model)
            pieces.append(mark)
            position += 1
            if mark in ".!?" and not espeak_text.startswith("[["):
                # espeak-ng ends a sentence only before a capital letter
                espeak_text = espeak_text[:1].upper() + espeak_text[1:]
        if pieces:
            pieces.append(" ")
            position += 1
        tokens.append(_Token(espeak_text, owned, fed, (position, position + len(espeak_text))))
        pieces.append(espeak_text)
        position += len(espeak_text)
    if trailing_marks:
        pieces.append(_pause_mark(trailing_marks, model))
    fed_labels = [units[k].label for t in tokens for k in t.units]
    if cursor != len(speech_index) or fed_labels != [units[k].label for k in speech_index]:
        raise AssertionError("espeak-ng's words are out of step with the planned units")
    return "".join(pieces), tokens


def _phoneme_spans(events: Sequence[_RawEvent], tokens: Sequence[_Token],
                   n_samples: int) -> list[tuple[str, int, int, int]]:
    """espeak-ng's phonemes as (name, start, end, token): samples in its output, each phoneme
    ending where the next begins, the token being the word the last WORD event pointed into.
    Language-switch markers (``(en)``) make no sound and are left out."""
    token_starts = [t.span[0] for t in tokens]
    phonemes: list[tuple[str, int, int]] = []
    current = -1
    for event in events:
        if event.kind == _EVENT_WORD:
            at = event.text_position - 1  # 1-based character position
            current = max((i for i, s in enumerate(token_starts) if s <= at), default=0)
        elif not event.name.startswith("("):
            phonemes.append((event.name, min(max(event.sample, 0), n_samples), current))
    ends = [start for _, start, _ in phonemes[1:]] + [n_samples]
    return [(name, start, max(end, start), token)
            for (name, start, token), end in zip(phonemes, ends, strict=True)]


def _unit_starts(tokens: Sequence[_Token], spans: Sequence[tuple[str, int, int, int]],
                 units: Sequence[TimedUnit], model: DurationModel
                 ) -> tuple[list[float | None], dict[int, float]]:
    """Start (sample) of each spoken unit, and the end of its last phoneme, from the phonemes
    of its espeak word (``sil`` units are placed by :func:`_place_pauses`)."""
    starts: list[float | None] = [None] * len(units)
    speech_ends: dict[int, float] = {}
    for t_index, token in enumerate(tokens):
        indices = [i for i, (name, _, _, tok) in enumerate(spans)
                   if tok == t_index and not name.startswith("_")]
        if not indices:
            continue
        heard = [spans[i][:3] for i in indices]
        first = indices[0]
        while first > 0 and spans[first - 1][0].startswith("_"):
            first -= 1  # a gap before a word (a stop's closure) belongs to the word
        if token.units[0] > 0 and units[token.units[0] - 1].label != SIL:
            heard[0] = (heard[0][0], spans[first][1], heard[0][2])
        if token.fed is not None:
            owner = _assign_by_edit_distance(token.fed, [name for name, _, _ in heard])
        elif len(token.units) == 2 and len(heard) >= 2:
            owner = [0] + [1] * (len(heard) - 1)  # the initial is espeak-ng's first phoneme
        else:
            owner = [0] * len(heard)
        for (_, a, b), o in zip(heard, owner, strict=True):
            k = token.units[o]
            if starts[k] is None:
                starts[k] = a
            speech_ends[k] = b
        _share_missing(token.units, starts, speech_ends, units, model)
    spoken = [k for k, u in enumerate(units) if u.label != SIL]
    if any(starts[k] is None for k in spoken):
        _place_unheard(spoken, starts, speech_ends)
    return starts, speech_ends


def _place_pauses(units: Sequence[TimedUnit], starts: list, speech_ends: dict,
                  sample_rate: int) -> list[tuple[int, int]]:
    """Start each inner and final ``sil`` where the speech before it ends; where espeak-ng made
    (almost) no pause, the silence to splice in: (sample position, number of samples)."""
    insertions = []
    for k in range(1, len(units)):
        if units[k].label != SIL:
            continue
        starts[k] = speech_ends[k - 1]  # time_plan never puts two sil units together
        if k == len(units) - 1:
            continue
        have = (starts[k + 1] - starts[k]) / sample_rate
        if have < MIN_PAUSE_SECONDS:
            starts[k] = min(starts[k], starts[k + 1])
            insertions.append((int(starts[k + 1]),
                               round(max(units[k].duration - have, 0.0) * sample_rate)))
    return insertions


def _share_missing(owned: Sequence[int], unit_start: list, unit_end: dict,
                   units: Sequence[TimedUnit], model: DurationModel) -> None:
    """Units of one espeak word that got no phoneme share the time of their neighbour in the
    word (the unit before them, or after them at the word's start) in proportion to the
    duration model's means. A word with no phoneme at all is left alone."""
    k = 0
    while k < len(owned):
        if unit_start[owned[k]] is not None:
            k += 1
            continue
        run_end = k
        while run_end < len(owned) and unit_start[owned[run_end]] is None:
            run_end += 1
        if k == 0 and run_end == len(owned):
            return
        host = owned[k - 1] if k > 0 else owned[run_end]
        group = owned[k - 1:run_end] if k > 0 else owned[k:run_end + 1]
        pieces = model.split([units[g].label for g in group], float(unit_start[host]),
                             float(unit_end[host]))
        for g, (a, b) in zip(group, pieces, strict=True):
            unit_start[g] = a
            unit_end[g] = b
        k = run_end


def _place_unheard(speech_index: Sequence[int], unit_start: list, unit_end: dict) -> None:
    """Units of espeak words that made no sound at all: placed at the end of the speech before
    them (the minimum duration is enforced later)."""
    previous = 0
    for k in speech_index:
        if unit_start[k] is None:
            unit_start[k] = previous
            unit_end[k] = previous
        previous = unit_end.get(k, previous)


@dataclass
class _Spliced:
    samples: np.ndarray
    insertions: list[tuple[int, int]]

    def __call__(self, sample: float, before_insertion: bool = False) -> float:
        """Position in the spliced waveform of a position in the original one; at an insertion
        point, the start of the inserted silence if ``before_insertion`` else its end."""
        if before_insertion:
            return sample + sum(n for at, n in self.insertions if at < sample)
        return sample + sum(n for at, n in self.insertions if at <= sample)


def _splice(samples: np.ndarray, insertions: list[tuple[int, int]]) -> _Spliced:
    """``samples`` with ``n`` zeros inserted before each position ``at`` (and the map of old
    positions to new)."""
    insertions = sorted((int(at), int(n)) for at, n in insertions if n > 0)
    if not insertions:
        return _Spliced(samples, [])
    parts = []
    previous = 0
    for at, n in insertions:
        parts.append(samples[previous:at])
        parts.append(np.zeros(n, samples.dtype))
        previous = at
    parts.append(samples[previous:])
    return _Spliced(np.concatenate(parts), insertions)


__all__ = ["VOICES", "Speech", "SpokenPhoneme", "enforce_min_durations", "speak", "target_units"]
