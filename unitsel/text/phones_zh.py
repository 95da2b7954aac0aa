"""Mandarin aligner phone labels → our units: pinyin and MFA IPA phone sets (DESIGN.md §3).

The alignment readers (:func:`unitsel.alignment.intervals.phones_to_units`) hand each run of
non-silent phones to :func:`pinyin_phones_to_units` or :func:`ipa_phones_to_units`;
:func:`detect_mandarin_phone_set` chooses between them for ``phone_set="auto"``. A label that
is not a phone of the set raises :class:`~unitsel.text.phone_labels.PhoneLabelError` naming
the phone.

Pinyin phones (``phone_set="pinyin"``: charsiu, MFA ``mandarin_pinyin``, our writers)
    - an initial (``zh``, ``b``, ... without a tone digit) is an initial unit;
    - a final with an optional tone digit (``e4``, ``ing1``) is read after the initial before it:
      ``i`` after z/c/s is ``ii`` and after zh/ch/sh/r ``iii``; ``u...`` after j/q/x is ``v...``
      (``ju`` = jü); the spellings ``ui`` = uei, ``iu`` = iou, ``un`` = uen (ün after j/q/x),
      ``ue`` = ``ve`` (üe), ``io`` = iou; ``ü``/``u:``/``v`` all mean ü, ``ê`` is ``eh``;
    - a bare final with no initial before it is a zero-initial syllable (``ui2`` for 为 wei2 is
      the final ``uei``); ``ii``/``iii`` are taken as written;
    - a whole syllable in one interval (``zhong1``, ``wei2``, ``huar1``) is parsed by
      :func:`unitsel.text.pinyin.parse_syllable` and its interval split among its units
      in proportion to their mean durations (``DurationModel("zh").split``);
    - the tone digit (1–5) goes on the final; no digit means the tone is unknown (``None``);
    - ``rr`` is charsiu's r-colouring (its processors write 二/儿 ``er4`` as ``e4 rr``): after
      a bare ``e`` (no initial before it) the two intervals are the syllable ``er`` with the
      tone of the ``e``; after another final it is erhua, an ``er`` unit over the ``rr``
      interval in the neutral tone (as an IPA ``ɻ`` coda below).

IPA phones (``phone_set="ipa"``: MFA ``mandarin_mfa`` / ``mandarin_china_mfa``)
    Phones are regrouped into syllables, one nucleus (the tone-bearing vowel) each:
    ``[onset] [medial j w ɥ] nucleus [coda n ŋ j w] [ɻ]``, never across a word boundary when a
    words tier is given (the reader hands over one word's phones at a time). A consonant is an
    onset when a vowel or glide follows it, except that
    ``n`` after a vowel and before a glide is a coda (``a n w o`` is an + wo rather than a +
    nuo, about twice as frequent in running text; inside one word the guess can be wrong:
    一年 ``i n j e n`` reads as yin + yan); ``n`` between vowels starts the next syllable.
    Tone marks on the
    nucleus are Chao tone letters (``˥`` / ``˥˥`` 1, ``˧˥`` 2, ``˨˩˦`` / ``˨˩`` 3, ``˥˩`` 4, a
    single other level such as ``˩`` or ``˧`` the neutral tone 5), Chao digits (``a55``,
    ``a214``) or one pinyin tone digit (``a4``). The onset maps to the initial (table
    :data:`IPA_ONSETS`; ``ʔ`` is the zero initial; a palatalised ``pʲ`` or labialised ``kʷ``
    onset brings the medial j/w with it), the rest to the final (table :data:`IPA_RHYMES`),
    e.g. ``tɕ j a˥ n`` → j + ian, ``w o˨˩˦`` → uo, ``ʂ ʐ̩˥˩`` / ``ʂ ɻ̩`` → sh + iii, ``ts ɹ̩`` /
    ``ts z̩`` → z + ii, ``ʐ̩˥˩`` alone (日 in MFA) → r + iii, ``ʔ o˥˩ ɻ`` → er. A bare ``o``
    is ``o`` after b/p/m/f and ``e`` (ɤ) elsewhere, as MFA writes 个 ``k o˥˩``; ``o ŋ`` is
    ``eng`` and ``u ŋ`` is ``ong``. An r-coloured syllable (coda ``ɻ``) is its final followed
    by an ``er`` unit over the ``ɻ`` phone, in the neutral tone. The initial keeps the onset's
    times; the final spans the rest of the syllable.

``phone_set="auto"`` (the default) chooses pinyin when every label of the tier is spelled in
pinyin letters with at most one tone digit, IPA otherwise.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from unitsel.errors import TextError
from unitsel.text.durations import DurationModel
from unitsel.text.inventory import ZH_FINALS, ZH_INITIALS, Language, UnitKind
from unitsel.text.phone_labels import PhoneLabel, PhoneLabelError, clean_label, is_silence
from unitsel.text.pinyin import parse_syllable
from unitsel.text.utterance import TimedUnit, Utterance

#: The Mandarin phone sets an alignment reader accepts (``phone_set=``).
PHONE_SETS = ("auto", "pinyin", "ipa")

# --- pinyin --------------------------------------------------------------------------------

_PINYIN_RE = re.compile(r"^([a-zü:ê]+)([1-5])?$")
_ZCS = frozenset({"z", "c", "s"})
_RETROFLEX = frozenset({"zh", "ch", "sh", "r"})
_JQX = frozenset({"j", "q", "x", "y"})
_RESPELL = {"ue": "ve", "io": "iou"}
#: charsiu's phone for the r-colouring of er and erhua.
CHARSIU_R = "rr"


def detect_mandarin_phone_set(labels: Iterable[str]) -> str:
    """``"pinyin"`` if every non-silence label is pinyin letters with at most one tone digit,
    else ``"ipa"``."""
    for label in labels:
        if not is_silence(label) and not _PINYIN_RE.match(label.strip().lower()):
            return "ipa"
    return "pinyin"


def _respell(body: str) -> str:
    body = body.replace("u:", "v").replace("ü", "v").replace("ê", "eh")
    return _RESPELL.get(body, body)


def _final_after(initial: str, body: str, tone: int | None) -> tuple[str, bool] | None:
    """The final (and whether it is r-coloured) that ``body`` spells after ``initial``."""
    spelled = _respell(body)
    if initial in _JQX and spelled.startswith("u"):
        spelled = "v" + spelled[1:]
    if spelled == "i" and initial in _ZCS:
        spelled = "ii"
    elif spelled == "i" and initial in _RETROFLEX:
        spelled = "iii"
    if spelled in ZH_FINALS:
        return spelled, False
    try:
        syllable = parse_syllable(f"{initial}{spelled}{tone or ''}")
    except TextError:
        syllable = None
    if syllable is not None and syllable.initial == initial:
        return syllable.final, syllable.erhua
    if body in ZH_FINALS:
        return body, False
    return None


def pinyin_phones_to_units(run: Sequence[PhoneLabel], inventory: Language) -> list[TimedUnit]:
    """Timed units of a run of non-silent pinyin phones (see the module docstring).

    Parameters
    ----------
    run : sequence of PhoneLabel
        Checked phones in time order, no silence among them.
    inventory : Language
        The Mandarin inventory.

    Raises
    ------
    PhoneLabelError
        For a label that is not a pinyin initial, final or syllable.
    """
    units: list[TimedUnit] = []
    model = DurationModel("zh")
    for phone in run:
        match = _PINYIN_RE.match(phone.label.strip().lower())
        if not match:
            raise PhoneLabelError(_unknown_pinyin(phone.label), phone)
        body, digit = match.group(1), match.group(2)
        tone = int(digit) if digit else None
        if body == CHARSIU_R:
            units[-1:] = _r_colouring(inventory, units, phone)
            continue
        if digit is None and body in ZH_INITIALS:
            units.append(Utterance.make_unit(inventory, body, phone.start, phone.end))
            continue
        after_initial = units and units[-1].kind is UnitKind.INITIAL
        if after_initial:
            found = _final_after(units[-1].label, body, tone)
            if found is None:
                raise PhoneLabelError(f"{phone.label!r} is not a Mandarin final after the "
                                      f"initial {units[-1].label!r} before it; expected a final "
                                      "with a tone digit such as e4, ong1, ui4", phone)
            final, erhua = found
            units.extend(_final_units(inventory, model, final, erhua, tone, phone))
            continue
        spelled = _respell(body)
        if spelled in ZH_FINALS:
            units.append(Utterance.make_unit(inventory, spelled, phone.start, phone.end, tone))
            continue
        try:
            syllable = parse_syllable(f"{spelled}{digit or ''}")
        except TextError:
            raise PhoneLabelError(_unknown_pinyin(phone.label), phone) from None
        labels = syllable.units()
        spans = model.split(labels, phone.start, phone.end)
        for k, (label, (a, b)) in enumerate(zip(labels, spans, strict=True)):
            erhua_er = syllable.erhua and k == len(labels) - 1
            unit_tone = _tone_of(inventory, label, tone, erhua_er)
            units.append(Utterance.make_unit(inventory, label, a, b, unit_tone))
    return units


def _r_colouring(inventory: Language, units: list[TimedUnit],
                 phone: PhoneLabel) -> list[TimedUnit]:
    """What charsiu's ``rr`` makes of the last unit (module docstring): its replacement."""
    last = units[-1] if units else None
    if last is None or last.kind is not UnitKind.FINAL:
        after = "the start of the word" if last is None else f"the initial {last.label!r}"
        raise PhoneLabelError(f"{phone.label!r} (charsiu's r-colouring, as in e4 rr for er4) "
                              f"must follow a final, not {after}", phone)
    zero_initial = len(units) < 2 or units[-2].kind is not UnitKind.INITIAL
    if last.label == "e" and zero_initial:
        return [Utterance.make_unit(inventory, "er", last.start, phone.end, last.tone)]
    return [last, Utterance.make_unit(inventory, "er", phone.start, phone.end,
                                      None if last.tone is None else 5)]


def _tone_of(inventory: Language, label: str, tone: int | None, erhua_er: bool) -> int | None:
    if inventory.info(label).kind is not UnitKind.FINAL:
        return None
    if erhua_er:
        return None if tone is None else 5
    return tone


def _final_units(inventory: Language, model: DurationModel, final: str, erhua: bool,
                 tone: int | None, phone: PhoneLabel) -> list[TimedUnit]:
    if not erhua:
        return [Utterance.make_unit(inventory, final, phone.start, phone.end, tone)]
    (a0, a1), (b0, b1) = model.split([final, "er"], phone.start, phone.end)
    return [Utterance.make_unit(inventory, final, a0, a1, tone),
            Utterance.make_unit(inventory, "er", b0, b1, None if tone is None else 5)]


def _unknown_pinyin(label: str) -> str:
    return (f"unknown Mandarin phone label {label!r}: expected a pinyin initial (b, zh, ...), "
            "a final with a tone digit (e4, ve2, ui4, iii4), a whole syllable (zhong1) or a "
            "silence label (sil, sp, [SIL], empty); MFA IPA phones (tɕ, a˥˩) are read when "
            "the tier uses them")


# --- IPA (MFA) -----------------------------------------------------------------------------

#: IPA onset consonant → pinyin initial ("" = zero initial). Tie bars are ignored; a trailing
#: ʲ or ʷ (palatalised / labialised allophones of MFA v3) adds the medial j / w (ɥ after the
#: alveolo-palatals).
IPA_ONSETS: dict[str, str] = {
    "p": "b", "pʰ": "p", "m": "m", "f": "f",
    "t": "d", "tʰ": "t", "n": "n", "l": "l",
    "k": "g", "kʰ": "k", "x": "h", "h": "h",
    "tɕ": "j", "tɕʰ": "q", "ɕ": "x", "ʨ": "j", "ʨʰ": "q",
    "ʈʂ": "zh", "ʈʂʰ": "ch", "tʂ": "zh", "tʂʰ": "ch", "ʂ": "sh", "ʐ": "r", "ɻ": "r",
    "ts": "z", "tsʰ": "c", "ʦ": "z", "ʦʰ": "c", "s": "s",
    "ʔ": "", "ŋ": "",
    "ɲ": "n", "ʎ": "l",  # palatal allophones before i/j
}
_PALATAL_ONSETS = frozenset({"ɲ", "ʎ"})
_ALVEOLO_PALATAL = frozenset({"j", "q", "x"})
_GLIDES = frozenset({"j", "w", "ɥ"})

#: IPA nucleus spellings → the canonical nucleus used in :data:`IPA_RHYMES`.
IPA_NUCLEI: dict[str, str] = {
    "a": "a", "ɑ": "a", "æ": "a", "e": "e", "ɛ": "ɛ", "ə": "ə", "ɤ": "ə", "o": "o", "ɔ": "o",
    "i": "i", "u": "u", "ʊ": "u", "y": "y",
    "ai": "ai", "aj": "ai", "aɪ": "ai", "au": "au", "aw": "au", "aʊ": "au",
    "ei": "ei", "ej": "ei", "eɪ": "ei", "ou": "ou", "ow": "ou", "oʊ": "ou", "əu": "ou",
    "əw": "ou",
    "z̩": "z̩", "ɹ̩": "z̩", "ɿ": "z̩", "ʐ̩": "ʐ̩", "ɻ̩": "ʐ̩", "ʅ": "ʐ̩", "ɨ": "ɨ",
    "m̩": "m̩", "n̩": "n̩", "ŋ̍": "ŋ̍", "ŋ̩": "ŋ̍",
    "ɚ": "er", "ə˞": "er", "ɑ˞": "er",
}
# A coda glide joins the vowel before it into a diphthong nucleus.
_DIPHTHONGS = {("a", "j"): "ai", ("a", "w"): "au", ("e", "j"): "ei", ("ə", "j"): "ei",
               ("o", "w"): "ou", ("ə", "w"): "ou"}
_TONELESS_GLIDE_VOWELS = {"i": "j", "ɪ": "j", "u": "w", "ʊ": "w", "o": "w"}

#: (medial, canonical nucleus, coda) → final. ``"o*"``: ``o`` after b/p/m/f, else ``e``;
#: ``"uo*"``: ``o`` after b/p/m/f, else ``uo``; ``"ɨ*"``: ``ii`` after z/c/s, ``iii`` after
#: zh/ch/sh/r, else ``i``.
IPA_RHYMES: dict[tuple[str, str, str], str] = {
    ("", "a", ""): "a", ("", "a", "n"): "an", ("", "a", "ŋ"): "ang",
    ("", "ai", ""): "ai", ("", "au", ""): "ao",
    ("", "o", ""): "o*", ("", "o", "ŋ"): "eng", ("", "ou", ""): "ou",
    ("", "ə", ""): "e", ("", "ə", "n"): "en", ("", "ə", "ŋ"): "eng",
    ("", "e", ""): "e", ("", "e", "n"): "en", ("", "e", "ŋ"): "eng", ("", "ei", ""): "ei",
    ("", "ɛ", ""): "eh", ("", "er", ""): "er",
    ("", "i", ""): "i", ("", "i", "n"): "in", ("", "i", "ŋ"): "ing",
    ("", "u", ""): "u", ("", "u", "ŋ"): "ong",
    ("", "y", ""): "v", ("", "y", "n"): "vn",
    ("", "z̩", ""): "ii", ("", "ʐ̩", ""): "iii", ("", "ɨ", ""): "ɨ*",
    ("", "m̩", ""): "en", ("", "n̩", ""): "en", ("", "ŋ̍", ""): "eng",
    ("j", "a", ""): "ia", ("j", "a", "n"): "ian", ("j", "e", "n"): "ian",
    ("j", "ɛ", "n"): "ian", ("j", "a", "ŋ"): "iang", ("j", "au", ""): "iao",
    ("j", "e", ""): "ie", ("j", "ɛ", ""): "ie", ("j", "ou", ""): "iou", ("j", "o", ""): "iou",
    ("j", "u", "ŋ"): "iong", ("j", "o", "ŋ"): "iong",
    ("w", "a", ""): "ua", ("w", "ai", ""): "uai", ("w", "a", "n"): "uan",
    ("w", "a", "ŋ"): "uang", ("w", "o", ""): "uo*", ("w", "ə", ""): "uo",
    ("w", "ei", ""): "uei", ("w", "ə", "n"): "uen",
    ("w", "e", "n"): "uen", ("w", "ə", "ŋ"): "ueng", ("w", "o", "ŋ"): "ueng",
    ("ɥ", "e", ""): "ve", ("ɥ", "ɛ", ""): "ve", ("ɥ", "e", "n"): "van",
    ("ɥ", "ɛ", "n"): "van", ("ɥ", "a", "n"): "van", ("ɥ", "ə", "n"): "vn",
    ("ɥ", "u", "ŋ"): "iong",
}
_LABIALS = frozenset({"b", "p", "m", "f"})

_TONE_LETTER_DIGITS = {"˥": "5", "˦": "4", "˧": "3", "˨": "2", "˩": "1"}
_CHAO_TONES = {"55": 1, "5": 1, "44": 1, "35": 2, "24": 2, "25": 2, "34": 2, "214": 3, "213": 3,
               "212": 3, "21": 3, "211": 3, "51": 4, "53": 4, "52": 4, "41": 4, "42": 4}
_IPA_TONE_RE = re.compile(r"^(.*?)([˥˦˧˨˩]+|[0-9]+)$")


@dataclass(frozen=True)
class _IpaPhone:
    base: str
    tone: int | None
    phone: PhoneLabel


def _parse_ipa(phone: PhoneLabel) -> _IpaPhone:
    text = clean_label(phone.label)
    tone = None
    match = _IPA_TONE_RE.match(text)
    if match and match.group(1):
        marks = match.group(2)
        if marks.isdigit() and len(marks) == 1:
            if "1" <= marks <= "5":
                text, tone = match.group(1), int(marks)
        else:
            contour = "".join(_TONE_LETTER_DIGITS.get(ch, ch) for ch in marks)
            text, tone = match.group(1), _CHAO_TONES.get(contour, 5 if len(contour) == 1 else None)
    return _IpaPhone(text, tone, phone)


def _onset(base: str) -> tuple[str, str] | None:
    """(initial, implied medial) of an onset consonant, or None if ``base`` is not one."""
    medial = "j" if "ʲ" in base else "w" if "ʷ" in base else ""
    core = base.replace("ʲ", "").replace("ʷ", "")  # kʷʰ and kʰʷ both become kʰ
    if core not in IPA_ONSETS:
        return None
    initial = IPA_ONSETS[core]
    if core in _PALATAL_ONSETS:
        medial = "j"
    if medial == "w" and initial in _ALVEOLO_PALATAL:
        medial = "ɥ"
    return initial, medial


def _is_nucleus(p: _IpaPhone) -> bool:
    return p.base in IPA_NUCLEI


def ipa_phones_to_units(run: Sequence[PhoneLabel], inventory: Language) -> list[TimedUnit]:
    """Timed units of a run of non-silent MFA IPA phones, regrouped into syllables (see the
    module docstring).

    Parameters
    ----------
    run : sequence of PhoneLabel
        Checked phones in time order, no silence among them; one word's phones when the
        alignment has words (a syllable never spans two runs).
    inventory : Language
        The Mandarin inventory.

    Raises
    ------
    PhoneLabelError
        For a label that is not an IPA phone, or phones that form no Mandarin syllable.
    """
    phones = [_parse_ipa(p) for p in run]
    for p in phones:
        if not (_is_nucleus(p) or p.base in _GLIDES or _onset(p.base) is not None):
            raise PhoneLabelError(
                f"unknown Mandarin phone label {p.phone.label!r}: expected an MFA IPA phone "
                "(consonants such as tɕ tɕʰ ɕ ʈʂ ʂ ʐ ts s p pʰ t k x m n l ŋ ʔ, glides j w ɥ, "
                "vowels such as a e ə o i u y z̩ ʐ̩ with tone marks like a˥˩) or pinyin "
                "(zh, e4) throughout the tier", p.phone)
    units: list[TimedUnit] = []
    model = DurationModel("zh")
    n = len(phones)
    i = 0

    def vowel_or_glide_at(k: int) -> bool:
        return k < n and (_is_nucleus(phones[k]) or phones[k].base in _GLIDES)

    while i < n:
        first = i
        onset = None
        if not _is_nucleus(phones[i]) and phones[i].base not in _GLIDES:
            if not vowel_or_glide_at(i + 1):
                raise PhoneLabelError(
                    f"the consonant {phones[i].phone.label!r} is not followed by a vowel, so it "
                    "does not start a Mandarin syllable", phones[i].phone)
            onset = phones[i]
            i += 1
        medial = None
        if phones[i].base in _GLIDES:
            if not (i + 1 < n and _is_nucleus(phones[i + 1])):
                raise PhoneLabelError(
                    f"the glide {phones[i].phone.label!r} is not followed by a vowel",
                    phones[i].phone)
            medial = phones[i]
            i += 1
        nucleus = phones[i]
        i += 1
        coda = ""
        coda_phone = None
        if i < n:
            b = phones[i].base
            if b == "ŋ" and not vowel_or_glide_at(i + 1):
                coda, coda_phone = "ŋ", phones[i]
            elif b == "n" and not (i + 1 < n and _is_nucleus(phones[i + 1])):
                # before a glide n is taken as a coda: "a n w o" is an wo, not a nuo (about
                # twice as frequent in Mandarin text); a words tier settles it between words
                coda, coda_phone = "n", phones[i]
            elif b in ("j", "w") and not (i + 1 < n and _is_nucleus(phones[i + 1])):
                coda, coda_phone = b, phones[i]
            elif (b in _TONELESS_GLIDE_VOWELS and phones[i].tone is None
                  and nucleus.tone is not None):
                coda, coda_phone = _TONELESS_GLIDE_VOWELS[b], phones[i]
            if coda_phone is not None:
                i += 1
        rhotic = None
        if i < n and phones[i].base == "ɻ" and not vowel_or_glide_at(i + 1):
            rhotic = phones[i]
            i += 1
        units.extend(_ipa_syllable(inventory, model, onset, medial, nucleus, coda, rhotic,
                                   phones[first:i]))
    return units


def _ipa_syllable(inventory: Language, model: DurationModel, onset: _IpaPhone | None,
                  medial: _IpaPhone | None, nucleus: _IpaPhone, coda: str,
                  rhotic: _IpaPhone | None, syllable: Sequence[_IpaPhone]) -> list[TimedUnit]:
    initial, implied = ("", "") if onset is None else _onset(onset.base) or ("", "")
    vowel = IPA_NUCLEI[nucleus.base]
    glide = medial.base if medial is not None else implied
    if medial is None and (
        (implied in ("j", "ɥ") and vowel in ("i", "y")) or (implied == "w" and vowel == "u")
    ):
        glide = ""
    if (vowel, coda) in _DIPHTHONGS:
        vowel, coda = _DIPHTHONGS[vowel, coda], ""
    spelled = " ".join(p.phone.label for p in syllable)
    first, last = syllable[0].phone, syllable[-1].phone
    if first.line is not None:
        where = (f"lines {first.line}–{last.line}" if first.line != last.line
                 else f"line {first.line}")
    else:
        where = (f"intervals {first.number}–{last.number}" if first.number != last.number
                 else f"interval {first.number}")
    final = IPA_RHYMES.get((glide, vowel, coda))
    if final is None:
        raise PhoneLabelError(f"the phones {spelled!r} ({where}) do not form a Mandarin syllable "
                              "that this reader knows (see IPA_RHYMES in unitsel.text.phones_zh)",
                              first)
    if final == "o*":
        final = "o" if initial in _LABIALS else "e"
    elif final == "uo*":
        final = "o" if initial in _LABIALS else "uo"
    elif final == "ɨ*":
        final = "ii" if initial in _ZCS else "iii" if initial in _RETROFLEX else "i"
    elif final == "i" and initial in _ZCS:
        final = "ii"
    elif final == "i" and initial in _RETROFLEX:
        final = "iii"
    tone = nucleus.tone
    start, end = first.start, last.end
    final_start = onset.phone.end if onset is not None and initial else start
    final_end = end
    labels_er: list[TimedUnit] = []
    if rhotic is not None:
        if not initial and glide == "" and final in ("e", "o", "er"):
            final = "er"
        else:
            final_end = rhotic.phone.start
            labels_er = [Utterance.make_unit(inventory, "er", rhotic.phone.start, end,
                                             None if tone is None else 5)]
    units: list[TimedUnit] = []
    implied_initial = ""
    if not initial:
        if vowel == "ʐ̩":
            implied_initial = "r"  # 日 as MFA writes it: the syllabic ʐ̩ alone
        elif vowel == "m̩":
            implied_initial = "m"  # 呣: lips closed, as parse_syllable reads "m"
    if implied_initial:
        (a0, a1), (b0, b1) = model.split([implied_initial, final], final_start, final_end)
        units.append(Utterance.make_unit(inventory, implied_initial, a0, a1))
        units.append(Utterance.make_unit(inventory, final, b0, b1, tone))
    else:
        if initial:
            units.append(Utterance.make_unit(inventory, initial, onset.phone.start,
                                             onset.phone.end))
        units.append(Utterance.make_unit(inventory, final, final_start, final_end, tone))
    return units + labels_er


__all__ = [
    "IPA_NUCLEI",
    "IPA_ONSETS",
    "IPA_RHYMES",
    "PHONE_SETS",
    "detect_mandarin_phone_set",
    "ipa_phones_to_units",
    "pinyin_phones_to_units",
]
