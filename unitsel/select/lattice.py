"""Unit selection over a corpus: the candidate lattice, backoff and the search (DESIGN.md §4).

For each target unit of an :class:`~unitsel.text.utterance.Utterance` the lattice has one column
of candidates: the corpus's usable clips of the same label. The search
(:meth:`SelectionLattice.select`, :func:`unitsel.select.viterbi.viterbi`) then picks one clip per
column, minimising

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
    the :class:`~unitsel.select.selection.Selection` reports it. When the trees in use do not
    place the target label at all (a corpus tree that left it out: D = 1 to every other label),
    the nearest labels are chosen by the default trees (static viseme classes) instead, and the
    penalty stays ``w_b·1``. Backoff never crosses trees: a consonant is never replaced by a vowel.

Shape ranges
    SD is normalised by the corpus's inner-lip height and lip width ranges
    (:meth:`unitsel.select.costs.ShapeRanges.from_corpus`; a zero span makes its term 0).

Given clips
    :meth:`SelectionLattice.evaluate` reports any clip sequence (one clip per target unit, e.g. a
    baseline's) as the search would: it searches the lattice whose columns hold only those clips,
    so the costs, runs and report come from the same code as the search's. The result of the
    search is a :class:`unitsel.select.selection.Selection`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from unitsel.corpus import CONTEXT_FIELDS
from unitsel.corpus.clips import output_frame_count
from unitsel.errors import UnitselError
from unitsel.select.confusion import ConfusionTrees, corpus_trees, default_trees
from unitsel.select.costs import (
    DEFAULT_ALPHA,
    DEFAULT_BACKOFF_WEIGHT,
    DEFAULT_BETA,
    CostTables,
    CostWeights,
    ShapeRanges,
    backoff_distance,
    build_cost_tables,
    duration_mismatch,
    shape_distance,
    visual_distance,
)
from unitsel.select.guide import (
    DEFAULT_CONTRAST,
    DEFAULT_DURATION_SCALE,
    DEFAULT_TAU,
    GuideTrack,
    TrajectoryGuide,
)
from unitsel.select.hardness import HARD_UNIT, Hardness, corpus_hardness
from unitsel.select.selection import Run, SelectedUnit, Selection
from unitsel.select.viterbi import Lattice, LatticeColumn, SearchResult, search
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
        return corpus_hardness(corpus), "corpus"
    if hardness == "default":
        return Hardness.default(corpus.language), "default"
    raise ValueError(f"hardness={hardness!r}: use 'corpus' (estimated when the corpus was "
                     "built) or 'default' (the inventory's values)")


def _trees_of(corpus, trees: str | ConfusionTrees) -> tuple[ConfusionTrees, str]:
    if isinstance(trees, ConfusionTrees):
        return trees, trees.source
    if trees == "corpus":
        return corpus_trees(corpus), "corpus"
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
        self.joinable = units["usable"].astype(bool) & np.isfinite(joins).all(axis=1)
        self.joinable &= np.isfinite(self.durations)
        ok = self.joinable.copy()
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
    the search, so one lattice serves a whole alpha sweep) and :meth:`evaluate` reports a given
    choice of clips the same way.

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
    candidates : object
        The corpus's clips with their label indices, contexts and join data (what columns are
        built from; :meth:`evaluate` builds its own).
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
    candidates: _CorpusCandidates
    excluded: tuple[str, ...] = ()
    guide: TrajectoryGuide | None = None
    guide_track: GuideTrack | None = None

    def select(
        self,
        *,
        alpha: float = DEFAULT_ALPHA,
        beta: float = DEFAULT_BETA,
        gamma: float = 0.0,
        backoff_weight: float = DEFAULT_BACKOFF_WEIGHT,
        prune_to: int | None = None,
    ) -> Selection:
        """The best clip sequence through this lattice (see :func:`select_units`)."""
        weights = CostWeights(alpha, gamma, backoff_weight, beta)
        result = search(self.lattice, self.ranges, weights, prune_to=prune_to)
        return _selection(self, result)

    def evaluate(
        self,
        clips: Sequence[int],
        *,
        alpha: float = DEFAULT_ALPHA,
        beta: float = DEFAULT_BETA,
        gamma: float = 0.0,
        backoff_weight: float = DEFAULT_BACKOFF_WEIGHT,
    ) -> Selection:
        """The :class:`~unitsel.select.selection.Selection` of given clips, with the cost parts
        and runs the search reports (DESIGN.md §4), for clip sequences chosen without it.

        It searches the lattice whose column ``n`` holds ``clips[n]`` alone, so costs, runs and
        report come from :meth:`select`'s code: evaluating the search's own clips gives its
        selection and total cost, and any other choice among this lattice's candidates costs at
        least as much (exact search).

        Parameters
        ----------
        clips : sequence of int
            Corpus unit id of one clip per target unit. Any usable clip with lip measures at
            both ends will do, also one outside its column (a clip of another label pays the
            backoff term ``w_b·D(target label, clip label)``).
        alpha, beta, gamma, backoff_weight : float
            The weights, as for :meth:`select` (TG against this lattice's guide).

        Returns
        -------
        Selection
            ``candidates`` is 1 for every unit; ``search`` is the search over those clips.

        Raises
        ------
        ValueError
            For a number of clips other than the number of target units, or clips the corpus
            cannot join (unknown ids, unusable, or without lip measures).
        """
        CostWeights(alpha, gamma, backoff_weight, beta)  # bad weights fail before any work
        restricted = replace(self, **self._restricted_to(clips))
        return restricted.select(alpha=alpha, beta=beta, gamma=gamma,
                                 backoff_weight=backoff_weight)

    def with_guide_track(self, height: np.ndarray, width: np.ndarray) -> SelectionLattice:
        """This lattice with TG computed against another per-frame track (same output frames
        as :attr:`guide_track`), e.g. the recording's own lips: the oracle guide of
        ``benchmarks/ablation.py --oracle``. Frames where the given track is unknown (NaN)
        keep the guide's prediction."""
        if self.guide is None or self.guide_track is None:
            raise ValueError("this lattice has no trajectory guide")
        own = self.guide_track
        height = np.asarray(height, dtype=np.float64)
        width = np.asarray(width, dtype=np.float64)
        if height.shape != own.height.shape or width.shape != own.width.shape:
            raise ValueError(f"a track of {height.shape} / {width.shape} frames for a guide of "
                             f"{own.height.shape}")
        track = replace(own, height=np.where(np.isfinite(height), height, own.height),
                        width=np.where(np.isfinite(width), width, own.width))
        offsets = self.lattice.offsets
        distances = [self.guide.distances(track, n, self.unit_ids[offsets[n]:offsets[n + 1]])
                     for n in range(len(self.utterance.units))]
        return replace(self, lattice=replace(self.lattice, guide=np.concatenate(distances)),
                       guide_track=track)

    def _restricted_to(self, clips: Sequence[int]) -> dict[str, Any]:
        """The lattice fields of a lattice whose column ``n`` holds only ``clips[n]``."""
        clips = np.asarray(clips, dtype=np.int64).reshape(-1)
        if len(clips) != len(self.utterance):
            raise ValueError(f"{len(clips)} clips for {len(self.utterance)} target units")
        known = (clips >= 0) & (clips < len(self.candidates.joinable))
        bad = ~known
        bad[known] = ~self.candidates.joinable[clips[known]]
        if bad.any():
            raise ValueError(f"clips {clips[bad].tolist()} of {self.corpus.path} cannot be joined "
                             "(unknown ids, not usable, or without lip measures at their ends)")
        frame = 1.0 / self.fps
        pools = [self.candidates.pool(clips[n:n + 1], frame) for n in range(len(clips))]
        lattice, ids, labels = _lattice_of(pools, self.utterance, self.tables,
                                           self.target_durations, self.guide, self.guide_track)
        return {"lattice": lattice, "unit_ids": ids, "candidate_labels": labels}


def build_lattice(
    corpus,
    utterance: Utterance,
    *,
    hardness: str | Hardness = "corpus",
    trees: str | ConfusionTrees = "corpus",
    exclude_labels: Iterable[str] = (),
    guide_tau: float = DEFAULT_TAU,
    guide_contrast: float = DEFAULT_CONTRAST,
    guide_duration_scale: float | None = DEFAULT_DURATION_SCALE,
    output_fps: float | None = None,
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
    guide_tau, guide_contrast, guide_duration_scale
        The trajectory guide's context temperature, contrast and duration scale
        (:class:`unitsel.select.guide.TrajectoryGuide`).
    output_fps : float, optional
        The output video's frame rate: the guide judges the frames the renderer will show
        (default the corpus's, the renderer's default). The one-frame floor of the target
        durations stays the corpus's frame.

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
    ranges = ShapeRanges.from_corpus(corpus)
    frame = 1.0 / fps
    pools = {label: candidates.pool(ids, frame) for label, ids in served.items()}
    target_durations = np.array([max(u.duration, frame) for u in utterance.units])
    column_pools = [pools[label] for label in labels]
    contexts = tables.utterance_contexts(utterance)
    visual = [visual_distance(contexts[n], pool.contexts, tables.distance_matrix,
                              tables.hardness) for n, pool in enumerate(column_pools)]
    guide = TrajectoryGuide(corpus, tau=guide_tau, contrast=guide_contrast,
                            duration_scale=guide_duration_scale)
    hard = np.array([hardness_values.get(u.label, 0.0) >= HARD_UNIT for u in utterance.units])
    shown_fps = fps if output_fps is None else float(output_fps)
    if not (shown_fps > 0 and np.isfinite(shown_fps)):
        raise ValueError(f"fps must be a positive number, got {output_fps!r}")
    guide_track = guide.predict(
        [u.start for u in utterance.units], [u.end for u in utterance.units],
        [pool.ids for pool in column_pools], visual,
        output_frame_count(utterance.end, shown_fps), shown_fps, hard)
    lattice, ids, cand_labels = _lattice_of(column_pools, utterance, tables, target_durations,
                                            guide, guide_track, visual)
    return SelectionLattice(
        corpus=corpus,
        utterance=utterance,
        lattice=lattice,
        unit_ids=ids,
        candidate_labels=cand_labels,
        backoff_labels=tuple(backoffs.get(label, ()) for label in labels),
        target_durations=target_durations,
        tables=tables,
        ranges=ranges,
        fps=fps,
        hardness=hardness_source,
        trees=trees_source,
        candidates=candidates,
        excluded=excluded,
        guide=guide,
        guide_track=guide_track,
    )


def _lattice_of(pools: Sequence[_Pool], utterance: Utterance, tables: CostTables,
                target_durations: np.ndarray, guide: TrajectoryGuide | None = None,
                guide_track: GuideTrack | None = None,
                visual: Sequence[np.ndarray] | None = None,
                ) -> tuple[Lattice, np.ndarray, np.ndarray]:
    """The lattice of one candidate pool per target unit, with the unit id and label index of
    every candidate (flattened like the lattice); TG against ``guide_track`` when given, VD
    computed here unless given."""
    contexts = tables.utterance_contexts(utterance)
    if visual is None:
        visual = [visual_distance(contexts[n], pool.contexts, tables.distance_matrix,
                                  tables.hardness) for n, pool in enumerate(pools)]
    columns = []
    for n, (unit, pool) in enumerate(zip(utterance.units, pools, strict=True)):
        target = tables.index(unit.label)
        columns.append(LatticeColumn(
            visual=visual[n],
            h_first=pool.h_first, w_first=pool.w_first, h_last=pool.h_last, w_last=pool.w_last,
            recording=pool.recording, position=pool.position,
            duration=duration_mismatch(pool.durations, float(target_durations[n])),
            backoff=backoff_distance(target, pool.labels, tables.distance_matrix),
            guide=None if guide is None or guide_track is None else guide.distances(
                guide_track, n, pool.ids),
        ))
    return (Lattice.from_columns(columns),
            np.concatenate([pool.ids for pool in pools]).astype(np.int64),
            np.concatenate([pool.labels for pool in pools]).astype(np.int64))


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
    beta: float = DEFAULT_BETA,
    gamma: float = 0.0,
    backoff_weight: float = DEFAULT_BACKOFF_WEIGHT,
    prune_to: int | None = None,
    hardness: str | Hardness = "corpus",
    trees: str | ConfusionTrees = "corpus",
    exclude_labels: Iterable[str] = (),
    guide_tau: float = DEFAULT_TAU,
    guide_contrast: float = DEFAULT_CONTRAST,
    guide_duration_scale: float | None = DEFAULT_DURATION_SCALE,
    output_fps: float | None = None,
) -> Selection:
    """Choose one corpus clip per target unit of ``utterance`` (DESIGN.md §4).

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus
    utterance : Utterance
        Target units with times (from text and a duration model, or from an alignment).
    alpha : float
        Context weight in [0, 1]: target cost alpha·VD, join cost (1 - alpha)·SD.
    beta : float
        Weight (>= 0) of the trajectory-guide term TG (:mod:`unitsel.select.guide`); 0 is the
        seed's cost.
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
    guide_tau, guide_contrast, guide_duration_scale
        The guide's context temperature, contrast and duration scale (:func:`build_lattice`).
    output_fps : float, optional
        The output video's frame rate, at which the guide judges the frames
        (:func:`build_lattice`; default the corpus's).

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
    CostWeights(alpha, gamma, backoff_weight, beta)  # bad weights fail before any work
    lattice = build_lattice(corpus, utterance, hardness=hardness, trees=trees,
                            exclude_labels=exclude_labels, guide_tau=guide_tau,
                            guide_contrast=guide_contrast,
                            guide_duration_scale=guide_duration_scale, output_fps=output_fps)
    return lattice.select(alpha=alpha, beta=beta, gamma=gamma, backoff_weight=backoff_weight,
                          prune_to=prune_to)


# --- the report ----------------------------------------------------------------------------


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
            guide_distance=float(lat.guide[chosen[k]]), guide_cost=float(result.guide_cost[k]),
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
    "SelectionLattice",
    "build_lattice",
    "corpus_fps",
    "nearest_labels",
    "select_units",
]
