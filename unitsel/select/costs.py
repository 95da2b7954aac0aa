"""The co-articulation cost of unit selection, over numpy arrays (DESIGN.md §4).

For target unit *i* and corpus candidate *j* (the seed's cost plus two optional terms):

    target cost      = alpha * VD(i, j) + beta * TG(i, j) + gamma * |log(d_j / d_i)|
                       + w_b * D(label_i, label_j)
    transition cost  = (1 - alpha) * SD(j_i, j_{i+1})

The functions here work on label *indices* into one inventory (``get_language(lang).labels()``):
a dense distance matrix ``D[a, b]`` (confusion-tree distance, 0 on the diagonal, at most 1) and a
hardness vector ``H[a]``. :func:`build_cost_tables` makes both from any object with a
``distance(a, b)`` method (a confusion tree, or the two-tree container) and a hardness mapping.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from unitsel.text.inventory import get_language
from unitsel.text.utterance import CONTEXT_OFFSETS, Utterance

# Chosen by the benchmark's alpha sweep (DESIGN.md §4: "chosen by the benchmark ... not
# guessed"; `python -m benchmarks`, results/results.md, "alpha sweep"): on the 29 held-out GRID
# sentences (corpus of the other 257 recordings) 0.2 is within one paired standard error of the
# lowest mouth LMD re-detected on the rendered output (alpha = 0) with fewer joins, and has the
# sweep's lowest inner-lip height RMSE and centred LMD; 0.3 to 1 are 2-2.7 standard errors worse.
DEFAULT_ALPHA = 0.2
# gamma = 0 reproduces the seed's cost exactly (DESIGN.md §4, "Duration").
DEFAULT_GAMMA = 0.0
# beta = 0 is the seed's cost (DESIGN.md §4, "Trajectory guide"; unitsel.select.guide). Chosen by
# 5-fold cross-validation over the 286 shared GRID sentences (benchmarks/tune_guide.py; README,
# "Trajectory guide, 5-fold"): planned lip tracks improve steadily with beta up to 4
# (r(height) 0.811 -> 0.857, r(width) 0.506 -> 0.637), and on the rendered output, re-measured
# by an independent dlib meter on 29 of those sentences, beta = 2 is within one paired standard
# error of beta = 4 (the best) with fewer joins (9.0 vs 11.5 a sentence): the rule alpha was
# chosen by. The second round (the guide's contrast and duration weight, `tune_guide.py
# --tuning-only`, 211 sentences) kept it: beta = 3 gains 0.004 in r(height) and 0.008 in r(width)
# for two more joins a sentence.
DEFAULT_BETA = 2.0
# VD lies in [0, 2]; w_b = 0.5 makes the farthest backoff (D = 1) cost a quarter of the worst
# context mismatch: a backed-off clip is used when it is clearly better, not at any price.
DEFAULT_BACKOFF_WEIGHT = 0.5


# --- weights ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class CostWeights:
    """Weights of the selection cost (DESIGN.md §4).

    Parameters
    ----------
    alpha : float
        Context weight in [0, 1]: target cost ``alpha * VD``, transition cost ``(1 - alpha) * SD``.
    gamma : float
        Weight (>= 0) of the duration term ``|log(d_candidate / d_target)|``; 0 is the seed's cost.
    backoff_weight : float
        Weight w_b (>= 0) of the backoff penalty ``D(target label, candidate label)``.
    beta : float
        Weight (>= 0) of the trajectory-guide term TG (:mod:`unitsel.select.guide`); 0 is the
        seed's cost.
    """

    alpha: float = DEFAULT_ALPHA
    gamma: float = DEFAULT_GAMMA
    backoff_weight: float = DEFAULT_BACKOFF_WEIGHT
    beta: float = DEFAULT_BETA

    def __post_init__(self) -> None:
        checks = (
            ("alpha", self.alpha, 0.0, 1.0, "the context weight alpha must lie in [0, 1]"),
            ("gamma", self.gamma, 0.0, math.inf, "the duration weight gamma must be >= 0"),
            ("backoff_weight", self.backoff_weight, 0.0, math.inf,
             "the backoff weight w_b must be >= 0"),
            ("beta", self.beta, 0.0, math.inf, "the trajectory-guide weight beta must be >= 0"),
        )
        for name, value, low, high, rule in checks:
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{name}={value!r} is not a number: {rule}") from None
            if not (low <= number <= high) or math.isinf(number):
                raise ValueError(f"{name}={value!r} is invalid: {rule}")
            object.__setattr__(self, name, number)

    @property
    def join_weight(self) -> float:
        """``1 - alpha``, the weight of the shape distance SD."""
        return 1.0 - self.alpha


# --- visual distance VD ----------------------------------------------------------------------


def visual_distance(
    target_context: np.ndarray,
    candidate_contexts: np.ndarray,
    distance_matrix: np.ndarray,
    hardness: np.ndarray,
) -> np.ndarray:
    """Visual distance VD between a target's context and each candidate's recorded context.

    DESIGN.md §4: VD = H[-2](1 - H[-1]) D[-2] + H[-1] D[-1] + H[+1] D[+1] + H[+2](1 - H[+1]) D[+2],
    with H[t] = max(H(target unit at t), H(candidate unit at t)) and D[t] = D(target unit at t,
    candidate unit at t).

    Parameters
    ----------
    target_context : (4,) int array
        Label indices of the target's units at offsets -2, -1, +1, +2.
    candidate_contexts : (K, 4) int array
        The same for each of K candidates.
    distance_matrix : (L, L) float array
        Confusion-tree distance ``D[a, b]`` between label indices.
    hardness : (L,) float array
        Hardness ``H[a]`` of each label index.

    Returns
    -------
    (K,) float64 array
    """
    target = np.asarray(target_context, dtype=np.intp)
    candidates = np.asarray(candidate_contexts, dtype=np.intp)
    if target.shape != (4,):
        raise ValueError(f"target_context must have shape (4,), got {target.shape}")
    if candidates.ndim != 2 or candidates.shape[1] != 4:
        raise ValueError(f"candidate_contexts must have shape (K, 4), got {candidates.shape}")
    D = np.asarray(distance_matrix, dtype=np.float64)
    H = np.asarray(hardness, dtype=np.float64)
    # One column (offset) at a time, vectorised over the K candidates.
    h = [np.maximum(H[target[t]], H[candidates[:, t]]) for t in range(4)]
    d = [D[target[t], candidates[:, t]] for t in range(4)]
    m2, m1, p1, p2 = 0, 1, 2, 3  # offsets -2, -1, +1, +2
    return (h[m2] * (1.0 - h[m1]) * d[m2] + h[m1] * d[m1]
            + h[p1] * d[p1] + h[p2] * (1.0 - h[p1]) * d[p2])


# --- shape distance SD -----------------------------------------------------------------------


@dataclass(frozen=True)
class ShapeRanges:
    """Corpus-wide ranges of lip height and width that normalise SD (DESIGN.md §4).

    A zero span (every clip has the same height, say) makes that term 0: no clip pair can differ.
    """

    height_min: float
    height_max: float
    width_min: float
    width_max: float

    def __post_init__(self) -> None:
        for name in ("height_min", "height_max", "width_min", "width_max"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"ShapeRanges.{name}={value!r} must be finite")
            object.__setattr__(self, name, value)
        if self.height_max < self.height_min or self.width_max < self.width_min:
            raise ValueError(
                f"ShapeRanges max below min (height {self.height_min}..{self.height_max}, "
                f"width {self.width_min}..{self.width_max}): pass (min, max) in that order"
            )

    @classmethod
    def from_values(cls, heights: np.ndarray, widths: np.ndarray) -> ShapeRanges:
        """The ranges of the given lip heights and widths (all frames of a corpus)."""
        heights = np.asarray(heights, dtype=np.float64)
        widths = np.asarray(widths, dtype=np.float64)
        if heights.size == 0 or widths.size == 0:
            raise ValueError("ShapeRanges.from_values needs at least one height and one width")
        return cls(float(heights.min()), float(heights.max()),
                   float(widths.min()), float(widths.max()))

    @classmethod
    def from_corpus(cls, corpus) -> ShapeRanges:
        """The SD normalisers of a corpus: the inner-lip height and lip width ranges it stores
        (``corpus.shape_ranges``, a :class:`unitsel.corpus.CorpusShapeRanges`)."""
        stored = corpus.shape_ranges
        return cls(stored.h_min, stored.h_max, stored.w_min, stored.w_max)

    @property
    def inverse_height_span(self) -> float:
        """``1 / (max H - min H)``, or 0 for a zero span."""
        span = self.height_max - self.height_min
        return 1.0 / span if span > 0 else 0.0

    @property
    def inverse_width_span(self) -> float:
        """``1 / (max W - min W)``, or 0 for a zero span."""
        span = self.width_max - self.width_min
        return 1.0 / span if span > 0 else 0.0


def are_consecutive(
    recording_a: np.ndarray, position_a: np.ndarray, recording_b: np.ndarray, position_b: np.ndarray
) -> np.ndarray:
    """Whether clip *b* directly follows clip *a* in the same recording (broadcasting)."""
    return (np.asarray(recording_a) == np.asarray(recording_b)) & (
        np.asarray(position_b) == np.asarray(position_a) + 1
    )


def shape_distance(
    h_last_a: np.ndarray,
    w_last_a: np.ndarray,
    h_first_b: np.ndarray,
    w_first_b: np.ndarray,
    ranges: ShapeRanges,
    consecutive: np.ndarray | bool = False,
) -> np.ndarray:
    """Shape distance SD of joining clip *a* (its last frame) to clip *b* (its first frame).

    DESIGN.md §4: SD = |Ha - Hb| / (max H - min H) + |Wa - Wb| / (max W - min W); SD = 0 for clips
    consecutive in one recording (see :func:`are_consecutive`). Arguments broadcast.
    """
    sd = (np.abs(np.asarray(h_last_a, dtype=np.float64) - h_first_b) * ranges.inverse_height_span
          + np.abs(np.asarray(w_last_a, dtype=np.float64) - w_first_b) * ranges.inverse_width_span)
    return np.where(consecutive, 0.0, sd)


# --- duration and backoff --------------------------------------------------------------------


def duration_mismatch(candidate_durations: np.ndarray, target_duration: float) -> np.ndarray:
    """``|log(d_candidate / d_target)|`` — the duration term before its weight gamma (DESIGN.md §4).

    Durations are in seconds and must be positive.
    """
    durations = np.asarray(candidate_durations, dtype=np.float64)
    if not (target_duration > 0 and math.isfinite(target_duration)):
        raise ValueError(f"target duration {target_duration!r} s must be positive and finite")
    if durations.size and not (np.all(durations > 0) and np.all(np.isfinite(durations))):
        bad = int(np.flatnonzero(~((durations > 0) & np.isfinite(durations)))[0])
        raise ValueError(f"candidate {bad} has duration {durations[bad]!r} s: must be positive")
    return np.abs(np.log(durations / target_duration))


def backoff_distance(
    target_label: int, candidate_labels: np.ndarray, distance_matrix: np.ndarray
) -> np.ndarray:
    """``D(target label, candidate label)`` — the backoff term before its weight w_b (DESIGN.md §4).

    0 for candidates of the target's own label.
    """
    D = np.asarray(distance_matrix, dtype=np.float64)
    return D[int(target_label), np.asarray(candidate_labels, dtype=np.intp)]


# --- the two costs ---------------------------------------------------------------------------


def unit_cost(
    visual: np.ndarray,
    weights: CostWeights,
    duration: np.ndarray | float = 0.0,
    backoff: np.ndarray | float = 0.0,
    guide: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Target cost of candidates: alpha·VD + beta·TG + gamma·|log(d_c/d_t)| + w_b·D
    (DESIGN.md §4).

    ``visual`` is VD, ``guide`` the trajectory-guide distance TG
    (:meth:`unitsel.select.guide.TrajectoryGuide.distances`), ``duration`` the
    :func:`duration_mismatch`, ``backoff`` the :func:`backoff_distance`, all unweighted.
    """
    total = weights.alpha * np.asarray(visual, dtype=np.float64)
    if weights.beta:  # beta = 0: the seed's cost, whatever the guide says
        total = total + weights.beta * np.asarray(guide, dtype=np.float64)
    if weights.gamma:  # gamma = 0: the seed's cost, whatever the durations
        total = total + weights.gamma * np.asarray(duration, dtype=np.float64)
    if weights.backoff_weight:
        total = total + weights.backoff_weight * np.asarray(backoff, dtype=np.float64)
    return total


def transition_cost(shape: np.ndarray, weights: CostWeights) -> np.ndarray:
    """Transition cost (1 - alpha)·SD of joins with shape distance ``shape`` (DESIGN.md §4)."""
    return weights.join_weight * np.asarray(shape, dtype=np.float64)


# --- label-index tables ----------------------------------------------------------------------


class HasDistance(Protocol):
    def distance(self, a: str, b: str) -> float: ...


@dataclass(frozen=True)
class CostTables:
    """Dense label-index tables of one inventory: distances ``D`` and hardness ``H``.

    Attributes
    ----------
    language : str
        Inventory code (``zh``, ``en``).
    labels : tuple of str
        ``get_language(language).labels()``; row/column ``k`` of ``D`` is ``labels[k]``.
    distance_matrix : (L, L) float64 array
        Confusion-tree distance, 0 on the diagonal, within [0, 1].
    hardness : (L,) float64 array
        Hardness in [0, 1].
    default_hardness_labels : tuple of str
        Labels whose hardness came from the inventory default because the mapping lacked them.
    """

    language: str
    labels: tuple[str, ...]
    distance_matrix: np.ndarray
    hardness: np.ndarray
    default_hardness_labels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", {label: k for k, label in enumerate(self.labels)})

    def index(self, label: str) -> int:
        """Index of ``label``; ``KeyError`` names it if it is not in the inventory."""
        try:
            return self._index[label]  # type: ignore[attr-defined]
        except KeyError:
            raise KeyError(f"{label!r} is not a unit of the {self.language!r} inventory") from None

    def indices(self, labels: list[str] | tuple[str, ...]) -> np.ndarray:
        """Indices of several labels, as an int64 array."""
        return np.array([self.index(label) for label in labels], dtype=np.int64)

    def context_indices(self, utterance: Utterance, unit: int) -> np.ndarray:
        """(4,) label indices of unit ``unit``'s context at offsets -2, -1, +1, +2 (``sil`` past
        the edges)."""
        return self.indices([utterance.context(unit, t) for t in CONTEXT_OFFSETS])

    def utterance_contexts(self, utterance: Utterance) -> np.ndarray:
        """(N, 4) context label indices of every unit of ``utterance``."""
        return np.array([self.context_indices(utterance, i) for i in range(len(utterance))],
                        dtype=np.int64).reshape(len(utterance), 4)


def build_cost_tables(
    distance: HasDistance | Callable[[str, str], float],
    language: str,
    hardness: Mapping[str, float] | None = None,
) -> CostTables:
    """Tables ``D[a, b]`` and ``H[a]`` over ``get_language(language).labels()``.

    Parameters
    ----------
    distance : object with ``distance(a, b)``, or a callable ``(a, b) -> float``
        Confusion-tree distance between labels (a two-tree container gives 1 across trees).
    language : str
        Inventory code.
    hardness : mapping label -> float, optional
        Hardness per label (e.g. corpus-estimated). Labels it lacks, or all labels when None,
        take the inventory default; :attr:`CostTables.default_hardness_labels` lists them.

    Raises
    ------
    ValueError
        When a distance or hardness lies outside [0, 1] or D(a, a) != 0, naming the labels.
    """
    inventory = get_language(language)
    labels = tuple(inventory.labels())
    measure = distance.distance if hasattr(distance, "distance") else distance
    D = np.empty((len(labels), len(labels)), dtype=np.float64)
    for a_index, a in enumerate(labels):
        for b_index, b in enumerate(labels):
            D[a_index, b_index] = float(measure(a, b))
    bad = np.argwhere(~((D >= 0) & (D <= 1)))
    if bad.size:
        a, b = labels[bad[0][0]], labels[bad[0][1]]
        raise ValueError(f"distance({a!r}, {b!r}) = {D[bad[0][0], bad[0][1]]!r} lies outside "
                         "[0, 1]: confusion-tree distances are normalised by the root height")
    nonzero = np.flatnonzero(np.diag(D) != 0)
    if nonzero.size:
        a = labels[nonzero[0]]
        raise ValueError(f"distance({a!r}, {a!r}) = {D[nonzero[0], nonzero[0]]!r}, must be 0")
    H = np.empty(len(labels), dtype=np.float64)
    defaulted = []
    for k, label in enumerate(labels):
        if hardness is not None and label in hardness:
            H[k] = float(hardness[label])
        else:
            H[k] = inventory.info(label).hardness
            defaulted.append(label)
        if not 0.0 <= H[k] <= 1.0:
            raise ValueError(f"hardness of {label!r} = {H[k]!r} lies outside [0, 1]")
    D.setflags(write=False)
    H.setflags(write=False)
    return CostTables(inventory.code, labels, D, H, tuple(defaulted))


__all__ = [
    "DEFAULT_ALPHA",
    "DEFAULT_BACKOFF_WEIGHT",
    "DEFAULT_GAMMA",
    "CostTables",
    "CostWeights",
    "ShapeRanges",
    "are_consecutive",
    "backoff_distance",
    "build_cost_tables",
    "duration_mismatch",
    "shape_distance",
    "transition_cost",
    "unit_cost",
    "visual_distance",
]
