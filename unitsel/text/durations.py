"""Duration model: unit durations and pauses when no alignment gives times (DESIGN.md §3).

Per unit a mean and spread in seconds — defaults from typical read speech here, fitted from a
corpus later (:meth:`DurationModel.fit`) — times a speaking-rate factor; Mandarin tones scale the
final (the neutral tone is short, the third tone long); punctuation gives pauses of lengths that
depend on the mark (、 < ， < ； < 。).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from unitsel.text.inventory import SIL, UnitKind, get_language
from unitsel.text.utterance import TimedUnit, Utterance, Word

# Default mean durations (s) by kind, and the spread as a fraction of the mean.
_DEFAULT_MEAN = {
    UnitKind.INITIAL: 0.075,
    UnitKind.FINAL: 0.165,
    UnitKind.CONSONANT: 0.070,
    UnitKind.VOWEL: 0.105,
    UnitKind.SIL: 0.250,
}
_DEFAULT_SPREAD = 0.35
_LONG_ENGLISH_VOWELS = {"AW": 0.150, "AY": 0.150, "EY": 0.140, "OW": 0.140, "OY": 0.160,
                        "AA": 0.120, "AE": 0.125, "IY": 0.110, "UW": 0.115, "ER": 0.120,
                        "AH": 0.070, "IH": 0.080, "UH": 0.080}
_COMPOUND_FINAL_EXTRA = 0.025  # a final that moves through several classes takes longer
TONE_FACTOR = {1: 1.0, 2: 1.0, 3: 1.12, 4: 0.92, 5: 0.65}

#: Pause length (s) per punctuation mark at rate 1. Marks not listed are silent (no pause).
PAUSES = {
    "、": 0.12, ",": 0.22, "，": 0.22, "—": 0.22, "-": 0.0, "：": 0.30, ":": 0.30,
    "；": 0.32, ";": 0.32, "。": 0.45, ".": 0.45, "！": 0.45, "!": 0.45, "？": 0.45, "?": 0.45,
    "…": 0.55, "⋯": 0.55, "\n": 0.45,
}
#: Silence before the first and after the last unit of an utterance made from text.
EDGE_PAUSE = 0.25


@dataclass
class DurationModel:
    """Unit durations in seconds.

    Parameters
    ----------
    language : str
        ``"zh"`` or ``"en"``.
    means, spreads : dict, optional
        Per-label mean and standard deviation (s); labels not given use the defaults.
    rate : float
        Speaking-rate factor: 2 speaks twice as fast (all durations and pauses halved).
    fitted_on : int
        Number of unit instances the means were fitted on (0 = defaults).
    """

    language: str
    means: dict[str, float] = field(default_factory=dict)
    spreads: dict[str, float] = field(default_factory=dict)
    rate: float = 1.0
    fitted_on: int = 0

    def __post_init__(self) -> None:
        if not (self.rate > 0 and math.isfinite(self.rate)):
            raise ValueError(f"speaking rate must be a positive number, got {self.rate!r}")
        self._inventory = get_language(self.language)

    def default_mean(self, label: str) -> float:
        info = self._inventory.info(label)
        if self.language == "en" and label in _LONG_ENGLISH_VOWELS:
            return _LONG_ENGLISH_VOWELS[label]
        mean = _DEFAULT_MEAN[info.kind]
        if info.kind is UnitKind.FINAL and len(info.sequence) > 1:
            mean += _COMPOUND_FINAL_EXTRA
        return mean

    def mean(self, label: str, tone: int | None = None) -> float:
        """Expected duration of ``label`` (s) at this model's rate."""
        base = self.means.get(label)
        if base is None:
            base = self.default_mean(label)
        if tone is not None and not self.fitted_on:
            base *= TONE_FACTOR.get(tone, 1.0)
        return base / self.rate

    def spread(self, label: str) -> float:
        """Standard deviation of the duration of ``label`` (s) at this model's rate."""
        value = self.spreads.get(label)
        if value is None:
            value = _DEFAULT_SPREAD * (self.means.get(label) or self.default_mean(label))
        return value / self.rate

    def pause(self, mark: str) -> float:
        """Pause length (s) for a punctuation mark (0 for marks that are silent)."""
        return PAUSES.get(mark, 0.0) / self.rate

    def with_rate(self, rate: float) -> DurationModel:
        return DurationModel(self.language, dict(self.means), dict(self.spreads), rate,
                             self.fitted_on)

    def split(self, labels: Sequence[str], start: float, end: float) -> list[tuple[float, float]]:
        """Divide ``[start, end]`` among ``labels`` in proportion to their mean durations.

        The first piece starts at ``start`` and the last ends at ``end`` exactly.
        """
        weights = [self.mean(label) for label in labels]
        total = sum(weights)
        bounds = [start]
        acc = 0.0
        for w in weights[:-1]:
            acc += w
            bounds.append(start + (end - start) * acc / total)
        bounds.append(end)
        return list(itertools.pairwise(bounds))

    # --- fitting and storage ----------------------------------------------------------------

    @classmethod
    def fit(cls, language: str, samples: Mapping[str, Iterable[float]],
            min_count: int = 3) -> DurationModel:
        """Per-label mean and spread from measured durations; labels with fewer than
        ``min_count`` samples keep the defaults."""
        means: dict[str, float] = {}
        spreads: dict[str, float] = {}
        n_total = 0
        for label, values in samples.items():
            values = [float(v) for v in values if v > 0]
            n_total += len(values)
            if len(values) < min_count:
                continue
            mu = sum(values) / len(values)
            var = sum((v - mu) ** 2 for v in values) / (len(values) - 1)
            means[label] = mu
            spreads[label] = math.sqrt(var)
        return cls(language, means, spreads, 1.0, n_total)

    def to_dict(self) -> dict:
        return {"language": self.language, "means": self.means, "spreads": self.spreads,
                "fitted_on": self.fitted_on}

    @classmethod
    def from_dict(cls, data: Mapping) -> DurationModel:
        return cls(data["language"], dict(data.get("means", {})), dict(data.get("spreads", {})),
                   1.0, int(data.get("fitted_on", 0)))


@dataclass(frozen=True)
class PlannedUnit:
    """A unit before it has times: a label with its tone and word, or a pause.

    A pause has ``label == "sil"`` and ``mark`` set to the punctuation (or ``"edge"``).
    """

    label: str
    tone: int | None = None
    word: int | None = None
    mark: str | None = None


def _pause_length(item: PlannedUnit, model: DurationModel) -> float:
    return EDGE_PAUSE / model.rate if item.mark == "edge" else model.pause(item.mark or "")


def time_plan(
    language: str,
    plan: Sequence[PlannedUnit],
    words: Sequence[tuple[str, str]],
    model: DurationModel | None = None,
    edges: bool = True,
    source: str | None = None,
) -> Utterance:
    """Give a planned unit sequence times from the duration model.

    Parameters
    ----------
    plan : sequence of PlannedUnit
        Units and pauses in order. Consecutive pauses merge into one ``sil`` (the longest).
    words : sequence of (text, pronunciation)
        The words that ``PlannedUnit.word`` indexes.
    edges : bool
        Add an edge silence at both ends (if the plan does not start/end with a pause).
    """
    model = model or DurationModel(language)
    steps: list[PlannedUnit] = []
    for item in plan:
        if item.label == SIL:
            length = _pause_length(item, model)
            if length <= 0:
                continue
            if steps and steps[-1].label == SIL:
                prev = steps[-1]
                if length > _pause_length(prev, model):
                    steps[-1] = item
                continue
        steps.append(item)
    if edges:
        if not steps or steps[0].label != SIL:
            steps.insert(0, PlannedUnit(SIL, mark="edge"))
        if steps[-1].label != SIL:
            steps.append(PlannedUnit(SIL, mark="edge"))

    units: list[TimedUnit] = []
    t = 0.0
    for item in steps:
        d = _pause_length(item, model) if item.label == SIL else model.mean(item.label, item.tone)
        units.append(Utterance.make_unit(language, item.label, t, t + d, item.tone, item.word))
        t += d

    word_times: list[Word] = []
    for w, (text, pron) in enumerate(words):
        spans = [u for u in units if u.word == w]
        if spans:
            word_times.append(Word(text, spans[0].start, spans[-1].end, pron))
        else:
            word_times.append(Word(text, 0.0, 0.0, pron))
    return Utterance(language, tuple(units), tuple(word_times), source)
