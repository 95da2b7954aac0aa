"""Our units and viseme classes as Rhubarb Lip Sync mouth shapes (DESIGN.md §1, §3).

Rhubarb's shapes (its ``README.adoc`` "Mouth shapes" and ``rhubarb/src/core/shape.h``): six
basic Hanna-Barbera shapes and three optional extended ones —

===  ==========================================================================================
A    closed lips, slight pressure: P B M
B    slightly open, clenched teeth: most consonants (K S T), also EE
C    open mouth: EH (men), AE (bat); also the in-between from A/B to D
D    wide open: AA (father)
E    slightly rounded: AO (off), ER (bird); the in-between from C/D to F
F    puckered lips: UW (you), OW (show), W (way)
G    (extended) upper teeth on the lower lip: F V
H    (extended) long L: tongue raised behind the upper teeth, mouth open about as far as C
X    (extended) idle, relaxed closed mouth: pauses
===  ==========================================================================================

How a unit becomes shapes
    Every cue carries its unit label, so the map is by **label** first: the seed's static
    classes (and Jeffers–Barley's) lump sounds that Rhubarb draws differently (class 3 "d t n l"
    holds both B and H; English class 9 holds AA = D, EH = C and IY = B). The label tables below
    follow Rhubarb's own phone rules (``getShapeSets`` in
    ``rhubarb/src/animation/animation-rules.cpp``), picking one shape where Rhubarb leaves a set
    for its context search to choose from. Labels outside the tables fall back to the **class**
    tables. Diphthongs and Mandarin compound finals move through shapes, timed as fractions of
    the cue (Rhubarb switches its diphthongs at 60%; a Mandarin medial i/u/ü is a short glide,
    30% or 25%); cues shorter than :data:`MIN_SPLIT_SECONDS` keep only their longest shape.
    Some English rules depend on the duration, as in Rhubarb (AH is C below 0.20 s, else D).

Timeline
    :func:`shape_timeline` maps the cues, fills gaps (and the time after the last cue) with X,
    converts to the shapes the user draws (``extended_shapes``, Rhubarb's ``--extendedShapes``:
    without G it becomes A, without H → C, without X → A, Rhubarb's ``getBasicShape``) and
    merges consecutive cues of the same shape, as Rhubarb's joining timeline does.
    :func:`centisecond_timeline` rounds the boundaries to Rhubarb's 0.01 s steps for the
    TSV/JSON/XML exporters; the Moho exporter samples frames from the exact timeline.

Table syntax: ``label(s) | shapes | why``. *shapes* is a shape, or shapes with the cue fraction
where the next one starts (``D 0.6 B``: D, then B from 60% of the cue), optionally
``SHORT <seconds> LONG``: SHORT below that duration, LONG otherwise.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass

from unitsel.errors import UnitselError
from unitsel.export.base import TIME_TOLERANCE
from unitsel.export.options import (
    BASIC_SHAPES,
    EXTENDED_SHAPES,
    CueOptions,
    parse_extended_shapes,
)
from unitsel.export.track import MouthTrack

SHAPES = BASIC_SHAPES + EXTENDED_SHAPES

#: What an extended shape becomes when the user does not draw it (Rhubarb's ``getBasicShape``).
BASIC_SHAPE_OF = {"G": "A", "H": "C", "X": "A"}

#: Preston Blair names of the shapes (Rhubarb's ``--datUsePrestonBlair``; OpenToonz needs them).
PRESTON_BLAIR_NAMES = {"A": "MBP", "B": "etc", "C": "E", "D": "AI", "E": "O", "F": "U",
                       "G": "FV", "H": "L", "X": "rest"}

#: Cues shorter than this (seconds; two frames at 25 fps) are not split into several shapes.
MIN_SPLIT_SECONDS = 0.08

MANDARIN_SHAPES = """
b p m       | A              | lips pressed together (Rhubarb A: P B M)
f           | G              | upper teeth on the lower lip (Rhubarb G: F V)
d t n       | B              | tongue tip on the ridge, jaw nearly closed (Rhubarb T D N: B)
l           | H              | tongue tip raised behind the upper teeth, mouth open (Rhubarb H: L)
g k h       | B              | velars leave the lips free; B is Rhubarb's shape for most consonants
j q x       | B              | alveolo-palatal: teeth close, lips spread (like Rhubarb's IY, CH)
zh ch sh r  | B              | retroflex: teeth close (Rhubarb CH JH SH ZH: B or F; little rounding)
z c s       | B              | dental sibilants: teeth close (Rhubarb S Z: B)
a           | D              | open [a] (Rhubarb AA: D)
o           | E              | rounded mid [o] (Rhubarb AO: E)
e           | C              | unrounded mid [ɤ], half open (Rhubarb's short AH: C)
eh          | C              | ê [ɛ] (Rhubarb EH: C)
ai          | D 0.6 B        | [a] gliding to [i] (Rhubarb AY: D then B at 60%)
ei          | C 0.6 B        | [e] gliding to [i] (Rhubarb EY: C then B at 60%)
ao          | D 0.6 E        | [a] gliding to [u] (Rhubarb AW: D then E at 60%)
ou          | E 0.6 F        | [o] gliding to [u] (Rhubarb OW: E then F at 60%)
an ang      | D              | the nasal coda is weak: the mouth stays open for [a]
en eng      | C              | [ə] before the nasal: half open
ong         | F              | [ʊŋ]: rounded throughout (Rhubarb UH: F)
er          | E              | r-coloured vowel (Rhubarb ER: E)
i in ing    | B              | spread [i], teeth close (Rhubarb IY: B)
ia iang     | B 0.3 D        | short [i] glide, then [a]
ie ian      | B 0.3 C        | short [i] glide, then [ɛ] (ian is [iɛn])
iao         | B 0.25 D 0.7 E | [i] glide, [a], [u] off-glide
iou         | B 0.25 E 0.7 F | [i] glide, [o], [u] off-glide
iong        | F              | [yʊŋ]: rounded throughout
u           | F              | [u] (Rhubarb UW: F)
ua uan uang | F 0.3 D        | short [u] glide, then [a]
uo          | F 0.3 E        | short [u] glide, then [o]
uai         | F 0.25 D 0.7 B | [u] glide, [a], [i] off-glide
uei         | F 0.3 C 0.7 B  | [u] glide, [e], [i] off-glide
uen ueng    | F 0.3 C        | short [u] glide, then [ə]
v vn        | F              | ü [y]: lips rounded and pushed forward
ve van      | F 0.3 C        | short [y] glide, then [ɛ]
ii iii      | B              | apical vowels after z c s / zh ch sh r: teeth stay close
sil         | X              | pause: the idle mouth (Rhubarb X)
"""

ENGLISH_SHAPES = """
B P M       | A              | Rhubarb: A (P B M)
F V         | G              | Rhubarb: G
D T         | B              | Rhubarb: B or F; B
DH TH S Z   | B              | Rhubarb: B or F; B
CH JH SH ZH | B              | Rhubarb: B or F; B (Jeffers–Barley put them apart from the rounded W)
G K NG      | B              | Rhubarb: B C E F H (NG: B C E F), chosen by context; B
HH          | B              | Rhubarb: any shape (it takes its neighbours'); B on its own
L           | H              | Rhubarb: H (long L; short L may be B E F or H)
N           | B              | Rhubarb: B C F or H; B
R           | E              | Rhubarb: B E or F; E, as Jeffers–Barley group R with the rounded W UW
W           | F              | Rhubarb: F
Y           | B              | Rhubarb: B C or F; B
AA          | D              | Rhubarb: D
AE EH       | C              | Rhubarb: C
AH          | C <0.20> D     | Rhubarb: C below 0.20 s, else D
AO          | E              | Rhubarb: E
ER          | B <0.07> E     | Rhubarb: a schwa (B or C) below 0.07 s, else E
IH IY       | B              | Rhubarb: B
UH UW       | F              | Rhubarb: F
AW          | C 0.6 E <0.30> D 0.6 E | Rhubarb: C then E below 0.30 s, else D then E
AY          | C 0.6 B <0.20> D 0.6 B | Rhubarb: C then B below 0.20 s, else D then B
EY          | C 0.6 B        | Rhubarb: C then B at 60%
OW          | E 0.6 F        | Rhubarb: E then F at 60%
OY          | E 0.6 B        | Rhubarb: E then B at 60%
sil         | X              | pause: the idle mouth
"""

MANDARIN_CLASS_SHAPES = """
0   | X        | neutral (silence)
1   | A        | b p m
2   | G        | f
3   | B        | d t n l: B for d t n (l alone is H, by label)
4   | B        | g k h
5   | B        | j q x
6   | B        | zh ch sh r
7   | B        | z c s
8   | D        | a ang
9   | D        | ai an: open, as their main vowel
10  | D 0.6 E  | ao
11  | C        | e eng
12  | C        | ei en
13  | E        | er
14  | B        | i, -i after z/c/s
15  | E        | o
16  | E 0.6 F  | ou
17  | F        | u
18  | F        | ü
19  | B        | -i after zh/ch/sh/r
"""

ENGLISH_CLASS_SHAPES = """
0   | X        | neutral (silence)
1   | G        | f v
2   | F        | er ow r w uh uw: rounded
3   | A        | b p m
4   | D 0.6 E  | aw
5   | B        | dh th
6   | B        | ch jh sh zh
7   | E        | oy ao
8   | B        | s z
9   | C        | aa ae ah ay eh ey ih iy y: C lies between their D and B
10  | B        | d l n t: B for d n t (l alone is H, by label)
11  | B        | g k ng hh
"""


@dataclass(frozen=True)
class ShapeRule:
    """The shapes one cue moves through.

    Attributes
    ----------
    shapes : tuple of str
        Shapes in order.
    bounds : tuple of float
        Where shape ``i + 1`` starts, as a fraction of the cue (``len(shapes) - 1`` values).
    short : ShapeRule, optional
        The rule for cues shorter than ``short_below`` seconds.
    short_below : float
    """

    shapes: tuple[str, ...]
    bounds: tuple[float, ...] = ()
    short: ShapeRule | None = None
    short_below: float = 0.0

    def main_shape(self) -> str:
        """The shape that lasts longest (what a cue too short to split shows)."""
        edges = (0.0, *self.bounds, 1.0)
        lengths = [b - a for a, b in itertools.pairwise(edges)]
        return self.shapes[lengths.index(max(lengths))]

    def split(self, start: float, end: float) -> list[ShapeCue]:
        """Shapes of a cue [start, end) seconds."""
        duration = end - start
        if self.short is not None and duration < self.short_below:
            return self.short.split(start, end)
        if len(self.shapes) == 1 or duration < MIN_SPLIT_SECONDS:
            return [ShapeCue(start, end, self.main_shape())]
        edges = [start, *(start + f * duration for f in self.bounds), end]
        return [ShapeCue(a, b, shape)
                for (a, b), shape in zip(itertools.pairwise(edges), self.shapes, strict=True)]


@dataclass(frozen=True)
class ShapeCue:
    """One mouth shape from ``start`` to ``end`` seconds."""

    start: float
    end: float
    shape: str


_TOKEN = re.compile(r"<([0-9.]+)>|([A-HX])|([0-9.]+)|(\S+)")


def _parse_sequence(text: str, where: str) -> ShapeRule:
    shapes: list[str] = []
    bounds: list[float] = []
    for threshold, shape, fraction, junk in _TOKEN.findall(text):
        if junk or threshold:
            raise ValueError(f"{where}: cannot read {junk or threshold!r}")
        if shape:
            if len(shapes) != len(bounds):
                raise ValueError(f"{where}: two shapes without a fraction between them")
            shapes.append(shape)
        else:
            value = float(fraction)
            if len(shapes) != len(bounds) + 1 or not 0 < value < 1 or (bounds and
                                                                         value <= bounds[-1]):
                raise ValueError(f"{where}: misplaced fraction {fraction}")
            bounds.append(value)
    if not shapes or len(shapes) != len(bounds) + 1:
        raise ValueError(f"{where}: expected shapes like 'D' or 'D 0.6 B'")
    return ShapeRule(tuple(shapes), tuple(bounds))


def parse_rule(text: str, where: str = "shape rule") -> ShapeRule:
    """A :class:`ShapeRule` from the table syntax (module docstring)."""
    match = re.fullmatch(r"(.*?)<([0-9.]+)>(.*)", text.strip())
    if match is None:
        return _parse_sequence(text, where)
    short, threshold, long = match.groups()
    rule = _parse_sequence(long, where)
    return ShapeRule(rule.shapes, rule.bounds, _parse_sequence(short, where), float(threshold))


def parse_table(table: str) -> dict[str, tuple[ShapeRule, str]]:
    """``label -> (rule, reason)`` from a ``labels | shapes | why`` table."""
    rules: dict[str, tuple[ShapeRule, str]] = {}
    for line in table.strip().splitlines():
        labels, shapes, reason = (part.strip() for part in line.split("|"))
        rule = parse_rule(shapes, f"rule for {labels!r}")
        for label in labels.split():
            if label in rules:
                raise ValueError(f"{label!r} appears twice in the shape table")
            rules[label] = (rule, reason)
    return rules


LABEL_RULES = {"zh": parse_table(MANDARIN_SHAPES), "en": parse_table(ENGLISH_SHAPES)}
CLASS_RULES = {
    language: {int(k): v for k, v in parse_table(table).items()}
    for language, table in (("zh", MANDARIN_CLASS_SHAPES), ("en", ENGLISH_CLASS_SHAPES))
}


def rule_for(language: str, label: str, viseme: int) -> ShapeRule:
    """The shape rule of a unit: by its label, else by its viseme class.

    Raises
    ------
    UnitselError
        For a label and class that neither table knows.
    """
    by_label = LABEL_RULES.get(language, {}).get(label)
    if by_label is not None:
        return by_label[0]
    by_class = CLASS_RULES.get(language, {}).get(int(viseme))
    if by_class is not None:
        return by_class[0]
    raise UnitselError(f"no Rhubarb mouth shape for unit {label!r} (viseme class {viseme}) "
                       f"of language {language!r}")


def to_shape_set(shape: str, extended_shapes: str = EXTENDED_SHAPES) -> str:
    """``shape`` if the user draws it, else its basic shape (Rhubarb's ``getBasicShape``)."""
    if shape in BASIC_SHAPES or shape in extended_shapes:
        return shape
    return BASIC_SHAPE_OF[shape]


def merge(cues: list[ShapeCue]) -> list[ShapeCue]:
    """Drop empty cues and join neighbours of the same shape."""
    merged: list[ShapeCue] = []
    for cue in cues:
        if cue.end - cue.start <= TIME_TOLERANCE:
            continue
        if merged and merged[-1].shape == cue.shape:
            merged[-1] = ShapeCue(merged[-1].start, cue.end, cue.shape)
        else:
            merged.append(cue)
    return merged


def shape_timeline(track: MouthTrack, extended_shapes: str = EXTENDED_SHAPES,
                   duration: float | None = None) -> list[ShapeCue]:
    """Rhubarb mouth shapes covering [0, ``duration``] (module docstring).

    Parameters
    ----------
    track : MouthTrack
        Checked by :func:`unitsel.export.base.check_track`.
    extended_shapes : str
        Which of G, H, X the user draws (Rhubarb's ``--extendedShapes``; default all).
    duration : float, optional
        Where the timeline ends (default ``track.duration``, the last cue's end; the exporters
        give :attr:`MouthTrack.media_duration`): cues past it are cut, time after the last cue
        is idle.

    Returns
    -------
    list of ShapeCue
        Contiguous, first at 0, last ending at the duration, no two neighbours alike, no empty
        cue (a zero-length utterance gives one empty idle cue, as Rhubarb's
        ``dummyShapeIfEmpty``).
    """
    extended = parse_extended_shapes(extended_shapes)
    idle = to_shape_set("X", extended)
    pieces: list[ShapeCue] = []
    t = 0.0
    for cue in track.cues:
        if cue.start > t:
            pieces.append(ShapeCue(t, cue.start, idle))
        start = max(cue.start, t)
        rule = rule_for(track.language, cue.label, cue.viseme)
        pieces.extend(ShapeCue(p.start, p.end, to_shape_set(p.shape, extended))
                      for p in rule.split(start, max(cue.end, start)))
        t = max(t, cue.end)
    if duration is None:
        duration = track.duration
    if duration > t:
        pieces.append(ShapeCue(t, duration, idle))
    timeline = merge([ShapeCue(p.start, min(p.end, duration), p.shape) for p in pieces
                      if p.start < duration])
    if not timeline:
        return [ShapeCue(0.0, 0.0, idle)]
    # Gaps were filled and cues are contiguous, so only float noise can move the ends.
    timeline[0] = ShapeCue(0.0, timeline[0].end, timeline[0].shape)
    timeline[-1] = ShapeCue(timeline[-1].start, max(duration, timeline[-1].start),
                            timeline[-1].shape)
    return timeline


def centiseconds(seconds: float) -> int:
    """``seconds`` rounded to whole centiseconds (Rhubarb's time unit)."""
    return math.floor(seconds * 100 + 0.5)


def centisecond_timeline(timeline: list[ShapeCue], duration: float) -> list[ShapeCue]:
    """``timeline`` with boundaries rounded to 0.01 s and the end truncated to 0.01 s, as
    Rhubarb writes its duration; cues that become empty are dropped and neighbours merged.

    Times of the result are exact multiples of 0.01 (``cs / 100``).
    """
    end_cs = math.floor(duration * 100 + 1e-6)
    pieces = []
    for cue in timeline:
        start = min(centiseconds(cue.start), end_cs)
        stop = min(centiseconds(cue.end), end_cs)
        if stop > start:
            pieces.append((start, stop, cue.shape))
    merged: list[list] = []
    for start, stop, shape in pieces:
        if merged and merged[-1][2] == shape:
            merged[-1][1] = stop
        else:
            merged.append([start, stop, shape])
    if not merged:
        idle = timeline[-1].shape if timeline else "X"
        return [ShapeCue(0.0, 0.0, idle)]
    merged[0][0] = 0
    merged[-1][1] = end_cs
    return [ShapeCue(a / 100, b / 100, s) for a, b, s in merged]


def rhubarb_cues(track: MouthTrack, options: CueOptions | None = None) -> list[ShapeCue]:
    """The cues the Rhubarb TSV/JSON/XML exporters write: the shapes of ``options`` over the
    video's length (:attr:`MouthTrack.media_duration`) in 0.01 s steps."""
    options = options or CueOptions()
    duration = track.media_duration
    return centisecond_timeline(shape_timeline(track, options.extended_shapes, duration),
                                duration)


def format_centiseconds(seconds: float) -> str:
    """A time as Rhubarb writes it: seconds with two decimals (``0.05``)."""
    return f"{centiseconds(seconds) / 100:.2f}"
