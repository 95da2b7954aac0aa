"""Unit selection (DESIGN.md §4): confusion trees, hardness, the costs, the Viterbi search, the
candidate lattice and the selection it reports.

Modules, from the data up
    :mod:`~unitsel.select.viseme_tables`
        Prototype mouth shapes of the static viseme classes; each unit's default features.
    :mod:`~unitsel.select.statistics`
        What the stored statistics share (JSON document versions, feature samples).
    :mod:`~unitsel.select.confusion`
        Confusion trees: default, clustered from samples, or stored with a corpus.
    :mod:`~unitsel.select.hardness`
        Hardness H(u): defaults, the estimator, or stored with a corpus.
    :mod:`~unitsel.select.costs`
        VD, SD, the duration and backoff terms and their weights.
    :mod:`~unitsel.select.viterbi`
        The exact search over a flattened lattice.
    :mod:`~unitsel.select.lattice`
        Candidates and backoff from a corpus, :func:`build_lattice`, :func:`select_units`.
    :mod:`~unitsel.select.selection`
        The result: :class:`Selection` of :class:`SelectedUnit` and :class:`Run`.

This room reads corpora (``unitsel.corpus``) and decodes their stored statistics into its own
types (:func:`corpus_trees`, :func:`corpus_hardness`, :meth:`ShapeRanges.from_corpus`); the
corpus room never imports it. The names below load their module on first use, so importing one
module of this room (say :mod:`~unitsel.select.costs`) does not import the others; SciPy's
clustering is imported only to cluster or draw trees.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from unitsel.lazy import attach

if TYPE_CHECKING:
    from unitsel.select.confusion import (
        ConfusionTree,
        ConfusionTrees,
        corpus_trees,
        default_trees,
        trees_from_samples,
    )
    from unitsel.select.costs import (
        DEFAULT_ALPHA,
        DEFAULT_BACKOFF_WEIGHT,
        DEFAULT_GAMMA,
        CostTables,
        CostWeights,
        ShapeRanges,
        build_cost_tables,
        shape_distance,
        visual_distance,
    )
    from unitsel.select.hardness import (
        Hardness,
        corpus_hardness,
        default_hardness,
        estimate_hardness,
    )
    from unitsel.select.lattice import (
        SelectionLattice,
        build_lattice,
        corpus_fps,
        nearest_labels,
        select_units,
    )
    from unitsel.select.selection import Run, SelectedUnit, Selection
    from unitsel.select.viseme_tables import MOUTH_FEATURES, default_features
    from unitsel.select.viterbi import Lattice, LatticeColumn, SearchResult

#: Where each exported name lives.
_HOMES = {
    "ConfusionTree": "confusion",
    "ConfusionTrees": "confusion",
    "corpus_trees": "confusion",
    "default_trees": "confusion",
    "trees_from_samples": "confusion",
    "DEFAULT_ALPHA": "costs",
    "DEFAULT_BACKOFF_WEIGHT": "costs",
    "DEFAULT_GAMMA": "costs",
    "CostTables": "costs",
    "CostWeights": "costs",
    "ShapeRanges": "costs",
    "build_cost_tables": "costs",
    "shape_distance": "costs",
    "visual_distance": "costs",
    "Hardness": "hardness",
    "corpus_hardness": "hardness",
    "default_hardness": "hardness",
    "estimate_hardness": "hardness",
    "SelectionLattice": "lattice",
    "build_lattice": "lattice",
    "corpus_fps": "lattice",
    "nearest_labels": "lattice",
    "select_units": "lattice",
    "Run": "selection",
    "SelectedUnit": "selection",
    "Selection": "selection",
    "MOUTH_FEATURES": "viseme_tables",
    "default_features": "viseme_tables",
    "Lattice": "viterbi",
    "LatticeColumn": "viterbi",
    "SearchResult": "viterbi",
}


__getattr__, __dir__ = attach(__name__, _HOMES)


__all__ = [
    "DEFAULT_ALPHA",
    "DEFAULT_BACKOFF_WEIGHT",
    "DEFAULT_GAMMA",
    "MOUTH_FEATURES",
    "ConfusionTree",
    "ConfusionTrees",
    "CostTables",
    "CostWeights",
    "Hardness",
    "Lattice",
    "LatticeColumn",
    "Run",
    "SearchResult",
    "SelectedUnit",
    "Selection",
    "SelectionLattice",
    "ShapeRanges",
    "build_cost_tables",
    "build_lattice",
    "corpus_fps",
    "corpus_hardness",
    "corpus_trees",
    "default_features",
    "default_hardness",
    "default_trees",
    "estimate_hardness",
    "nearest_labels",
    "select_units",
    "shape_distance",
    "trees_from_samples",
    "visual_distance",
]
