"""The result of unit selection (DESIGN.md §4): the chosen clip of every target unit, its cost
parts and the contiguous runs of clips, for people (:meth:`Selection.explain`) and for JSON
(:meth:`Selection.to_dict`).

The search that makes one is :meth:`unitsel.select.lattice.SelectionLattice.select` (and
:func:`unitsel.select.lattice.select_units`);
:meth:`unitsel.select.lattice.SelectionLattice.evaluate` reports given clips the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from unitsel.select.costs import CostWeights
    from unitsel.select.viterbi import SearchResult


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
    guide_distance, guide_cost : float
        TG of the clip against the trajectory guide (unweighted, :mod:`unitsel.select.guide`)
        and beta·TG.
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
    guide_distance: float = 0.0
    guide_cost: float = 0.0

    @property
    def backoff_label(self) -> str | None:
        """The label backed off to, or None."""
        return self.clip_label if self.backoff else None

    @property
    def cost(self) -> float:
        """This unit's share of the total cost."""
        return (self.context_cost + self.guide_cost + self.join_cost + self.duration_cost
                + self.backoff_cost)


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
                         (u.context_cost, u.guide_cost, u.join_cost, u.duration_cost,
                          u.backoff_cost))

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
                f"{self.total_cost:.4f} (alpha={w.alpha:g}, beta={w.beta:g}, gamma={w.gamma:g}, "
                f"w_b={w.backoff_weight:g}; hardness {self.hardness}, trees {self.trees}"
                f"{prune})")

    def explain(self) -> str:
        """A table: per target unit its times, the chosen clip (recording:position), VD, TG,
        SD, duration ratio, backoff and run; then the summary line."""
        clip_names = [f"{u.recording_name}:{u.position}" for u in self.units]
        backoffs = [f"{u.label}->{u.clip_label} D={u.backoff_distance:.2f}" if u.backoff else ""
                    for u in self.units]
        width = max([len("clip"), *map(len, clip_names)])
        b_width = max([len("backoff"), *map(len, backoffs)])
        rows = [f"{'#':>3} {'unit':<5} {'start':>7} {'end':>7}  {'clip':<{width}} {'label':<5} "
                f"{'VD':>6} {'TG':>6} {'SD':>7} {'dur':>5}  {'backoff':<{b_width}} {'run':>3}"]
        for u, name, backoff in zip(self.units, clip_names, backoffs, strict=True):
            if u.index == 0:
                sd = "-"
            elif u.natural_join:
                sd = "natural"
            else:
                sd = f"{u.shape_distance:.4f}"
            rows.append(f"{u.index + 1:>3} {u.label:<5} {u.start:7.3f} {u.end:7.3f}  "
                        f"{name:<{width}} {u.clip_label:<5} {u.visual_distance:6.3f} "
                        f"{u.guide_distance:6.3f} {sd:>7} "
                        f"{u.duration_ratio:5.2f}  {backoff:<{b_width}} {u.run:>3}")
        rows.append("VD: context distance; TG: distance to the trajectory guide; SD: shape "
                    "distance of the join into the clip (natural: the next clip of the same "
                    "recording); dur: clip / target duration")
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
            "weights": {"alpha": w.alpha, "beta": w.beta, "gamma": w.gamma,
                        "backoff_weight": w.backoff_weight},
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
                "visual_distance": u.visual_distance, "guide_distance": u.guide_distance,
                "shape_distance": u.shape_distance,
                "natural_join": u.natural_join, "duration_ratio": u.duration_ratio,
                "backoff": u.backoff, "backoff_label": u.backoff_label,
                "backoff_distance": u.backoff_distance, "context_cost": u.context_cost,
                "guide_cost": u.guide_cost, "join_cost": u.join_cost,
                "duration_cost": u.duration_cost,
                "backoff_cost": u.backoff_cost, "run": u.run, "candidates": u.candidates,
            } for u in self.units],
        }


__all__ = ["Run", "SelectedUnit", "Selection"]
