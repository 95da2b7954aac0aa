"""Exact Viterbi search over a candidate lattice (DESIGN.md §4, "Search").

The lattice has one column of candidates per target unit. Column *n* holds K_n candidates with
their unweighted target-cost terms (VD, duration mismatch, backoff distance) and the join data of
each clip (lip height and width of its first and last frame, recording id, position of the clip
in its recording). All columns are stored flattened, one array per quantity, with ``offsets``
marking where each column starts (CSR-like), so one compiled call searches the whole lattice.

The search minimises

    sum_n [alpha·VD + gamma·dur + w_b·backoff](j_n) + sum_n (1 - alpha)·SD(j_n, j_{n+1})

exactly, in O(sum K_n K_{n+1}) time and O(sum K_n) memory: transition costs are computed on the
fly inside the compiled loop, never stored as a K×K matrix.

Ties break deterministically: among end candidates of equal total cost the lowest index wins,
and every candidate keeps, among predecessors of equal accumulated cost, the lowest index; the
path is read back from the end. (So of two equal paths 0-1 and 1-0, 1-0 is chosen: its end has
the lower index.)

Weights (alpha, gamma, w_b) are applied by the search, not stored in the lattice, so one lattice
serves a whole alpha sweep.

The compiled kernel lives in :mod:`unitsel.select.viterbi_kernel` (numba is imported with it);
:func:`search`, which the selection uses, runs a small lattice in numpy in a process that has
not loaded the kernel, so a one-sentence command does not pay for numba.
"""

from __future__ import annotations

import math
import operator
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from unitsel.select.costs import (
    CostWeights,
    ShapeRanges,
    are_consecutive,
    shape_distance,
    transition_cost,
    unit_cost,
)

#: Largest K_prev × block temporary of the numpy reference :func:`viterbi_numpy` (floats):
#: ~32 MB. Read at each call.
NUMPY_BLOCK_ELEMENTS = 1 << 22

_FLOAT_FIELDS = ("visual", "duration", "backoff", "guide", "h_first", "w_first", "h_last",
                 "w_last")
_INT_FIELDS = ("recording", "position")
_INT32_MIN, _INT32_MAX = int(np.iinfo(np.int32).min), int(np.iinfo(np.int32).max)


@dataclass(frozen=True, eq=False)
class LatticeColumn:
    """The candidates of one target unit.

    Attributes
    ----------
    visual : (K,) float array
        Visual distance VD of each candidate (unweighted,
        :func:`unitsel.select.costs.visual_distance`).
    h_first, w_first, h_last, w_last : (K,) float arrays
        Lip height and width of the clip's first and last frame.
    recording, position : (K,) int arrays
        Recording id of the clip and its position (unit index) in that recording; two clips
        are consecutive when their recording is the same and the positions differ by +1.
        Stored as int32.
    duration : (K,) float array, optional
        ``|log(d_candidate / d_target)|`` (:func:`unitsel.select.costs.duration_mismatch`); 0 if
        None.
    backoff : (K,) float array, optional
        ``D(target label, candidate label)`` (:func:`unitsel.select.costs.backoff_distance`); 0 if
        None.
    guide : (K,) float array, optional
        The trajectory-guide distance TG (:mod:`unitsel.select.guide`); 0 if None.
    """

    visual: np.ndarray
    h_first: np.ndarray
    w_first: np.ndarray
    h_last: np.ndarray
    w_last: np.ndarray
    recording: np.ndarray
    position: np.ndarray
    duration: np.ndarray | None = None
    backoff: np.ndarray | None = None
    guide: np.ndarray | None = None

    def __len__(self) -> int:
        return len(np.asarray(self.visual))


@dataclass(frozen=True, eq=False)
class Lattice:
    """All columns flattened: column ``n`` is ``[offsets[n], offsets[n + 1])`` of every array.

    Build one with :meth:`from_columns`, or directly from flat arrays of equal length M with
    ``offsets`` of length N + 1 (``offsets[0] = 0``, ``offsets[-1] = M``, every column non-empty).
    """

    offsets: np.ndarray
    visual: np.ndarray
    duration: np.ndarray
    backoff: np.ndarray
    h_first: np.ndarray
    w_first: np.ndarray
    h_last: np.ndarray
    w_last: np.ndarray
    recording: np.ndarray
    position: np.ndarray
    guide: np.ndarray | None = None

    def __post_init__(self) -> None:
        offsets = np.ascontiguousarray(self.offsets, dtype=np.int64)
        if offsets.ndim != 1 or offsets.size < 2 or offsets[0] != 0:
            raise ValueError("lattice offsets must be a 1-d array [0, ..., M] with >= 1 column")
        sizes = np.diff(offsets)
        if np.any(sizes < 1):
            empty = int(np.flatnonzero(sizes < 1)[0])
            raise ValueError(f"lattice column {empty} has no candidates: back off to other "
                             "labels before searching")
        object.__setattr__(self, "offsets", offsets)
        total = int(offsets[-1])
        if self.guide is None:
            object.__setattr__(self, "guide", np.zeros(total))
        for name in _FLOAT_FIELDS + _INT_FIELDS:
            values = np.asarray(getattr(self, name))
            if name in _INT_FIELDS:
                if values.size and not np.issubdtype(values.dtype, np.integer):
                    raise ValueError(f"lattice {name!r} must hold integers, got {values.dtype}")
                # int32 join data: ~12 % faster search than int64 (benchmarks/bench_search.py).
                if values.size and (values.min() < _INT32_MIN or values.max() > _INT32_MAX - 1):
                    raise ValueError(f"lattice {name!r} ids must fit in int32 (got "
                                     f"{values.min()}..{values.max()})")
                dtype = np.int32
            else:
                dtype = np.float64
            values = np.ascontiguousarray(values, dtype=dtype)
            if values.shape != (total,):
                raise ValueError(f"lattice array {name!r} has shape {values.shape}, expected "
                                 f"({total},) = one value per candidate")
            if dtype is np.float64 and not np.all(np.isfinite(values)):
                bad = int(np.flatnonzero(~np.isfinite(values))[0])
                column = int(np.searchsorted(offsets, bad, side="right") - 1)
                raise ValueError(f"lattice {name!r} of candidate {bad - offsets[column]} in "
                                 f"column {column} is {values[bad]!r}: must be finite")
            object.__setattr__(self, name, values)

    @classmethod
    def from_columns(cls, columns: Sequence[LatticeColumn]) -> Lattice:
        """Flatten per-column candidate arrays into one lattice."""
        if not columns:
            raise ValueError("a lattice needs at least one column")
        sizes = []
        for n, column in enumerate(columns):
            k = len(column)
            for name in _FLOAT_FIELDS + _INT_FIELDS:
                values = getattr(column, name)
                if values is not None and np.shape(values) != (k,):
                    raise ValueError(f"lattice column {n}: {name!r} has shape "
                                     f"{np.shape(values)}, expected ({k},)")
            sizes.append(k)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        arrays = {}
        for name in _FLOAT_FIELDS + _INT_FIELDS:
            parts = [np.zeros(len(c)) if getattr(c, name) is None else getattr(c, name)
                     for c in columns]
            arrays[name] = np.concatenate(parts)
        return cls(offsets=offsets, **arrays)

    @property
    def n_columns(self) -> int:
        return len(self.offsets) - 1

    @property
    def sizes(self) -> np.ndarray:
        """K_n, the number of candidates of each column."""
        return np.diff(self.offsets)

    def column(self, n: int) -> LatticeColumn:
        """Column ``n`` as a :class:`LatticeColumn` (views, not copies)."""
        part = slice(int(self.offsets[n]), int(self.offsets[n + 1]))
        return LatticeColumn(**{name: getattr(self, name)[part]
                                for name in _FLOAT_FIELDS + _INT_FIELDS})

    def target_costs(self, weights: CostWeights) -> np.ndarray:
        """(M,) target cost alpha·VD + beta·TG + gamma·dur + w_b·backoff of every candidate
        (DESIGN.md §4)."""
        return unit_cost(self.visual, weights, self.duration, self.backoff, self.guide)

    def subset(self, keep: Sequence[np.ndarray]) -> Lattice:
        """The lattice of candidates ``keep[n]`` (indices within column ``n``) of each column."""
        if len(keep) != self.n_columns:
            raise ValueError(f"subset needs one index array per column ({self.n_columns})")
        flat = np.concatenate([self.offsets[n] + np.asarray(k, dtype=np.int64)
                               for n, k in enumerate(keep)])
        offsets = np.concatenate([[0], np.cumsum([len(k) for k in keep])])
        return Lattice(offsets=offsets, **{name: getattr(self, name)[flat]
                                           for name in _FLOAT_FIELDS + _INT_FIELDS})


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The best path through a lattice and its cost, step by step.

    Attributes
    ----------
    choice : (N,) int64 array
        Index of the chosen candidate within each column (the column's own indexing, also when
        pruned).
    total_cost : float
        The minimum total cost; equals the sum of all per-step parts.
    context_cost, guide_cost, duration_cost, backoff_cost : (N,) float arrays
        alpha·VD, beta·TG, gamma·|log(d_c/d_t)| and w_b·D of each chosen candidate.
    join_cost : (N,) float array
        (1 - alpha)·SD of the join from step n - 1 into step n (0 at n = 0).
    consecutive : (N,) bool array
        Whether that join is between clips consecutive in one recording (a free, natural join).
    weights : CostWeights
        The weights searched with.
    candidates : (N,) int64 array
        Number of candidates searched per column (after pruning).
    pruned_to : int or None
        When not None, each column was pruned to its ``pruned_to`` lowest target costs first:
        the path is then the best among those, not necessarily the lattice's best.
    method : str
        ``"numba"`` or ``"numpy"``.
    """

    choice: np.ndarray
    total_cost: float
    context_cost: np.ndarray
    join_cost: np.ndarray
    duration_cost: np.ndarray
    backoff_cost: np.ndarray
    consecutive: np.ndarray
    weights: CostWeights
    candidates: np.ndarray
    pruned_to: int | None
    method: str
    guide_cost: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.guide_cost is None:
            object.__setattr__(self, "guide_cost", np.zeros(len(self.choice)))

    @property
    def target_cost(self) -> np.ndarray:
        """Per-step target cost: context + guide + duration + backoff."""
        return self.context_cost + self.guide_cost + self.duration_cost + self.backoff_cost

    def parts_total(self) -> float:
        """Sum of all per-step parts (equals :attr:`total_cost` up to rounding)."""
        return math.fsum(np.concatenate([self.context_cost, self.guide_cost, self.join_cost,
                                         self.duration_cost, self.backoff_cost]))

    def describe(self) -> str:
        """One line per step: chosen candidate and its cost parts, for people."""
        note = (f"pruned to the {self.pruned_to} lowest target costs per column"
                if self.pruned_to is not None else "exact search over all candidates")
        rows = [f"total cost {self.total_cost:.4f} (alpha={self.weights.alpha}, "
                f"beta={self.weights.beta}, gamma={self.weights.gamma}, "
                f"w_b={self.weights.backoff_weight}; {note})",
                f"{'step':>4} {'choice':>7} {'of':>6} {'alpha*VD':>9} {'beta*TG':>9} "
                f"{'(1-a)*SD':>9} {'duration':>9} {'backoff':>9}"]
        for n in range(len(self.choice)):
            join = "natural" if self.consecutive[n] else f"{self.join_cost[n]:9.4f}"
            rows.append(f"{n:>4} {self.choice[n]:>7} {self.candidates[n]:>6} "
                        f"{self.context_cost[n]:9.4f} {self.guide_cost[n]:9.4f} {join:>9} "
                        f"{self.duration_cost[n]:9.4f} {self.backoff_cost[n]:9.4f}")
        return "\n".join(rows)


# --- the compiled search ---------------------------------------------------------------------


def _search_arrays(lattice: Lattice, weights: CostWeights, ranges: ShapeRanges):
    return (lattice.offsets, lattice.target_costs(weights), lattice.h_first, lattice.w_first,
            lattice.h_last, lattice.w_last, lattice.recording, lattice.position,
            ranges.inverse_height_span, ranges.inverse_width_span, weights.join_weight)


def _viterbi_numpy_arrays(offsets, target, h_first, w_first, h_last, w_last, recording, position,
                          inverse_height_span, inverse_width_span, join_weight):
    n_columns = len(offsets) - 1
    accumulated = target[offsets[0]:offsets[1]].copy()
    backpointers = []  # per column n >= 1: predecessor index within column n - 1
    for n in range(1, n_columns):
        p, c = slice(offsets[n - 1], offsets[n]), slice(offsets[n], offsets[n + 1])
        size = c.stop - c.start
        block = max(1, NUMPY_BLOCK_ELEMENTS // (p.stop - p.start))
        best = np.empty(size)
        back = np.empty(size, dtype=np.int64)
        for b0 in range(0, size, block):
            b = slice(c.start + b0, min(c.stop, c.start + b0 + block))
            # DESIGN.md §4: SD (K_prev × block), 0 between consecutive clips of one recording.
            shape = (np.abs(h_last[p, None] - h_first[None, b]) * inverse_height_span
                     + np.abs(w_last[p, None] - w_first[None, b]) * inverse_width_span)
            shape[are_consecutive(recording[p, None], position[p, None],
                                  recording[None, b], position[None, b])] = 0.0
            cost = accumulated[:, None] + join_weight * shape
            arg = np.argmin(cost, axis=0)  # first minimum: the lowest index wins ties
            back[b0:b0 + len(arg)] = arg
            best[b0:b0 + len(arg)] = cost[arg, np.arange(len(arg))]
        accumulated = best + target[c]
        backpointers.append(back)
    choice = np.empty(n_columns, dtype=np.int64)
    choice[-1] = int(np.argmin(accumulated))
    for n in range(n_columns - 1, 0, -1):
        choice[n - 1] = backpointers[n - 1][choice[n]]
    return choice, float(accumulated[choice[-1]])


def _check_prune_to(prune_to: int | None) -> int | None:
    if prune_to is None:
        return None
    try:
        count = operator.index(prune_to) if not isinstance(prune_to, bool) else 0
    except TypeError:
        count = 0
    if count < 1:
        raise ValueError(f"prune_to={prune_to!r}: give a positive number of candidates to keep "
                         "per column, or None for the exact search")
    return int(count)


def _search(lattice, ranges, weights, prune_to, method) -> SearchResult:
    if not isinstance(lattice, Lattice):
        raise TypeError(f"expected a Lattice, got {type(lattice).__name__}")
    weights = CostWeights() if weights is None else weights
    prune_to = _check_prune_to(prune_to)
    searched, kept = lattice, None
    if prune_to is not None:
        target = lattice.target_costs(weights)
        kept = []
        for n in range(lattice.n_columns):
            column = target[lattice.offsets[n]:lattice.offsets[n + 1]]
            best = np.argsort(column, kind="stable")[:prune_to]
            kept.append(np.sort(best))  # keep column order: ties still go to the lowest index
        searched = lattice.subset(kept)
    arrays = _search_arrays(searched, weights, ranges)
    if method == "numba":
        from unitsel.select.viterbi_kernel import viterbi_kernel

        choice, total = viterbi_kernel(*arrays)
        total = float(total)
    else:
        choice, total = _viterbi_numpy_arrays(*arrays)
    if kept is not None:
        choice = np.array([kept[n][k] for n, k in enumerate(choice)], dtype=np.int64)
    return _explain_path(lattice, np.asarray(choice, dtype=np.int64), total, weights, ranges,
                         searched.sizes, prune_to, method)


def _explain_path(lattice, choice, total, weights, ranges, sizes, prune_to, method):
    chosen = lattice.offsets[:-1] + choice
    consecutive = np.zeros(len(choice), dtype=bool)
    join = np.zeros(len(choice))
    if len(choice) > 1:
        a, b = chosen[:-1], chosen[1:]
        consecutive[1:] = are_consecutive(lattice.recording[a], lattice.position[a],
                                          lattice.recording[b], lattice.position[b])
        join[1:] = transition_cost(
            shape_distance(lattice.h_last[a], lattice.w_last[a], lattice.h_first[b],
                           lattice.w_first[b], ranges, consecutive[1:]),
            weights,
        )
    zero = np.zeros(len(choice))
    return SearchResult(
        choice=choice,
        total_cost=total,
        context_cost=weights.alpha * lattice.visual[chosen],
        join_cost=join,
        duration_cost=weights.gamma * lattice.duration[chosen] if weights.gamma else zero,
        backoff_cost=(weights.backoff_weight * lattice.backoff[chosen]
                      if weights.backoff_weight else zero.copy()),
        guide_cost=weights.beta * lattice.guide[chosen] if weights.beta else zero.copy(),
        consecutive=consecutive,
        weights=weights,
        candidates=np.asarray(sizes, dtype=np.int64),
        pruned_to=prune_to,
        method=method,
    )


def viterbi(
    lattice: Lattice,
    ranges: ShapeRanges,
    weights: CostWeights | None = None,
    *,
    prune_to: int | None = None,
) -> SearchResult:
    """The minimum-cost path through ``lattice`` (compiled; DESIGN.md §4, "Search").

    Parameters
    ----------
    lattice : Lattice
        Candidates per target unit with their target-cost terms and join data.
    ranges : ShapeRanges
        Corpus-wide lip height and width ranges normalising SD.
    weights : CostWeights, optional
        alpha, gamma, w_b; defaults to ``CostWeights()``.
    prune_to : int, optional
        Keep only the ``prune_to`` candidates of lowest target cost per column before searching
        (ties: lowest index). Off by default; :attr:`SearchResult.pruned_to` records it.

    Returns
    -------
    SearchResult
    """
    return _search(lattice, ranges, weights, prune_to, "numba")


def viterbi_numpy(
    lattice: Lattice,
    ranges: ShapeRanges,
    weights: CostWeights | None = None,
    *,
    prune_to: int | None = None,
) -> SearchResult:
    """The same search as :func:`viterbi`, vectorised in numpy per column pair (reference).

    Each column pair builds a K_prev × K temporary (in blocks of at most 2**22 elements); the
    result, ties included, equals :func:`viterbi`'s.
    """
    return _search(lattice, ranges, weights, prune_to, "numpy")


#: Below this many candidate pairs (sum of K_n K_{n+1}) :func:`search` runs the numpy search
#: unless the compiled kernel is already loaded in this process: importing numba and loading
#: the cached kernel costs 0.5-1 s of a command's start, while the numpy search of a GRID
#: sentence (44 candidates a unit) takes ~2 ms and of 20 x 300 candidates ~0.1 s.
COMPILED_FROM_PAIRS = 2_000_000


def candidate_pairs(lattice: Lattice) -> int:
    """sum K_n K_{n+1}: the transitions the search weighs."""
    sizes = np.asarray(lattice.sizes, dtype=np.int64)
    return int((sizes[:-1] * sizes[1:]).sum()) if len(sizes) > 1 else 0


def kernel_loaded() -> bool:
    """Whether this process has loaded the compiled kernel (:func:`warm_up` loads it)."""
    return "unitsel.select.viterbi_kernel" in sys.modules


def search(
    lattice: Lattice,
    ranges: ShapeRanges,
    weights: CostWeights | None = None,
    *,
    prune_to: int | None = None,
) -> SearchResult:
    """:func:`viterbi` or :func:`viterbi_numpy`, whichever is quicker here (same path, ties
    included): the compiled kernel once it is loaded or for lattices of
    :data:`COMPILED_FROM_PAIRS` pairs and more, numpy for a small lattice in a fresh process."""
    method = ("numba" if kernel_loaded() or candidate_pairs(lattice) >= COMPILED_FROM_PAIRS
              else "numpy")
    return _search(lattice, ranges, weights, prune_to, method)


def warm_up() -> float:
    """Compile (or load from numba's cache) the search kernel; returns the seconds it took."""
    start = time.perf_counter()
    two = np.array([0.0, 1.0])
    column = LatticeColumn(two, two, two, two, two, np.array([0, 0]), np.array([0, 1]))
    viterbi(Lattice.from_columns([column, column]), ShapeRanges(0.0, 1.0, 0.0, 1.0))
    return time.perf_counter() - start


__all__ = [
    "COMPILED_FROM_PAIRS",
    "NUMPY_BLOCK_ELEMENTS",
    "Lattice",
    "LatticeColumn",
    "SearchResult",
    "candidate_pairs",
    "kernel_loaded",
    "search",
    "viterbi",
    "viterbi_numpy",
    "warm_up",
]
