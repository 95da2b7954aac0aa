"""Unit inventories, unit kinds, static viseme classes and default hardness (DESIGN.md §3, §4).

Two languages:

``zh``
    Mandarin initials and finals. Labels are pinyin spellings with ``v`` for ü (as pypinyin and
    charsiu write it), ``eh`` for ê, and the two apical vowels that pinyin writes as "i" kept
    apart with charsiu's names: ``ii`` is the -i after z/c/s ([ɿ]) and ``iii`` the -i after
    zh/ch/sh/r ([ʅ]). Viseme classes are the seed's 20 static classes (DESIGN.md §3).
``en``
    ARPAbet phonemes (39, stress stripped) with the 11 viseme classes of Jeffers & Barley
    (J. Jeffers and M. Barley, *Speechreading (Lipreading)*, C. C. Thomas, 1971), in the
    phoneme-to-viseme form tabulated by L. Cappelletta and N. Harte, "Phoneme-to-viseme mapping
    for visual speech recognition", ICPRAM 2012, Table 2; class 0 is silence.

``sil`` is a unit of both languages (viseme class 0, neutral mouth).

Default hardness H(u) ∈ [0, 1] encodes DESIGN.md §4: bilabials must close the lips (hardest),
labiodentals put lip on teeth, rounded vowels round, tongue-only consonants (g k h, d t n l) are
soft. A corpus re-estimates them (``unitsel.select.hardness.estimate_hardness``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

SIL = "sil"


class UnitKind(StrEnum):
    """What kind of unit a label is."""

    INITIAL = "initial"
    FINAL = "final"
    CONSONANT = "consonant"
    VOWEL = "vowel"
    SIL = "sil"


@dataclass(frozen=True)
class UnitInfo:
    """Static knowledge about one unit label.

    Attributes
    ----------
    label : str
        The unit's name in the inventory.
    kind : UnitKind
        Initial/final (zh), consonant/vowel (en), or sil.
    viseme : int
        Static viseme class id (0 = neutral/silence).
    hardness : float
        Default hardness H(u) (DESIGN.md §4).
    sequence : tuple of int
        The viseme classes a compound final moves through (i→a for ``ia``); a single class for
        every other unit. Used as the shape feature of default confusion trees.
    tree : str
        Which confusion tree the unit belongs to: ``initials``/``finals`` (zh) or
        ``consonants``/``vowels`` (en). ``sil`` lives in the finals/vowels tree.
    """

    label: str
    kind: UnitKind
    viseme: int
    hardness: float
    sequence: tuple[int, ...]
    tree: str


@dataclass(frozen=True)
class Language:
    """A unit inventory with its viseme classes."""

    code: str
    name: str
    units: dict[str, UnitInfo]
    viseme_names: dict[int, str]
    trees: tuple[str, str]

    def __contains__(self, label: object) -> bool:
        return label in self.units

    def info(self, label: str) -> UnitInfo:
        """The :class:`UnitInfo` of ``label``; ``KeyError`` names the label if unknown."""
        try:
            return self.units[label]
        except KeyError:
            raise KeyError(f"{label!r} is not a unit of the {self.name} inventory") from None

    def labels(self, tree: str | None = None) -> list[str]:
        """All labels, or those of one confusion tree, in inventory order."""
        return [u.label for u in self.units.values() if tree is None or u.tree == tree]


# --- Mandarin -------------------------------------------------------------------------------

ZH_VISEME_NAMES = {
    0: "neutral", 1: "b p m", 2: "f", 3: "d t n l", 4: "g k h", 5: "j q x", 6: "zh ch sh r",
    7: "z c s", 8: "a ang", 9: "ai an", 10: "ao", 11: "e eng", 12: "ei en", 13: "er",
    14: "i, -i after z/c/s", 15: "o", 16: "ou", 17: "u", 18: "ü", 19: "-i after zh/ch/sh/r",
}

ZH_INITIALS = ("b", "p", "m", "f", "d", "t", "n", "l", "g", "k", "h", "j", "q", "x",
               "zh", "ch", "sh", "r", "z", "c", "s")

# initial -> (viseme class, default hardness)
_ZH_INITIAL_CLASSES = {
    "b": (1, 0.95), "p": (1, 0.95), "m": (1, 0.95),
    "f": (2, 0.85),
    "d": (3, 0.25), "t": (3, 0.25), "n": (3, 0.25), "l": (3, 0.25),
    "g": (4, 0.10), "k": (4, 0.10), "h": (4, 0.10),
    "j": (5, 0.45), "q": (5, 0.45), "x": (5, 0.45),
    "zh": (6, 0.55), "ch": (6, 0.55), "sh": (6, 0.55), "r": (6, 0.55),
    "z": (7, 0.45), "c": (7, 0.45), "s": (7, 0.45),
}

# Default hardness of a final by its static (main-vowel) class: open, spread and rounded vowels
# dictate the lips more than the mid vowels e/ei/en.
_ZH_FINAL_CLASS_HARDNESS = {
    8: 0.70, 9: 0.55, 10: 0.65, 11: 0.40, 12: 0.40, 13: 0.50, 14: 0.60,
    15: 0.70, 16: 0.70, 17: 0.80, 18: 0.80, 19: 0.50,
}

# final -> (static class = class of the main vowel, sequence of classes it moves through)
ZH_FINAL_CLASSES: dict[str, tuple[int, tuple[int, ...]]] = {
    "a": (8, (8,)), "o": (15, (15,)), "e": (11, (11,)), "eh": (12, (12,)),
    "ai": (9, (9,)), "ei": (12, (12,)), "ao": (10, (10,)), "ou": (16, (16,)),
    "an": (9, (9,)), "en": (12, (12,)), "ang": (8, (8,)), "eng": (11, (11,)),
    "ong": (15, (15, 17)), "er": (13, (13,)),
    "i": (14, (14,)), "ia": (8, (14, 8)), "ie": (12, (14, 12)), "iao": (10, (14, 8, 15)),
    "iou": (16, (14, 16)), "ian": (9, (14, 9)), "in": (14, (14,)), "iang": (8, (14, 8)),
    "ing": (14, (14,)), "iong": (15, (18, 15)),
    "u": (17, (17,)), "ua": (8, (17, 8)), "uo": (15, (17, 15)), "uai": (9, (17, 9)),
    "uei": (12, (17, 12)), "uan": (9, (17, 9)), "uen": (12, (17, 12)), "uang": (8, (17, 8)),
    "ueng": (11, (17, 11)),
    "v": (18, (18,)), "ve": (12, (18, 12)), "van": (9, (18, 9)), "vn": (18, (18,)),
    "ii": (14, (14,)), "iii": (19, (19,)),
}
ZH_FINALS = tuple(ZH_FINAL_CLASSES)


def _zh_units() -> dict[str, UnitInfo]:
    units: dict[str, UnitInfo] = {}
    for label, (viseme, hardness) in _ZH_INITIAL_CLASSES.items():
        units[label] = UnitInfo(label, UnitKind.INITIAL, viseme, hardness, (viseme,), "initials")
    for label, (viseme, sequence) in ZH_FINAL_CLASSES.items():
        # A medial u/ü rounds the lips at the start of the final: at least as hard as rounding.
        hardness = _ZH_FINAL_CLASS_HARDNESS[viseme]
        if sequence[0] in (17, 18):
            hardness = max(hardness, 0.70)
        units[label] = UnitInfo(label, UnitKind.FINAL, viseme, hardness, sequence, "finals")
    units[SIL] = UnitInfo(SIL, UnitKind.SIL, 0, 0.40, (0,), "finals")
    return units


# --- English --------------------------------------------------------------------------------

EN_VISEME_NAMES = {
    0: "neutral", 1: "f v", 2: "er ow r w uh uw", 3: "b p m", 4: "aw", 5: "dh th",
    6: "ch jh sh zh", 7: "oy ao", 8: "s z", 9: "aa ae ah ay eh ey ih iy y", 10: "d l n t",
    11: "g k ng hh",
}

EN_VOWELS = ("AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW", "OY",
             "UH", "UW")
EN_CONSONANTS = ("B", "CH", "D", "DH", "F", "G", "HH", "JH", "K", "L", "M", "N", "NG", "P",
                 "R", "S", "SH", "T", "TH", "V", "W", "Y", "Z", "ZH")

_EN_CLASSES = {  # Jeffers & Barley (1971) via Cappelletta & Harte (2012)
    "F": 1, "V": 1,
    "ER": 2, "OW": 2, "R": 2, "W": 2, "UH": 2, "UW": 2,
    "B": 3, "P": 3, "M": 3,
    "AW": 4,
    "DH": 5, "TH": 5,
    "CH": 6, "JH": 6, "SH": 6, "ZH": 6,
    "OY": 7, "AO": 7,
    "S": 8, "Z": 8,
    "AA": 9, "AE": 9, "AH": 9, "AY": 9, "EH": 9, "EY": 9, "IH": 9, "IY": 9, "Y": 9,
    "D": 10, "L": 10, "N": 10, "T": 10,
    "G": 11, "K": 11, "NG": 11, "HH": 11,
}
_EN_CLASS_HARDNESS = {1: 0.85, 2: 0.75, 3: 0.95, 4: 0.60, 5: 0.60, 6: 0.60, 7: 0.65, 8: 0.40,
                      9: 0.45, 10: 0.25, 11: 0.10}

# Diphthongs move through two classes (shape features of the default vowel tree).
_EN_SEQUENCES = {"AW": (9, 2), "AY": (9, 9), "EY": (9, 9), "OY": (7, 9), "OW": (7, 2)}


def _en_units() -> dict[str, UnitInfo]:
    units: dict[str, UnitInfo] = {}
    for label in EN_CONSONANTS + EN_VOWELS:
        viseme = _EN_CLASSES[label]
        vowel = label in EN_VOWELS
        units[label] = UnitInfo(
            label,
            UnitKind.VOWEL if vowel else UnitKind.CONSONANT,
            viseme,
            _EN_CLASS_HARDNESS[viseme],
            _EN_SEQUENCES.get(label, (viseme,)),
            "vowels" if vowel else "consonants",
        )
    units[SIL] = UnitInfo(SIL, UnitKind.SIL, 0, 0.40, (0,), "vowels")
    return units


MANDARIN = Language("zh", "Mandarin", _zh_units(), ZH_VISEME_NAMES, ("initials", "finals"))
ENGLISH = Language("en", "English", _en_units(), EN_VISEME_NAMES, ("consonants", "vowels"))
LANGUAGES = {"zh": MANDARIN, "en": ENGLISH}


def get_language(code: str) -> Language:
    """The inventory for ``code`` (``"zh"`` or ``"en"``)."""
    try:
        return LANGUAGES[code]
    except KeyError:
        raise ValueError(f"unknown language {code!r}: use one of {', '.join(LANGUAGES)}") from None
