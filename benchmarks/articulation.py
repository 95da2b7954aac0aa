"""Does the rendered mouth articulate? The demo speaker's articulation table (DESIGN.md §7, §8).

The figures, on a video re-detected by the corpus builder's tracker and the units it shows
(definitions as the independent meter ``../shared/meters/articulation.py``, so that the two
agree; that meter is not imported)
    Per frame, from the tracker's *raw* 68 image landmarks (:func:`raw_landmarks`:
    :class:`unitsel.face.tracker.FaceTracker` frame by frame, without the corpus builder's
    temporal smoothing, which would fill in a closure held for one or two frames): inner
    height = mean of |61-67|, |62-66|, |63-65|, width = |48-54|, both over the distance between
    the eye centres (means of 36-41 and 42-47). Frame *k* shows ``(k + 0.5) / fps``; a unit
    owns the frames whose instant lies in ``[start, end)``.

    - **rest**: median height over the silent frames (10th percentile when there are none);
    - **closure** of each bilabial unit (b p m; English B P M): the lowest height over the
      unit ±1 frame, minus rest — 0 means the lips close as far as at rest;
    - **opening**: the highest height over the open vowels (:data:`OPEN`);
    - **rounding**: median width over the frames of the rounded units (:data:`ROUND`) over the
      median width over the spread ones (:data:`SPREAD`);
    - per viseme class (the seed's static classes): mean height and width at the unit
      centres (the frame showing each unit's midpoint).

Targets (issue 12): worst closure ≤ 0.03, opening ≥ 0.18, rounding ≤ 0.90, the face found
in every frame (:data:`TARGETS`).

On the demo dataset of the quality suite (:func:`demo_articulation`) the table has two rows:
the held-out recordings (the demo speaker moved by the default DVM: the DVM's rendering) and
unit selection at the defaults from the demo corpus, rendered and encoded as a user gets it.
Sentences are pooled as the worst case: the largest closure, the smallest peak opening, the
largest rounding ratio of any sentence.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

BILABIAL = frozenset({"b", "p", "m", "B", "P", "M"})
OPEN = frozenset({"a", "ang", "ao", "an", "ai", "ia", "ua", "AA", "AE", "AY", "AW"})
ROUND = frozenset({"u", "v", "o", "ou", "uo", "UW", "OW", "W"})
SPREAD = frozenset({"i", "e", "a", "ai", "IY", "IH", "EH", "AE"})
TARGETS = {"closure": 0.03, "opening": 0.18, "rounding": 0.90, "face_found": 1.0}
"""Worst closure at most, peak opening at least, rounding ratio at most, face found in
(share of frames) at least."""

_INNER_PAIRS = ((61, 67), (62, 66), (63, 65))


def lip_figures(landmarks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inner height and width per frame (module docstring) from image landmarks (F, 68, 2);
    NaN where a frame has no landmarks."""
    p = np.asarray(landmarks, dtype=np.float64)
    eyes = np.linalg.norm(p[:, 36:42].mean(axis=1) - p[:, 42:48].mean(axis=1), axis=1)
    eyes = np.where(eyes > 0, eyes, np.nan)
    inner = np.mean([np.linalg.norm(p[:, a] - p[:, b], axis=1) for a, b in _INNER_PAIRS],
                    axis=0)
    width = np.linalg.norm(p[:, 48] - p[:, 54], axis=1)
    return inner / eyes, width / eyes


def articulation(height: np.ndarray, width: np.ndarray, utterance, fps: float,
                 lost: np.ndarray | None = None) -> dict[str, Any]:
    """The figures of one video (module docstring).

    Parameters
    ----------
    height, width : ndarray, shape (F,)
        :func:`lip_figures` of its frames.
    utterance : unitsel.text.utterance.Utterance
        The timed units it shows.
    fps : float
    lost : ndarray of bool, shape (F,), optional
        Frames in which the tracker lost the face.

    Returns
    -------
    dict
        ``rest``, ``closures`` (one per bilabial unit), ``closure`` (the worst), ``opening``,
        ``rounding``, ``face_found`` and ``classes``: per viseme class id (str) ``height``,
        ``width`` (means at unit centres) and ``units``.
    """
    h = np.asarray(height, dtype=np.float64)
    w = np.asarray(width, dtype=np.float64)
    if h.shape != w.shape or h.ndim != 1:
        raise ValueError("height and width must be 1-D tracks of the same length")
    n = len(h)
    t = (np.arange(n) + 0.5) / float(fps)
    units = list(utterance.units)

    def frames(unit, pad: float = 0.0) -> np.ndarray:
        return (t >= unit.start - pad) & (t < unit.end + pad)

    def nan_reduce(function, values: np.ndarray) -> float:
        values = values[np.isfinite(values)]
        return float(function(values)) if values.size else math.nan

    silent = np.zeros(n, dtype=bool)
    for unit in units:
        if unit.label == "sil":
            silent |= frames(unit)
    rest = (nan_reduce(np.median, h[silent]) if silent.any()
            else nan_reduce(lambda v: np.percentile(v, 10), h))
    closures = [nan_reduce(np.min, h[frames(u, 1.0 / fps)]) - rest for u in units
                if u.label in BILABIAL]
    openings = [nan_reduce(np.max, h[frames(u)]) for u in units
                if u.label in OPEN and frames(u).any()]
    rounded = np.concatenate([w[frames(u)] for u in units if u.label in ROUND] or [[]])
    spread = np.concatenate([w[frames(u)] for u in units if u.label in SPREAD] or [[]])
    per_class: dict[str, dict[str, list[float]]] = {}
    for unit in units:
        k = math.floor(0.5 * (unit.start + unit.end) * fps)
        if not 0 <= k < n or not np.isfinite(h[k]):
            continue
        key = str(unit.viseme)
        entry = per_class.setdefault(key, {"height": [], "width": []})
        entry["height"].append(float(h[k]))
        entry["width"].append(float(w[k]))
    classes = {key: {"height": float(np.mean(v["height"])), "width": float(np.mean(v["width"])),
                     "units": len(v["height"])}
               for key, v in sorted(per_class.items(), key=lambda item: int(item[0]))}
    finite_closures = [c for c in closures if math.isfinite(c)]
    return {
        "rest": rest,
        "closures": closures,
        "closure": max(finite_closures) if finite_closures else math.nan,
        "opening": max((o for o in openings if math.isfinite(o)), default=math.nan),
        "rounding": nan_reduce(np.median, rounded) / nan_reduce(np.median, spread),
        "face_found": (1.0 - float(np.mean(lost))) if lost is not None and n else
        float(np.isfinite(h).mean()) if n else math.nan,
        "classes": classes,
    }


def pool(figures: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Several videos' figures as the worst case (module docstring); class means over all
    their units."""
    if not figures:
        return {}

    def worst(key: str, function) -> float:
        values = [f[key] for f in figures if math.isfinite(f[key])]
        return float(function(values)) if values else math.nan

    classes: dict[str, dict[str, float]] = {}
    for f in figures:
        for key, c in f["classes"].items():
            entry = classes.setdefault(key, {"height": 0.0, "width": 0.0, "units": 0})
            entry["height"] += c["height"] * c["units"]
            entry["width"] += c["width"] * c["units"]
            entry["units"] += c["units"]
    for entry in classes.values():
        entry["height"] /= entry["units"]
        entry["width"] /= entry["units"]
    return {"videos": len(figures), "rest": worst("rest", np.median),
            "closure": worst("closure", max), "opening": worst("opening", min),
            "rounding": worst("rounding", max), "face_found": worst("face_found", min),
            "classes": dict(sorted(classes.items(), key=lambda item: int(item[0])))}


def meets_targets(figures: dict[str, Any]) -> dict[str, bool]:
    """Which of :data:`TARGETS` the (pooled) figures meet."""
    return {"closure": figures["closure"] <= TARGETS["closure"],
            "opening": figures["opening"] >= TARGETS["opening"],
            "rounding": figures["rounding"] <= TARGETS["rounding"],
            "face_found": figures["face_found"] >= TARGETS["face_found"]}


def raw_landmarks(path: Path) -> tuple[np.ndarray, float]:
    """Unsmoothed landmarks of every frame of a video, (F, 68, 2) image pixels (NaN where the
    face is lost), and its frame rate: the corpus builder's tracker, frame by frame."""
    import cv2

    from unitsel.face.tracker import FaceTracker
    from unitsel.media.video import VideoReader

    tracker = FaceTracker()
    out = []
    with VideoReader(path) as reader:
        fps = float(reader.info.fps)
        for _, rgb in reader.frames():
            found = tracker.update(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)).landmarks
            out.append(np.full((68, 2), np.nan) if found is None else found)
    return (np.array(out, dtype=np.float64) if out else np.zeros((0, 68, 2))), fps


def measure_video(path: Path, utterance) -> dict[str, Any]:
    """:func:`articulation` of a video (:func:`raw_landmarks`) showing ``utterance``."""
    landmarks, fps = raw_landmarks(path)
    height, width = lip_figures(landmarks)
    return articulation(height, width, utterance, fps, np.isnan(landmarks[:, 0, 0]))


def demo_articulation(dataset, work: Path, log=None) -> dict[str, Any]:
    """The table's rows on the quality suite's demo dataset (module docstring)."""
    from unitsel.alignment import read_alignment
    from unitsel.corpus import Corpus
    from unitsel.media.encode import encode_video
    from unitsel.select.costs import DEFAULT_ALPHA, DEFAULT_BETA
    from unitsel.select.lattice import build_lattice
    from unitsel.synthesizer import Synthesizer

    recordings, selected = [], []
    with Corpus.open(dataset.corpus) as corpus:
        synthesizer = Synthesizer(corpus)
        try:
            for held in dataset.held_out:
                utterance = read_alignment(held.alignment, dataset.language)
                recordings.append(measure_video(held.video, utterance))
                selection = build_lattice(corpus, utterance).select(alpha=DEFAULT_ALPHA,
                                                                    beta=DEFAULT_BETA)
                result = synthesizer.render(utterance, selection)
                path = work / "articulation.mp4"
                encode_video((layer.image for layer in result.layers()), path, result.fps)
                selected.append(measure_video(path, utterance))
                path.unlink(missing_ok=True)
                if log:
                    log(f"demo articulation {held.name}: recording closure "
                        f"{recordings[-1]['closure']:.3f}, unit selection "
                        f"{selected[-1]['closure']:.3f}")
        finally:
            synthesizer.close()
    return {"recording": pool(recordings), "unitsel": pool(selected),
            "per_sentence": {h.name: {"recording": r, "unitsel": s} for h, r, s in
                             zip(dataset.held_out, recordings, selected, strict=True)}}


ROWS = {"recording": "demo speaker recording (the DVM's rendering)",
        "unitsel": "unit selection from the demo corpus (defaults)"}


def articulation_tables(table: dict[str, Any], language: str = "zh") -> list[str]:
    """Markdown: the summary figures per row, then mean height / width per viseme class."""
    from unitsel.parametric.dvm import ENGLISH_TARGETS, MANDARIN_TARGETS

    rows = [(key, table[key]) for key in ROWS if table.get(key)]
    if not rows:
        return []

    def f(value: float, decimals: int = 3) -> str:
        return f"{value:.{decimals}f}" if math.isfinite(value) else "–"

    lines = ["| output | rest height | worst bilabial closure above rest (≤ 0.03) | "
             "peak opening (≥ 0.18) | rounded / spread width (≤ 0.90) | face found |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for key, t in rows:
        lines.append(f"| {ROWS[key]} | {f(t['rest'])} | {f(t['closure'])} | "
                     f"{f(t['opening'])} | {f(t['rounding'], 2)} | {f(t['face_found'], 3)} |")
    names = {k: v.name for k, v in (MANDARIN_TARGETS if language == "zh"
                                     else ENGLISH_TARGETS).items()}
    keys = sorted({k for _, t in rows for k in t["classes"]}, key=int)
    lines += ["", "Mean re-detected inner height / width at unit centres, per viseme class:",
              "", "| viseme class | " + " | ".join(ROWS[k] for k, _ in rows) + " |",
              "| --- |" + " ---: |" * len(rows)]
    for k in keys:
        cells = []
        for _, t in rows:
            c = t["classes"].get(k)
            cells.append(f"{c['height']:.3f} / {c['width']:.3f} ({c['units']})" if c else "–")
        lines.append(f"| {k} {names.get(int(k), '')} | " + " | ".join(cells) + " |")
    return lines


__all__ = [
    "BILABIAL",
    "OPEN",
    "ROUND",
    "ROWS",
    "SPREAD",
    "TARGETS",
    "articulation",
    "articulation_tables",
    "demo_articulation",
    "lip_figures",
    "measure_video",
    "meets_targets",
    "pool",
    "raw_landmarks",
]
