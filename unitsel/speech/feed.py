"""What espeak-ng is fed: our pronunciation as espeak-ng input text (DESIGN.md §3).

Our front end decides the pronunciation, espeak-ng only speaks it. :func:`espeak_plan` gives the
plan of the text (as :func:`~unitsel.text.text_to_utterance` makes it) with the espeak-ng words
that say it; :func:`espeak_input` joins them into espeak-ng's input, with pause marks.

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
  units say. The phoneme fed for each unit is kept (:attr:`Token.fed`) for
  :func:`~unitsel.speech.timing.assign_by_edit_distance`.
- **Pauses**: at each ``sil`` of the plan (after :func:`~unitsel.text.durations.time_plan`
  merged the marks) espeak-ng gets a punctuation mark that makes it pause (``?`` ``!`` keep
  their intonation, long pauses become ``.``, others ``,``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from unitsel.text.durations import DurationModel, PlannedUnit
from unitsel.text.english import dictionary_pronunciations, fold
from unitsel.text.inventory import SIL, get_language
from unitsel.text.pinyin import Syllable, spell
from unitsel.text.utterance import TimedUnit

#: espeak-ng's words of a text: (pause marks before it, (espeak text, number of our units,
#: phoneme fed per unit or None)) per word.
EspeakWords = list[tuple[list[str], tuple[str, int, list[str] | None]]]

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
class Token:
    """One espeak-ng word of the input.

    Attributes
    ----------
    text : str
        Its input text.
    units : list of int
        Our units it says (indices into the utterance).
    fed : list of str or None
        English: the phoneme mnemonic fed for each unit; None for Mandarin.
    span : tuple of int
        Its character span in espeak-ng's input.
    """

    text: str
    units: list[int]
    fed: list[str] | None = None
    span: tuple[int, int] = (0, 0)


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
    key = fold(word.strip())
    if key in UNSTRESSED_WORDS and len(key) > 1:
        return [0 if p in _ARPABET_VOWELS else None for p in phones]
    for entry in dictionary_pronunciations(key):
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
    """:func:`~unitsel.text.english.english_plan`, every one-letter word said with
    ``letter_names`` (GRID's "zed"; "a" too, the letter and not the article) when given."""
    from unitsel.text.english import english_plan

    plan, words = english_plan(text)
    if not letter_names:
        return plan, words
    changed: dict[int, list[str]] = {}
    for w, (written, _) in enumerate(words):
        key = written.strip().lower()
        if len(key) == 1 and key.isalpha() and key in letter_names:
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


def espeak_plan(text: str, lang: str, letter_names: Mapping[str, Sequence[str]] | None
                ) -> tuple[list[PlannedUnit], list[tuple[str, str]], EspeakWords, list[str]]:
    """The plan of ``text`` and the espeak-ng words that say it.

    Parameters
    ----------
    text : str
    lang : {"zh", "en"}
    letter_names : mapping or None
        English: pronunciations of one-letter words (GRID's "zed").

    Returns
    -------
    plan : list of PlannedUnit
        As the front end plans it (:func:`~unitsel.text.durations.time_plan` times it).
    words : list of (str, str)
        Written word and pronunciation.
    items : EspeakWords
        Each espeak-ng word with the pause marks before it.
    trailing_marks : list of str
        The marks after the last word.

    Raises
    ------
    TextError, PronunciationError
        From the front end.
    """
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



def espeak_input(items: EspeakWords, trailing_marks: Sequence[str], units: Sequence[TimedUnit],
                 model: DurationModel) -> tuple[str, list[Token]]:
    """espeak-ng's input text and its tokens (words), a pause mark wherever the target has a
    ``sil`` between two of them.

    Parameters
    ----------
    items, trailing_marks
        From :func:`espeak_plan`.
    units : sequence of TimedUnit
        The timed plan (with ``sil`` at both ends).
    model : DurationModel
        Gives the pause lengths that choose the marks.

    Returns
    -------
    text : str
    tokens : list of Token
    """
    speech_index = [k for k, u in enumerate(units) if u.label != SIL]
    tokens: list[Token] = []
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
        tokens.append(Token(espeak_text, owned, fed, (position, position + len(espeak_text))))
        pieces.append(espeak_text)
        position += len(espeak_text)
    if trailing_marks:
        pieces.append(_pause_mark(trailing_marks, model))
    fed_labels = [units[k].label for t in tokens for k in t.units]
    if cursor != len(speech_index) or fed_labels != [units[k].label for k in speech_index]:
        raise AssertionError("espeak-ng's words are out of step with the planned units")
    return "".join(pieces), tokens


__all__ = ["UNSTRESSED_WORDS", "EspeakWords", "Token", "espeak_input", "espeak_plan"]
