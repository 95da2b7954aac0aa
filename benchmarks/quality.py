"""Quality suite: held-out sentences against their real recordings (DESIGN.md §8).

Protocol
    A corpus is built without the held-out sentences; each held-out sentence is synthesised
    from its own real alignment and compared, frame by frame, with its real recording.

    - **GRID** (``../shared/data/grid_s1``, English): the held-out set is every 10th sentence
      in sorted file-name order, starting with the first (``names[::10]``: 29 of 286); the
      corpus is built from the other 257. ``--quick`` and ``--tiny`` take evenly spaced subsets
      of both lists (:data:`SIZES`), never a held-out sentence in the corpus.
    - **Demo speaker** (Mandarin, full mode and ``--quick``): a script is designed
      (:func:`corpus_tools.design.design_script`, built-in pool, seeded); every sentence whose
      index is 5 modulo 10 is held out and rendered on its own
      (:func:`corpus_tools.demo_corpus.render_recording`), the others make the corpus
      (:func:`corpus_tools.demo_corpus.build_demo_corpus`). The demo speaker is *moved by the
      default DVM*, so the DVM baseline is the generator itself there (an oracle, not a rival).

    The real recording is measured by the corpus builder's own tracker
    (:func:`corpus_tools.measure.measure_recording`: dlib landmarks, zero-phase smoothing, pose
    normalisation). A synthesis is measured twice:

    - **planned**: the mouth track the selection and time-warp put on screen
      (``SynthesisResult.cues``: the corpus's measured landmarks of the chosen frames, blended
      at joins) — what the selection controls;
    - **rendered**: the frames are rendered, encoded as the user gets them (H.264,
      :func:`unitsel.media.encode.encode_video`), and the *same tracker* is run on the mp4 — mouth
      landmarks re-detected on the output, which checks the rendering too.

Metrics (:mod:`benchmarks.metrics`), per sentence, then mean and spread over sentences
    inner-lip height and lip width RMSE and Pearson r per frame; DTW cost of the (height,
    width) track; mouth LMD (landmarks 48–67, canonical units, and in pixels of the recording's
    inter-ocular distance), and *centred* LMD (each track's mean mouth position removed: the
    movement without where the mouth sits, which varies between GRID recordings); at every
    join the mouth speed over the recording's 95th percentile speed (mean ratio, and the share
    of joins above 1); PSNR of the output against its
    background outside the composite mask (mean over frames, after encoding), the share of
    outside pixels that differ before encoding (must be 0), and the share of output frames in
    which the tracker finds the face.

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

α sweep
    Each held-out sentence's lattice is built once (:func:`unitsel.select.selection.build_lattice`)
    and searched at every α of the sweep; per α: total VD and total SD of the chosen path,
    joins, and the planned and rendered metrics.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import metrics
from unitsel.corpus import CONTEXT_FIELDS
from unitsel.select.costs import (
    DEFAULT_ALPHA,
    DEFAULT_BACKOFF_WEIGHT,
    CostWeights,
    are_consecutive,
    shape_distance,
    visual_distance,
)
from unitsel.select.selection import Run, SelectedUnit, Selection, SelectionLattice

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
GRID = DATA / "grid_s1"
HOLD_OUT_EVERY = 10
"""GRID: every 10th sentence in sorted order (starting with the first) is held out."""
DEMO_HOLD_OUT = 5
"""Demo script: sentences whose index is 5 modulo :data:`HOLD_OUT_EVERY` are held out."""
MOUTH = slice(48, 68)

Log = Callable[[str], None]


# --- sizes ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class QualitySize:
    """How much of the protocol a mode runs.

    Attributes
    ----------
    corpus_clips : int or None
        GRID corpus recordings (evenly spaced over the non-held-out ones; None: all of them).
    held_out : int or None
        GRID held-out sentences evaluated (evenly spaced over the held-out list; None: all).
    alphas : tuple of float
        The α sweep.
    render_sweep : bool
        Render (and re-detect) every α of the sweep, not only 0, the default and 1.
    demo_sentences : int
        Sentences of the demo speaker's script (0: no demo corpus).
    """

    corpus_clips: int | None
    held_out: int | None
    alphas: tuple[float, ...]
    render_sweep: bool
    demo_sentences: int


ALPHAS = tuple(round(0.1 * k, 1) for k in range(11))
SIZES = {
    "tiny": QualitySize(corpus_clips=12, held_out=2, alphas=(0.0, 0.5, 1.0),
                        render_sweep=False, demo_sentences=0),
    "quick": QualitySize(corpus_clips=43, held_out=6, alphas=ALPHAS, render_sweep=True,
                         demo_sentences=12),
    "full": QualitySize(corpus_clips=None, held_out=None, alphas=ALPHAS, render_sweep=True,
                        demo_sentences=60),
}

METHODS: dict[str, str] = {
    "unitsel": f"unit selection, α = {DEFAULT_ALPHA:g} (default)",
    "alpha0": "α = 0 (shape only)",
    "alpha1": "α = 1 (context only)",
    "random": "random clip of the right label",
    "static": "static visemes (one clip per class)",
    "dvm": "DVM parametric, default targets",
    "dvm_corpus": "DVM parametric, targets from the corpus",
    "floor": "tracker floor (recording re-encoded)",
    "truth_floor": "tracker vs exact lips (demo ground truth)",
}
RENDERED_METHODS = ("unitsel", "alpha0", "alpha1", "random", "static")
"""Methods rendered through the same renderer (the others have lip tracks only)."""


def spread(items: Sequence[Any], n: int | None) -> list[Any]:
    """``n`` items evenly spaced over ``items`` (all of them when ``n`` is None or larger)."""
    items = list(items)
    if n is None or n >= len(items):
        return items
    return [items[(k * len(items)) // n] for k in range(n)]


def grid_names(data: Path = GRID) -> list[str]:
    """GRID sentence names that have both a video and an alignment, sorted."""
    return sorted(p.stem for p in (data / "video").glob("*.mpg")
                  if (data / "align" / f"{p.stem}.align").is_file())


def grid_split(names: Sequence[str], size: QualitySize) -> tuple[list[str], list[str]]:
    """``(corpus, held_out)`` names (module docstring); disjoint by construction."""
    held_all = list(names)[::HOLD_OUT_EVERY]
    held_set = set(held_all)
    rest = [n for n in names if n not in held_set]
    return spread(rest, size.corpus_clips), spread(held_all, size.held_out)


# --- the real recording ---------------------------------------------------------------------


@dataclass
class Reference:
    """A recording measured by the corpus builder's tracker.

    Attributes
    ----------
    lips : ndarray, shape (F, 3)
        Outer height, inner height, width (canonical units; NaN where the face is lost).
    mouth : ndarray, shape (F, 20, 2)
        Canonical mouth landmarks 48–67.
    speeds : ndarray, shape (F,)
        Frame-to-frame mouth speed (:func:`benchmarks.metrics.mouth_speeds`).
    pixels_per_unit : float
        Median inter-ocular distance in pixels (converts canonical units to pixels).
    image_landmarks : ndarray, shape (F, 68, 2)
        Landmarks in image pixels (to crop contact sheets).
    lost : ndarray, shape (F,), bool
    """

    path: Path
    fps: float
    lips: np.ndarray
    mouth: np.ndarray
    speeds: np.ndarray
    pixels_per_unit: float
    image_landmarks: np.ndarray
    lost: np.ndarray

    @property
    def n_frames(self) -> int:
        return len(self.lips)


def measure_reference(path: Path) -> Reference:
    """Measure a video with :func:`corpus_tools.measure.measure_recording`."""
    from corpus_tools.measure import measure_recording

    track = measure_recording(path)
    mouth = np.asarray(track.canonical, dtype=np.float64)[:, MOUTH]
    ppu = metrics.pixels_per_unit(track.to_canonical)
    ppu = ppu[np.isfinite(ppu)]
    return Reference(path=Path(path), fps=float(track.fps),
                     lips=np.asarray(track.lips, dtype=np.float64), mouth=mouth,
                     speeds=metrics.mouth_speeds(mouth),
                     pixels_per_unit=float(np.median(ppu)) if ppu.size else math.nan,
                     image_landmarks=np.asarray(track.landmarks, dtype=np.float64),
                     lost=np.asarray(track.lost, dtype=bool))


def compare_tracks(lips: np.ndarray, mouth: np.ndarray | None, reference: Reference,
                   join_frames: Sequence[int] = ()) -> dict[str, float]:
    """The per-frame lip and landmark metrics of a track against the recording's.

    Parameters
    ----------
    lips : ndarray, shape (F, 3)
        Outer height, inner height, width per output frame.
    mouth : ndarray, shape (F, 20, 2), optional
        Canonical mouth landmarks (None for a parametric track).
    join_frames : sequence of int
        First frame after every join (for the join-speed metrics).
    """
    lips, ref_lips = metrics.common_length(np.asarray(lips, dtype=np.float64), reference.lips)
    height, width = lips[:, 1], lips[:, 2]
    out = {
        "height_rmse": metrics.rmse(height, ref_lips[:, 1]),
        "width_rmse": metrics.rmse(width, ref_lips[:, 2]),
        "height_r": metrics.pearson(height, ref_lips[:, 1]),
        "width_r": metrics.pearson(width, ref_lips[:, 2]),
        "dtw": metrics.dtw_cost(lips[:, 1:3], ref_lips[:, 1:3]),
    }
    if mouth is not None:
        mouth, ref_mouth = metrics.common_length(np.asarray(mouth, dtype=np.float64),
                                                 reference.mouth)
        out["lmd"] = metrics.lmd(mouth, ref_mouth)
        out["lmd_px"] = out["lmd"] * reference.pixels_per_unit
        out["lmd_centred"] = metrics.lmd(mouth, ref_mouth, centred=True)
        ratios = metrics.join_speed_ratio(metrics.mouth_speeds(mouth), join_frames,
                                          reference.speeds)
        ratios = ratios[np.isfinite(ratios)]
        out["join_speed"] = float(ratios.mean()) if ratios.size else math.nan
        out["joins_fast"] = float((ratios > 1.0).mean()) if ratios.size else math.nan
    return out


def decode(path: Path) -> list[np.ndarray]:
    """Every RGB frame of a video (:func:`unitsel.media.video.iter_frames`)."""
    from unitsel.media.video import iter_frames

    return [rgb for _, rgb in iter_frames(path)]


def tracker_floor(reference: Reference, work: Path) -> dict[str, float]:
    """The recording encoded by :func:`unitsel.media.encode.encode_video` and measured again,
    against its first measurement (module docstring); PSNR over the whole frame."""
    from unitsel.media.encode import encode_video

    frames = decode(reference.path)
    out = work / "floor.mp4"
    encode_video(iter(frames), out, reference.fps)
    again = measure_reference(out)
    result = compare_tracks(again.lips, again.mouth, reference)
    decoded = decode(out)
    values = [metrics.psnr(a, b) for a, b in zip(decoded, frames, strict=False)]
    result["psnr_outside"] = float(np.mean(values)) if values else math.nan
    result["face_found"] = float(1.0 - again.lost.mean())
    out.unlink(missing_ok=True)
    del result["join_speed"], result["joins_fast"]  # the recording has no joins
    return result


# --- selections without the search ----------------------------------------------------------


def selection_of_clips(lattice: SelectionLattice, clips: Sequence[int], *,
                       alpha: float = DEFAULT_ALPHA, gamma: float = 0.0,
                       backoff_weight: float = DEFAULT_BACKOFF_WEIGHT) -> Selection:
    """A :class:`unitsel.select.selection.Selection` of given corpus clips, one per target unit of
    the lattice's utterance, with its costs under the given weights (DESIGN.md §4), as the
    search would report them — for baselines that choose clips without the Viterbi."""
    corpus, tables, utterance = lattice.corpus, lattice.tables, lattice.utterance
    units = corpus.units
    clips = np.asarray(clips, dtype=np.int64)
    if len(clips) != len(utterance):
        raise ValueError(f"{len(clips)} clips for {len(utterance)} target units")
    weights = CostWeights(alpha, gamma, backoff_weight)
    D, H = tables.distance_matrix, tables.hardness
    targets = tables.utterance_contexts(utterance)
    contexts = np.array([[tables.index(str(units[f][c])) for f in CONTEXT_FIELDS]
                         for c in clips], dtype=np.int64).reshape(len(clips), 4)
    visual = np.array([visual_distance(targets[n], contexts[n:n + 1], D, H)[0]
                       for n in range(len(clips))])
    clip_labels = [str(units["label"][c]) for c in clips]
    backoff = np.array([D[tables.index(u.label), tables.index(c)]
                        for u, c in zip(utterance.units, clip_labels, strict=True)])
    recording = units["recording"][clips].astype(np.int64)
    position = units["position"][clips].astype(np.int64)
    consecutive = np.zeros(len(clips), dtype=bool)
    shape = np.zeros(len(clips))
    if len(clips) > 1:
        consecutive[1:] = are_consecutive(recording[:-1], position[:-1], recording[1:],
                                          position[1:])
        shape[1:] = shape_distance(units["h_last"][clips[:-1]], units["w_last"][clips[:-1]],
                                   units["h_first"][clips[1:]], units["w_first"][clips[1:]],
                                   lattice.ranges, consecutive[1:])
    durations = np.maximum(units["duration"][clips].astype(np.float64), 1.0 / lattice.fps)
    ratio = durations / lattice.target_durations
    run = np.cumsum(~consecutive) - 1
    names = {r.id: Path(r.path).stem for r in corpus.recordings}
    selected = tuple(SelectedUnit(
        index=k, label=u.label, start=float(u.start), end=float(u.end), clip=int(clips[k]),
        clip_label=clip_labels[k], recording=int(recording[k]),
        recording_name=names.get(int(recording[k]), str(int(recording[k]))),
        position=int(position[k]), visual_distance=float(visual[k]),
        shape_distance=float(shape[k]), natural_join=bool(consecutive[k]),
        duration_ratio=float(ratio[k]), backoff=clip_labels[k] != u.label,
        backoff_distance=float(backoff[k]), context_cost=weights.alpha * float(visual[k]),
        join_cost=weights.join_weight * float(shape[k]),
        duration_cost=weights.gamma * abs(math.log(ratio[k])),
        backoff_cost=weights.backoff_weight * float(backoff[k]), run=int(run[k]),
        candidates=1) for k, u in enumerate(utterance.units))
    starts = np.flatnonzero(~consecutive)
    stops = np.r_[starts[1:], len(clips)]
    runs = tuple(Run(r, int(recording[s]), names.get(int(recording[s]), ""), int(s), int(e),
                     int(clips[s])) for r, (s, e) in enumerate(zip(starts, stops, strict=True)))
    total = math.fsum(x for u in selected for x in (u.context_cost, u.join_cost,
                                                     u.duration_cost, u.backoff_cost))
    return Selection(units=selected, runs=runs, total_cost=total, weights=weights,
                     hardness=lattice.hardness, trees=lattice.trees, corpus=str(corpus.path),
                     language=corpus.language, fps=lattice.fps, excluded=lattice.excluded)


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


# --- rendering a given selection -------------------------------------------------------------


@dataclass
class Rendered:
    """A synthesis rendered, encoded, decoded and measured again."""

    metrics: dict[str, float]
    frames: list[np.ndarray] | None = None
    lips: np.ndarray | None = None
    image_landmarks: np.ndarray | None = None


def render_and_measure(result, reference: Reference, work: Path, keep: bool = False
                       ) -> Rendered:
    """Render ``result``, encode it, re-detect the face on the mp4 and compare (module
    docstring: the rendered metrics)."""
    from unitsel.media.encode import encode_video

    layers = list(result.layers())
    backgrounds = list(result.background_frames())
    changed = outside = 0
    masks = []
    for layer, background in zip(layers, backgrounds, strict=True):
        mask = layer.alpha_full() > 0
        masks.append(mask)
        differs = (layer.image != background).any(axis=2)
        changed += int(np.count_nonzero(differs & ~mask))
        outside += int(np.count_nonzero(~mask))
    path = work / "rendered.mp4"
    encode_video((layer.image for layer in layers), path, result.fps)
    del layers
    decoded = decode(path)
    psnrs = [metrics.psnr_outside_mask(frame, background, mask)
             for frame, background, mask in zip(decoded, backgrounds, masks, strict=False)]
    measured = measure_reference(path)
    path.unlink(missing_ok=True)
    out = compare_tracks(measured.lips, measured.mouth, reference, result.join_frames)
    out["psnr_outside"] = float(np.mean(psnrs)) if psnrs else math.nan
    out["outside_changed"] = changed / outside if outside else math.nan
    out["face_found"] = float(1.0 - measured.lost.mean())
    if not keep:
        return Rendered(out)
    return Rendered(out, decoded, measured.lips, measured.image_landmarks)


def selection_totals(selection: Selection) -> dict[str, float]:
    """Total VD and SD of a selection's path (unweighted), joins and backoffs."""
    return {"total_vd": math.fsum(u.visual_distance for u in selection.units),
            "total_sd": math.fsum(u.shape_distance for u in selection.units),
            "joins": float(selection.n_joins), "backoffs": float(len(selection.backoffs)),
            "units": float(len(selection))}


# --- datasets -------------------------------------------------------------------------------


@dataclass(frozen=True)
class HeldOut:
    """One held-out sentence: its recording, its alignment and (demo) exact lips."""

    name: str
    video: Path
    alignment: Path
    truth: Path | None = None
    text: str | None = None


@dataclass
class Dataset:
    """A corpus and the held-out sentences it was built without."""

    key: str
    title: str
    language: str
    corpus: Path
    held_out: list[HeldOut]
    corpus_recordings: list[str]
    notes: list[str] = field(default_factory=list)
    build_seconds: float = 0.0


def _words(alignment: Path) -> str:
    """The words of a GRID alignment (silences left out)."""
    from unitsel.alignment import read_alignment

    return " ".join(w.text for w in read_alignment(alignment, "en").words)


def grid_dataset(size: QualitySize, work: Path, workers: int, log: Log,
                 data: Path = GRID) -> Dataset:
    """Build the GRID corpus of the split (:func:`grid_split`)."""
    from corpus_tools.build import RecordingJob, build_corpus

    train, held = grid_split(grid_names(data), size)
    jobs = [RecordingJob(data / "video" / f"{n}.mpg", data / "align" / f"{n}.align")
            for n in train]
    log(f"GRID: building a corpus of {len(jobs)} recordings ({len(held)} held out)")
    clock = time.perf_counter()
    result = build_corpus(jobs, "en", work / "grid_corpus", workers=workers,
                          show_progress=False)
    notes = [f"{len(result.failures)} corpus recordings failed to index"] if result.failures \
        else []
    return Dataset(
        key="grid", title="GRID speaker 1 (English, real recordings)", language="en",
        corpus=work / "grid_corpus",
        held_out=[HeldOut(n, data / "video" / f"{n}.mpg", data / "align" / f"{n}.align",
                          text=_words(data / "align" / f"{n}.align"))
                  for n in held],
        corpus_recordings=list(train), notes=notes,
        build_seconds=time.perf_counter() - clock)


def demo_dataset(sentences: int, work: Path, workers: int, seed: int, log: Log) -> Dataset:
    """Design the demo script, build the corpus without the held-out sentences and render
    those on their own (module docstring)."""
    from corpus_tools.demo_corpus import build_demo_corpus, render_recording
    from corpus_tools.design import design_script
    from unitsel.parametric.demo_speaker import DemoSpeaker
    from unitsel.parametric.dvm import DynamicVisemeModel

    clock = time.perf_counter()
    script = design_script("builtin", sentences, "zh", seed).sentences
    held = [k for k in range(len(script)) if k % HOLD_OUT_EVERY == DEMO_HOLD_OUT]
    train = [text for k, text in enumerate(script) if k not in held]
    log(f"demo speaker: rendering and indexing {len(train)} sentences ({len(held)} held out)")
    (work / "demo").mkdir(parents=True, exist_ok=True)
    built = build_demo_corpus(work / "demo" / "corpus", "zh", sentences=len(train), seed=seed,
                              workers=workers, texts=train)
    folder = work / "demo" / "held_out"
    folder.mkdir(exist_ok=True)
    speaker, model = DemoSpeaker(seed=seed), DynamicVisemeModel("zh")
    held_out = []
    for k in held:
        recording = render_recording(script[k], folder / f"held_{k:03d}", "zh",
                                     seed * 100003 + 50000 + k, built.speech, speaker, model)
        held_out.append(HeldOut(f"demo_{k:03d}", recording.video, recording.alignment,
                                recording.ground_truth, script[k]))
    notes = ["espeak-ng timings" if built.speech else
             "duration-model timings (espeak-ng not available)"]
    return Dataset(key="demo", title="demo speaker (Mandarin, rendered by the DVM)",
                   language="zh", corpus=work / "demo" / "corpus", held_out=held_out,
                   corpus_recordings=train, notes=notes,
                   build_seconds=time.perf_counter() - clock)


# --- the suite ------------------------------------------------------------------------------


def _sweep_alphas(size: QualitySize) -> list[float]:
    return sorted({*size.alphas, 0.0, 1.0, float(DEFAULT_ALPHA)})


def evaluate_sentence(held: HeldOut, index: int, dataset: Dataset, corpus, synthesizer,
                      size: QualitySize, per_class: dict[int, int], fitted_dvm, seed: int,
                      work: Path) -> dict[str, Any]:
    """Every method and every α on one held-out sentence (module docstring)."""
    from corpus_tools.demo_corpus import read_ground_truth
    from unitsel.alignment import read_alignment
    from unitsel.parametric.dvm import DynamicVisemeModel
    from unitsel.select.selection import build_lattice

    reference = measure_reference(held.video)
    utterance = read_alignment(held.alignment, dataset.language)
    lattice = build_lattice(corpus, utterance)
    rng = np.random.default_rng([seed, index])
    selections: dict[str, Selection] = {
        "unitsel": lattice.select(alpha=DEFAULT_ALPHA),
        "alpha0": lattice.select(alpha=0.0),
        "alpha1": lattice.select(alpha=1.0),
        "random": selection_of_clips(lattice, random_clips(lattice, rng)),
        "static": selection_of_clips(lattice, static_clips(lattice, per_class)),
    }
    out: dict[str, Any] = {"methods": {}, "sweep": {}, "frames": reference.n_frames,
                           "units": len(utterance)}
    for method, selection in selections.items():
        result = synthesizer.render(utterance, selection)
        out["methods"][method] = {
            "planned": compare_tracks(result.cues.lips, result.cues.mouth, reference,
                                      result.join_frames),
            "rendered": render_and_measure(result, reference, work).metrics,
            "selection": selection_totals(selection)}
    for method, model in (("dvm", DynamicVisemeModel(dataset.language)),
                          ("dvm_corpus", fitted_dvm)):
        track = model.track(utterance, fps=reference.fps, n_frames=reference.n_frames)
        out["methods"][method] = {"planned": compare_tracks(track.lips(), None, reference)}
    out["methods"]["floor"] = {"rendered": tracker_floor(reference, work)}
    out["methods"]["floor"]["planned"] = dict(out["methods"]["floor"]["rendered"])
    if held.truth is not None:
        truth = read_ground_truth(held.truth)
        lips = np.stack([truth["outer_height"], truth["inner_height"], truth["width"]], axis=1)
        out["methods"]["truth_floor"] = {"planned": compare_tracks(reference.lips, None,
                                                                   _truth_reference(lips,
                                                                                    reference))}
    reused = {0.0: "alpha0", 1.0: "alpha1", float(DEFAULT_ALPHA): "unitsel"}
    for alpha in _sweep_alphas(size):
        if alpha in reused:
            entry = {k: v for k, v in out["methods"][reused[alpha]].items()}
        else:
            selection = lattice.select(alpha=alpha)
            result = synthesizer.render(utterance, selection)
            entry = {"planned": compare_tracks(result.cues.lips, result.cues.mouth, reference,
                                               result.join_frames),
                     "selection": selection_totals(selection)}
            if size.render_sweep:
                entry["rendered"] = render_and_measure(result, reference, work).metrics
        out["sweep"][f"{alpha:g}"] = entry
    return out


def showcase_sentence(held: HeldOut, dataset: Dataset, corpus, synthesizer, work: Path
                      ) -> dict[str, Any]:
    """One held-out sentence at the default α with everything the contact sheet and the
    lip-track plot show: recorded and synthesised frames (decoded from the mp4), both
    re-detected tracks, the planned track and the joins."""
    from unitsel.alignment import read_alignment
    from unitsel.select.selection import build_lattice

    reference = measure_reference(held.video)
    utterance = read_alignment(held.alignment, dataset.language)
    selection = build_lattice(corpus, utterance).select(alpha=DEFAULT_ALPHA)
    result = synthesizer.render(utterance, selection)
    rendered = render_and_measure(result, reference, work, keep=True)
    return {"name": held.name, "text": held.text, "fps": reference.fps,
            "recording": decode(held.video), "reference": reference, "synthesis": rendered,
            "planned_lips": np.asarray(result.cues.lips, dtype=np.float64),
            "join_frames": [int(j) for j in result.join_frames],
            "summary": selection.summary()}


def _truth_reference(lips: np.ndarray, like: Reference) -> Reference:
    """The exact lip track as a :class:`Reference` (no landmarks: lip metrics only)."""
    n = len(lips)
    return Reference(path=like.path, fps=like.fps, lips=lips, mouth=np.full((n, 20, 2), np.nan),
                     speeds=np.full(n, np.nan), pixels_per_unit=like.pixels_per_unit,
                     image_landmarks=np.full((n, 68, 2), np.nan), lost=np.zeros(n, bool))


def summarise(per_sentence: dict[str, dict], path: Sequence[str]) -> dict[str, dict]:
    """Mean and spread over sentences of every metric found at ``path`` in each record."""
    collected: dict[str, list[float]] = {}
    for record in per_sentence.values():
        node: Any = record
        for key in path:
            node = node.get(key) if isinstance(node, dict) else None
            if node is None:
                break
        if not isinstance(node, dict):
            continue
        for metric, value in node.items():
            collected.setdefault(metric, []).append(value)
    return {metric: metrics.summary(values) for metric, values in collected.items()}


def run_dataset(dataset: Dataset, size: QualitySize, work: Path, seed: int, log: Log,
                showcase: bool = False) -> dict[str, Any]:
    """Evaluate every held-out sentence of ``dataset``; per-sentence results and summaries.

    With ``showcase``, the sentence with the median unit-selection LMD is rendered again and
    its frames and tracks are returned under ``"_showcase"`` (for the contact sheet).
    """
    from unitsel.corpus import Corpus
    from unitsel.synthesizer import Synthesizer

    clock = time.perf_counter()
    per_sentence: dict[str, dict] = {}
    with Corpus.open(dataset.corpus) as corpus:
        synthesizer = Synthesizer(corpus)
        try:
            per_class = static_viseme_clips(corpus)
            fitted = corpus_dvm(corpus)
            for index, held in enumerate(dataset.held_out):
                tick = time.perf_counter()
                per_sentence[held.name] = evaluate_sentence(
                    held, index, dataset, corpus, synthesizer, size, per_class, fitted, seed,
                    work)
                lmd = per_sentence[held.name]["methods"]["unitsel"]["rendered"]["lmd"]
                log(f"{dataset.key} {index + 1}/{len(dataset.held_out)} {held.name}: "
                    f"LMD {lmd:.3f} ({time.perf_counter() - tick:.1f} s)")
            showcase_data = None
            if showcase and per_sentence:
                names = list(per_sentence)
                lmds = np.array([per_sentence[n]["methods"]["unitsel"]["rendered"]["lmd"]
                                 for n in names])
                order = np.argsort(np.where(np.isfinite(lmds), lmds, np.inf), kind="stable")
                name = names[int(order[(len(order) - 1) // 2])]
                showcase_data = showcase_sentence(dataset.held_out[names.index(name)],
                                                  dataset, corpus, synthesizer, work)
            info = {"recordings": len(corpus.recordings), "frames": int(corpus.n_frames),
                    "units": int(corpus.n_units),
                    "usable_units": int(np.count_nonzero(corpus.units["usable"])),
                    "few_clips": list(corpus.few_clips),
                    "static_clips": {str(k): v for k, v in per_class.items()}}
        finally:
            synthesizer.close()
    methods = {}
    for method in METHODS:
        entry: dict[str, Any] = {"label": METHODS[method]}
        for part in ("planned", "rendered", "selection"):
            summary = summarise(per_sentence, ("methods", method, part))
            if summary:
                entry[part] = summary
        if len(entry) > 1:
            methods[method] = entry
    sweep = []
    for alpha in _sweep_alphas(size):
        key = f"{alpha:g}"
        entry = {"alpha": alpha}
        for part in ("planned", "rendered", "selection"):
            summary = summarise(per_sentence, ("sweep", key, part))
            if summary:
                entry[part] = summary
        sweep.append(entry)
    result = {
        "title": dataset.title, "language": dataset.language, "corpus": info,
        "corpus_recordings": dataset.corpus_recordings,
        "held_out": [h.name for h in dataset.held_out],
        "held_out_texts": {h.name: h.text for h in dataset.held_out if h.text},
        "notes": dataset.notes, "methods": methods, "sweep": sweep,
        "per_sentence": per_sentence,
        "timings": {"build": dataset.build_seconds, "evaluate": time.perf_counter() - clock},
    }
    if showcase_data is not None:
        result["_showcase"] = showcase_data
    return result


CHOICE_METRIC = ("rendered", "lmd")
"""The metric the default α is chosen by (:func:`choose_alpha`)."""


def choose_alpha(per_sentence: dict[str, dict], metric: tuple[str, str] = CHOICE_METRIC
                 ) -> dict[str, Any]:
    """The α the sweep recommends as the default (the one-standard-error rule).

    The α with the lowest mean ``metric`` over the held-out sentences is the best; every α
    whose paired difference to it (per sentence, the same sentences) has a mean within one
    standard error of that difference is as good as the data can tell. Among those the one
    with the fewest joins per sentence wins (a join is what a viewer sees, and LMD hardly
    notices it); ties go to the α nearest 0.5.

    Returns
    -------
    dict
        ``alpha`` (None without data), ``metric``, ``best`` (the lowest-mean α), the means,
        paired differences and standard errors, mean joins and the candidate set.
    """
    part, name = metric
    records = list(per_sentence.values())
    if not records:
        return {"alpha": None, "metric": f"{part} {name}"}
    keys = list(records[0]["sweep"])
    values = {k: np.array([r["sweep"][k].get(part, {}).get(name, math.nan) for r in records])
              for k in keys}
    joins = {k: float(np.mean([r["sweep"][k]["selection"]["joins"] for r in records]))
             for k in keys}
    usable = [k for k in keys if np.isfinite(values[k]).all()]
    if not usable:
        return {"alpha": None, "metric": f"{part} {name}"}
    means = {k: float(values[k].mean()) for k in usable}
    best = min(usable, key=lambda k: (round(means[k], 12), abs(float(k) - 0.5)))
    n = len(records)
    difference, error, candidates = {}, {}, []
    for k in usable:
        d = values[k] - values[best]
        difference[k] = float(d.mean())
        error[k] = float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0
        if difference[k] <= error[k]:
            candidates.append(k)
    chosen = min(candidates, key=lambda k: (joins[k], abs(float(k) - 0.5)))
    return {"alpha": float(chosen), "metric": f"{part} {name}", "best": float(best),
            "mean": means[chosen], "best_mean": means[best], "n": n,
            "candidates": [float(k) for k in candidates], "means": means,
            "paired_difference": difference, "standard_error": error, "joins": joins}


def run_quality(mode: str, work: Path, workers: int, seed: int, log: Log,
                data: Path = GRID) -> dict[str, Any]:
    """The whole quality suite of a mode: GRID, then (when the mode has it) the demo
    speaker."""
    size = SIZES[mode]
    results: dict[str, Any] = {"size": {
        "corpus_clips": size.corpus_clips, "held_out": size.held_out,
        "alphas": list(size.alphas), "render_sweep": size.render_sweep,
        "demo_sentences": size.demo_sentences}}
    grid = grid_dataset(size, work, workers, log, data)
    results["grid"] = run_dataset(grid, size, work, seed, log, showcase=True)
    results["grid"]["alpha_choice"] = choose_alpha(results["grid"]["per_sentence"])
    if size.demo_sentences:
        demo = demo_dataset(size.demo_sentences, work, workers, seed, log)
        results["demo"] = run_dataset(demo, size, work, seed, log)
        results["demo"]["alpha_choice"] = choose_alpha(results["demo"]["per_sentence"])
    return results


__all__ = [
    "GRID",
    "METHODS",
    "SIZES",
    "Dataset",
    "HeldOut",
    "QualitySize",
    "Reference",
    "choose_alpha",
    "compare_tracks",
    "corpus_dvm",
    "demo_dataset",
    "evaluate_sentence",
    "grid_dataset",
    "grid_split",
    "measure_reference",
    "random_clips",
    "render_and_measure",
    "run_dataset",
    "run_quality",
    "selection_of_clips",
    "static_clips",
    "static_viseme_clips",
    "tracker_floor",
]
