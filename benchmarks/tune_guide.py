"""Choose the trajectory guide's weight beta (and its temperature tau, contrast and duration
scale) by k-fold cross-validation over every shared GRID sentence (DESIGN.md §4 "Trajectory
guide", §8 "Tuning").

The 286 sentences of ``../shared/data/grid_s1`` are split into ``K`` folds by sorted name
(sentence ``i`` is in fold ``i mod K``). For each fold a corpus is built from the other folds
(cached in ``results/cv/``), and every sentence of the fold is selected for from its own GRID
alignment. The *planned* lip track — the chosen clips' measured inner-lip height and width on
the frames the renderer's time-warp gives each output frame (:mod:`unitsel.corpus.clips`) — is
compared with the sentence's own recording (measured by the same builder, taken from a fold
corpus that holds it). Figures are mean ± standard error over all sentences (``--tuning-only``:
all but the ones the ablation reports); the guide's own prediction and the DVM with default
targets are reported beside them.

The rendered output is checked by the harness (``python -m benchmarks``), which uses the
defaults chosen here.

    python benchmarks/tune_guide.py [--folds 5] [--every 1] [--betas 0,1,2,3]
        [--contrasts 1,1.5,2] [--duration-scales none,0.5,0.25] [--tuning-only]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))

GRID = ROOT.parent / "shared" / "data" / "grid_s1"
CACHE = ROOT / "results" / "cv"
REPORTED_EVERY = 4
"""``benchmarks/ablation.py --every 4`` reports every 4th held-out sentence of each fold;
``--tuning-only`` tunes on the others."""


def fold_corpora(names: list[str], folds: int) -> list[Path]:
    """One corpus per fold, built from the other folds' recordings (reused when present)."""
    from corpus_tools.build import RecordingJob, build_corpus
    from unitsel.corpus import is_corpus

    CACHE.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(folds):
        path = CACHE / f"grid_k{folds}_fold{k}.corpus"
        if not is_corpus(path):
            jobs = [RecordingJob(GRID / "video" / f"{n}.mpg", GRID / "align" / f"{n}.align")
                    for i, n in enumerate(names) if i % folds != k]
            clock = time.perf_counter()
            result = build_corpus(jobs, "en", path, show_progress=False)
            print(f"built {path.name}: {result.recordings} recordings in "
                  f"{time.perf_counter() - clock:.0f} s", file=sys.stderr)
        paths.append(path)
    return paths


def real_tracks(corpus, names: set[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Inner-lip height and width of the recordings ``names`` held by ``corpus``."""
    lips = corpus.lips
    out = {}
    for r in corpus.recordings:
        name = Path(r.path).stem
        if name in names:
            rows = slice(r.first_row, r.first_row + r.n_frames)
            out[name] = (lips[rows, 1].astype(np.float64), lips[rows, 2].astype(np.float64))
    return out


def planned_track(corpus, lattice, clips: np.ndarray, n_frames: int, fps: float):
    """The chosen clips' inner height and width on every output frame (nearest-frame warp,
    with the unit times the guide and the renderer map frames with)."""
    from unitsel.corpus.clips import (
        ClipTimes,
        frame_centres,
        nearest_source_frames,
        units_of_frames,
    )

    starts, ends = lattice.guide_track.starts, lattice.guide_track.ends
    times = frame_centres(n_frames, fps)
    unit = units_of_frames(times, starts)
    chosen = ClipTimes.from_corpus(corpus, clips)
    rows = chosen.rows[unit] + nearest_source_frames(times, starts, ends, chosen, unit)
    return corpus.lips[rows, 1].astype(np.float64), corpus.lips[rows, 2].astype(np.float64)


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.std(a[ok]) == 0 or np.std(b[ok]) == 0:
        return float("nan")
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def run(folds: int, every: int, alphas: list[float], betas: list[float],
        taus: list[float], contrasts: list[float] | None = None,
        duration_scales: list[float | None] | None = None, tuning_only: bool = False) -> dict:
    from unitsel.alignment import read_alignment
    from unitsel.corpus import Corpus
    from unitsel.corpus.clips import output_frame_count
    from unitsel.parametric.dvm import DynamicVisemeModel
    from unitsel.select.lattice import build_lattice

    contrasts = contrasts or [1.0]
    duration_scales = duration_scales if duration_scales is not None else [None]
    names = sorted(p.stem for p in (GRID / "align").glob("*.align"))
    paths = fold_corpora(names, folds)
    scores: dict[str, list[tuple[float, float, int]]] = {}
    dvm = DynamicVisemeModel("en")
    for k, path in enumerate(paths):
        fold = [n for i, n in enumerate(names) if i % folds == k]
        if tuning_only:  # leave out what the ablation reports (every 4th of each fold)
            fold = [n for j, n in enumerate(fold) if j % REPORTED_EVERY]
        held = fold[::every]
        with Corpus.open(paths[(k + 1) % folds]) as other:
            truth = real_tracks(other, set(held))
        with Corpus.open(path) as corpus:
            fps = float(corpus.recordings[0].fps)
            for name in held:
                utterance = read_alignment(GRID / "align" / f"{name}.align", "en")
                n = output_frame_count(utterance.end, fps)
                real_h, real_w = truth[name]
                track = dvm.track(utterance, fps, n).lips()
                scores.setdefault("DVM, default targets", []).append(
                    (correlation(track[:, 1], real_h), correlation(track[:, 2], real_w), 0))
                guides = [(tau, c, d) for tau in taus for c in contrasts
                          for d in duration_scales]
                for number, (tau, contrast, scale) in enumerate(guides):
                    lattice = build_lattice(corpus, utterance, guide_tau=tau,
                                            guide_contrast=contrast,
                                            guide_duration_scale=scale)
                    g = lattice.guide_track
                    name_of_guide = (f"tau={tau:g}, c={contrast:g}, "
                                     f"sigma_d={'-' if scale is None else f'{scale:g}'}")
                    if contrast == contrasts[0]:  # r does not depend on the contrast
                        scores.setdefault(f"guide itself, {name_of_guide}", []).append(
                            (correlation(g.height, real_h), correlation(g.width, real_w), 0))
                    for alpha in alphas:
                        for beta in betas:
                            if beta == 0 and number:
                                continue  # the seed's cost does not depend on the guide
                            s = lattice.select(alpha=alpha, beta=beta)
                            h, w = planned_track(corpus, lattice, s.clips, n, fps)
                            key = (f"alpha={alpha:g}, beta={beta:g}" +
                                   ("" if beta == 0 else f", {name_of_guide}"))
                            scores.setdefault(key, []).append(
                                (correlation(h, real_h), correlation(w, real_w), s.n_joins))
        print(f"fold {k}: {len(held)} sentences", file=sys.stderr)
    table = {}
    for key, rows in scores.items():
        a = np.array(rows, dtype=np.float64)
        mean = np.nanmean(a, axis=0)
        se = np.nanstd(a, axis=0) / np.sqrt(np.isfinite(a).sum(axis=0))
        table[key] = {"r_height": mean[0], "r_height_se": se[0], "r_width": mean[1],
                      "r_width_se": se[1], "joins": mean[2], "sentences": len(rows)}
    return table


def choose(table: dict) -> str:
    """The setting with the best mean of r(height) and r(width) among the searched ones."""
    searched = {k: v for k, v in table.items() if k.startswith("alpha=")}
    return max(searched, key=lambda k: searched[k]["r_height"] + searched[k]["r_width"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--every", type=int, default=1,
                        help="use every N-th held-out sentence (faster, noisier)")
    parser.add_argument("--alphas", default="0.2")
    parser.add_argument("--betas", default="0,1,2,3")
    parser.add_argument("--taus", default="0.1")
    parser.add_argument("--contrasts", default="1,1.5,2")
    parser.add_argument("--duration-scales", default="none,0.5,0.25",
                        help="sigma_d of the guide's duration weight; none: no weight")
    parser.add_argument("--tuning-only", action="store_true",
                        help="leave out the sentences benchmarks/ablation.py --every 4 reports")
    parser.add_argument("-o", "--output", default=str(ROOT / "results" / "tune_guide.json"))
    args = parser.parse_args(argv)
    if not GRID.is_dir():
        print(f"tune_guide: GRID data not found at {GRID}", file=sys.stderr)
        return 2
    numbers = [[float(x) for x in getattr(args, name).split(",")]
               for name in ("alphas", "betas", "taus")]
    scales = [None if x.strip().lower() == "none" else float(x)
              for x in args.duration_scales.split(",")]
    contrasts = [float(x) for x in args.contrasts.split(",")]
    table = run(args.folds, args.every, *numbers, contrasts=contrasts, duration_scales=scales,
                tuning_only=args.tuning_only)
    best = choose(table)
    print(f"{'setting':52s} {'r(height)':>15s} {'r(width)':>15s} {'joins':>6s}")
    for key, v in table.items():
        print(f"{key:52s} {v['r_height']:.3f} ± {v['r_height_se']:.3f}   "
              f"{v['r_width']:.3f} ± {v['r_width_se']:.3f} {v['joins']:6.1f}")
    print(f"best (mean of both r, planned tracks, {args.folds}-fold): {best}")
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    Path(args.output).write_text(json.dumps({"folds": args.folds, "every": args.every,
                                             "table": table, "best": best}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
