"""English aligner phone labels → our ARPAbet units (DESIGN.md §3).

The alignment readers (:func:`unitsel.alignment.intervals.phones_to_units`) hand each run of
non-silent English phones to :func:`english_phones_to_units`; a label that is not an English
phone raises :class:`~unitsel.text.phone_labels.PhoneLabelError` naming the phone.

ARPAbet with stress digits (MFA ``english_us_arpa``, CMUdict): the digit is dropped, case is
ignored, and the TIMIT-style variants AX AXR IX UX EL EM EN NX ENG DX HV Q map to AH ER IH UW L
M N N NG T HH HH. MFA ``english_mfa`` / ``english_us_mfa`` IPA phones map to ARPAbet by
:data:`IPA_TO_ARPABET` (after removing tie bars; if a phone is not listed, its length,
aspiration, palatalisation, labialisation, dental, syllabic and nasal marks are dropped and it
is looked up again). Flaps ``ɾ`` are T (as CMUdict writes "butter"), a nasal flap ``ɾ̃`` is N,
the glottal stop ``ʔ`` is HH (no oral articulation of its own). ARPAbet and IPA labels are told
apart per label.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from unitsel.text.inventory import Language, get_language
from unitsel.text.phone_labels import PhoneLabel, PhoneLabelError, clean_label
from unitsel.text.utterance import TimedUnit, Utterance

_ARPABET_RE = re.compile(r"^([A-Za-z]+)[0-2]?$")

#: TIMIT-style ARPAbet variants → the 39 CMUdict phonemes.
ARPABET_ALIASES = {"AX": "AH", "AXR": "ER", "IX": "IH", "UX": "UW", "EL": "L", "EM": "M",
                   "EN": "N", "NX": "N", "ENG": "NG", "DX": "T", "HV": "HH", "Q": "HH"}

#: MFA ``english_mfa`` / ``english_us_mfa`` IPA phones → ARPAbet.
IPA_TO_ARPABET: dict[str, str] = {
    # consonants
    "b": "B", "c": "K", "ç": "HH", "d": "D", "ɖ": "D", "dʒ": "JH", "ʤ": "JH", "f": "F",
    "ɡ": "G", "g": "G", "ɟ": "G", "h": "HH", "ɦ": "HH", "j": "Y", "k": "K", "kp": "P",
    "l": "L", "ɫ": "L", "ʎ": "L", "m": "M", "ɱ": "M", "n": "N", "ɲ": "N", "ŋ": "NG",
    "p": "P", "ɹ": "R", "r": "R", "ɻ": "R", "s": "S", "ʃ": "SH", "t": "T", "ʈ": "T",
    "tʃ": "CH", "ʧ": "CH", "θ": "TH", "ð": "DH", "v": "V", "ʋ": "V", "w": "W", "ʍ": "W",
    "z": "Z", "ʒ": "ZH", "ɾ": "T", "ɾ̃": "N", "ʔ": "HH",
    # vowels
    "i": "IY", "iː": "IY", "ɪ": "IH", "e": "EY", "eː": "EY", "ej": "EY", "eɪ": "EY",
    "ɛ": "EH", "ɛː": "EH", "æ": "AE", "a": "AA", "aː": "AA", "ɑ": "AA", "ɑː": "AA",
    "ɒ": "AA", "ɒː": "AA", "ɔ": "AO", "ɔː": "AO", "ɔj": "OY", "ɔɪ": "OY", "o": "OW",
    "oː": "OW", "ow": "OW", "oʊ": "OW", "əw": "OW", "əʊ": "OW", "ʊ": "UH", "u": "UW",
    "uː": "UW", "ʉ": "UW", "ʉː": "UW", "ə": "AH", "ɐ": "AH", "ʌ": "AH", "ɚ": "ER", "ɝ": "ER",
    "ɜ": "ER", "ɜː": "ER", "ɜ˞": "ER", "aj": "AY", "aɪ": "AY", "aw": "AW", "aʊ": "AW",
}
# Marks dropped when a phone is not in the table as written.
_ENGLISH_MODIFIERS = ("ː", "ˑ", "ʰ", "ʲ", "ʷ", "\u032a", "\u0329", "\u030d", "\u0303", "\u0325",
                      "\u02de")


def english_phone(label: str, inventory: Language | None = None) -> str | None:
    """The ARPAbet unit for an English ARPAbet or IPA phone label, or None if unknown."""
    inventory = inventory or get_language("en")
    text = clean_label(label)
    match = _ARPABET_RE.match(text)
    if match:
        arpa = match.group(1).upper()
        arpa = ARPABET_ALIASES.get(arpa, arpa)
        if arpa in inventory:
            return arpa
    if text in IPA_TO_ARPABET:
        return IPA_TO_ARPABET[text]
    bare = text
    for mark in _ENGLISH_MODIFIERS:
        bare = bare.replace(mark, "")
    return IPA_TO_ARPABET.get(bare)


def english_phones_to_units(run: Sequence[PhoneLabel], inventory: Language) -> list[TimedUnit]:
    """Timed units of a run of non-silent English phones, one unit per phone.

    Parameters
    ----------
    run : sequence of PhoneLabel
        Checked phones in time order, no silence among them.
    inventory : Language
        The English inventory.

    Raises
    ------
    PhoneLabelError
        For a label that is neither ARPAbet nor a known IPA phone (see :func:`english_phone`).
    """
    units = []
    for phone in run:
        arpa = english_phone(phone.label, inventory)
        if arpa is None:
            raise PhoneLabelError(
                f"unknown English phone label {phone.label!r}: expected ARPAbet (AH0, T, "
                "CMUdict style), an MFA IPA phone (ə, tʰ, ɹ) or a silence label (sil, sp, "
                "spn, empty)", phone)
        units.append(Utterance.make_unit(inventory, arpa, phone.start, phone.end))
    return units


__all__ = [
    "ARPABET_ALIASES",
    "IPA_TO_ARPABET",
    "english_phone",
    "english_phones_to_units",
]
