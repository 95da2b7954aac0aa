"""Prototype mouth shapes of the static viseme classes and every unit's default shape feature
(DESIGN.md §3–4): the data the default confusion trees are clustered from.

Each class has a prototype mouth shape, eight values in [0, 1] (:data:`MOUTH_FEATURES`); a
unit's feature vector (:func:`default_features`) is its class sequence (``UnitInfo.sequence``,
e.g. ``ia`` = (14, 8)) resampled by linear interpolation to three positions (start, middle, end)
and concatenated, so a single-class unit holds its shape throughout and a compound final sits
between its component vowels. Units of one class have identical vectors.

Prototype mouth shapes. Columns: jaw opening, lip opening (vertical aperture), lip width
(0 pursed, 0.5 rest, 1 spread), rounding/protrusion, lip closure (1 lips pressed together),
labiodental contact (lower lip on upper teeth), teeth visible, tongue visible.

Mandarin, the seed's 20 classes:

==  ==================  ====  ====  =====  =====  =====  =====  =====  ======  ===========
id  units               jaw   lips  width  round  close  labio  teeth  tongue  reasoning
==  ==================  ====  ====  =====  =====  =====  =====  =====  ======  ===========
0   neutral (sil)       0.10  0.05  0.50   0.10   0.60   0      0      0       relaxed lips
                                                                               lightly
                                                                               together
1   b p m               0.15  0     0.50   0.10   1      0      0      0       lips must
                                                                               close
2   f                   0.15  0.10  0.50   0      0      1      0.60   0       lower lip on
                                                                               upper teeth
3   d t n l             0.30  0.30  0.55   0.05   0      0      0.50   0.30    tongue tip at
                                                                               the ridge,
                                                                               lips free
4   g k h               0.35  0.30  0.50   0.05   0      0      0.40   0       tongue back,
                                                                               lips free
5   j q x               0.15  0.15  0.75   0.10   0      0      0.80   0.10    spread, teeth
                                                                               near closed
6   zh ch sh r          0.20  0.20  0.40   0.50   0      0      0.50   0.10    retroflex,
                                                                               slight
                                                                               protrusion
7   z c s               0.10  0.10  0.70   0.05   0      0      0.90   0.10    teeth together
                                                                               and visible
8   a ang               1     1     0.60   0      0      0      0.30   0.20    widest open
9   ai an               0.80  0.75  0.70   0      0      0      0.40   0.20    open, spreading
10  ao                  0.80  0.75  0.40   0.45   0      0      0.20   0.10    open, rounding
11  e eng               0.45  0.40  0.60   0.05   0      0      0.40   0.10    mid, unrounded
12  ei en               0.35  0.30  0.70   0      0      0      0.50   0.10    mid-close,
                                                                               spread
13  er                  0.40  0.35  0.45   0.30   0      0      0.40   0.20    mid, curled
                                                                               tongue
14  i, -i after z/c/s   0.10  0.15  0.90   0      0      0      0.70   0       close, widest
                                                                               spread
15  o                   0.50  0.45  0.25   0.80   0      0      0.10   0       mid, rounded
16  ou                  0.40  0.35  0.25   0.75   0      0      0.10   0       mid, rounded
17  u                   0.15  0.10  0.10   1      0      0      0      0       close, most
                                                                               rounded
18  ü                   0.10  0.10  0.15   0.90   0      0      0.10   0       close, rounded
19  -i after zh/ch/sh/r 0.20  0.20  0.50   0.30   0      0      0.50   0.10    like zh ch sh
                                                                               r, less round
==  ==================  ====  ====  =====  =====  =====  =====  =====  ======  ===========

English, the 11 Jeffers & Barley classes plus silence (``unitsel.text.inventory``):

==  =======================  ====  ====  =====  =====  =====  =====  =====  ======
id  units                    jaw   lips  width  round  close  labio  teeth  tongue
==  =======================  ====  ====  =====  =====  =====  =====  =====  ======
0   neutral (sil)            0.10  0.05  0.50   0.10   0.60   0      0      0
1   f v                      0.15  0.10  0.50   0      0      1      0.60   0
2   er ow r w uh uw          0.25  0.20  0.20   0.85   0      0      0.10   0
3   b p m                    0.15  0     0.50   0.10   1      0      0      0
4   aw                       0.75  0.70  0.40   0.45   0      0      0.20   0.10
5   dh th                    0.20  0.20  0.55   0      0      0      0.80   1
6   ch jh sh zh              0.20  0.25  0.35   0.60   0      0      0.60   0
7   oy ao                    0.60  0.55  0.30   0.70   0      0      0.10   0
8   s z                      0.10  0.10  0.70   0.05   0      0      0.90   0.10
9   aa ae ah ay eh ey ih     0.55  0.50  0.70   0      0      0      0.50   0.10
    iy y
10  d l n t                  0.30  0.30  0.55   0.05   0      0      0.50   0.30
11  g k ng hh                0.35  0.30  0.50   0.05   0      0      0.40   0
==  =======================  ====  ====  =====  =====  =====  =====  =====  ======

Reasoning for English as for Mandarin: 1 labiodental, 2 rounded and protruded (w, r, the
back rounded vowels and r-coloured er), 3 bilabial closure, 4 an open vowel closing to round
(as Mandarin ao), 5 the tongue tip between the teeth, 6 protruded post-alveolars, 7 open
rounded, 8 teeth together (as z c s), 9 the broad unrounded-vowel class (prototype in the
middle of its range, from open aa to spread iy), 10 and 11 tongue-only consonants (as
Mandarin d t n l and g k h). Class 4 is listed for completeness: ``AW`` moves 9 → 2 and
diphthongs use their sequence.
"""

from __future__ import annotations

import numpy as np

from unitsel.text.inventory import get_language

#: Names of the prototype mouth-shape features, in vector order (values in [0, 1]).
MOUTH_FEATURES = (
    "jaw_opening",
    "lip_opening",
    "lip_width",
    "rounding",
    "lip_closure",
    "labiodental",
    "teeth_visible",
    "tongue_visible",
)

#: Positions a unit's class sequence is resampled to (start, middle, end).
SEQUENCE_POSITIONS = 3

_NEUTRAL = (0.10, 0.05, 0.50, 0.10, 0.60, 0.0, 0.0, 0.0)
_BILABIAL = (0.15, 0.0, 0.50, 0.10, 1.0, 0.0, 0.0, 0.0)
_LABIODENTAL = (0.15, 0.10, 0.50, 0.0, 0.0, 1.0, 0.60, 0.0)
_ALVEOLAR = (0.30, 0.30, 0.55, 0.05, 0.0, 0.0, 0.50, 0.30)
_VELAR = (0.35, 0.30, 0.50, 0.05, 0.0, 0.0, 0.40, 0.0)
_SIBILANT = (0.10, 0.10, 0.70, 0.05, 0.0, 0.0, 0.90, 0.10)
_OPEN_ROUNDING = (0.80, 0.75, 0.40, 0.45, 0.0, 0.0, 0.20, 0.10)

#: Prototype mouth shape of each Mandarin viseme class (table in the module docstring).
ZH_VISEME_PROTOTYPES: dict[int, tuple[float, ...]] = {
    0: _NEUTRAL,
    1: _BILABIAL,
    2: _LABIODENTAL,
    3: _ALVEOLAR,
    4: _VELAR,
    5: (0.15, 0.15, 0.75, 0.10, 0.0, 0.0, 0.80, 0.10),
    6: (0.20, 0.20, 0.40, 0.50, 0.0, 0.0, 0.50, 0.10),
    7: _SIBILANT,
    8: (1.0, 1.0, 0.60, 0.0, 0.0, 0.0, 0.30, 0.20),
    9: (0.80, 0.75, 0.70, 0.0, 0.0, 0.0, 0.40, 0.20),
    10: _OPEN_ROUNDING,
    11: (0.45, 0.40, 0.60, 0.05, 0.0, 0.0, 0.40, 0.10),
    12: (0.35, 0.30, 0.70, 0.0, 0.0, 0.0, 0.50, 0.10),
    13: (0.40, 0.35, 0.45, 0.30, 0.0, 0.0, 0.40, 0.20),
    14: (0.10, 0.15, 0.90, 0.0, 0.0, 0.0, 0.70, 0.0),
    15: (0.50, 0.45, 0.25, 0.80, 0.0, 0.0, 0.10, 0.0),
    16: (0.40, 0.35, 0.25, 0.75, 0.0, 0.0, 0.10, 0.0),
    17: (0.15, 0.10, 0.10, 1.0, 0.0, 0.0, 0.0, 0.0),
    18: (0.10, 0.10, 0.15, 0.90, 0.0, 0.0, 0.10, 0.0),
    19: (0.20, 0.20, 0.50, 0.30, 0.0, 0.0, 0.50, 0.10),
}

#: Prototype mouth shape of each English (Jeffers & Barley) viseme class.
EN_VISEME_PROTOTYPES: dict[int, tuple[float, ...]] = {
    0: _NEUTRAL,
    1: _LABIODENTAL,
    2: (0.25, 0.20, 0.20, 0.85, 0.0, 0.0, 0.10, 0.0),
    3: _BILABIAL,
    4: (0.75, 0.70, 0.40, 0.45, 0.0, 0.0, 0.20, 0.10),
    5: (0.20, 0.20, 0.55, 0.0, 0.0, 0.0, 0.80, 1.0),
    6: (0.20, 0.25, 0.35, 0.60, 0.0, 0.0, 0.60, 0.0),
    7: (0.60, 0.55, 0.30, 0.70, 0.0, 0.0, 0.10, 0.0),
    8: _SIBILANT,
    9: (0.55, 0.50, 0.70, 0.0, 0.0, 0.0, 0.50, 0.10),
    10: _ALVEOLAR,
    11: _VELAR,
}

VISEME_PROTOTYPES = {"zh": ZH_VISEME_PROTOTYPES, "en": EN_VISEME_PROTOTYPES}


def _resample(prototypes: np.ndarray, positions: int = SEQUENCE_POSITIONS) -> np.ndarray:
    """Linear interpolation of a (L, m) class sequence to (positions, m)."""
    if len(prototypes) == 1:
        return np.repeat(prototypes, positions, axis=0)
    src = np.linspace(0.0, 1.0, len(prototypes))
    dst = np.linspace(0.0, 1.0, positions)
    return np.stack([np.interp(dst, src, column) for column in prototypes.T], axis=1)


def default_features(language: str) -> dict[str, np.ndarray]:
    """Each unit's default shape feature: its class sequence resampled to start/middle/end.

    Returns
    -------
    dict of str to ndarray, shape (SEQUENCE_POSITIONS * len(MOUTH_FEATURES),)
    """
    inventory = get_language(language)
    prototypes = VISEME_PROTOTYPES[inventory.code]
    features = {}
    for label, info in inventory.units.items():
        sequence = np.array([prototypes[c] for c in info.sequence], dtype=np.float64)
        features[label] = _resample(sequence).ravel()
    return features


__all__ = [
    "EN_VISEME_PROTOTYPES",
    "MOUTH_FEATURES",
    "SEQUENCE_POSITIONS",
    "VISEME_PROTOTYPES",
    "ZH_VISEME_PROTOTYPES",
    "default_features",
]
