"""PNG plots of a corpus (``corpus-tools report``), drawn with matplotlib's Agg backend.

- ``lips_NAME.png``: inner-lip height, outer-lip height and lip width of a recording over time,
  with the unit boundaries and labels, lost-face frames shaded.
- ``unit_counts.png``: usable clips per label, the few-clips threshold marked.
- ``trees.png``: both confusion-tree dendrograms (``ConfusionTrees.plot``).
- ``hardness.png``: hardness per label, estimated from the corpus next to the default.
- ``index.html``: the plots on one page.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from corpus_tools.stats import MIN_CLIPS
from unitsel.corpus import Corpus, RecordingInfo
from unitsel.errors import UnitselError
from unitsel.select.confusion import corpus_trees
from unitsel.select.hardness import corpus_hardness


def _figure(width: float, height: float):
    from matplotlib.figure import Figure  # Agg canvas: no display needed

    return Figure(figsize=(width, height), layout="constrained")


def _safe_name(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in text)


def plot_lip_tracks(corpus: Corpus, recording: RecordingInfo, path: Path) -> Path:
    """Lip height and width over time for one recording, with unit boundaries."""
    table = corpus.frame_table
    rows = slice(recording.first_row, recording.first_row + recording.n_frames)
    times = table["time"][rows]
    lips = corpus.lips[rows]
    lost = table["lost"][rows]
    ids = corpus.units_of(recording.id)
    units = corpus.units[ids]
    fig = _figure(max(8.0, min(30.0, 0.06 * len(times) + 4.0)), 5.0)
    ax_h, ax_w = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    ax_h.plot(times, lips[:, 1], color="tab:red", lw=1.4, label="inner height")
    ax_h.plot(times, lips[:, 0], color="tab:orange", lw=1.0, label="outer height")
    ax_w.plot(times, lips[:, 2], color="tab:blue", lw=1.4, label="width")
    frame = 1.0 / recording.fps
    for ax in (ax_h, ax_w):
        for t in times[lost]:
            ax.axvspan(t, t + frame, color="0.8", lw=0)
        for u in units:
            ax.axvline(u["start"], color="0.55", lw=0.6, ls=":")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)
    top = np.nanmax(lips[:, 0]) if np.isfinite(lips[:, 0]).any() else 1.0
    for u in units:
        color = "black" if u["usable"] else "tab:red"
        ax_h.text(0.5 * (u["start"] + u["end"]), top * 1.04, str(u["label"]), ha="center",
                  va="bottom", fontsize=7, color=color, rotation=90 if u["duration"] < 0.06
                  else 0)
    ax_h.set_ylim(min(0.0, float(np.nanmin(lips[:, :2])) if np.isfinite(lips).any() else 0.0),
                  top * 1.25)
    ax_h.set_ylabel("height (canonical)")
    ax_w.set_ylabel("width (canonical)")
    ax_w.set_xlabel("time (s); dotted: unit boundaries, grey: face lost, red label: unusable")
    ax_h.set_title(f"recording {recording.id}: {Path(recording.path).name}")
    fig.savefig(path, format="png", dpi=110)
    return path


def plot_unit_counts(corpus: Corpus, path: Path) -> Path:
    """Bar chart of usable clips per label (inventory order), threshold MIN_CLIPS marked."""
    coverage = corpus.coverage
    labels = list(coverage)
    counts = np.array([coverage[label] for label in labels])
    fig = _figure(max(8.0, 0.22 * len(labels) + 2.0), 4.0)
    ax = fig.add_subplot()
    colors = ["tab:red" if c < MIN_CLIPS else "tab:blue" for c in counts]
    ax.bar(range(len(labels)), np.maximum(counts, 0.0), color=colors)
    ax.set_xticks(range(len(labels)), labels, rotation=90, fontsize=8)
    ax.axhline(MIN_CLIPS, color="tab:red", lw=0.8, ls="--")
    ax.set_yscale("symlog", linthresh=10)
    ax.set_ylabel("usable clips")
    ax.set_title(f"clips per label ({corpus.n_units} units; red: fewer than {MIN_CLIPS})")
    fig.savefig(path, format="png", dpi=110)
    return path


def plot_hardness(corpus: Corpus, path: Path) -> Path:
    """Hardness per label: estimated (where measured) next to the inventory default."""
    hardness = corpus_hardness(corpus)
    labels = [label for label in corpus.labels if label in hardness.defaults]
    default = np.array([hardness.defaults[label] for label in labels])
    estimated = np.array([hardness[label] if label in hardness.estimated else np.nan
                          for label in labels])
    x = np.arange(len(labels))
    fig = _figure(max(8.0, 0.26 * len(labels) + 2.0), 4.0)
    ax = fig.add_subplot()
    ax.bar(x - 0.2, default, width=0.4, color="0.7", label="default")
    ax.bar(x + 0.2, np.nan_to_num(estimated), width=0.4, color="tab:green",
           label="estimated from the corpus")
    ax.set_xticks(x, labels, rotation=90, fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("hardness H")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"hardness ({len(hardness.estimated)} of {len(labels)} labels estimated; "
                 "no green bar: too few clips, default used)")
    fig.savefig(path, format="png", dpi=110)
    return path


def _pick_recordings(corpus: Corpus, wanted: Sequence[str] | None) -> list[RecordingInfo]:
    if not corpus.recordings:
        return []
    if not wanted:
        return [corpus.recordings[0]]
    picked = []
    for key in wanted:
        match = [r for r in corpus.recordings
                 if str(r.id) == key or r.path == key or Path(r.path).name == key
                 or Path(r.path).stem == key]
        if not match:
            raise UnitselError(f"{corpus.path} has no recording {key!r} (give its id, path or "
                               "file name; `corpus-tools info` lists them)")
        picked.extend(match)
    return picked


def write_report(corpus: Corpus, out_dir: Path, recordings: Sequence[str] | None = None
                 ) -> list[Path]:
    """Write every plot and an ``index.html`` into ``out_dir``; return the files written."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UnitselError(f"{out_dir} is a file; give a folder for the report")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for recording in _pick_recordings(corpus, recordings):
        name = _safe_name(f"lips_{recording.id}_{Path(recording.path).stem}.png")
        written.append(plot_lip_tracks(corpus, recording, out_dir / name))
    written.append(plot_unit_counts(corpus, out_dir / "unit_counts.png"))
    written.append(corpus_trees(corpus).plot(out_dir / "trees.png"))
    written.append(plot_hardness(corpus, out_dir / "hardness.png"))
    page = ["<!doctype html><meta charset='utf-8'>",
            f"<title>corpus report: {html.escape(str(corpus.path))}</title>",
            f"<h1>{html.escape(str(corpus.path))}</h1>",
            f"<p>{len(corpus.recordings)} recordings, {corpus.n_frames} frames, "
            f"{corpus.n_units} units, language {html.escape(corpus.language)}</p>"]
    for path in written:
        page.append(f"<h2>{html.escape(path.stem)}</h2><img src='{html.escape(path.name)}' "
                    "style='max-width:100%'>")
    index = out_dir / "index.html"
    index.write_text("\n".join(page) + "\n", encoding="utf-8")
    written.append(index)
    return [Path(p) for p in written]


__all__ = ["plot_hardness", "plot_lip_tracks", "plot_unit_counts", "write_report"]
