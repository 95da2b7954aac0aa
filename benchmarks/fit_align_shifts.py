"""Fit the aligner's word-boundary shifts (``corpus_tools/aligner/calibration.py``) on GRID's
tuning clips, never on the held-out ones (DESIGN.md §8; issue #14).

The 257 GRID clips outside ``bench_align.py``'s held-out split (every 10th in sorted order)
are aligned by PocketSphinx without shifts (``sphinx_align(..., boundary_shifts={})``, the path
the aligner takes for English), each alone and joined into nine recordings (the clips with
index ``k mod 10`` for k = 1..9, about 29 sentences and 86 s each, one PocketSphinx search as
the aligner runs it below 120 s). Every word boundary's signed error against GRID's
alignment is grouped by its class (``boundary_class``: the phone classes either side); per
class the shift among multiples of ``SHIFT_STEP`` up to ``MAX_SHIFT`` that brings the most
boundaries (alone and joined together) within 40 ms, ties to the smallest, is kept when it
brings at least ``MIN_GAIN`` more than none. Prints the table to paste as
``BOUNDARY_SHIFTS``, the tuning figures before and after, and the same fit cross-validated
over three folds of the nine groups (fitted on two, scored on the third), also per joined
recording (how much the figure of one recording of 29 sentences varies).

    python benchmarks/fit_align_shifts.py          # about 3 minutes
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))

from benchmarks.bench_align import (  # noqa: E402
    DEFAULT_DATA,
    HELD_OUT_EVERY,
    WITHIN,
    grid_words,
    joined,
)
from corpus_tools.aligner import load_audio, sphinx_align  # noqa: E402
from corpus_tools.aligner.calibration import (  # noqa: E402
    MAX_SHIFT,
    MIN_GAIN,
    SHIFT_STEP,
    boundary_class,
)
from unitsel.speech import target_units  # noqa: E402
from unitsel.text.english import GRID_LETTER_NAMES  # noqa: E402

FOLDS = 3

Boundary = tuple[str, int, tuple[str, str] | None, float]  # set-up, group, class, error (s)


def boundary_errors(utterance, words, setup: str, group: int) -> list[Boundary]:
    """The start and end of every word of ``utterance`` against GRID's ``words`` (start, end,
    text), as ``bench_align.py`` counts them (a boundary between two words without a pause
    is an end and a start)."""
    units = utterance.units
    first, last = {}, {}
    for k, unit in enumerate(units):
        if unit.word is not None:
            first.setdefault(unit.word, k)
            last[unit.word] = k
    return [(setup, group, boundary_class(units[k - 1].label, units[k].label),
             units[k].start - ref)
            for w, (start, end, _) in enumerate(words) if w in first
            for k, ref in ((first[w], start), (last[w] + 1, end))
            if 0 < k < len(units)]  # a word at the recording's very start or end: no class


def collect(data: Path) -> list[Boundary]:
    """PocketSphinx's unshifted word boundaries on the tuning clips, alone and joined."""
    names = sorted(p.stem for p in (data / "grid_s1" / "align").glob("*.align"))
    tuning = [(n, k % HELD_OUT_EVERY) for k, n in enumerate(names) if k % HELD_OUT_EVERY]
    words = {n: grid_words(data / "grid_s1" / "align" / f"{n}.align") for n, _ in tuning}
    audios = {n: load_audio(data / "grid_s1" / "video" / f"{n}.mpg") for n, _ in tuning}
    text = {n: " ".join(t for *_, t in w) for n, w in words.items()}
    en = {"letter_names": GRID_LETTER_NAMES}
    out: list[Boundary] = []
    missed = 0
    for n, group in tuning:
        aligned = sphinx_align(audios[n], target_units(text[n], "en", **en), boundary_shifts={})
        if aligned is None:
            missed += 1
            continue
        out += boundary_errors(aligned, words[n], "alone", group)
    for group in range(1, HELD_OUT_EVERY):
        members = [n for n, g in tuning if g == group]
        recording, reference = joined([audios[n] for n in members], [words[n] for n in members])
        aligned = sphinx_align(recording, target_units(" ".join(text[n] for n in members), "en",
                                                       **en), boundary_shifts={})
        if aligned is None:
            missed += 1
            continue
        out += boundary_errors(aligned, reference, "joined", group)
    if missed:
        print(f"  ({missed} recordings PocketSphinx could not align left out)")
    return out


def fit(boundaries: list[Boundary]) -> dict[tuple[str, str], float]:
    """The shift per class (module docstring)."""
    by_class: dict[tuple[str, str], list[float]] = defaultdict(list)
    for _, _, cls, error in boundaries:
        if cls is not None:
            by_class[cls].append(error)
    steps = round(MAX_SHIFT / SHIFT_STEP)
    shifts = np.arange(-steps, steps + 1) * SHIFT_STEP
    table = {}
    for cls, errors in by_class.items():
        e = np.asarray(errors)
        counts = np.array([np.sum(np.abs(e + s) <= WITHIN + 1e-6) for s in shifts])
        best = min(np.flatnonzero(counts == counts.max()), key=lambda i: abs(shifts[i]))
        if counts[best] - counts[steps] >= MIN_GAIN:
            table[cls] = round(float(shifts[best]), 4)
    return table


def scores(boundaries: list[Boundary], table) -> dict[str, float]:
    """Share within 40 ms (%) per set-up present with ``table`` applied."""
    out = {}
    for setup in sorted({b[0] for b in boundaries}):
        e = np.array([err + table.get(cls, 0.0) for s, _, cls, err in boundaries if s == setup])
        out[setup] = float(np.mean(np.abs(e) <= WITHIN + 1e-6)) * 100
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA,
                        help=f"the shared data folder (default {DEFAULT_DATA})")
    args = parser.parse_args(argv)
    if not (args.data / "grid_s1").is_dir():
        print(f"fit_align_shifts: the test data is not at {args.data}; give --data",
              file=sys.stderr)
        return 2
    boundaries = collect(args.data)
    table = fit(boundaries)
    print("BOUNDARY_SHIFTS = {")
    for cls, shift in sorted(table.items()):
        print(f'    ("{cls[0]}", "{cls[1]}"): {shift},')
    print("}")
    before, after = scores(boundaries, {}), scores(boundaries, table)
    print("tuning clips, word boundaries within 40 ms (fitted on them): "
          + ", ".join(f"{s} {before[s]:.1f} -> {after[s]:.1f} %" for s in before))
    folds = {s: [] for s in before} | {f"{s} unshifted": [] for s in before}
    recordings = {}  # each joined recording's figure, cross-validated
    for fold in range(FOLDS):
        held = [b for b in boundaries if b[1] % FOLDS == fold]
        table = fit([b for b in boundaries if b[1] % FOLDS != fold])
        for s, v in scores(held, table).items():
            folds[s].append(v)
        for s, v in scores(held, {}).items():
            folds[f"{s} unshifted"].append(v)
        for group in sorted({b[1] for b in held}):
            one = [b for b in held if b[1] == group and b[0] == "joined"]
            if one:
                recordings[group] = scores(one, table)["joined"]
    print(f"{FOLDS}-fold over the nine groups (fitted on two folds, scored on the third): "
          + ", ".join(f"{s} {np.mean(folds[f'{s} unshifted']):.1f} -> {np.mean(folds[s]):.1f} %"
                      for s in before))
    print("each joined recording, cross-validated: "
          + ", ".join(f"{recordings[g]:.1f}" for g in sorted(recordings)) + " %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
