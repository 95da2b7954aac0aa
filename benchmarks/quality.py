"""Quality suite: held-out sentences against their real recordings (DESIGN.md §8).

Protocol
    A corpus is built without the held-out sentences; each held-out sentence is synthesised
    from its own real alignment and compared, frame by frame, with its real recording.

    - **GRID** (``../shared/data/grid_s1``, English). Full mode: *k-fold* over all 286
      sentences (DESIGN.md §8 "Tuning"): sentence ``i`` in sorted file-name order is in fold
      ``i mod 5``; each fold is synthesised from a corpus of the other four, so every sentence
      is held out once and figures are mean ± standard error over all of them (the folds of
      ``benchmarks/tune_guide.py``). ``--quick`` and ``--tiny``: one split, the held-out set
      every 10th sentence starting with the first (``names[::10]``), the corpus from the
      others, both lists thinned evenly (:data:`SIZES`); never a held-out sentence in the
      corpus.
    - **Demo speaker** (Mandarin, full mode and ``--quick``): a script is designed
      (:func:`corpus_tools.design.design_script`, built-in pool, seeded); every sentence whose
      index is 5 modulo 10 is held out and rendered on its own
      (:func:`corpus_tools.demo_corpus.render_recording`), the others make the corpus
      (:func:`corpus_tools.demo_corpus.build_demo_corpus`). The demo speaker is *moved by the
      default DVM*, so the DVM baseline is the generator itself there (an oracle, not a rival).
      Its articulation table (bilabial closure, peak opening, rounding, per viseme class) is
      :func:`benchmarks.articulation.demo_articulation`'s.

    The real recording and each synthesis are measured by the corpus builder's tracker and
    compared, planned and rendered (:mod:`benchmarks.measuring`: the metrics, the tracker
    floor); the methods and baselines are in :mod:`benchmarks.baselines`.

α sweep
    Each held-out sentence's lattice is built once (:func:`unitsel.select.lattice.build_lattice`)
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
from benchmarks.baselines import (
    METHODS,
    corpus_dvm,
    random_clips,
    selection_totals,
    static_clips,
    static_viseme_clips,
)
from benchmarks.measuring import (
    compare_tracks,
    decode,
    measure_reference,
    render_and_measure,
    tracker_floor,
    truth_reference,
)
from unitsel.select.costs import DEFAULT_ALPHA, DEFAULT_BETA
from unitsel.select.selection import Selection

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
GRID = DATA / "grid_s1"
HOLD_OUT_EVERY = 10
"""GRID: every 10th sentence in sorted order (starting with the first) is held out."""
DEMO_HOLD_OUT = 5
"""Demo script: sentences whose index is 5 modulo :data:`HOLD_OUT_EVERY` are held out."""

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
    folds : int
        GRID folds (1: the single split of the module docstring).
    """

    corpus_clips: int | None
    held_out: int | None
    alphas: tuple[float, ...]
    render_sweep: bool
    demo_sentences: int
    folds: int = 1


ALPHAS = tuple(round(0.1 * k, 1) for k in range(11))
SIZES = {
    "tiny": QualitySize(corpus_clips=12, held_out=2, alphas=(0.0, 0.5, 1.0),
                        render_sweep=False, demo_sentences=0),
    "quick": QualitySize(corpus_clips=43, held_out=6, alphas=ALPHAS, render_sweep=True,
                         demo_sentences=12),
    "full": QualitySize(corpus_clips=None, held_out=None, alphas=ALPHAS, render_sweep=False,
                        demo_sentences=60, folds=5),
}
"""Full mode renders the α sweep only for the demo speaker's and the methods' α (286 GRID
sentences × 11 α would take hours); the GRID α choice then uses the planned LMD."""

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


def grid_split(names: Sequence[str], size: QualitySize, fold: int = 0
               ) -> tuple[list[str], list[str]]:
    """``(corpus, held_out)`` names of one split or fold (module docstring); disjoint by
    construction."""
    if size.folds > 1:
        held = [n for i, n in enumerate(names) if i % size.folds == fold]
        return ([n for i, n in enumerate(names) if i % size.folds != fold],
                spread(held, size.held_out))
    held_all = list(names)[::HOLD_OUT_EVERY]
    held_set = set(held_all)
    rest = [n for n in names if n not in held_set]
    return spread(rest, size.corpus_clips), spread(held_all, size.held_out)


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
                 data: Path = GRID, fold: int = 0) -> Dataset:
    """Build the GRID corpus of the split or fold (:func:`grid_split`)."""
    from corpus_tools.build import RecordingJob, build_corpus

    train, held = grid_split(grid_names(data), size, fold)
    jobs = [RecordingJob(data / "video" / f"{n}.mpg", data / "align" / f"{n}.align")
            for n in train]
    name = "grid_corpus" if size.folds <= 1 else f"grid_corpus_fold{fold}"
    of_fold = "" if size.folds <= 1 else f" (fold {fold + 1} of {size.folds})"
    log(f"GRID{of_fold}: building a corpus of {len(jobs)} recordings ({len(held)} held out)")
    clock = time.perf_counter()
    result = build_corpus(jobs, "en", work / name, workers=workers, show_progress=False)
    notes = [f"{len(result.failures)} corpus recordings failed to index"] if result.failures \
        else []
    return Dataset(
        key="grid", title="GRID speaker 1 (English, real recordings)", language="en",
        corpus=work / name,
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
    from unitsel.select.lattice import build_lattice

    reference = measure_reference(held.video)
    utterance = read_alignment(held.alignment, dataset.language)
    lattice = build_lattice(corpus, utterance)
    rng = np.random.default_rng([seed, index])
    selections: dict[str, Selection] = {
        "unitsel": lattice.select(alpha=DEFAULT_ALPHA, beta=DEFAULT_BETA),
        "seed": lattice.select(alpha=DEFAULT_ALPHA, beta=0.0),
        "alpha0": lattice.select(alpha=0.0, beta=0.0),
        "alpha1": lattice.select(alpha=1.0, beta=0.0),
        "random": lattice.evaluate(random_clips(lattice, rng)),
        "static": lattice.evaluate(static_clips(lattice, per_class)),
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
                                                                   truth_reference(lips,
                                                                                    reference))}
    # the sweep is of alpha with the default beta; alpha0/alpha1 (beta = 0) are reused only
    # when the default beta is 0 too
    reused = {float(DEFAULT_ALPHA): "unitsel"}
    if DEFAULT_BETA == 0:
        reused.update({0.0: "alpha0", 1.0: "alpha1"})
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
    from unitsel.select.lattice import build_lattice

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


def evaluate_dataset(dataset: Dataset, size: QualitySize, work: Path, seed: int, log: Log,
                     showcase: bool = False) -> dict[str, Any]:
    """Evaluate every held-out sentence of ``dataset``: ``per_sentence`` results, the corpus
    ``info`` and, with ``showcase``, the sentence with the median unit-selection LMD rendered
    again with its frames and tracks (``"showcase"``, for the contact sheet)."""
    from unitsel.corpus import Corpus
    from unitsel.synthesizer import Synthesizer

    per_sentence: dict[str, dict] = {}
    showcase_data = None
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
    return {"per_sentence": per_sentence, "info": info, "showcase": showcase_data}


def dataset_result(datasets: Sequence[Dataset], evaluated: Sequence[dict], size: QualitySize,
                   seconds: float) -> dict[str, Any]:
    """The summaries over every held-out sentence of one dataset's split or folds (the first
    fold names the corpus the speed suite reuses)."""
    per_sentence = {k: v for e in evaluated for k, v in e["per_sentence"].items()}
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
    first = datasets[0]
    result = {
        "title": first.title, "language": first.language, "corpus": evaluated[0]["info"],
        "folds": len(datasets), "corpus_path": str(first.corpus),
        "corpus_recordings": first.corpus_recordings,
        "held_out": [h.name for d in datasets for h in d.held_out],
        "held_out_texts": {h.name: h.text for d in datasets for h in d.held_out if h.text},
        "notes": sorted({note for d in datasets for note in d.notes}), "methods": methods,
        "sweep": sweep, "per_sentence": per_sentence,
        "timings": {"build": sum(d.build_seconds for d in datasets), "evaluate": seconds},
    }
    if evaluated[0]["showcase"] is not None:
        result["_showcase"] = evaluated[0]["showcase"]
    return result


def run_dataset(dataset: Dataset, size: QualitySize, work: Path, seed: int, log: Log,
                showcase: bool = False) -> dict[str, Any]:
    """Evaluate every held-out sentence of ``dataset``; per-sentence results and summaries
    (the showcase under ``"_showcase"``, :func:`evaluate_dataset`)."""
    clock = time.perf_counter()
    evaluated = evaluate_dataset(dataset, size, work, seed, log, showcase)
    return dataset_result([dataset], [evaluated], size, time.perf_counter() - clock)


def run_grid(size: QualitySize, work: Path, workers: int, seed: int, log: Log,
             data: Path = GRID) -> dict[str, Any]:
    """GRID in every fold of the mode (one split below full mode), summarised together."""
    clock = time.perf_counter()
    datasets, evaluated = [], []
    for fold in range(size.folds):
        dataset = grid_dataset(size, work, workers, log, data, fold)
        datasets.append(dataset)
        evaluated.append(evaluate_dataset(dataset, size, work, seed, log, showcase=fold == 0))
    return dataset_result(datasets, evaluated, size, time.perf_counter() - clock)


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
    results["size"]["folds"] = size.folds
    results["grid"] = run_grid(size, work, workers, seed, log, data)
    metric = CHOICE_METRIC if size.render_sweep else ("planned", "lmd")
    results["grid"]["alpha_choice"] = choose_alpha(results["grid"]["per_sentence"], metric)
    if size.demo_sentences:
        demo = demo_dataset(size.demo_sentences, work, workers, seed, log)
        results["demo"] = run_dataset(demo, size, work, seed, log)
        results["demo"]["alpha_choice"] = choose_alpha(results["demo"]["per_sentence"])
        from benchmarks.articulation import demo_articulation

        results["demo"]["articulation"] = demo_articulation(demo, work, log)
    return results


__all__ = [
    "GRID",
    "SIZES",
    "Dataset",
    "HeldOut",
    "QualitySize",
    "choose_alpha",
    "dataset_result",
    "demo_dataset",
    "evaluate_dataset",
    "evaluate_sentence",
    "grid_dataset",
    "grid_split",
    "run_dataset",
    "run_grid",
    "run_quality",
]
