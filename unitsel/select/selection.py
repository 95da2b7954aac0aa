"""Unit selection over a corpus: the candidate lattice, backoff, the search and its report
(DESIGN.md §4).

For each target unit of an :class:`~unitsel.text.utterance.Utterance` the lattice has one column of
candidates: the corpus's usable clips of the same label. The search
(:func:`unitsel.select.viterbi.viterbi`) then picks one clip per column, minimising

    alpha·sum VD + (1 - alpha)·sum SD + gamma·sum |log(d_clip / d_target)| + w_b·sum D_backoff

Candidates (documented choices)
    A clip is a candidate when the corpus marks it usable and its join data (lip height and
    width of its first and last frame) are finite. ``sil`` is a unit like any other: its
    candidates are the corpus's silence clips. Candidate and target durations are floored at one
    frame of the corpus frame rate (:func:`corpus_fps`; the duration term needs positive
    durations, and a clip always shows at least one frame).

Backoff
    When the corpus has no candidate of a label, the column takes every clip of the *nearest
    labels* in the label's own confusion tree (consonants/vowels, initials/finals; ``sil`` is in
    the vowels/finals tree): among the labels of that tree that have candidates, those at the
    smallest distance D(target, label). In an ultrametric tree that is the lowest node above
    the target that holds any clips, so the backoff climbs the tree only as far as it must.
    Each backed-off candidate pays ``w_b·D(target, its label)`` on top of its target cost, and
    the :class:`Selection` reports it. When the trees in use do not place the target label at
    all (a corpus tree that left it out: D = 1 to every other label), the nearest labels are
    chosen by the default trees (static viseme classes) instead, and the penalty stays
    ``w_b·1``. Backoff never crosses trees: a consonant is never replaced by a vowel.

Shape ranges
    SD is normalised by the corpus's inner-lip height and lip width ranges
    (``Corpus.shape_ranges.shape_distance_ranges()``, a :class:`unitsel.select.costs.ShapeRanges`; a
    zero span makes its term 0).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from unitsel.corpus import CONTEXT_FIELDS
from unitsel.errors import UnitselError
from unitsel.select.confusion import ConfusionTrees, Hardness, default_trees
from unitsel.select.costs import (
    DEFAULT_ALPHA,
    DEFAULT_BACKOFF_WEIGHT,
    CostTables,
    CostWeights,
    ShapeRanges,
    backoff_distance,
    build_cost_tables,
    duration_mismatch,
    shape_distance,
    visual_distance,
)
from unitsel.select.viterbi import Lattice, LatticeColumn, SearchResult, viterbi
from unitsel.text.inventory import get_language
from unitsel.text.utterance import Utterance

#: Two distances closer than this are the same tree level (merge heights are float sums).
_LEVEL_TOLERANCE = 1e-9
_SOURCES = ("corpus", "default")


# --- corpus side --------------------------------------------------------------------------------


def corpus_fps(corpus) -> float:
    """The corpus frame rate: the recordings' fps (the highest when they differ, so a floor of
    one frame is never longer than any recording's frame).

    Raises
    ------
    UnitselError
        When the corpus has no recordings.
    """
    rates = [float(r.fps) for r in corpus.recordings]
    if not rates:
        raise UnitselError(f"{corpus.path}: the corpus has no recordings; build it from "
                           "recordings with `corpus-tools build`")
    return max(rates)


def _hardness_of(corpus, hardness: str | Hardness) -> tuple[Hardness, str]:
    if isinstance(hardness, Hardness):
        return hardness, hardness.source
    if hardness == "corpus":
        return corpus.hardness, "corpus"
    if hardness == "default":
        return Hardness.default(corpus.language), "default"
    raise ValueError(f"hardness={hardness!r}: use 'corpus' (estimated when the corpus was "
                     "built) or 'default' (the inventory's values)")


def _trees_of(corpus, trees: str | ConfusionTrees) -> tuple[ConfusionTrees, str]:
    if isinstance(trees, ConfusionTrees):
        return trees, trees.source
    if trees == "corpus":
        return corpus.trees, "corpus"
    if trees == "default":
        return default_trees(corpus.language), "default"
    raise ValueError(f"trees={trees!r}: use 'corpus' (clustered from the corpus's own "
                     "measurements) or 'default' (from the static viseme classes)")


@dataclass(frozen=True, eq=False)
class _Pool:
    """The candidates of one label, ready for a lattice column."""

    ids: np.ndarray          # corpus unit ids
    labels: np.ndarray       # label index of each (the label itself, or a backoff label)
    contexts: np.ndarray     # (K, 4) context label indices
    durations: np.ndarray    # seconds, floored at one frame
    h_first: np.ndarray
    w_first: np.ndarray
    h_last: np.ndarray
    w_last: np.ndarray
    recording: np.ndarray
    position: np.ndarray


def _label_indices(corpus, values: np.ndarray, tables: CostTables) -> np.ndarray:
    """Inventory indices of a column of corpus labels (one dictionary look-up per distinct
    label)."""
    distinct, inverse = np.unique(values, return_inverse=True)
    try:
        lookup = np.array([tables.index(str(x)) for x in distinct], dtype=np.int64)
    except KeyError as error:
        raise UnitselError(f"{corpus.path}: the units table holds a label that is not a "
                           f"{tables.language!r} unit ({error.args[0]}); the corpus is damaged, "
                           "rebuild it") from None
    return lookup[inverse.reshape(-1)] if distinct.size else np.zeros(0, dtype=np.int64)


class _CorpusCandidates:
    """Per-label candidate pools of one corpus (label indices of one cost table)."""

    def __init__(self, corpus, tables: CostTables, exclude: frozenset[str]):
        units = corpus.units
        self.units = units
        self.label_index = _label_indices(corpus, units["label"], tables)
        self.contexts = np.stack([_label_indices(corpus, units[f], tables)
                                  for f in CONTEXT_FIELDS], axis=1).reshape(len(units), 4)
        self.durations = units["duration"].astype(np.float64)
        joins = np.stack([units[f].astype(np.float64)
                          for f in ("h_first", "w_first", "h_last", "w_last")], axis=1)
        ok = units["usable"].astype(bool) & np.isfinite(joins).all(axis=1)
        ok &= np.isfinite(self.durations)
        for label in exclude:
            ok &= units["label"] != label
        self.ok = ok
        self._ids: dict[str, np.ndarray] = {}
        self._corpus = corpus

    def ids_of(self, label: str) -> np.ndarray:
        """Candidate unit ids of ``label`` (ascending)."""
        if label not in self._ids:
            ids = np.asarray(self._corpus.clips_of(label), dtype=np.int64)
            self._ids[label] = ids[self.ok[ids]] if ids.size else ids
        return self._ids[label]

    def pool(self, ids: np.ndarray, frame: float) -> _Pool:
        """The candidates ``ids``; durations floored at ``frame`` seconds."""
        u = self.units
        return _Pool(ids, self.label_index[ids], self.contexts[ids],
                     np.maximum(self.durations[ids], frame),
                     u["h_first"][ids].astype(np.float64), u["w_first"][ids].astype(np.float64),
                     u["h_last"][ids].astype(np.float64), u["w_last"][ids].astype(np.float64),
                     u["recording"][ids].astype(np.int64), u["position"][ids].astype(np.int64))


def nearest_labels(
    label: str,
    available: Iterable[str],
    trees: ConfusionTrees,
    fallback_trees: ConfusionTrees | None = None,
) -> tuple[tuple[str, ...], float]:
    """The labels a target label backs off to, and their distance D (module docstring).

    Parameters
    ----------
    label : str
        The target label (the corpus has no candidate of it).
    available : iterable of str
        Labels that have candidates.
    trees : ConfusionTrees
        The trees in use; D comes from them.
    fallback_trees : ConfusionTrees, optional
        Ranks the labels when ``trees`` does not place ``label`` (default trees of the language).

    Returns
    -------
    labels : tuple of str
        The nearest labels of the same tree, in inventory order; empty when the tree has none.
    distance : float
        D(label, nearest) in ``trees`` (1.0 when ranked by the fallback trees).
    """
    inventory = get_language(trees.language)
    tree_name = inventory.info(label).tree
    have = set(available)
    pool = [x for x in inventory.labels(tree_name) if x != label and x in have]
    if not pool:
        return (), math.nan
    distance = np.asarray(trees.distances(label, pool), dtype=np.float64)
    rank = distance
    tree = trees.tree_of(label)
    if tree is not None and label not in tree:
        fallback = fallback_trees or default_trees(trees.language)
        rank = np.asarray(fallback.distances(label, pool), dtype=np.float64)
    best = float(rank.min())
    chosen = [k for k in range(len(pool)) if rank[k] <= best + _LEVEL_TOLERANCE]
    return tuple(pool[k] for k in chosen), float(distance[chosen].min())


# --- the lattice -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SelectionLattice:
    """The candidate lattice of one utterance on one corpus, with what the report needs.

    Build one with :func:`build_lattice`; :meth:`select` searches it (the weights are applied by
    the search, so one lattice serves a whole alpha sweep).

    Attributes
    ----------
    lattice : Lattice
        Unweighted target-cost terms and join data, one column per target unit.
    unit_ids : (M,) int64 array
        Corpus unit id of every lattice candidate (flattened like the lattice).
    candidate_labels : (M,) int64 array
        Label index (into ``tables.labels``) of every candidate.
    backoff_labels : tuple of tuple of str
        Per column, the labels backed off to (empty when the column has clips of its own label).
    target_durations : (N,) float array
        Target durations (s) after the one-frame floor.
    """

    corpus: Any
    utterance: Utterance
    lattice: Lattice
    unit_ids: np.ndarray
    candidate_labels: np.ndarray
    backoff_labels: tuple[tuple[str, ...], ...]
    target_durations: np.ndarray
    tables: CostTables
    ranges: ShapeRanges
    fps: float
    hardness: str
    trees: str
    excluded: tuple[str, ...] = ()

    def select(
        self,
        *,
        alpha: float = DEFAULT_ALPHA,
        gamma: float = 0.0,
        backoff_weight: float = DEFAULT_BACKOFF_WEIGHT,
        prune_to: int | None = None,
    ) -> Selection:
        """The best clip sequence through this lattice (see :func:`select_units`)."""
        weights = CostWeights(alpha, gamma, backoff_weight)
        result = viterbi(self.lattice, self.ranges, weights, prune_to=prune_to)
        return _selection(self, result)


def build_lattice(
    corpus,
    utterance: Utterance,
    *,
    hardness: str | Hardness = "corpus",
    trees: str | ConfusionTrees = "corpus",
    exclude_labels: Iterable[str] = (),
) -> SelectionLattice:
    """One column of candidates per target unit of ``utterance`` (module docstring).

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus
    utterance : Utterance
        The target units, in the corpus's language.
    hardness : {"corpus", "default"} or Hardness
        H(u) of VD: the corpus's estimates or the inventory defaults.
    trees : {"corpus", "default"} or ConfusionTrees
        D of VD and of the backoff: the corpus's trees or the static-viseme default trees.
    exclude_labels : iterable of str
        Treat these labels as if the corpus had no clip of them (ablations; they back off).

    Raises
    ------
    UnitselError
        For an utterance in another language than the corpus, an empty utterance, or target
        labels that neither a clip nor a backoff can serve (the message names the labels and
        the corpus).
    ValueError
        For an unknown ``hardness``/``trees`` name or an excluded label not in the inventory.
    """
    inventory = get_language(corpus.language)
    if utterance.language != inventory.code:
        raise UnitselError(
            f"the utterance is {get_language(utterance.language).name} but the corpus "
            f"{corpus.path} is {inventory.name}: use a corpus recorded in the utterance's "
            f"language, or give {inventory.name} input")
    if not len(utterance):
        raise UnitselError("the utterance has no units: nothing to select")
    excluded = tuple(dict.fromkeys(str(x) for x in exclude_labels))
    unknown = [x for x in excluded if x not in inventory]
    if unknown:
        raise ValueError(f"exclude_labels: {', '.join(map(repr, unknown))} are not "
                         f"{inventory.name} units")
    hardness_values, hardness_source = _hardness_of(corpus, hardness)
    tree_set, trees_source = _trees_of(corpus, trees)
    tables = build_cost_tables(tree_set, inventory.code, hardness_values.values)
    candidates = _CorpusCandidates(corpus, tables, frozenset(excluded))

    labels = utterance.labels
    served = {label: candidates.ids_of(label) for label in dict.fromkeys(labels)}
    missing = [label for label, ids in served.items() if ids.size == 0]
    backoffs: dict[str, tuple[str, ...]] = {}
    if missing:
        available = [x for x in inventory.labels() if candidates.ids_of(x).size]
        fallback = default_trees(inventory.code) if trees_source != "default" else tree_set
        unserved = []
        for label in missing:
            nearest, _ = nearest_labels(label, available, tree_set, fallback)
            if not nearest:
                unserved.append(label)
                continue
            backoffs[label] = nearest
            served[label] = np.sort(np.concatenate([candidates.ids_of(x) for x in nearest]))
        if unserved:
            raise _unserved_error(corpus, inventory, unserved, excluded)

    fps = corpus_fps(corpus)
    ranges = corpus.shape_ranges.shape_distance_ranges()
    frame = 1.0 / fps
    pools = {label: candidates.pool(ids, frame) for label, ids in served.items()}
    target_durations = np.array([max(u.duration, frame) for u in utterance.units])
    contexts = tables.utterance_contexts(utterance)
    columns, ids, cand_labels = [], [], []
    for n, label in enumerate(labels):
        pool = pools[label]
        target = tables.index(label)
        columns.append(LatticeColumn(
            visual=visual_distance(contexts[n], pool.contexts, tables.distance_matrix,
                                   tables.hardness),
            h_first=pool.h_first, w_first=pool.w_first, h_last=pool.h_last, w_last=pool.w_last,
            recording=pool.recording, position=pool.position,
            duration=duration_mismatch(pool.durations, float(target_durations[n])),
            backoff=backoff_distance(target, pool.labels, tables.distance_matrix),
        ))
        ids.append(pool.ids)
        cand_labels.append(pool.labels)
    return SelectionLattice(
        corpus=corpus,
        utterance=utterance,
        lattice=Lattice.from_columns(columns),
        unit_ids=np.concatenate(ids).astype(np.int64),
        candidate_labels=np.concatenate(cand_labels).astype(np.int64),
        backoff_labels=tuple(backoffs.get(label, ()) for label in labels),
        target_durations=target_durations,
        tables=tables,
        ranges=ranges,
        fps=fps,
        hardness=hardness_source,
        trees=trees_source,
        excluded=excluded,
    )


def _unserved_error(corpus, inventory, unserved: list[str], excluded: tuple[str, ...]):
    trees = sorted({inventory.info(x).tree for x in unserved})
    names = ", ".join(unserved)
    if corpus.n_units == 0:
        why = "the corpus has no clips at all"
    else:
        why = (f"the corpus has no usable clip of any other label of the "
               f"{' or '.join(trees)} tree")
        if excluded:
            why += f" (excluded: {', '.join(excluded)})"
    return UnitselError(
        f"{corpus.path}: no clips of {names} and nothing to back off to: {why}; build the "
        f"corpus from {inventory.name} recordings that contain these units")


def select_units(
    corpus,
    utterance: Utterance,
    *,
    alpha: float = DEFAULT_ALPHA,
    gamma: float = 0.0,
    backoff_weight: float = DEFAULT_BACKOFF_WEIGHT,
    prune_to: int | None = None,
    hardness: str | Hardness = "corpus",
    trees: str | ConfusionTrees = "corpus",
    exclude_labels: Iterable[str] = (),
) -> Selection:
    """Choose one corpus clip per target unit of ``utterance`` (DESIGN.md §4).

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus
    utterance : Utterance
        Target units with times (from text and a duration model, or from an alignment).
    alpha : float
        Context weight in [0, 1]: target cost alpha·VD, join cost (1 - alpha)·SD.
    gamma : float
        Weight (>= 0) of the duration term |log(d_clip / d_target)|; 0 is the seed's cost.
    backoff_weight : float
        w_b (>= 0), the weight of the backoff penalty D(target label, clip label).
    prune_to : int, optional
        Keep the ``prune_to`` lowest target costs per column before searching (off by default:
        the search is then exact).
    hardness : {"corpus", "default"} or Hardness
    trees : {"corpus", "default"} or ConfusionTrees
    exclude_labels : iterable of str
        Labels treated as absent from the corpus (they back off).

    Returns
    -------
    Selection

    Raises
    ------
    UnitselError
        See :func:`build_lattice`.
    ValueError
        For alpha, gamma, backoff_weight or prune_to out of range
        (:class:`unitsel.select.costs.CostWeights`).
    """
    CostWeights(alpha, gamma, backoff_weight)  # bad weights fail before the lattice is built
    lattice = build_lattice(corpus, utterance, hardness=hardness, trees=trees,
                            exclude_labels=exclude_labels)
    return lattice.select(alpha=alpha, gamma=gamma, backoff_weight=backoff_weight,
                          prune_to=prune_to)


# --- the result --------------------------------------------------------------------------------


@dataclass(frozen=True)
class SelectedUnit:
    """The clip chosen for one target unit.

    Attributes
    ----------
    index : int
        Position of the target unit in the utterance.
    label, start, end : str, float, float
        The target unit and its times (s).
    clip : int
        Corpus unit id of the chosen clip.
    clip_label : str
        Its label (differs from ``label`` after a backoff).
    recording, recording_name, position : int, str, int
        Its recording (id and file stem) and position in that recording.
    visual_distance : float
        VD of the clip's recorded context against the target's (unweighted).
    shape_distance : float
        SD of the join into this clip from the previous one (0 for the first unit and for a
        natural join).
    natural_join : bool
        The previous clip is the one before it in the same recording (SD = 0 by definition).
    duration_ratio : float
        Clip duration / target duration (both floored at one frame).
    backoff : bool
        No clip of ``label`` was available and a neighbour in the confusion tree was used.
    backoff_distance : float
        D(label, clip_label) (0 without backoff).
    context_cost, join_cost, duration_cost, backoff_cost : float
        alpha·VD, (1 - alpha)·SD, gamma·|log ratio| and w_b·D: this unit's share of the total.
    run : int
        Index of the contiguous run (:class:`Run`) the clip belongs to.
    candidates : int
        Candidates searched in this column (after pruning).
    """

    index: int
    label: str
    start: float
    end: float
    clip: int
    clip_label: str
    recording: int
    recording_name: str
    position: int
    visual_distance: float
    shape_distance: float
    natural_join: bool
    duration_ratio: float
    backoff: bool
    backoff_distance: float
    context_cost: float
    join_cost: float
    duration_cost: float
    backoff_cost: float
    run: int
    candidates: int

    @property
    def backoff_label(self) -> str | None:
        """The label backed off to, or None."""
        return self.clip_label if self.backoff else None

    @property
    def cost(self) -> float:
        """This unit's share of the total cost."""
        return self.context_cost + self.join_cost + self.duration_cost + self.backoff_cost


@dataclass(frozen=True)
class Run:
    """A maximal stretch of consecutive clips from one recording: target units
    ``start .. stop - 1`` take clips ``first_clip .. first_clip + length - 1``."""

    id: int
    recording: int
    recording_name: str
    start: int
    stop: int
    first_clip: int

    @property
    def length(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True, eq=False)
class Selection:
    """The chosen clip of every target unit, its costs and the contiguous runs.

    Attributes
    ----------
    units : tuple of SelectedUnit
    runs : tuple of Run
    total_cost : float
        The search's minimum; equals the sum of the units' cost parts (:meth:`parts_total`).
    weights : CostWeights
    hardness, trees : str
        Where H and the confusion trees came from (``"corpus"`` or ``"default"``).
    corpus : str
        Path of the corpus.
    language : str
    fps : float
        The corpus frame rate used for the one-frame duration floor.
    backoff_offers : dict of str to tuple of str
        Each target label the corpus could not serve and the labels it backed off to.
    excluded : tuple of str
        Labels excluded on request.
    search : SearchResult
        The raw search result (choices within columns, per-step cost parts).
    """

    units: tuple[SelectedUnit, ...]
    runs: tuple[Run, ...]
    total_cost: float
    weights: CostWeights
    hardness: str
    trees: str
    corpus: str
    language: str
    fps: float
    backoff_offers: dict[str, tuple[str, ...]] = field(default_factory=dict)
    excluded: tuple[str, ...] = ()
    search: SearchResult | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.units)

    @property
    def clips(self) -> np.ndarray:
        """Corpus unit ids of the chosen clips, in target order."""
        return np.array([u.clip for u in self.units], dtype=np.int64)

    @property
    def backoffs(self) -> list[SelectedUnit]:
        """The units that took a clip of another label."""
        return [u for u in self.units if u.backoff]

    @property
    def n_joins(self) -> int:
        """Joins between clips that are not consecutive in one recording (= runs - 1)."""
        return sum(1 for u in self.units[1:] if not u.natural_join)

    def parts_total(self) -> float:
        """Sum of every unit's cost parts (equals :attr:`total_cost` up to rounding)."""
        return math.fsum(x for u in self.units for x in
                         (u.context_cost, u.join_cost, u.duration_cost, u.backoff_cost))

    def summary(self) -> str:
        """One line for people: units, joins, runs, backoffs, total cost, weights."""
        w = self.weights
        recordings = len({u.recording for u in self.units})
        backoff = ""
        if self.backoffs:
            pairs = dict.fromkeys(f"{u.label}->{u.clip_label}" for u in self.backoffs)
            backoff = f" ({', '.join(pairs)})"
        prune = "" if self.search is None or self.search.pruned_to is None else (
            f", pruned to {self.search.pruned_to} per column")
        return (f"{len(self.units)} units from {recordings} recording(s): {len(self.runs)} runs, "
                f"{self.n_joins} joins, {len(self.backoffs)} backoffs{backoff}; total cost "
                f"{self.total_cost:.4f} (alpha={w.alpha:g}, gamma={w.gamma:g}, "
                f"w_b={w.backoff_weight:g}; hardness {self.hardness}, trees {self.trees}"
                f"{prune})")

    def explain(self) -> str:
        """A table: per target unit its times, the chosen clip (recording:position), VD, SD,
        duration ratio, backoff and run; then the summary line."""
        clip_names = [f"{u.recording_name}:{u.position}" for u in self.units]
        backoffs = [f"{u.label}->{u.clip_label} D={u.backoff_distance:.2f}" if u.backoff else ""
                    for u in self.units]
        width = max([len("clip"), *map(len, clip_names)])
        b_width = max([len("backoff"), *map(len, backoffs)])
        rows = [f"{'#':>3} {'unit':<5} {'start':>7} {'end':>7}  {'clip':<{width}} {'label':<5} "
                f"{'VD':>6} {'SD':>7} {'dur':>5}  {'backoff':<{b_width}} {'run':>3}"]
        for u, name, backoff in zip(self.units, clip_names, backoffs, strict=True):
            if u.index == 0:
                sd = "-"
            elif u.natural_join:
                sd = "natural"
            else:
                sd = f"{u.shape_distance:.4f}"
            rows.append(f"{u.index + 1:>3} {u.label:<5} {u.start:7.3f} {u.end:7.3f}  "
                        f"{name:<{width}} {u.clip_label:<5} {u.visual_distance:6.3f} {sd:>7} "
                        f"{u.duration_ratio:5.2f}  {backoff:<{b_width}} {u.run:>3}")
        rows.append("VD: context distance; SD: shape distance of the join into the clip "
                    "(natural: the next clip of the same recording); dur: clip / target "
                    "duration")
        rows.append(self.summary())
        return "\n".join(rows)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: weights, sources, totals, runs and every unit's choice and costs."""
        w = self.weights
        return {
            "format": "unitsel-selection",
            "version": 1,
            "corpus": self.corpus,
            "language": self.language,
            "weights": {"alpha": w.alpha, "gamma": w.gamma, "backoff_weight": w.backoff_weight},
            "hardness": self.hardness,
            "trees": self.trees,
            "pruned_to": None if self.search is None else self.search.pruned_to,
            "fps": self.fps,
            "total_cost": self.total_cost,
            "n_units": len(self.units),
            "n_joins": self.n_joins,
            "n_runs": len(self.runs),
            "n_backoffs": len(self.backoffs),
            "backoff_offers": {k: list(v) for k, v in self.backoff_offers.items()},
            "excluded": list(self.excluded),
            "runs": [{"id": r.id, "recording": r.recording, "recording_name": r.recording_name,
                      "start": r.start, "stop": r.stop, "first_clip": r.first_clip,
                      "length": r.length} for r in self.runs],
            "units": [{
                "index": u.index, "label": u.label, "start": u.start, "end": u.end,
                "clip": u.clip, "clip_label": u.clip_label, "recording": u.recording,
                "recording_name": u.recording_name, "position": u.position,
                "visual_distance": u.visual_distance, "shape_distance": u.shape_distance,
                "natural_join": u.natural_join, "duration_ratio": u.duration_ratio,
                "backoff": u.backoff, "backoff_label": u.backoff_label,
                "backoff_distance": u.backoff_distance, "context_cost": u.context_cost,
                "join_cost": u.join_cost, "duration_cost": u.duration_cost,
                "backoff_cost": u.backoff_cost, "run": u.run, "candidates": u.candidates,
            } for u in self.units],
        }


def _selection(lattice: SelectionLattice, result: SearchResult) -> Selection:
    """Turn a search result into the report of chosen clips, parts and runs."""
    lat = lattice.lattice
    chosen = lat.offsets[:-1] + result.choice
    clips = lattice.unit_ids[chosen]
    labels = lattice.tables.labels
    corpus = lattice.corpus
    units_table = corpus.units
    names = {r.id: Path(r.path).stem for r in corpus.recordings}
    n = len(chosen)
    shape = np.zeros(n)
    if n > 1:
        a, b = chosen[:-1], chosen[1:]
        shape[1:] = shape_distance(lat.h_last[a], lat.w_last[a], lat.h_first[b], lat.w_first[b],
                                   lattice.ranges, result.consecutive[1:])
    run_ids = np.cumsum(~result.consecutive) - 1
    run_ids[0] = 0
    durations = np.maximum(units_table["duration"][clips].astype(np.float64), 1.0 / lattice.fps)
    ratio = durations / lattice.target_durations
    units = []
    for k in range(n):
        clip = int(clips[k])
        u = units_table[clip]
        target = lattice.utterance.units[k]
        clip_label = labels[int(lattice.candidate_labels[chosen[k]])]
        units.append(SelectedUnit(
            index=k, label=target.label, start=float(target.start), end=float(target.end),
            clip=clip, clip_label=clip_label, recording=int(u["recording"]),
            recording_name=names.get(int(u["recording"]), str(int(u["recording"]))),
            position=int(u["position"]), visual_distance=float(lat.visual[chosen[k]]),
            shape_distance=float(shape[k]), natural_join=bool(result.consecutive[k]),
            duration_ratio=float(ratio[k]), backoff=clip_label != target.label,
            backoff_distance=float(lat.backoff[chosen[k]]),
            context_cost=float(result.context_cost[k]), join_cost=float(result.join_cost[k]),
            duration_cost=float(result.duration_cost[k]),
            backoff_cost=float(result.backoff_cost[k]), run=int(run_ids[k]),
            candidates=int(result.candidates[k]),
        ))
    runs = []
    starts = [k for k in range(n) if k == 0 or not result.consecutive[k]]
    for r, start in enumerate(starts):
        stop = starts[r + 1] if r + 1 < len(starts) else n
        first = units[start]
        runs.append(Run(r, first.recording, first.recording_name, start, stop, first.clip))
    offers = {lattice.utterance.units[k].label: offer
              for k, offer in enumerate(lattice.backoff_labels) if offer}
    return Selection(
        units=tuple(units),
        runs=tuple(runs),
        total_cost=float(result.total_cost),
        weights=result.weights,
        hardness=lattice.hardness,
        trees=lattice.trees,
        corpus=str(corpus.path),
        language=corpus.language,
        fps=lattice.fps,
        backoff_offers=offers,
        excluded=lattice.excluded,
        search=result,
    )


__all__ = [
    "Run",
    "SelectedUnit",
    "Selection",
    "SelectionLattice",
    "build_lattice",
    "corpus_fps",
    "nearest_labels",
    "select_units",
]
