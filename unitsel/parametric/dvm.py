"""The seed's weight-blending dynamic viseme model, WB-DVM (DESIGN.md §7).

Mouth parameters (:data:`PARAMETERS`), in the spirit of MPEG-4 facial animation parameters and in
the canonical units of :mod:`unitsel.face.canonical` (inter-ocular distance 1, which is MPEG-4's eye
separation unit ES0):

``jaw``
    Jaw opening: downward displacement of the chin (landmark 8) from the closed jaw (FAP 3
    ``open_jaw``).
``inner_height``
    Inner lip opening ``y66 - y62`` (FAPs 4/5 ``lower_t_midlip``/``raise_b_midlip``).
``outer_height``
    Outer lip opening ``y57 - y51`` (FAPs 51/52); minus ``inner_height`` it is the lips'
    vertical thickness (thin when pressed or spread, thick when rounded).
``width``
    Lip width ``|p54 - p48|`` (FAPs 6/7/53/54 ``stretch_cornerlip``).
``protrusion``
    Rounding and protrusion, 0 (spread or neutral) to 1 (fully rounded, as for u) (FAPs 16/17
    ``push_b_lip``/``push_t_lip``). A frontal camera sees it as a narrow, thick, round mouth.

The three lip parameters are exactly what the corpus builder measures (``outer_height``,
``inner_height``, ``width`` of :func:`unitsel.face.canonical.lip_measurements`), so a DVM track
can be compared with a recording's lip track frame by frame, and the demo speaker
(:mod:`unitsel.parametric.demo_speaker`, its landmarks from
:mod:`unitsel.parametric.mouth_geometry`) moves its landmarks so that they measure exactly so.

The model (DESIGN.md §7, the seed's formulas)
    Every non-silent unit contributes one viseme, a compound final (``ia``, ``iao``, ``uang``)
    or an English diphthong one viseme per element of its shape sequence
    (``UnitInfo.sequence``), on consecutive sub-segments of the unit (a medial i/u/ü takes the
    first :data:`MEDIAL_SHARE` of the final, the other elements share the rest equally). A
    viseme *i* has, per parameter *p*, a target ``T_ip``, a magnitude ``alpha_ip``, an
    anticipatory rate ``theta_ip(-)``, a carry-over rate ``theta_ip(+)``, a centre offset and
    the parameter's exponent ``c_p``; its dominance is

        W_ip(t) = alpha_ip * exp(-theta_ip(-) * |tau|^c_p)   for tau >= 0 (before the centre)
        W_ip(t) = alpha_ip * exp(-theta_ip(+) * |tau|^c_p)   for tau <  0 (after it)

    with ``tau = centre - t`` and the centre at the segment start plus an offset for an
    initial (``t_si + t_iip``), at the segment centre plus an offset for a final (``t_ci +
    t_ifp``), an English phoneme or an element of a compound; a centre is kept inside its
    segment. (The seed writes ``t_si - t_iip - t``; here offsets are signed and added, positive
    = later.) An initial's ``t_iip`` is :data:`INITIAL_SHARE` of its duration rather than a
    fixed distance, so that it follows the speaking rate (~30 ms into a 75 ms initial: the
    middle of a stop's closure, before the burst); a final's ``t_ifp`` is a distance
    (``Dominance.offset``). Rates are per second to the power ``c_p``.

    Silence: every run of speech has a *left silence model* centred ``t_l`` before its start
    and a *right silence model* centred ``t_r`` after its end, each decaying into the speech
    and growing into the silence (``alpha * exp(+theta * |tau|^c)``, the exponent capped at
    :data:`MAX_GROWTH`). At the utterance's edges they stand alone; in a pause between two
    runs the silence weight is the smaller of the previous run's right model and the next
    run's left model (the seed: "the right silence model of the viseme before and the left one
    of the viseme after cross"), so a long pause returns the mouth to neutral and a short one
    only partly. Their target is the neutral mouth ``T_0p``.

    The parameter track is ``F_p(t) = (sum_i W_ip T_ip + W_0p T_0p) / (sum_i W_ip + W_0p)``.

    Visemes that must reach their target (bilabial closure: ``inner_height`` and
    ``outer_height`` of b p m) get the seed's special rule

        W_ip = W_ip0 + (C * sum_{k != i} W_kp - W_ip0) * (1 - |tau| / T)   for |tau| < T

    with ``W_ip0`` the basic weight above, the sum over the basic weights of every other viseme
    and the silence, :data:`BLEND_CONSTANT` ``C`` and ``T`` half the unit's duration but at
    least :data:`MIN_RULE_HALF_WIDTH` (so that at 25 fps a frame always falls well inside).
    The rule only ever raises a weight: where ``W_ip0`` already exceeds ``C`` times the others
    it is kept. At the centre the viseme outweighs everything else ``C`` to 1, so the lips
    close to within 1/(C+1) of the neighbours' opening, even between open vowels. The linear
    ramp makes most of the closing happen just inside the window's edge, within one frame at
    25 fps — as fast as a stop closure, and continuous.

Targets
    :data:`MANDARIN_TARGETS` (the seed's 20 static classes, DESIGN.md §3) and
    :data:`ENGLISH_TARGETS` (Jeffers & Barley's classes, :mod:`unitsel.text.inventory`)
    come from articulatory phonetics — open/mid/close vowels set jaw and lip opening, front
    vowels spread the lips, back rounded vowels round and protrude them, bilabials close them,
    labiodentals put the lower lip under the upper teeth, sibilants bring the teeth together,
    retroflexes and English postalveolars protrude slightly (e.g. P. Ladefoged and K. Johnson,
    *A Course in Phonetics*, ch. 1 and 9; S. Duanmu, *The Phonology of Standard Chinese*, ch. 2)
    — scaled into the ranges measured on GRID speaker 1 in canonical units (inner height
    ~0.02–0.5, width 0.69–1.04; outer minus inner ~0.2); the Mandarin rounded and spread
    vowels reach a little beyond that width range (u 0.62, i 1.04), so that the demo speaker
    moved by them reads as rounded and spread to a landmark tracker too. Jeffers & Barley's
    class 9 joins open AA with close IY, so the DVM gives each English vowel of a broad class
    its own target (:data:`ENGLISH_PHONEME_TARGETS`) and each diphthong a sequence
    (:data:`ENGLISH_SEQUENCES`). These are defaults for a parametric baseline and the demo
    speaker, not measurements of one speaker.

Frames
    :meth:`DynamicVisemeModel.track` samples frame ``k`` at ``(k + 0.5) / fps``, the instant the
    frame shows under the corpus builder's frame-centre rule (``corpus_tools.build``), and makes
    ``ceil(utterance.end * fps)`` frames.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from unitsel.text.inventory import SIL, UnitKind, get_language
from unitsel.text.utterance import Utterance

PARAMETERS = ("jaw", "inner_height", "outer_height", "width", "protrusion")
"""The mouth parameters of a DVM track, in column order (module docstring)."""
JAW, INNER, OUTER, WIDTH, PROTRUSION = range(len(PARAMETERS))
LIP_PARAMETERS = ("outer_height", "inner_height", "width")
"""The parameters that :func:`unitsel.face.canonical.lip_measurements` measures, in its order."""

#: Exponent ``c_p`` of the dominance functions, per parameter (Cohen & Massaro's exponential).
EXPONENTS = (1.0, 1.0, 1.0, 1.0, 1.0)
#: The seed's constant ``C`` of the special blending rule.
BLEND_CONSTANT = 40.0
#: Smallest half-width ``T`` (s) of the special rule's window.
MIN_RULE_HALF_WIDTH = 0.06
#: ``t_iip`` of an initial as a share of its duration.
INITIAL_SHARE = 0.4
#: Share of a compound final taken by its medial i/u/ü.
MEDIAL_SHARE = 0.3
#: Cap on the exponent of a silence model's growing side (keeps weights finite).
MAX_GROWTH = 30.0
#: Frames evaluated together (bounds memory on long utterances).
CHUNK_FRAMES = 256


# --- visemes --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Dominance:
    """How strongly and how far a viseme pulls each parameter (DESIGN.md §7).

    Attributes
    ----------
    magnitude : tuple of float
        ``alpha_ip`` per parameter.
    anticipation, carryover : tuple of float
        ``theta_ip(-)`` (before the centre) and ``theta_ip(+)`` (after it), per second^c.
    offset : float
        ``t_ifp``: seconds from the segment centre to the viseme's centre (not used for
        initials, whose centre is :data:`INITIAL_SHARE` of the way in).
    must_reach : tuple of str
        Parameters that get the special blending rule.
    """

    magnitude: tuple[float, ...]
    anticipation: tuple[float, ...]
    carryover: tuple[float, ...]
    offset: float = 0.0
    must_reach: tuple[str, ...] = ()


def _dominance(magnitude, anticipation, carryover=None, offset=0.0, must_reach=()) -> Dominance:
    def per_parameter(value) -> tuple[float, ...]:
        values = (value,) * len(PARAMETERS) if np.isscalar(value) else tuple(value)
        if len(values) != len(PARAMETERS):
            raise ValueError(f"expected {len(PARAMETERS)} values ({', '.join(PARAMETERS)})")
        return tuple(float(v) for v in values)

    carry = anticipation if carryover is None else carryover
    return Dominance(per_parameter(magnitude), per_parameter(anticipation), per_parameter(carry),
                     float(offset), tuple(must_reach))


# Dominance by manner of articulation. Magnitudes per parameter (jaw, inner, outer, width,
# protrusion): what the articulation dictates is strong, what it leaves free is weak, so that
# neighbours shape it (the lips of g k h take the vowel's shape, DESIGN.md §4).
_FINAL_OFFSET = -0.01  # a vowel target is reached a little before the acoustic centre
DOMINANCE: dict[str, Dominance] = {
    "neutral": _dominance(1.0, 15.0),
    "bilabial": _dominance((0.6, 1.0, 1.0, 0.5, 0.4), 20.0,
                           must_reach=("inner_height", "outer_height")),
    "labiodental": _dominance((0.6, 0.9, 0.9, 0.5, 0.4), 20.0),
    "dental": _dominance((0.5, 0.45, 0.45, 0.3, 0.2), 22.0),
    "alveolar": _dominance((0.5, 0.3, 0.3, 0.2, 0.15), 22.0),
    "velar": _dominance((0.4, 0.2, 0.2, 0.15, 0.1), 22.0),
    "glottal": _dominance(0.1, 22.0),
    "sibilant": _dominance((0.8, 0.6, 0.6, 0.5, 0.3), 20.0),
    "postalveolar": _dominance((0.7, 0.5, 0.5, 0.7, 0.8), 20.0),
    "glide": _dominance((0.6, 0.8, 0.8, 1.0, 1.0), 16.0),
    "open": _dominance((1.0, 1.0, 1.0, 0.8, 0.5), 12.0, offset=_FINAL_OFFSET),
    "spread": _dominance((0.9, 0.9, 0.9, 0.9, 0.6), 12.0, offset=_FINAL_OFFSET),
    # rounding is anticipated further than opening (slower anticipatory rate for width and
    # protrusion): the lips of "s" already round before u
    "rounded": _dominance((0.9, 0.9, 0.9, 1.0, 1.0), (12.0, 12.0, 12.0, 8.0, 8.0), 12.0,
                          offset=_FINAL_OFFSET),
}


@dataclass(frozen=True)
class VisemeTarget:
    """One viseme's mouth: target per parameter and its dominance.

    Attributes
    ----------
    name : str
        What it is (the static class or phoneme).
    target : tuple of float
        ``T_ip`` in :data:`PARAMETERS` order (canonical units; protrusion 0–1).
    dominance : Dominance
    """

    name: str
    target: tuple[float, ...]
    dominance: Dominance

    def __post_init__(self) -> None:
        if len(self.target) != len(PARAMETERS):
            raise ValueError(f"viseme {self.name!r}: expected {len(PARAMETERS)} targets")
        _jaw, inner, outer, width, protrusion = self.target
        if not (inner >= 0 and outer >= inner and width > 0 and 0 <= protrusion <= 1):
            raise ValueError(f"viseme {self.name!r}: impossible target {self.target}")


def _target(name: str, manner: str, jaw: float, inner: float, thickness: float, width: float,
            protrusion: float) -> VisemeTarget:
    """A viseme from jaw and inner opening, lip thickness (outer minus inner), width, rounding."""
    return VisemeTarget(name, (jaw, inner, inner + thickness, width, protrusion),
                        DOMINANCE[manner])


#: The neutral (closed, relaxed) mouth: target of silence and of the silence models.
NEUTRAL = _target("neutral", "neutral", 0.0, 0.0, 0.23, 0.86, 0.0)

#: Targets of the seed's 20 static Mandarin viseme classes (module docstring).
MANDARIN_TARGETS: dict[int, VisemeTarget] = {
    0: NEUTRAL,
    1: _target("b p m", "bilabial", 0.04, 0.0, 0.20, 0.85, 0.05),  # lips pressed together
    2: _target("f", "labiodental", 0.04, 0.03, 0.16, 0.88, 0.0),  # lower lip under the teeth
    3: _target("d t n l", "alveolar", 0.08, 0.10, 0.23, 0.88, 0.0),
    4: _target("g k h", "velar", 0.10, 0.14, 0.23, 0.86, 0.0),
    5: _target("j q x", "sibilant", 0.03, 0.05, 0.20, 0.97, 0.0),  # teeth close, lips spread
    6: _target("zh ch sh r", "postalveolar", 0.05, 0.08, 0.24, 0.78, 0.45),  # slight rounding
    7: _target("z c s", "sibilant", 0.03, 0.05, 0.21, 0.93, 0.0),
    8: _target("a ang", "open", 0.30, 0.42, 0.23, 0.93, 0.0),  # open [a]
    9: _target("ai an", "open", 0.24, 0.33, 0.23, 0.96, 0.0),  # front [a], spreading
    10: _target("ao", "open", 0.26, 0.36, 0.24, 0.80, 0.30),  # back [ɑ] closing to [u]
    11: _target("e eng", "open", 0.15, 0.20, 0.22, 0.94, 0.0),  # mid back unrounded [ɤ], spread
    12: _target("ei en", "spread", 0.12, 0.16, 0.22, 0.94, 0.0),  # mid front [e]/[ə]
    13: _target("er", "rounded", 0.12, 0.16, 0.24, 0.80, 0.30),  # r-coloured schwa
    14: _target("i", "spread", 0.06, 0.08, 0.20, 1.04, 0.0),  # close front, spread
    15: _target("o", "rounded", 0.16, 0.22, 0.27, 0.68, 0.75),  # mid back rounded
    16: _target("ou", "rounded", 0.12, 0.17, 0.26, 0.69, 0.70),
    17: _target("u", "rounded", 0.06, 0.07, 0.28, 0.62, 1.00),  # close back, rounded
    18: _target("ü", "rounded", 0.05, 0.06, 0.27, 0.64, 0.90),  # close front, rounded
    19: _target("-i after zh ch sh r", "spread", 0.07, 0.09, 0.22, 0.84, 0.20),
}

#: Targets of the English viseme classes (Jeffers & Barley, as in the inventory).
ENGLISH_TARGETS: dict[int, VisemeTarget] = {
    0: NEUTRAL,
    1: _target("f v", "labiodental", 0.04, 0.03, 0.16, 0.88, 0.0),
    2: _target("er ow r w uh uw", "rounded", 0.07, 0.10, 0.26, 0.72, 0.85),
    3: _target("b p m", "bilabial", 0.04, 0.0, 0.20, 0.85, 0.05),
    4: _target("aw", "open", 0.24, 0.34, 0.24, 0.84, 0.30),
    5: _target("dh th", "dental", 0.07, 0.08, 0.22, 0.88, 0.0),  # tongue tip between teeth
    6: _target("ch jh sh zh", "postalveolar", 0.04, 0.07, 0.25, 0.76, 0.60),
    7: _target("oy ao", "rounded", 0.20, 0.30, 0.26, 0.76, 0.60),
    8: _target("s z", "sibilant", 0.03, 0.05, 0.21, 0.92, 0.0),
    9: _target("aa ae ah ay eh ey ih iy y", "open", 0.14, 0.24, 0.23, 0.93, 0.0),
    10: _target("d l n t", "alveolar", 0.08, 0.10, 0.23, 0.88, 0.0),
    11: _target("g k ng hh", "velar", 0.10, 0.14, 0.23, 0.86, 0.0),
}

#: English phonemes whose broad class hides a mouth difference the DVM must show.
ENGLISH_PHONEME_TARGETS: dict[str, VisemeTarget] = {
    "AA": _target("AA", "open", 0.30, 0.40, 0.23, 0.90, 0.0),
    "AE": _target("AE", "open", 0.26, 0.36, 0.22, 0.98, 0.0),
    "AH": _target("AH", "open", 0.18, 0.26, 0.23, 0.90, 0.0),
    "EH": _target("EH", "open", 0.16, 0.24, 0.22, 0.95, 0.0),
    "IH": _target("IH", "spread", 0.09, 0.13, 0.21, 0.97, 0.0),
    "IY": _target("IY", "spread", 0.06, 0.08, 0.20, 1.00, 0.0),
    "Y": _target("Y", "spread", 0.05, 0.07, 0.20, 0.98, 0.0),
    "UW": _target("UW", "rounded", 0.06, 0.07, 0.28, 0.68, 1.00),
    "UH": _target("UH", "rounded", 0.10, 0.13, 0.26, 0.76, 0.70),
    "ER": _target("ER", "rounded", 0.11, 0.14, 0.24, 0.80, 0.40),
    "R": _target("R", "rounded", 0.07, 0.10, 0.25, 0.76, 0.60),
    "W": _target("W", "glide", 0.04, 0.05, 0.27, 0.66, 1.00),
    "AO": _target("AO", "rounded", 0.22, 0.32, 0.26, 0.76, 0.60),
    "HH": _target("HH", "glottal", 0.10, 0.14, 0.23, 0.86, 0.0),
    "NG": _target("NG", "velar", 0.10, 0.14, 0.23, 0.86, 0.0),
}

#: English diphthongs as sequences of phoneme targets (their glide from the first to the second).
ENGLISH_SEQUENCES: dict[str, tuple[str, ...]] = {
    "AY": ("AA", "IY"), "AW": ("AA", "UW"), "EY": ("EH", "IY"), "OY": ("AO", "IY"),
    "OW": ("AO", "UW"),
}

_MEDIAL_CLASSES = {"zh": (14, 17, 18), "en": ()}


# --- the track ------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParameterTrack:
    """Per-frame mouth parameters of one utterance.

    Attributes
    ----------
    language : str
    fps : float
    times : ndarray, shape (F,)
        The instant each frame shows, ``(k + 0.5) / fps`` (frame-centre rule).
    values : ndarray, shape (F, len(PARAMETERS)), float64
        Columns :data:`PARAMETERS`.
    utterance : Utterance or None
        The timed units the track was made from.
    """

    language: str
    fps: float
    times: np.ndarray
    values: np.ndarray
    utterance: Utterance | None = field(default=None, compare=False)

    names = PARAMETERS

    @property
    def n_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def duration(self) -> float:
        """Seconds covered by the frames."""
        return self.n_frames / self.fps

    def __len__(self) -> int:
        return self.n_frames

    def __getitem__(self, name: str) -> np.ndarray:
        """One parameter's column, by name (``track["inner_height"]``)."""
        try:
            return self.values[:, PARAMETERS.index(name)]
        except ValueError:
            raise KeyError(f"no parameter {name!r}: the parameters are "
                           f"{', '.join(PARAMETERS)}") from None

    def lips(self) -> np.ndarray:
        """Outer height, inner height, width per frame, shape (F, 3) — the columns of
        :func:`unitsel.face.canonical.lip_measurements`."""
        return self.values[:, [PARAMETERS.index(name) for name in LIP_PARAMETERS]]


# --- the model ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Visemes:
    """The visemes of one utterance as arrays (V visemes, P parameters)."""

    centre: np.ndarray  # (V,)
    target: np.ndarray  # (V, P)
    magnitude: np.ndarray  # (V, P)
    anticipation: np.ndarray  # (V, P)
    carryover: np.ndarray  # (V, P)
    must_reach: np.ndarray  # (V, P) bool
    rule_half_width: np.ndarray  # (V,)
    runs: list[tuple[float, float]]  # speech runs (start, end) in time order


class DynamicVisemeModel:
    """The WB-DVM of one language (module docstring).

    Parameters
    ----------
    language : {"zh", "en"}
    blend_constant : float
        ``C`` of the special blending rule.
    exponents : sequence of float
        ``c_p`` per parameter.
    silence_offset : float
        ``t_l`` = ``t_r``: seconds from a speech run's edge to its silence model's centre.
    targets : mapping, optional
        Replacement :class:`VisemeTarget` per static class id or unit label (labels win).
    """

    def __init__(self, language: str = "zh", *, blend_constant: float = BLEND_CONSTANT,
                 exponents: tuple[float, ...] = EXPONENTS, silence_offset: float = 0.06,
                 targets: Mapping[int | str, VisemeTarget] | None = None):
        self.inventory = get_language(language)
        self.language = self.inventory.code
        self.blend_constant = float(blend_constant)
        self.exponents = np.asarray(exponents, dtype=np.float64)
        if self.exponents.shape != (len(PARAMETERS),) or (self.exponents <= 0).any():
            raise ValueError(f"exponents: one positive value per parameter ({len(PARAMETERS)})")
        self.silence_offset = float(silence_offset)
        self._class_targets = dict(MANDARIN_TARGETS if self.language == "zh"
                                   else ENGLISH_TARGETS)
        self._label_targets = {} if self.language == "zh" else dict(ENGLISH_PHONEME_TARGETS)
        for key, value in (targets or {}).items():
            (self._label_targets if isinstance(key, str) else self._class_targets)[key] = value
        self.neutral = np.array(self._class_targets[0].target)
        self._silence = self._class_targets[0].dominance

    # -- per unit --

    def visemes_of(self, label: str) -> tuple[VisemeTarget, ...]:
        """The viseme(s) a unit moves through: one, or a sequence for a compound final or an
        English diphthong."""
        info = self.inventory.info(label)
        if label in self._label_targets:
            return (self._label_targets[label],)
        if self.language == "en" and label in ENGLISH_SEQUENCES:
            return tuple(self._label_targets.get(name) or self._class_targets[
                self.inventory.info(name).viseme] for name in ENGLISH_SEQUENCES[label])
        return tuple(self._class_targets[c] for c in info.sequence)

    def target(self, label: str) -> np.ndarray:
        """Target(s) of a unit, shape (n_visemes, P)."""
        return np.array([v.target for v in self.visemes_of(label)])

    def _sub_segments(self, label: str, start: float, end: float, n: int) -> list[tuple]:
        """Consecutive ``(start, end)`` pieces of a unit for its ``n`` visemes."""
        if n == 1:
            return [(start, end)]
        info = self.inventory.info(label)
        shares = np.full(n, 1.0 / n)
        if info.sequence[0] in _MEDIAL_CLASSES[self.language] and info.kind is UnitKind.FINAL:
            shares = np.concatenate([[MEDIAL_SHARE], np.full(n - 1, (1 - MEDIAL_SHARE) / (n - 1))])
        bounds = start + (end - start) * np.concatenate([[0.0], np.cumsum(shares)])
        bounds[-1] = end
        return list(itertools.pairwise(bounds.tolist()))

    def _visemes(self, utterance: Utterance) -> _Visemes:
        rows: list[tuple] = []
        runs: list[tuple[float, float]] = []
        for unit in utterance.units:
            if unit.label == SIL:
                continue
            if runs and abs(runs[-1][1] - unit.start) < 1e-9:
                runs[-1] = (runs[-1][0], unit.end)
            else:
                runs.append((unit.start, unit.end))
            visemes = self.visemes_of(unit.label)
            pieces = self._sub_segments(unit.label, unit.start, unit.end, len(visemes))
            for viseme, (start, end) in zip(visemes, pieces, strict=True):
                d = viseme.dominance
                # DESIGN.md §7: initials centre at t_si + t_iip, all else at t_ci + t_ifp
                if unit.kind is UnitKind.INITIAL:
                    centre = start + INITIAL_SHARE * (end - start)
                else:
                    centre = 0.5 * (start + end) + d.offset
                centre = min(max(centre, start), end)
                half_width = max(MIN_RULE_HALF_WIDTH, 0.5 * (end - start))
                reach = [name in d.must_reach for name in PARAMETERS]
                rows.append((centre, viseme.target, d.magnitude, d.anticipation, d.carryover,
                             reach, half_width))
        # Units that overlap or are out of order still give a run list in time order.
        runs = _merge_runs(runs)
        if not rows:
            empty = np.zeros((0, len(PARAMETERS)))
            return _Visemes(np.zeros(0), empty, empty, empty, empty, empty.astype(bool),
                            np.zeros(0), runs)
        columns = list(zip(*rows, strict=True))
        return _Visemes(
            centre=np.array(columns[0], dtype=np.float64),
            target=np.array(columns[1], dtype=np.float64),
            magnitude=np.array(columns[2], dtype=np.float64),
            anticipation=np.array(columns[3], dtype=np.float64),
            carryover=np.array(columns[4], dtype=np.float64),
            must_reach=np.array(columns[5], dtype=bool),
            rule_half_width=np.array(columns[6], dtype=np.float64),
            runs=runs)

    # -- weights --

    def _silence_weight(self, runs: list[tuple[float, float]], times: np.ndarray) -> np.ndarray:
        """``W_0p(t)``: left/right silence models at the edges, crossed in pauses, (T, P)."""
        d = self._silence
        alpha = np.asarray(d.magnitude)
        theta = np.asarray(d.anticipation)
        c = self.exponents
        t = times[:, None]

        def left(start: float) -> np.ndarray:  # grows before its centre, decays after
            tau = (start - self.silence_offset) - t
            exponent = theta * np.abs(tau) ** c
            return alpha * np.where(tau >= 0, np.exp(np.minimum(exponent, MAX_GROWTH)),
                                    np.exp(-exponent))

        def right(end: float) -> np.ndarray:  # decays before its centre, grows after
            tau = (end + self.silence_offset) - t
            exponent = theta * np.abs(tau) ** c
            return alpha * np.where(tau >= 0, np.exp(-exponent),
                                    np.exp(np.minimum(exponent, MAX_GROWTH)))

        if not runs:
            return np.broadcast_to(alpha, (len(times), len(alpha))).copy()
        weight = left(runs[0][0]) + right(runs[-1][1])
        for (_, end), (start, _) in itertools.pairwise(runs):
            weight += np.minimum(right(end), left(start))
        return weight

    def weights(self, utterance: Utterance, times: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Dominance of every viseme and of silence at ``times``.

        Returns
        -------
        weights : ndarray, shape (T, V, P)
            ``W_ip(t)`` after the special rule.
        silence : ndarray, shape (T, P)
            ``W_0p(t)``.
        targets : ndarray, shape (V, P)
        """
        visemes = self._visemes(utterance)
        times = np.asarray(times, dtype=np.float64)
        return (self._viseme_weights(visemes, times), self._silence_weight(visemes.runs, times),
                visemes.target)

    def _viseme_weights(self, v: _Visemes, times: np.ndarray) -> np.ndarray:
        tau = v.centre[None, :, None] - times[:, None, None]  # (T, V, 1): centre - t
        theta = np.where(tau >= 0, v.anticipation[None], v.carryover[None])
        # DESIGN.md §7: W_ip = alpha_ip exp(-theta_ip(-/+) |tau|^c_p)
        return v.magnitude[None] * np.exp(-theta * np.abs(tau) ** self.exponents)

    def _apply_rule(self, v: _Visemes, times: np.ndarray, basic: np.ndarray,
                    silence: np.ndarray) -> np.ndarray:
        """The seed's special blending rule for visemes that must reach their target."""
        if not v.must_reach.any():
            return basic
        weights = basic.copy()
        others = basic.sum(axis=1, keepdims=True) - basic + silence[:, None, :]  # (T, V, P)
        tau = np.abs(v.centre[None, :] - times[:, None])  # (T, V)
        ramp = np.clip(1.0 - tau / v.rule_half_width[None, :], 0.0, None)[..., None]
        # DESIGN.md §7: W_ip = W_ip0 + (C sum_{k!=i} W_kp - W_ip0)(1 - |tau|/T), raising only
        raised = basic + np.maximum(self.blend_constant * others - basic, 0.0) * ramp
        return np.where(v.must_reach[None], raised, weights)

    # -- parameters --

    def evaluate(self, utterance: Utterance, times: np.ndarray) -> np.ndarray:
        """``F_p(t)`` at ``times`` (seconds), shape (T, P)."""
        if utterance.language != self.language:
            raise ValueError(f"the utterance is {utterance.language!r} but the model is "
                             f"{self.language!r}")
        visemes = self._visemes(utterance)
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        out = np.empty((len(times), len(PARAMETERS)))
        for start in range(0, len(times), CHUNK_FRAMES):
            t = times[start:start + CHUNK_FRAMES]
            silence = self._silence_weight(visemes.runs, t)
            if len(visemes.centre):
                w = self._apply_rule(visemes, t, self._viseme_weights(visemes, t), silence)
                numerator = np.einsum("tvp,vp->tp", w, visemes.target)
                denominator = w.sum(axis=1)
            else:
                numerator = np.zeros_like(silence)
                denominator = np.zeros_like(silence)
            # DESIGN.md §7: F_p = (sum_i W_ip T_ip + W_0p T_0p) / (sum_i W_ip + W_0p)
            numerator += silence * self.neutral
            denominator += silence
            with np.errstate(invalid="ignore", divide="ignore"):
                value = numerator / denominator
            out[start:start + len(t)] = np.where(denominator > 0, value, self.neutral)
        return out

    def track(self, utterance: Utterance, fps: float = 25.0,
              n_frames: int | None = None) -> ParameterTrack:
        """Per-frame parameters of ``utterance`` at ``fps``.

        Parameters
        ----------
        utterance : Utterance
            Timed units (an alignment, the duration model's times or espeak-ng's).
        fps : float
        n_frames : int, optional
            Number of frames (default: enough to cover the utterance, ``ceil(end * fps)``).

        Returns
        -------
        ParameterTrack
            Frame ``k`` sampled at ``(k + 0.5) / fps``.
        """
        if not (fps > 0 and math.isfinite(fps)):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        if n_frames is None:
            n_frames = math.ceil(utterance.end * fps - 1e-9) if len(utterance) else 0
        times = (np.arange(int(n_frames)) + 0.5) / fps
        return ParameterTrack(self.language, float(fps), times, self.evaluate(utterance, times),
                              utterance)


def _merge_runs(runs: list[tuple[float, float]]) -> list[tuple[float, float]]:
    merged: list[tuple[float, float]] = []
    for start, end in sorted(runs):
        if merged and start <= merged[-1][1] + 1e-9:
            merged[-1] = (merged[-1][0], max(merged[-1][1], end))
        else:
            merged.append((start, end))
    return merged


__all__ = [
    "BLEND_CONSTANT",
    "DOMINANCE",
    "ENGLISH_PHONEME_TARGETS",
    "ENGLISH_SEQUENCES",
    "ENGLISH_TARGETS",
    "LIP_PARAMETERS",
    "MANDARIN_TARGETS",
    "NEUTRAL",
    "PARAMETERS",
    "Dominance",
    "DynamicVisemeModel",
    "ParameterTrack",
    "VisemeTarget",
]
