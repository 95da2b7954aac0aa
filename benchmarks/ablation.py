"""The quality work's ablation (issue #12): what each step adds, rendered and re-measured, by
k-fold cross-validation over the shared GRID sentences (DESIGN.md §8).

Rows are cumulative, each the one above plus one step:

1. **seed cost** — the seed's VD + SD (β = 0) on the lips *as measured*, hardness estimated
   without shrinkage, symmetric join windows;
2. **+ normalisation** — the search reads the mouth-normalised lips (corpus schema 2,
   :mod:`corpus_tools.normalise`);
3. **+ guide** — β = :data:`unitsel.select.costs.DEFAULT_BETA` (the trajectory guide as first
   built: the plain context-weighted mean, contrast 1, no duration weight);
4. **+ guide contrast and duration** — the guide's contrast and duration weight at their
   defaults (:data:`unitsel.select.guide.DEFAULT_CONTRAST`,
   :data:`unitsel.select.guide.DEFAULT_DURATION_SCALE`);
5. **+ shrinkage** — hardness shrunk toward the inventory defaults
   (:data:`corpus_tools.stats.HARDNESS_PRIOR_CLIPS`), the corpus's stored hardness;
6. **+ rendering fixes** — join windows that lean into the softer unit
   (:func:`unitsel.render.timewarp.join_windows`): today's defaults.

``--oracle`` adds two rows after them: today's defaults with the guide replaced by the
sentence's own recording's lip track (the builder's measurements, from a fold corpus that holds
it; :meth:`unitsel.select.lattice.SelectionLattice.with_guide_track`) at β =
:data:`ORACLE_BETAS`: what the best possible prediction would give, rendered and re-measured.

The folds and their corpora are :func:`benchmarks.tune_guide.fold_corpora`'s (sentence ``i``
in fold ``i mod K``, each fold synthesised from a corpus of the others); ``--every N`` takes
every N-th held-out sentence of each fold. Per sentence the synthesis is rendered, encoded
(H.264) and measured again by the builder's tracker; where ``../shared/meters/lipmeter.py`` is
present, also by that independent dlib meter, on the mp4 and on the recording. Cells are mean ±
standard error over sentences, and each row's paired difference from the row above (mean ± SE
of the per-sentence differences: the same sentences, so most of the between-sentence spread
cancels).

    python benchmarks/ablation.py [--folds 5] [--every 6] [--oracle] [-o results/ablation.json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))

from benchmarks.tune_guide import GRID, fold_corpora, planned_track, real_tracks  # noqa: E402

METER = ROOT.parent / "shared" / "meters" / "lipmeter.py"
ORACLE_BETAS = (2.0, 50.0)
"""β of the ``--oracle`` rows (module docstring): the default, and one at which TG decides."""


@dataclass(frozen=True)
class Step:
    """One row of the ablation."""

    name: str
    normalised: bool
    beta: float
    shrinkage: bool
    lean_joins: bool
    guide_contrast: float = 1.0
    guide_duration_scale: float | None = None


def steps() -> list[Step]:
    from unitsel.select.costs import DEFAULT_BETA
    from unitsel.select.guide import DEFAULT_CONTRAST, DEFAULT_DURATION_SCALE

    guide = {"guide_contrast": DEFAULT_CONTRAST, "guide_duration_scale": DEFAULT_DURATION_SCALE}
    return [
        Step("seed cost", False, 0.0, False, False),
        Step("+ normalisation", True, 0.0, False, False),
        Step("+ guide", True, DEFAULT_BETA, False, False),
        Step("+ guide contrast and duration", True, DEFAULT_BETA, False, False, **guide),
        Step("+ shrinkage", True, DEFAULT_BETA, True, False, **guide),
        Step("+ rendering fixes", True, DEFAULT_BETA, True, True, **guide),
    ]


class MeasuredLips:
    """A corpus whose search reads the lips as measured (before the mouth normalisation):
    ``lips`` is ``raw_lips`` and the clips' first/last/mean lip values follow it; everything
    else is the corpus's own."""

    def __init__(self, corpus):
        self._corpus = corpus
        lips = np.asarray(corpus.raw_lips, dtype=np.float32)
        units = corpus.units.copy()
        rows = units["row"].astype(np.int64)
        last = rows + np.maximum(units["n_frames"].astype(np.int64), 1) - 1
        for column, name in ((0, "o"), (1, "h"), (2, "w")):
            units[f"{name}_first"] = lips[rows, column]
            units[f"{name}_last"] = lips[last, column]
            units[f"{name}_mean"] = [np.nanmean(lips[a:b + 1, column]) if np.isfinite(
                lips[a:b + 1, column]).any() else np.nan for a, b in zip(rows, last, strict=True)]
        self.lips = lips
        self.units = units

    def __getattr__(self, name: str):
        return getattr(self._corpus, name)


def unshrunk_hardness(corpus):
    """The corpus's hardness estimated again without the shrinkage toward the defaults."""
    from corpus_tools.stats import MIN_CLIPS, feature_samples
    from unitsel.select.hardness import default_hardness, estimate_hardness

    return estimate_hardness(feature_samples(corpus), defaults=default_hardness(corpus.language),
                             min_count=MIN_CLIPS, prior_clips=0.0)


def load_meter():
    """The independent lip meter (``shared/meters/lipmeter.py``), or None when absent."""
    if not METER.is_file():
        return None
    import importlib.util

    spec = importlib.util.spec_from_file_location("lipmeter", METER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    from benchmarks.metrics import pearson as metric

    n = min(len(a), len(b))
    return metric(np.asarray(a[:n], dtype=np.float64), np.asarray(b[:n], dtype=np.float64))


METRICS = ("planned_h", "planned_w", "rendered_h", "rendered_w", "meter_h", "meter_w",
           "vs_planned_h", "vs_planned_w", "joins")


def oracle_name(beta: float) -> str:
    return f"the recording's own track as the guide (β = {beta:g})"


def evaluate(folds: int, every: int, log=print, oracle: bool = False) -> dict:
    """Per step, per sentence: the metrics of :data:`METRICS` (module docstring)."""
    from benchmarks.measuring import measure_reference
    from unitsel.alignment import read_alignment
    from unitsel.corpus import Corpus
    from unitsel.corpus.clips import output_frame_count
    from unitsel.media.encode import encode_video
    from unitsel.select.lattice import build_lattice
    from unitsel.synthesizer import Synthesizer

    meter = load_meter()
    names = sorted(p.stem for p in (GRID / "align").glob("*.align"))
    paths = fold_corpora(names, folds)
    rows = [s.name for s in steps()] + ([oracle_name(b) for b in ORACLE_BETAS] if oracle else [])
    table: dict[str, dict[str, list[float]]] = {name: {m: [] for m in METRICS} for name in rows}
    scratch = tempfile.TemporaryDirectory(prefix="unitsel-ablation-")
    work = Path(scratch.name)
    clock = time.perf_counter()
    for k, path in enumerate(paths):
        held = [n for i, n in enumerate(names) if i % folds == k][::every]
        truth = {}
        if oracle:
            with Corpus.open(paths[(k + 1) % folds]) as other:
                truth = real_tracks(other, set(held))
        with Corpus.open(path) as corpus:
            fps = float(corpus.recordings[0].fps)
            measured = MeasuredLips(corpus)
            hardness = {True: "corpus", False: unshrunk_hardness(corpus)}
            synths = {lean: Synthesizer(corpus, lean_joins=lean) for lean in (False, True)}
            for name in held:
                video = GRID / "video" / f"{name}.mpg"
                utt = read_alignment(GRID / "align" / f"{name}.align", "en")
                n = output_frame_count(utt.end, fps)
                real = measure_reference(video).lips
                real_meter = meter.lip_tracks(video) if meter else None
                runs = [(step.name, step, None) for step in steps()]
                if oracle:
                    runs += [(oracle_name(b), replace(runs[-1][1], beta=b), truth[name])
                             for b in ORACLE_BETAS]
                for row_name, step, own_track in runs:
                    searched = corpus if step.normalised else measured
                    lattice = build_lattice(searched, utt, hardness=hardness[step.shrinkage],
                                            guide_contrast=step.guide_contrast,
                                            guide_duration_scale=step.guide_duration_scale)
                    if own_track is not None:
                        lattice = lattice.with_guide_track(*(_frames(t, n) for t in own_track))
                    selection = lattice.select(beta=step.beta)
                    ph, pw = planned_track(corpus, lattice, selection.clips, n, fps)
                    result = synths[step.lean_joins].render(utt, selection)
                    mp4 = work / "rendered.mp4"
                    encode_video(result.frames(), mp4, fps)
                    lips = measure_reference(mp4).lips
                    row = table[row_name]
                    row["planned_h"].append(pearson(ph, real[:, 1]))
                    row["planned_w"].append(pearson(pw, real[:, 2]))
                    row["rendered_h"].append(pearson(lips[:, 1], real[:, 1]))
                    row["rendered_w"].append(pearson(lips[:, 2], real[:, 2]))
                    row["vs_planned_h"].append(pearson(lips[:, 1], ph))
                    row["vs_planned_w"].append(pearson(lips[:, 2], pw))
                    row["joins"].append(float(selection.n_joins))
                    if meter:
                        mh, mw = meter.lip_tracks(mp4)
                        row["meter_h"].append(pearson(mh, real_meter[0]))
                        row["meter_w"].append(pearson(mw, real_meter[1]))
                    else:
                        row["meter_h"].append(math.nan)
                        row["meter_w"].append(math.nan)
                log(f"fold {k} {name} ({time.perf_counter() - clock:.0f} s)")
            for synth in synths.values():
                synth.close()
    scratch.cleanup()
    return table


def _frames(track: np.ndarray, n: int) -> np.ndarray:
    """``track`` cut or NaN-padded to ``n`` frames."""
    out = np.full(n, np.nan)
    out[:min(n, len(track))] = track[:n]
    return out


def summarise(table: dict) -> dict:
    """Mean ± SE per step and metric, and the paired difference from the step above."""
    out: dict[str, dict] = {}
    previous = None
    for name, row in table.items():
        cells = {}
        for metric, values in row.items():
            a = np.asarray(values, dtype=np.float64)
            cell = _mean_se(a)
            if previous is not None:
                cell["diff"], cell["diff_se"] = _mean_se(
                    a - np.asarray(table[previous][metric], dtype=np.float64)).values()
            cells[metric] = cell
        out[name] = cells
        previous = name
    return out


def _mean_se(a: np.ndarray) -> dict[str, float]:
    ok = a[np.isfinite(a)]
    if not ok.size:
        return {"mean": math.nan, "se": math.nan}
    return {"mean": float(ok.mean()), "se": float(ok.std(ddof=1) / math.sqrt(ok.size))
            if ok.size > 1 else math.nan}


HEADERS = {"planned_h": "planned r(H)", "planned_w": "planned r(W)",
           "rendered_h": "rendered r(H)", "rendered_w": "rendered r(W)",
           "meter_h": "meter r(H)", "meter_w": "meter r(W)",
           "vs_planned_h": "rendered vs planned r(H)", "vs_planned_w": "rendered vs planned r(W)",
           "joins": "joins"}


def markdown(summary: dict, n: int) -> str:
    """The ablation as a markdown table (mean ± SE; Δ the paired difference from the row
    above)."""
    metrics = [m for m in METRICS if any(math.isfinite(s[m]["mean"]) for s in summary.values())]
    lines = [f"| step ({n} sentences) | " + " | ".join(HEADERS[m] for m in metrics) + " |",
             "| --- |" + " --- |" * len(metrics)]
    for name, cells in summary.items():
        parts = []
        for m in metrics:
            c = cells[m]
            digits = 1 if m == "joins" else 3
            text = f"{c['mean']:.{digits}f} ± {c['se']:.{digits}f}"
            if "diff" in c:
                text += f" (Δ {c['diff']:+.{digits}f} ± {c['diff_se']:.{digits}f})"
            parts.append(text)
        lines.append(f"| {name} | " + " | ".join(parts) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--every", type=int, default=6,
                        help="use every N-th held-out sentence of each fold")
    parser.add_argument("--oracle", action="store_true",
                        help="add rows with the recording's own lip track as the guide")
    parser.add_argument("-o", "--output", default=str(ROOT / "results" / "ablation.json"))
    args = parser.parse_args(argv)
    if not GRID.is_dir():
        print(f"ablation: GRID data not found at {GRID}", file=sys.stderr)
        return 2
    table = evaluate(args.folds, args.every, log=lambda m: print(m, file=sys.stderr, flush=True),
                     oracle=args.oracle)
    summary = summarise(table)
    n = len(next(iter(table.values()))["joins"])
    text = markdown(summary, n)
    print(text)
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps({"folds": args.folds, "every": args.every, "sentences": n,
                                  "per_sentence": table, "summary": summary,
                                  "markdown": text}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
