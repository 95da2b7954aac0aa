"""Pinyin syllables: spelling → (initial, final, tone) in the unit inventory (DESIGN.md §3).

One parser serves every source of pinyin: pypinyin's output, tone-numbered user input
("ni3 hao3"), and the phone labels of alignments. Spelling rules undone here:

- y/w are spelling, not sounds: ``yi`` → final ``i``, ``wu`` → ``u``, ``yu`` → ``v`` (ü),
  ``you`` → ``iou``, ``wei`` → ``uei``; zero-initial syllables have no initial unit.
- abbreviated finals: ``iu`` → ``iou``, ``ui`` → ``uei``, ``un`` → ``uen`` (``ün`` after j q x y).
- ``u`` after j q x y is ü.
- ``i`` after z c s is the apical ``ii``; after zh ch sh r the retroflex ``iii``.
- syllabic nasals (嗯 n/ng, 呣 m, hm, hng) have no vowel; they are read as the nearest units:
  ``n`` → final ``en``, ``ng`` → ``eng``, ``m`` → initial ``m`` + ``en``, ``hm``/``hng`` →
  ``h`` + ``en``/``eng``. The mouth of a hummed nasal is close to a lax ``en``.
- erhua: an r-coloured final (``huar``) is the final followed by an ``er`` unit in the neutral
  tone (``erhua=True``); 儿 as its own syllable (``er2``) is just the final ``er``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from unitsel.errors import TextError
from unitsel.text.inventory import ZH_FINAL_CLASSES, ZH_INITIALS

# longest first, so zh/ch/sh win over z/c/s
_INITIALS_BY_LENGTH = sorted(ZH_INITIALS, key=len, reverse=True)

_ZERO_INITIAL = {
    "yi": "i", "ya": "ia", "yo": "iou", "ye": "ie", "yao": "iao", "you": "iou", "yan": "ian",
    "yin": "in", "yang": "iang", "ying": "ing", "yong": "iong",
    "yu": "v", "yue": "ve", "yuan": "van", "yun": "vn",
    "wu": "u", "wa": "ua", "wo": "uo", "wai": "uai", "wei": "uei", "wan": "uan", "wen": "uen",
    "wang": "uang", "weng": "ueng",
}
_ABBREVIATED = {"iu": "iou", "ui": "uei", "un": "uen"}
_SYLLABIC_NASALS = {
    "n": ("", "en"), "ng": ("", "eng"), "m": ("m", "en"),
    "hm": ("h", "en"), "hng": ("h", "eng"),
}
_SYLLABLE_RE = re.compile(r"^([a-zü:ê]+?)([1-5])?$")


@dataclass(frozen=True)
class Syllable:
    """One Mandarin syllable in unit terms.

    Attributes
    ----------
    initial : str
        Initial unit label, ``""`` for a zero-initial syllable.
    final : str
        Final unit label.
    tone : int
        1–4, or 5 for the neutral tone.
    erhua : bool
        The final is r-coloured: an ``er`` unit follows it.
    text : str
        What the syllable was read from (a character, or the pinyin itself).
    """

    initial: str
    final: str
    tone: int
    erhua: bool = False
    text: str = ""

    @property
    def pinyin(self) -> str:
        """Tone-numbered pinyin of the syllable, in standard spelling (``ni3``, ``lv4``)."""
        body = spell(self.initial, self.final, self.tone)[:-1]
        return f"{body}{'r' if self.erhua else ''}{self.tone}"

    def units(self) -> list[str]:
        """The unit labels of the syllable, in order."""
        labels = [self.initial] if self.initial else []
        labels.append(self.final)
        if self.erhua:
            labels.append("er")
        return labels


def parse_syllable(token: str, text: str = "") -> Syllable:
    """Parse one tone-numbered pinyin syllable (``zhi4``, ``nv3``, ``nü3``, ``lu:4``, ``yuan2``).

    A missing tone digit means the neutral tone (5).

    Raises
    ------
    TextError
        When the spelling is not a Mandarin syllable.
    """
    raw = token
    token = token.strip().lower().replace("u:", "v").replace("ü", "v").replace("ê", "eh")
    match = _SYLLABLE_RE.match(token)
    if not match:
        raise TextError("not a tone-numbered pinyin syllable", span=raw)
    spelling, tone_digit = match.group(1), match.group(2)
    tone = int(tone_digit) if tone_digit else 5
    erhua = False
    if spelling.endswith("r") and spelling != "er" and len(spelling) > 1:
        spelling, erhua = spelling[:-1], True

    if spelling in _SYLLABIC_NASALS:
        initial, final = _SYLLABIC_NASALS[spelling]
        return Syllable(initial, final, tone, erhua, text or raw)
    if spelling in _ZERO_INITIAL:
        return Syllable("", _ZERO_INITIAL[spelling], tone, erhua, text or raw)

    initial = next((i for i in _INITIALS_BY_LENGTH if spelling.startswith(i)), "")
    rest = spelling[len(initial):]
    if initial in ("j", "q", "x") and rest.startswith("u"):
        rest = "v" + rest[1:]
    if rest in _ABBREVIATED and not (rest == "un" and initial in ("j", "q", "x")):
        rest = _ABBREVIATED[rest]
    if rest == "vn" or (rest == "un" and initial in ("j", "q", "x")):
        rest = "vn"
    if rest == "i" and initial in ("z", "c", "s"):
        rest = "ii"
    elif rest == "i" and initial in ("zh", "ch", "sh", "r"):
        rest = "iii"
    if (
        rest not in ZH_FINAL_CLASSES
        or (rest in ("ii", "iii") and not initial)
        or (rest.startswith("v") and initial not in ("", "n", "l", "j", "q", "x"))
        or (initial in ("j", "q", "x") and not rest.startswith(("i", "v")))
    ):
        raise TextError("not a Mandarin pinyin syllable", span=raw)
    return Syllable(initial, rest, tone, erhua, text or raw)


_SPELL_ZERO = {v: k for k, v in _ZERO_INITIAL.items() if k != "yo"}
_SPELL_ABBREVIATED = {"iou": "iu", "uei": "ui", "uen": "un"}


def spell(initial: str, final: str, tone: int) -> str:
    """Standard tone-numbered pinyin for an initial + final (the inverse of parsing)."""
    if not initial:
        body = _SPELL_ZERO.get(final, final)
    else:
        body = final
        if final in ("ii", "iii"):
            body = "i"
        elif final in _SPELL_ABBREVIATED:
            body = _SPELL_ABBREVIATED[final]
        elif initial in ("j", "q", "x") and final.startswith("v"):
            body = "u" + final[1:]
        body = initial + body
    return f"{body}{tone}"
