"""The methods the quality suite compares, and the baselines' clip choices (DESIGN.md §8).

Baselines, all in the same run
    unit selection at the default α (``unitsel.select.costs.DEFAULT_ALPHA``), α = 0 (shape only),
    α = 1 (context only), a random clip of the right label per unit (the lattice column, so a
    backed-off label's clips when the corpus has none; seeded per sentence), static visemes
    (one fixed clip per viseme class for every unit of that class: the clip whose mean lip
    height and width are nearest to the class median), the DVM parametric synthesiser with its
    default targets and with targets measured on the corpus (per label: median inner and
    outer height and width of its clips; lip parameters only — it renders another face on
    GRID), and the **tracker floor**: the recording itself encoded by the renderer's encoder
    and measured again, compared with its first measurement. It is what the tracker reports
    for two near-identical videos of one face — the same encode step every rendered output
    goes through — so no method can be expected below it. On the demo speaker, a second floor
    compares the tracker's lip measures with the exact ones of the renderer (``.lips.csv``).

The random and static clips are costed and reported by
:meth:`unitsel.select.lattice.SelectionLattice.evaluate`, as the search reports its own.
"""

from __future__ import annotations

import math

import numpy as np

from unitsel.select.costs import DEFAULT_ALPHA, DEFAULT_BETA
from unitsel.select.lattice import SelectionLattice
from unitsel.select.selection import Selection

METHODS: dict[str, str] = {
    "unitsel": f"unit selection, α = {DEFAULT_ALPHA:g}, β = {DEFAULT_BETA:g} (default)",
    "seed": f"the seed's cost (α = {DEFAULT_ALPHA:g}, β = 0: no guide)",
    "alpha0": "α = 0 (shape only, β = 0)",
    "alpha1": "α = 1 (context only, β = 0)",
    "random": "random clip of the right label",
    "static": "static visemes (one clip per class)",
    "dvm": "DVM parametric, default targets",
    "dvm_corpus": "DVM parametric, targets from the corpus",
    "floor": "tracker floor (recording re-encoded)",
    "truth_floor": "tracker vs exact lips (demo ground truth)",
}
RENDERED_METHODS = ("unitsel", "seed", "alpha0", "alpha1", "random", "static")
"""Methods rendered through the same renderer (the others have lip tracks only)."""


def column_clips(lattice: SelectionLattice, n: int) -> np.ndarray:
    """Corpus unit ids of lattice column ``n`` (the clips the search may choose there)."""
    offsets = lattice.lattice.offsets
    return lattice.unit_ids[offsets[n]:offsets[n + 1]]


def random_clips(lattice: SelectionLattice, rng: np.random.Generator) -> np.ndarray:
    """One uniformly random candidate per column: a random clip of the right label."""
    return np.array([rng.choice(column_clips(lattice, n))
                     for n in range(lattice.lattice.n_columns)], dtype=np.int64)


def static_viseme_clips(corpus) -> dict[int, int]:
    """One fixed clip per viseme class: among the class's usable clips (of two frames or more
    when it has any), the one whose mean inner-lip height and width lie nearest to the class
    median, each measure divided by its corpus range (ties: lowest id)."""
    units = corpus.units
    columns = ("h_first", "w_first", "h_last", "w_last", "h_mean", "w_mean")
    ok = units["usable"].astype(bool)
    for name in columns:
        ok &= np.isfinite(units[name].astype(np.float64))
    ranges = corpus.shape_ranges
    scale = np.array([max(ranges.h_max - ranges.h_min, 1e-9), max(ranges.w_max - ranges.w_min,
                                                                  1e-9)])
    chosen = {}
    for viseme in np.unique(units["viseme"][ok]):
        ids = np.flatnonzero(ok & (units["viseme"] == viseme))
        long_enough = ids[units["n_frames"][ids] >= 2]
        ids = long_enough if long_enough.size else ids
        features = np.stack([units["h_mean"][ids], units["w_mean"][ids]], axis=1) / scale
        distance = np.linalg.norm(features - np.median(features, axis=0), axis=1)
        chosen[int(viseme)] = int(ids[int(np.argmin(distance))])
    return chosen


def static_clips(lattice: SelectionLattice, per_class: dict[int, int]) -> np.ndarray:
    """The static-viseme clip of every target unit (a class the corpus lacks: the first
    candidate of the unit's lattice column, i.e. of its backoff labels)."""
    return np.array([per_class.get(int(u.viseme), int(column_clips(lattice, n)[0]))
                     for n, u in enumerate(lattice.utterance.units)], dtype=np.int64)


def corpus_dvm(corpus):
    """The DVM with lip targets measured on the corpus: per label with three clips or more,
    the median inner height, outer height and width of its clips (jaw, protrusion and the
    dominance functions stay the defaults; compound finals and diphthongs keep their
    sequences; ``sil`` sets the neutral mouth)."""
    from unitsel.parametric.dvm import NEUTRAL, DynamicVisemeModel, VisemeTarget
    from unitsel.text.inventory import SIL, get_language

    base = DynamicVisemeModel(corpus.language)
    targets: dict[int | str, VisemeTarget] = {}
    units = corpus.units
    for label in get_language(corpus.language).labels():
        ids = corpus.clips_of(label)
        visemes = base.visemes_of(label) if label != SIL else (NEUTRAL,)
        if len(ids) < 3 or len(visemes) != 1:
            continue
        inner = float(np.nanmedian(units["h_mean"][ids]))
        outer = float(np.nanmedian(units["o_mean"][ids]))
        width = float(np.nanmedian(units["w_mean"][ids]))
        if not all(map(math.isfinite, (inner, outer, width))) or width <= 0:
            continue
        inner = max(inner, 0.0)
        jaw, *_, protrusion = visemes[0].target
        target = VisemeTarget(f"{label} (corpus)", (jaw, inner, max(outer, inner), width,
                                                    protrusion), visemes[0].dominance)
        targets[0 if label == SIL else label] = target
    return DynamicVisemeModel(corpus.language, targets=targets)


def selection_totals(selection: Selection) -> dict[str, float]:
    """Total VD and SD of a selection's path (unweighted), joins and backoffs."""
    return {"total_vd": math.fsum(u.visual_distance for u in selection.units),
            "total_sd": math.fsum(u.shape_distance for u in selection.units),
            "joins": float(selection.n_joins), "backoffs": float(len(selection.backoffs)),
            "units": float(len(selection))}


__all__ = [
    "METHODS",
    "RENDERED_METHODS",
    "column_clips",
    "corpus_dvm",
    "random_clips",
    "selection_totals",
    "static_clips",
    "static_viseme_clips",
]
