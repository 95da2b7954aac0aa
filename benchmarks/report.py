"""Write the benchmark's results: ``results.md``, ``README-results.md``, ``results.json`` and
the figures (DESIGN.md §8, §9).

Everything here reads the dictionary that :func:`benchmarks.quality.run_quality` and
:func:`benchmarks.speed.run_speed` return; nothing is measured.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.baselines import METHODS, RENDERED_METHODS

GRID_ATTRIBUTION = (
    "GRID audio-visual corpus, speaker 1 (CC BY 4.0): M. Cooke, J. Barker, S. Cunningham and "
    "X. Shao, \"An audio-visual corpus for speech perception and automatic speech recognition\", "
    "J. Acoust. Soc. Am. 120(5), 2421–2424, 2006.")

#: Metric key -> (column title, decimals, better: "low" / "high" / "one" / "zero").
METRICS: dict[str, tuple[str, int, str]] = {
    "height_rmse": ("inner-lip height RMSE", 3, "low"),
    "width_rmse": ("lip width RMSE", 3, "low"),
    "height_r": ("r (height)", 2, "high"),
    "width_r": ("r (width)", 2, "high"),
    "dtw": ("DTW cost", 3, "low"),
    "lmd": ("mouth LMD", 3, "low"),
    "lmd_px": ("LMD (px)", 2, "low"),
    "lmd_centred": ("centred LMD", 3, "low"),
    "join_speed": ("join speed / p95", 2, "low"),
    "joins_fast": ("joins > p95", 2, "low"),
    "psnr_outside": ("PSNR outside mask (dB)", 1, "high"),
    "outside_changed": ("outside pixels changed", 3, "zero"),
    "face_found": ("face found", 3, "one"),
    "planned_height_r": ("r vs planned (height)", 2, "high"),
    "planned_width_r": ("r vs planned (width)", 2, "high"),
    "mouth_sharpness": ("mouth sharpness", 2, "one"),
    "source_sharpness": ("sharpness vs source frames", 2, "one"),
}
RENDERED_COLUMNS = ("height_rmse", "width_rmse", "height_r", "width_r", "planned_height_r",
                    "planned_width_r", "dtw", "lmd", "lmd_px", "lmd_centred", "join_speed",
                    "joins_fast", "psnr_outside", "face_found", "mouth_sharpness",
                    "source_sharpness")
PLANNED_COLUMNS = ("height_rmse", "width_rmse", "height_r", "width_r", "dtw", "lmd",
                   "lmd_centred", "join_speed")
PLANNED_METHODS = (*RENDERED_METHODS, "dvm", "dvm_corpus", "floor", "truth_floor")


# --- numbers ---------------------------------------------------------------------------------


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def cell(summary: dict | None, decimals: int) -> str:
    """``mean ± standard error`` of a summary (``—`` when there is none)."""
    if not summary or not _finite(summary.get("mean")):
        return "—"
    text = f"{summary['mean']:.{decimals}f}"
    n = summary.get("n", 0)
    if n > 1 and _finite(summary.get("std")):
        text += f" ± {summary['std'] / math.sqrt(n):.{decimals}f}"
    return text


def _json_ready(value: Any) -> Any:
    """NaN and infinities as null (JSON has neither); numpy scalars as numbers."""
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items() if not str(k).startswith("_")}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_ready(value.tolist())
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(results: dict, path: Path) -> None:
    """``results.json``: everything but the in-memory extras (keys starting with ``_``)."""
    path.write_text(json.dumps(_json_ready(results), indent=1, ensure_ascii=False) + "\n",
                    encoding="utf-8")


# --- tables ----------------------------------------------------------------------------------


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], left: int = 1) -> list[str]:
    """A Markdown table; the first ``left`` columns left-aligned, the rest right-aligned."""
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join(" --- " if k < left else " ---: " for k in range(len(header))) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def method_table(dataset: dict, part: str, methods: Sequence[str], columns: Sequence[str]
                 ) -> list[str]:
    """One row per method with mean ± standard error of each metric over the held-out sentences."""
    header = ["method", *(METRICS[c][0] for c in columns)]
    rows = []
    for method in methods:
        entry = dataset["methods"].get(method)
        if not entry or part not in entry:
            continue
        summaries = entry[part]
        rows.append([entry["label"], *(cell(summaries.get(c), METRICS[c][1]) for c in columns)])
    return _table(header, rows)


def selection_table(dataset: dict) -> list[str]:
    header = ["method", "total VD", "total SD", "joins", "clips of another label", "units"]
    rows = []
    for method in RENDERED_METHODS:
        entry = dataset["methods"].get(method, {})
        s = entry.get("selection")
        if s:
            rows.append([entry["label"], cell(s["total_vd"], 2), cell(s["total_sd"], 2),
                         cell(s["joins"], 1), cell(s["backoffs"], 1), cell(s["units"], 1)])
    return _table(header, rows)


def sweep_table(dataset: dict) -> list[str]:
    header = ["α", "total VD", "total SD", "joins", "DTW (planned)", "LMD (planned)",
              "LMD (rendered)", "centred LMD (rendered)", "DTW (rendered)",
              "join speed / p95 (rendered)"]
    rows = []
    for entry in dataset["sweep"]:
        s, p, r = entry.get("selection", {}), entry.get("planned", {}), entry.get("rendered", {})
        rows.append([f"{entry['alpha']:g}", cell(s.get("total_vd"), 2), cell(s.get("total_sd"), 2),
                     cell(s.get("joins"), 1), cell(p.get("dtw"), 3), cell(p.get("lmd"), 3),
                     cell(r.get("lmd"), 3), cell(r.get("lmd_centred"), 3), cell(r.get("dtw"), 3),
                     cell(r.get("join_speed"), 2)])
    return _table(header, rows)


def speed_table(speed: dict) -> list[str]:
    header = ["suite", "figure", "value", "floor (same run)", "ratio", "target"]
    rows = []
    for r in speed["rows"]:
        value = f"{r['value']:.{_decimals(r['value'])}f} {r['unit']}"
        floor = "—" if r["floor"] is None else (
            f"{r['floor']:.{_decimals(r['floor'])}f} {r['unit']} ({r['floor_label']})")
        ratio = "—" if r["ratio"] is None else f"{r['ratio']:.2f}"
        rows.append([r["suite"], r["figure"], value, floor, ratio, r["target"] or ""])
    return _table(header, rows, left=2)


def _decimals(x: float) -> int:
    x = abs(x)
    return 0 if x >= 100 else 1 if x >= 10 else 2 if x >= 1 else 3


# --- results.md ------------------------------------------------------------------------------


def alpha_choice_text(choice: dict) -> list[str]:
    """How the sweep's recommended α was found (:func:`benchmarks.quality.choose_alpha`)."""
    if choice.get("alpha") is None:
        return []
    alphas = ", ".join(f"{a:g}" for a in choice["candidates"])
    joins = choice["joins"][f"{choice['alpha']:g}"]
    return [f"Recommended α = **{choice['alpha']:g}**: the lowest mean {choice['metric']} is at "
            f"α = {choice['best']:g} ({choice['best_mean']:.4f}); the α whose paired "
            f"difference to it is within one standard error over the {choice['n']} "
            f"sentence{'s' * (choice['n'] != 1)} "
            f"are {alphas}, and of those α = {choice['alpha']:g} makes the fewest joins "
            f"({joins:.1f} per sentence; mean "
            f"{choice['metric']} {choice['mean']:.4f})."]


def _dataset_section(key: str, dataset: dict, figures: dict[str, str]) -> list[str]:
    c = dataset["corpus"]
    held = dataset["held_out"]
    lines = [f"## Quality: {dataset['title']}", ""]
    if key == "grid" and dataset.get("folds", 1) > 1:
        lines.append(
            f"{dataset['folds']}-fold cross-validation over `grid_s1`: sentence *i* in sorted "
            f"file-name order is in fold *i* mod {dataset['folds']}, synthesised from a corpus "
            f"of the other folds ({len(held)} sentences evaluated; the first fold's corpus: "
            f"{c['recordings']} recordings, {c['frames']} frames, {c['usable_units']} usable "
            f"unit clips of {c['units']}).")
    elif key == "grid":
        lines.append(
            f"Held out: every 10th sentence of `grid_s1` in sorted file-name order, starting with "
            f"the first ({len(held)} evaluated here: {', '.join(held)}). Corpus built from "
            f"{c['recordings']} of the other recordings ({c['frames']} frames, "
            f"{c['usable_units']} usable unit clips of {c['units']}).")
    else:
        texts = dataset.get("held_out_texts", {})
        named = "; ".join(f"{n} {texts.get(n, '')}".strip() for n in held)
        lines.append(
            f"Held out: the designed script's sentences with index 5 modulo 10 "
            f"({len(held)}: {named}). Corpus: "
            f"the other {c['recordings']} sentences ({c['frames']} frames, {c['usable_units']} "
            f"usable unit clips). The demo speaker is moved by the default DVM, so the DVM "
            f"baseline is its generator here (an oracle, not a rival): its lip track *is* the "
            f"exact one, and its row equals the tracker-vs-exact-lips row.")
    if dataset.get("notes"):
        lines.append("Notes: " + "; ".join(dataset["notes"]) + ".")
    lines += ["", "**Rendered output, face re-detected on the mp4** (mean ± standard error "
              "over the held-out sentences; canonical units = inter-ocular distance 1; r vs "
              "planned: the rendered track against the planned one):", ""]
    lines += method_table(dataset, "rendered", (*RENDERED_METHODS, "floor"), RENDERED_COLUMNS)
    lines += ["", "**Planned mouth track** (the selection's chosen frames as measured in the "
              "corpus, time-warped and blended at joins; the DVM's lip parameters):", ""]
    lines += method_table(dataset, "planned", PLANNED_METHODS, PLANNED_COLUMNS)
    lines += ["", "**Selections** (per sentence: sum of VD and SD over the chosen path, "
              "unweighted):", ""]
    lines += selection_table(dataset)
    lines += ["", "**α sweep** (one lattice per sentence, searched at every α):", ""]
    lines += sweep_table(dataset)
    lines += ["", *alpha_choice_text(dataset.get("alpha_choice", {}))]
    if dataset.get("articulation"):
        from benchmarks.articulation import articulation_tables

        lines += ["", "**Articulation** (`benchmarks.articulation`: inner height and width "
                  "over the eye distance, re-detected on the mp4; worst sentence):", ""]
        lines += articulation_tables(dataset["articulation"], dataset["language"])
    if figures:
        lines += [""] + [f"![{name}]({file})" for name, file in figures.items()]
    return [*lines, ""]


DEFINITIONS = """## How the numbers are made

- **Protocol** (DESIGN.md §8): each held-out sentence is synthesised from its own real
  alignment with a corpus built without it, and compared frame by frame with its real
  recording. Frame *k* of both shows the instant (k + 0.5) / fps.
- **Measurement**: the real recording and the rendered output (encoded to H.264 as a user gets
  it) are both measured by the corpus builder's tracker, `corpus_tools.measure.measure_recording`
  (dlib 68 points, zero-phase smoothing, pose normalisation to the canonical frame, inter-ocular
  distance 1). *Planned* tracks are what the selection put on screen (corpus measurements of the
  chosen frames), so planned vs rendered separates selection from rendering.
- **Lip metrics**: inner-lip height (62–66) and lip width (48–54) per frame: RMSE and Pearson r;
  DTW cost of the (height, width) track, per step of the optimal path (Euclidean local cost).
- **Mouth LMD**: mean distance of landmarks 48–67, canonical units and pixels (× the
  recording's median inter-ocular distance). *Centred LMD* removes each track's mean mouth
  position first: GRID recordings differ in where the mouth sits in the canonical frame (head
  pitch), and a selection that takes long runs from one recording inherits that recording's
  offset.
- **Joins**: mouth speed (mean landmark displacement from the previous frame) at the first
  frame after every join, over the 95th percentile of the real recording's own speeds; the
  share of joins above it.
- **Seams**: PSNR of the output against its background outside the composite mask (pixels
  where the patch has no weight), per frame after encoding; the share of those pixels that
  differ before encoding (0 means the rest of the frame is exactly the background); the share
  of output frames in which the tracker finds the face.
- **Baselines**: random clip of the right label (a random candidate of each lattice column,
  seeded per sentence), α = 0, α = 1, static visemes (one fixed clip per viseme class: the
  clip nearest to the class's median mean lip height and width), and the DVM (lip parameters
  only; default targets and targets measured on the corpus).
- **Floor**: the recording encoded by the renderer's encoder (`unitsel.media.encode.encode_video`)
  and measured again, against its first measurement: what the tracker reports for two
  near-identical videos of the same face, through the same encode step as every rendered
  output. On the demo speaker a second floor compares the tracker with the exact lips the
  renderer drew.
- **Determinism**: seeds are fixed; corpora, selections, planned tracks and every planned
  metric are bit-identical between runs on the same inputs. Rendered metrics can differ in
  the third or fourth significant digit: libx264 (through PyAV) does not always produce the
  same bitstream for the same frames within one process (seen with `threads=1`, after other
  multithreaded work; x264's macroblock-tree rate control), and the tracker then sees
  slightly different pixels. Speed figures are timings of a shared machine: each is printed
  next to its floor measured in the same run, and the ratio is what to compare.
"""


def _run_header(results: dict) -> list[str]:
    run = results["run"]
    lines = ["# unitsel benchmark results", "",
             f"Mode `{run['mode']}`, seed {run['seed']}, {run['date']}; {run['machine']}; "
             f"unitsel {run['unitsel']} (commit {run['commit']}); `{run['command']}`; "
             f"{run['seconds']:.0f} s in all.", ""]
    return lines


def write_markdown(results: dict, path: Path, figures: dict[str, dict[str, str]]) -> None:
    """``results.md``: every table of the run."""
    lines = _run_header(results)
    quality = results.get("quality", {})
    for key in ("grid", "demo"):
        if key in quality:
            lines += _dataset_section(key, quality[key], figures.get(key, {}))
    if "speed" in results:
        lines += ["## Speed (DESIGN.md §9)", "",
                  "Each figure next to its floor measured in the same run; ratio = value / "
                  "floor (rates: higher is better; times and memory: lower is better).", ""]
        lines += speed_table(results["speed"])
        lines += [""] + [f"![{n}]({f})" for n, f in figures.get("speed", {}).items()] + [""]
    lines += [DEFINITIONS, "## Data", "", GRID_ATTRIBUTION, ""]
    if "demo" in quality:
        lines += ["The demo speaker is `skimage.data.astronaut()` (a NASA portrait, public "
                  "domain) moved by the project's DVM; its audio is espeak-ng's.", ""]
    path.write_text("\n".join(lines), encoding="utf-8")


def write_readme_section(results: dict, path: Path) -> None:
    """``README-results.md``: the section the lead pastes into README.md."""
    quality = results.get("quality", {})
    grid = quality.get("grid")
    run = results["run"]
    lines = ["## Results", "",
             f"Measured by `python -m benchmarks{' --quick' if run['mode'] == 'quick' else ''}` "
             f"({run['mode']} mode, {run['date']}, {run['machine']}); every number, table and "
             "figure is in `results/results.md` after a run.", ""]
    if grid:
        c = grid["corpus"]
        folds = grid.get("folds", 1)
        split = (f"{folds}-fold cross-validation (each sentence synthesised from a corpus of "
                 f"the other folds, about {c['recordings']} recordings)" if folds > 1 else
                 f"every 10th file in sorted order held out, corpus of {c['recordings']} other "
                 "recordings")
        lines += [f"**GRID speaker 1**, {len(grid['held_out'])} held-out sentences ({split}); "
                  "mouth landmarks re-detected on the rendered mp4, mean ± standard error over "
                  "sentences:", ""]
        columns = ("height_r", "width_r", "planned_height_r", "lmd", "lmd_centred",
                   "height_rmse", "dtw", "join_speed", "face_found", "mouth_sharpness",
                   "source_sharpness")
        lines += method_table(grid, "rendered", (*RENDERED_METHODS, "floor"), columns)
        lines += ["", "Lip tracks only (the DVM renders another face on GRID):", ""]
        lines += method_table(grid, "planned", ("unitsel", "dvm", "dvm_corpus", "floor"),
                              ("height_rmse", "height_r", "width_rmse", "dtw"))
        lines += ["", *alpha_choice_text(grid.get("alpha_choice", {}))]
        lines += ["", "![Recorded (top) and synthesised (bottom) frames of a held-out GRID "
                  "sentence](docs/contact_sheet.png)", "",
                  "![Inner-lip height of the recording and of the synthesis]"
                  "(docs/lip_tracks.png)", ""]
    demo = quality.get("demo")
    if demo:
        lines += ["**Demo speaker (Mandarin)**, rendered output re-detected:", ""]
        lines += method_table(demo, "rendered", ("unitsel", "random", "static", "floor"),
                              ("lmd", "height_rmse", "height_r", "dtw", "mouth_sharpness",
                               "source_sharpness"))
        if demo.get("articulation"):
            from benchmarks.articulation import articulation_tables

            lines += ["", *articulation_tables(demo["articulation"], "zh")[:4]]
        lines += [""]
    if "speed" in results:
        keep = [r for r in results["speed"]["rows"] if r["floor"] is not None]
        lines += ["**Speed** (2-core machine; each figure next to its floor from the same "
                  "run):", ""]
        lines += [*speed_table({"rows": keep}), ""]
    lines += ["Data: " + GRID_ATTRIBUTION, ""]
    path.write_text("\n".join(lines), encoding="utf-8")


# --- figures ---------------------------------------------------------------------------------


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _mean_std(summary: dict | None) -> tuple[float, float]:
    if not summary:
        return math.nan, math.nan
    return summary.get("mean", math.nan), summary.get("std", math.nan)


def plot_tradeoff(dataset: dict, path: Path) -> None:
    """Total VD against total SD along the α sweep, with the random and static baselines."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5), dpi=120)
    vd = [_mean_std(e.get("selection", {}).get("total_vd"))[0] for e in dataset["sweep"]]
    sd = [_mean_std(e.get("selection", {}).get("total_sd"))[0] for e in dataset["sweep"]]
    ax.plot(sd, vd, "o-", color="C0", label="Viterbi, α sweep")
    labelled: list[tuple[float, float]] = []
    for entry, x, y in zip(dataset["sweep"], sd, vd, strict=True):
        if not (x > 0 and y > 0):
            continue
        here = (math.log10(x), math.log10(y))
        if all(math.dist(here, other) > 0.08 for other in labelled):  # no overlapping labels
            ax.annotate(f"{entry['alpha']:g}", (x, y), textcoords="offset points",
                        xytext=(5, 4), fontsize=8)
            labelled.append(here)
    for method, marker in (("random", "s"), ("static", "^")):
        s = dataset["methods"].get(method, {}).get("selection")
        if s:
            ax.plot(_mean_std(s["total_sd"])[0], _mean_std(s["total_vd"])[0], marker,
                    color="C3" if method == "random" else "C2", label=METHODS[method])
    ax.set_xlabel("total shape distance SD per sentence (join cost)")
    ax.set_ylabel("total visual distance VD per sentence (context cost)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_title(f"{dataset['title'].split(' (')[0]}: context vs join cost", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_sweep_quality(dataset: dict, path: Path) -> None:
    """The quality metrics along the α sweep (mean and standard error), floor dashed."""
    plt = _pyplot()
    panels = (("lmd", "mouth LMD"), ("lmd_centred", "centred mouth LMD"), ("dtw", "DTW cost"),
              ("height_rmse", "inner-lip height RMSE"), ("height_r", "r (inner-lip height)"),
              ("join_speed", "join speed / p95"))
    fig, axes = plt.subplots(2, 3, figsize=(11, 6), dpi=110)
    alphas = [e["alpha"] for e in dataset["sweep"]]
    floor = dataset["methods"].get("floor", {}).get("rendered", {})
    for ax, (metric, title) in zip(axes.ravel(), panels, strict=True):
        for part, style in (("rendered", "o-"), ("planned", "s--")):
            values = [e.get(part, {}).get(metric) for e in dataset["sweep"]]
            if not any(values):
                continue
            mean = np.array([_mean_std(v)[0] for v in values])
            err = np.array([_mean_std(v)[1] / math.sqrt(max(v["n"], 1)) if v else math.nan
                            for v in values])
            ax.errorbar(alphas, mean, yerr=err, fmt=style, capsize=2, ms=4, label=part)
        if metric in floor and _finite(floor[metric].get("mean")):
            ax.axhline(floor[metric]["mean"], color="grey", ls=":", label="tracker floor")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("α")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{dataset['title']}: quality along the α sweep (mean ± s.e.)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_methods(quality: dict, path: Path) -> None:
    """LMD, centred LMD and DTW per method (rendered; DVM: planned DTW), every dataset."""
    plt = _pyplot()
    keys = [k for k in ("grid", "demo") if k in quality]
    panels = (("lmd", "rendered"), ("lmd_centred", "rendered"), ("dtw", "rendered"))
    fig, axes = plt.subplots(len(keys), 3, figsize=(12, 3.6 * len(keys)), dpi=110,
                             squeeze=False)
    for row_axes, key in zip(axes, keys, strict=True):
        dataset = quality[key]
        for ax, (metric, part) in zip(row_axes, panels, strict=True):
            names, means, errs = [], [], []
            for method in (*RENDERED_METHODS, "dvm", "dvm_corpus", "floor"):
                entry = dataset["methods"].get(method, {})
                summary = entry.get(part, {}).get(metric) or entry.get("planned", {}).get(metric)
                if not summary or not _finite(summary.get("mean")):
                    continue
                names.append(entry["label"])
                means.append(summary["mean"])
                errs.append(summary["std"] / math.sqrt(max(summary["n"], 1)))
            y = np.arange(len(names))
            ax.barh(y, means, xerr=errs, color=["0.6" if "floor" in n else "C0" for n in names])
            ax.set_yticks(y, names, fontsize=7)
            ax.invert_yaxis()
            ax.set_title(f"{METRICS[metric][0]} ({dataset['title'].split(' (')[0]})",
                         fontsize=9)
            ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_search(speed: dict, path: Path) -> None:
    """Search time against candidates per unit (20 units): compiled and numpy reference."""
    plt = _pyplot()
    synthetic = speed["raw"]["search"]["synthetic"]
    k = [s["candidates"] for s in synthetic]
    fig, ax = plt.subplots(figsize=(5.5, 4), dpi=120)
    ax.loglog(k, [s["numba_s"] * 1e3 for s in synthetic], "o-", label="Viterbi (numba)")
    ref = [(s["candidates"], s["numpy_s"] * 1e3) for s in synthetic if s["numpy_s"]]
    if ref:
        ax.loglog(*zip(*ref, strict=True), "s--", label="numpy reference")
    ax.axhline(50, color="grey", ls=":", label="target: 20 x 2000 < 50 ms")
    ax.set_xlabel("candidates per unit")
    ax.set_ylabel("ms per 20-unit utterance")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _face_box(landmarks: np.ndarray, width: int, height: int, margin: float = 0.12
              ) -> tuple[int, int, int, int]:
    """A box around the median face of a track (landmarks in pixels), inside the frame."""
    points = np.nanmedian(np.asarray(landmarks, dtype=np.float64), axis=0)
    x0, y0 = np.nanmin(points, axis=0)
    x1, y1 = np.nanmax(points, axis=0)
    w, h = x1 - x0, y1 - y0
    side = max(w, h) * (1 + 2 * margin)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    side = min(side, width, height)
    left = round(min(max(cx - side / 2, 0), width - side))
    top = round(min(max(cy - side / 2, 0), height - side))
    return left, top, left + int(side), top + int(side)


def plot_contact_sheet(showcase: dict, path: Path, columns: int = 8) -> None:
    """Recorded (top) and synthesised (bottom) frames of one held-out sentence, cropped to the
    face, with their frame numbers and the joins marked."""
    plt = _pyplot()
    recording, synthesis = showcase["recording"], showcase["synthesis"].frames
    n = min(len(recording), len(synthesis))
    picks = np.linspace(3, n - 4, columns).round().astype(int)
    joins = set(showcase["join_frames"])
    height, width = recording[0].shape[:2]
    boxes = (_face_box(showcase["reference"].image_landmarks, width, height),
             _face_box(showcase["synthesis"].image_landmarks, width, height))
    fig, axes = plt.subplots(2, columns, figsize=(1.6 * columns, 3.7), dpi=130)
    for col, k in enumerate(picks):
        for row_index, (frames, box) in enumerate(zip((recording, synthesis), boxes,
                                                      strict=True)):
            x0, y0, x1, y1 = box
            ax = axes[row_index, col]
            ax.imshow(frames[k][y0:y1, x0:x1])
            ax.set_xticks([])
            ax.set_yticks([])
            if row_index == 1:
                near = any(abs(k - j) <= 2 for j in joins)
                ax.set_xlabel(f"frame {k}{' (join)' if near else ''}", fontsize=7)
        axes[0, 0].set_ylabel("recorded", fontsize=8)
        axes[1, 0].set_ylabel("synthesised", fontsize=8)
    text = showcase.get("text") or showcase["name"]
    fig.suptitle(f"held-out GRID sentence {showcase['name']} \"{text}\": recording vs unit "
                 "selection from a corpus without it", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_lip_tracks(showcase: dict, path: Path) -> None:
    """Inner-lip height of the recording and of the synthesis (re-detected and planned), with
    the joins."""
    plt = _pyplot()
    fps = showcase["fps"]
    ref = showcase["reference"].lips[:, 1]
    rendered = showcase["synthesis"].lips[:, 1]
    planned = showcase["planned_lips"][:, 1]
    fig, ax = plt.subplots(figsize=(8, 3.4), dpi=120)
    ax.plot((np.arange(len(ref)) + 0.5) / fps, ref, color="k", lw=1.6, label="recording")
    ax.plot((np.arange(len(rendered)) + 0.5) / fps, rendered, color="C0", lw=1.4,
            label="synthesis (re-detected on the mp4)")
    ax.plot((np.arange(len(planned)) + 0.5) / fps, planned, color="C0", lw=0.9, ls="--",
            label="synthesis (planned)")
    for k, j in enumerate(showcase["join_frames"]):
        ax.axvline(j / fps, color="C3", lw=0.8, alpha=0.6, label="join" if k == 0 else None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("inner-lip height (inter-ocular units)")
    text = f" \"{showcase['text']}\"" if showcase.get("text") else ""
    ax.set_title(f"held-out GRID sentence {showcase['name']}{text}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_figures(results: dict, showcase: dict | None, folder: Path) -> dict[str, dict]:
    """Every PNG of the run into ``folder``; per section, figure title → file name."""
    figures: dict[str, dict[str, str]] = {}
    quality = results.get("quality", {})
    for key in ("grid", "demo"):
        if key not in quality:
            continue
        suffix = "" if key == "grid" else "_demo"
        plot_tradeoff(quality[key], folder / f"alpha_tradeoff{suffix}.png")
        plot_sweep_quality(quality[key], folder / f"alpha_quality{suffix}.png")
        figures[key] = {"context vs join cost along the α sweep": f"alpha_tradeoff{suffix}.png",
                        "quality along the α sweep": f"alpha_quality{suffix}.png"}
    if quality:
        plot_methods(quality, folder / "methods.png")
        figures.setdefault("grid", {})["methods"] = "methods.png"
    if showcase is not None:
        plot_contact_sheet(showcase, folder / "contact_sheet.png")
        plot_lip_tracks(showcase, folder / "lip_tracks.png")
        figures["grid"]["recorded vs synthesised frames"] = "contact_sheet.png"
        figures["grid"]["inner-lip height tracks"] = "lip_tracks.png"
    if "speed" in results:
        plot_search(results["speed"], folder / "search_speed.png")
        figures["speed"] = {"search time vs candidates per unit": "search_speed.png"}
    return figures


__all__ = [
    "GRID_ATTRIBUTION",
    "METRICS",
    "method_table",
    "plot_contact_sheet",
    "plot_lip_tracks",
    "plot_methods",
    "plot_search",
    "plot_sweep_quality",
    "plot_tradeoff",
    "speed_table",
    "sweep_table",
    "write_figures",
    "write_json",
    "write_markdown",
    "write_readme_section",
]
