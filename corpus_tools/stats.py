"""Corpus statistics stored with a corpus (DESIGN.md §4, §6).

- **Duration model**: per-label mean and spread of the aligned unit durations
  (:meth:`unitsel.text.durations.DurationModel.fit`, all units, usable or not: durations come
  from the alignment, not the face).
- **Unit features**: one mouth-shape vector per usable clip (:func:`unit_features`).
- **Hardness**: H(u) estimated from those features
  (:func:`unitsel.select.hardness.estimate_hardness`) and shrunk toward the inventory default
  with :data:`HARDNESS_PRIOR_CLIPS` pseudo-clips; labels with fewer than :data:`MIN_CLIPS`
  clips keep the default, and the stored :class:`~unitsel.select.hardness.Hardness` says which
  were estimated.
- **Confusion trees**: clustered from the per-label mean features
  (:func:`unitsel.select.confusion.trees_from_samples`).
- **Shape ranges**: min and max of inner-lip height, outer-lip height and lip width over every
  frame with a face — the SD normalisers.
- **Coverage**: usable clips per label (every label of the inventory) and the labels with fewer
  than :data:`MIN_CLIPS`.

Unit feature (documented choice)
    For a clip with frames ``1..n``, in canonical units (inter-ocular distance 1, no further
    scaling, so every dimension is a distance on the same face):

    ``[h_mean, h_min, w_mean, o_mean, o_min]`` — inner-lip height (mean over the clip and
    smallest), lip width (mean) and outer-lip height (mean and smallest). The smallest heights
    catch a closure anywhere inside the clip: a bilabial closes even when the alignment's phone
    boundaries are approximate (GRID's word-level alignments split by the duration model). The
    clip's first and last frames are left out on purpose: they are where the neighbours pull on
    the lips, and they would make every unit look context-dependent. Mean mouth landmarks were
    tried as well and left out: on GRID they add jaw and pose residue that pushed the bilabials
    from the hardest consonants to the middle.

    Measured on all 286 GRID clips of speaker 1: P is the hardest of 20 consonants, B the fourth
    and M the eighth (after the visible labiodental and dental F, TH, DH), and P, B, M merge
    at D = 0.13 in the corpus consonant tree, before joining any other consonant (D = 0.35).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from unitsel.corpus import Corpus, CorpusShapeRanges
from unitsel.select.confusion import trees_from_samples
from unitsel.select.hardness import default_hardness, estimate_hardness
from unitsel.text import get_language
from unitsel.text.durations import DurationModel

#: A label needs this many usable clips to have its hardness and tree position measured, and
#: fewer is reported as poor coverage.
MIN_CLIPS = 3
#: Pseudo-clips of the hardness shrinkage toward the inventory default
#: (:func:`unitsel.select.hardness.estimate_hardness`): a label with 10 clips is half its own
#: estimate, half the default; GRID's common phones (100+ clips) keep their own.
HARDNESS_PRIOR_CLIPS = 10.0

#: The unit feature, in vector order (module docstring).
UNIT_FEATURES = ("h_mean", "h_min", "w_mean", "o_mean", "o_min")


def unit_features(corpus: Corpus, ids: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mouth-shape feature vectors of clips (:data:`UNIT_FEATURES`, module docstring).

    Parameters
    ----------
    ids : ndarray of int, optional
        Unit ids; default every usable clip.

    Returns
    -------
    ids : ndarray, shape (n,)
    features : ndarray, shape (n, len(UNIT_FEATURES))
        Rows with any non-finite value are dropped (with their ids).
    """
    units = corpus.units
    if ids is None:
        ids = np.flatnonzero(units["usable"])
    ids = np.asarray(ids, dtype=np.int64)
    lips = corpus.lips.astype(np.float64)
    features = np.empty((len(ids), len(UNIT_FEATURES)))
    for k, (r, n) in enumerate(zip(units["row"][ids].tolist(), units["n_frames"][ids].tolist(),
                                   strict=True)):
        outer, inner, width = lips[r:r + n].T
        features[k] = (inner.mean(), inner.min(), width.mean(), outer.mean(), outer.min())
    keep = np.isfinite(features).all(axis=1)
    return ids[keep], features[keep]


def shape_ranges(corpus: Corpus) -> CorpusShapeRanges:
    """Min/max of inner height, width and outer height over every frame with a face."""
    table = corpus.frame_table
    ok = ~table["lost"]
    values = {}
    for key, column in (("h", "lip_inner"), ("w", "lip_width"), ("o", "lip_outer")):
        v = table[column][ok].astype(np.float64)
        v = v[np.isfinite(v)]
        values[f"{key}_min"] = float(v.min()) if v.size else 0.0
        values[f"{key}_max"] = float(v.max()) if v.size else 1.0
    return CorpusShapeRanges(**values)


def coverage(corpus: Corpus) -> dict[str, Any]:
    """Usable clips per label of the inventory, and the labels with fewer than MIN_CLIPS."""
    units = corpus.units
    labels, counts = np.unique(units["label"][units["usable"]], return_counts=True)
    found = dict(zip(labels.tolist(), counts.tolist(), strict=True))
    clips = {label: int(found.get(label, 0)) for label in get_language(corpus.language).labels()}
    return {"clips": clips, "few": [k for k, v in clips.items() if v < MIN_CLIPS],
            "min_clips": MIN_CLIPS}


def duration_model(corpus: Corpus) -> DurationModel:
    units = corpus.units
    samples: dict[str, list[float]] = {}
    for label, duration in zip(units["label"].tolist(), units["duration"].tolist(), strict=True):
        samples.setdefault(label, []).append(duration)
    return DurationModel.fit(corpus.language, samples, min_count=MIN_CLIPS)


def feature_samples(corpus: Corpus) -> dict[str, np.ndarray]:
    """Feature vectors of the usable clips, grouped by label."""
    ids, features = unit_features(corpus)
    labels = corpus.units["label"][ids]
    return {str(label): features[labels == label] for label in np.unique(labels)}


def corpus_statistics(corpus: Corpus) -> dict[str, Any]:
    """Every statistic, JSON-ready, keyed by the names the reader expects."""
    samples = feature_samples(corpus)
    hardness = estimate_hardness(samples, defaults=default_hardness(corpus.language),
                                 min_count=MIN_CLIPS, prior_clips=HARDNESS_PRIOR_CLIPS)
    trees = trees_from_samples(corpus.language, samples, min_count=MIN_CLIPS)
    units = corpus.units
    table = corpus.frame_table
    return {
        "duration_model": duration_model(corpus).to_dict(),
        "hardness": hardness.to_dict(),
        "trees": trees.to_dict(),
        "shape_ranges": shape_ranges(corpus).to_dict(),
        "coverage": coverage(corpus),
        "features": {"names": list(UNIT_FEATURES), "units": "canonical (inter-ocular = 1)",
                     "min_clips": MIN_CLIPS},
        "counts": {
            "recordings": len(corpus.recordings),
            "frames": int(corpus.n_frames),
            "lost_frames": int(np.count_nonzero(table["lost"])),
            "unreliable_frames": int(np.count_nonzero(table["unreliable"])),
            "units": len(units),
            "unusable_units": int(np.count_nonzero(~units["usable"])),
            "short_units": int(np.count_nonzero(units["short"])),
        },
    }


__all__ = [
    "HARDNESS_PRIOR_CLIPS",
    "MIN_CLIPS",
    "UNIT_FEATURES",
    "corpus_statistics",
    "coverage",
    "duration_model",
    "feature_samples",
    "shape_ranges",
    "unit_features",
]
