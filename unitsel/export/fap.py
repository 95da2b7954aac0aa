"""MPEG-4 facial animation parameters (FAPs) of the mouth, as an ASCII ``.fap`` file (DESIGN.md §1).

The FAPs (the seed's table, ISO/IEC 14496-2 Annex C)
    Each low-level FAP moves one feature point (FDP) of the face along one axis, away from the
    *neutral face* (mouth closed, lips in contact), in its own unit, with a positive direction
    fixed by the standard: open_jaw and the lower_t_* (top lip) FAPs are positive **down**, the
    raise_b_* (bottom lip) and raise_*_cornerlip FAPs positive **up**, stretch_l_* positive
    towards the face's own **left**, stretch_r_* towards its **right**. Directions and units
    checked against the FAP tables of Greta (``greta.tools.editors.aulibrary.Face``: per FDP the
    FAP, its sign and FAPU) and the FAP → axis table of Xface
    (``XFace::DeformableGeometry::prepareFAPLookup``). We write those derivable from the 20
    mouth landmarks (dlib numbering; canonical x points to the subject's left, y down):

    ===  ======================  =====  =============  ====  =====
    FAP  name                    FDP    landmark(s)    unit  +dir
    ===  ======================  =====  =============  ====  =====
    3    open_jaw                2.1    57 (see below) MNS   down
    4    lower_t_midlip          2.2    62             MNS   down
    5    raise_b_midlip          2.3    66             MNS   up
    6    stretch_l_cornerlip     2.4    64             MW    left
    7    stretch_r_cornerlip     2.5    60             MW    right
    8    lower_t_lip_lm          2.6    63             MNS   down
    9    lower_t_lip_rm          2.7    61             MNS   down
    10   raise_b_lip_lm          2.8    65             MNS   up
    11   raise_b_lip_rm          2.9    67             MNS   up
    12   raise_l_cornerlip       2.4    64             MNS   up
    13   raise_r_cornerlip       2.5    60             MNS   up
    51   lower_t_midlip_o        8.1    51             MNS   down
    52   raise_b_midlip_o        8.2    57             MNS   up
    53   stretch_l_cornerlip_o   8.3    54             MW    left
    54   stretch_r_cornerlip_o   8.4    48             MW    right
    55   lower_t_lip_lm_o        8.5    mean 52, 53    MNS   down
    56   lower_t_lip_rm_o        8.6    mean 49, 50    MNS   down
    57   raise_b_lip_lm_o        8.7    mean 55, 56    MNS   up
    58   raise_b_lip_rm_o        8.8    mean 58, 59    MNS   up
    59   raise_l_cornerlip_o     8.3    54             MNS   up
    60   raise_r_cornerlip_o     8.4    48             MNS   up
    ===  ======================  =====  =============  ====  =====

    (The seed's table spells #4 ``lower_t_lip`` and #7 ``stretch_r_conerlip``; these are the
    standard's names.) The outer lip FDPs 8.5–8.8 lie midway between a corner and the middle,
    where dlib has no point, so we take the mean of its two neighbours there.

Assumptions (what the mouth landmarks cannot give)
    * **open_jaw**: the chin (FDP 2.1) is not tracked. The standard says open_jaw "does not
      affect mouth opening" — the lip FAPs carry that — so we estimate the jaw by the lower
      outer lip midpoint 57, which rides on the lower incisors: ``open_jaw = max(0, Δy57) / MNS``
      (unidirectional, so never negative). The lip FAPs stay displacements from the neutral
      face, not from the jaw.
    * **Neutral face**: the coordinate-wise median mouth of the frames that fall in silence cues
      (label ``sil`` / class 0: the corpus's closed, relaxed mouth); when the track has no
      silence, its first frame. Neutral frames therefore give FAPs near 0.
      :func:`fap_values` accepts any other neutral mouth.
    * **FAPUs** (each 1/1024 of a neutral-face distance): ``MW0`` = mouth width, the x distance
      between the outer corners 48 and 54; ``MNS0`` = mouth–nose separation, from the nose base
      (dlib 33, FDP 9.15) down to the middle of the inner upper lip (62, FDP 2.2). The track
      holds only the mouth, so the nose base is taken from the canonical mean face
      (``unitsel.face.canonical.MEAN_SHAPE``): the canonical frame is fitted to the eyes and the
      nose bridge, which speech does not move.
    * Depth FAPs (thrust_jaw, push_*_lip) and the tongue need 3-D or the inside of the mouth:
      not written. Values are rounded to integers (FAPs are coded as integers).

File format (checked against the reader and writer of Xface, ``XFace::FAPFile::open`` and
``save`` in ``FapFile.cpp``, and the FAP parser of VREng in ``src/model/bap.cpp`` of
philippedax/vreng)
    A header line ``2.1 NAME FPS N_FRAMES``, then per frame a mask line of 68 flags (0/1, FAP 1
    first) and a value line: the frame number, counted **from 0** as both readers index it, then
    the values of the flagged FAPs in FAP order. A frame whose landmarks are missing (NaN) flags
    the FAPs it cannot give as 0. No comment lines (VREng does not skip them). NAME is the sound
    file's stem (``unitsel`` without audio); FPS is written as a plain number (Xface keeps its
    integer part).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unitsel.errors import UnitselError
from unitsel.export.base import Exporter
from unitsel.export.cues import frame_cues
from unitsel.export.options import CueOptions
from unitsel.export.track import MouthTrack
from unitsel.face.canonical import MEAN_SHAPE
from unitsel.text.inventory import SIL

N_FAPS = 68
FAPU_DIVISOR = 1024
NOSE_BASE = 33
FAP_VERSION = "2.1"


@dataclass(frozen=True)
class MouthFap:
    """One FAP computed from the mouth landmarks.

    Attributes
    ----------
    number : int
        FAP number (1–68).
    name : str
    points : tuple of int
        dlib landmarks (48–67) whose mean is the feature point.
    axis : int
        0 for x, 1 for y (canonical frame, y down).
    sign : int
        +1 when the standard's positive direction is canonical +x (the face's left) or +y
        (down); −1 for right and up.
    unit : str
        ``"MNS"`` or ``"MW"``.
    """

    number: int
    name: str
    points: tuple[int, ...]
    axis: int
    sign: int
    unit: str


X, Y = 0, 1
DOWN, UP, LEFT, RIGHT = 1, -1, 1, -1

MOUTH_FAPS: tuple[MouthFap, ...] = (
    MouthFap(3, "open_jaw", (57,), Y, DOWN, "MNS"),
    MouthFap(4, "lower_t_midlip", (62,), Y, DOWN, "MNS"),
    MouthFap(5, "raise_b_midlip", (66,), Y, UP, "MNS"),
    MouthFap(6, "stretch_l_cornerlip", (64,), X, LEFT, "MW"),
    MouthFap(7, "stretch_r_cornerlip", (60,), X, RIGHT, "MW"),
    MouthFap(8, "lower_t_lip_lm", (63,), Y, DOWN, "MNS"),
    MouthFap(9, "lower_t_lip_rm", (61,), Y, DOWN, "MNS"),
    MouthFap(10, "raise_b_lip_lm", (65,), Y, UP, "MNS"),
    MouthFap(11, "raise_b_lip_rm", (67,), Y, UP, "MNS"),
    MouthFap(12, "raise_l_cornerlip", (64,), Y, UP, "MNS"),
    MouthFap(13, "raise_r_cornerlip", (60,), Y, UP, "MNS"),
    MouthFap(51, "lower_t_midlip_o", (51,), Y, DOWN, "MNS"),
    MouthFap(52, "raise_b_midlip_o", (57,), Y, UP, "MNS"),
    MouthFap(53, "stretch_l_cornerlip_o", (54,), X, LEFT, "MW"),
    MouthFap(54, "stretch_r_cornerlip_o", (48,), X, RIGHT, "MW"),
    MouthFap(55, "lower_t_lip_lm_o", (52, 53), Y, DOWN, "MNS"),
    MouthFap(56, "lower_t_lip_rm_o", (49, 50), Y, DOWN, "MNS"),
    MouthFap(57, "raise_b_lip_lm_o", (55, 56), Y, UP, "MNS"),
    MouthFap(58, "raise_b_lip_rm_o", (58, 59), Y, UP, "MNS"),
    MouthFap(59, "raise_l_cornerlip_o", (54,), Y, UP, "MNS"),
    MouthFap(60, "raise_r_cornerlip_o", (48,), Y, UP, "MNS"),
)
"""The mouth FAPs we write, in FAP order (module docstring table)."""

UNIDIRECTIONAL = frozenset({3})
"""FAPs the standard defines in one direction only (open_jaw: the jaw cannot close past
neutral); negative estimates are clipped to 0."""


def _point(mouth: np.ndarray, p: int) -> np.ndarray:
    return mouth[..., p - 48, :]


def neutral_mouth(track: MouthTrack) -> np.ndarray:
    """The neutral mouth of ``track`` (module docstring): median of its silence frames, else
    its first frame.

    Returns
    -------
    ndarray, shape (20, 2), float64

    Raises
    ------
    UnitselError
        When the chosen frames have no finite landmarks.
    """
    mouth = np.asarray(track.mouth, dtype=np.float64)
    if mouth.shape[0] == 0:
        raise UnitselError("mouth track: no frames, so there is no neutral face for the FAPs")
    index = frame_cues(track)
    silent = np.array([i >= 0 and (track.cues[i].label == SIL or track.cues[i].viseme == 0)
                       for i in index], dtype=bool)
    frames = mouth[silent] if silent.any() else mouth[:1]
    finite = np.isfinite(frames).all(axis=(1, 2))
    if not finite.any():
        which = "silence frames" if silent.any() else "first frame"
        raise UnitselError(f"mouth track: the {which} (the neutral face of the FAPs) have no "
                           f"landmarks; the track needs a finite mouth there")
    return np.median(frames[finite], axis=0)


@dataclass(frozen=True)
class FapUnits:
    """FAP units of a neutral face (canonical units per FAP unit)."""

    MNS: float
    MW: float

    @classmethod
    def of(cls, neutral: np.ndarray) -> FapUnits:
        """``MNS0 / 1024`` and ``MW0 / 1024`` of a neutral mouth (module docstring)."""
        mns0 = _point(neutral, 62)[Y] - MEAN_SHAPE[NOSE_BASE, Y]
        mw0 = _point(neutral, 54)[X] - _point(neutral, 48)[X]
        if not (mns0 > 0 and mw0 > 0):
            raise UnitselError(f"the neutral mouth is not a mouth: mouth–nose separation "
                               f"{mns0:.3f}, width {mw0:.3f} (canonical units) must be "
                               f"positive")
        return cls(mns0 / FAPU_DIVISOR, mw0 / FAPU_DIVISOR)


def fap_values(track: MouthTrack, neutral: np.ndarray | None = None
               ) -> tuple[np.ndarray, FapUnits]:
    """The mouth FAPs of every frame, in FAP units (not rounded).

    Parameters
    ----------
    track : MouthTrack
    neutral : ndarray, shape (20, 2), optional
        The neutral mouth; default :func:`neutral_mouth`.

    Returns
    -------
    values : ndarray, shape (F, len(MOUTH_FAPS)), float64
        Column ``k`` is ``MOUTH_FAPS[k]``; NaN where the frame's landmarks are missing.
    units : FapUnits
    """
    mouth = np.asarray(track.mouth, dtype=np.float64)
    neutral = neutral_mouth(track) if neutral is None else np.asarray(neutral, np.float64)
    units = FapUnits.of(neutral)
    values = np.empty((mouth.shape[0], len(MOUTH_FAPS)))
    for k, fap in enumerate(MOUTH_FAPS):
        points = [p - 48 for p in fap.points]
        moved = mouth[:, points, fap.axis].mean(axis=1) - neutral[points, fap.axis].mean()
        values[:, k] = fap.sign * moved / getattr(units, fap.unit)
        if fap.number in UNIDIRECTIONAL:
            values[:, k] = np.where(values[:, k] < 0, 0.0, values[:, k])
    return values, units


def _header_name(sound_file: str | os.PathLike | None) -> str:
    stem = "_".join(Path(sound_file).stem.split()) if sound_file is not None else ""
    return stem or "unitsel"


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


class FapExporter(Exporter):
    name = "fap"
    suffix = ".fap"
    description = ("MPEG-4 FAP file (2.1 ASCII: mask + values per frame) of the mouth FAPs "
                   "3-13 and 51-60, for MPEG-4 face players (Xface, Greta)")

    def to_text(self, track: MouthTrack, *, sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> str:
        lines = [f"{FAP_VERSION} {_header_name(sound_file)} {_number(track.fps)} "
                 f"{track.n_frames}"]
        if track.n_frames == 0:
            return lines[0] + "\n"
        values, _ = fap_values(track)
        numbers = [f.number for f in MOUTH_FAPS]
        for i, row in enumerate(values):
            known = np.isfinite(row)
            mask = ["0"] * N_FAPS
            for number, ok in zip(numbers, known, strict=True):
                if ok:
                    mask[number - 1] = "1"
            lines.append(" ".join(mask))
            lines.append(" ".join([str(i), *(str(int(v)) for v in np.rint(row[known]))]))
        return "\n".join(lines) + "\n"
