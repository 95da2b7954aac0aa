"""Evaluation of the built-in aligner (DESIGN.md §8 "Aligner", §9).

- **GRID** word boundaries (../shared/data/grid_s1: audio from ``video/NAME.mpg``, transcript =
  the ``.align`` words without sil/sp, reference = their ``.align`` times): the start and end of
  every word. Three ways: each clip aligned alone (``align``: DTW + adaptation to that clip), all
  clips aligned together (``align_many``: the speaker adaptation shared, as for a corpus of one
  speaker), and the naive baseline (units spread evenly between the start and end of the
  speech). Also split into inner boundaries and the two speech edges (GRID's alignments often
  start the first word well before the speech, at lip smacks and breaths).
- **Mandarin** initial/final boundaries on the two charsiu utterances (transcript from the
  ``words`` tier, or the ``phones`` tier's pinyin for SSB16240001), each aligned alone.
- **Speed**: seconds of audio aligned per second, next to the floor it is bounded by (decoding
  the audio and computing its MFCCs, measured in the same run), and a 60 s recording (GRID
  clips joined) aligned in one piece.

Figures: median absolute boundary error and the share within 40 ms (one video frame at 25 fps).
Targets: >= 80 % of GRID word boundaries and >= 70 % of the Mandarin boundaries within 40 ms.

    python benchmarks/bench_align.py            # every GRID clip (a few minutes)
    python benchmarks/bench_align.py --quick    # 30 GRID clips

GRID: M. Cooke, J. Barker, S. Cunningham and X. Shao, "An audio-visual corpus for speech
perception and automatic speech recognition", J. Acoust. Soc. Am. 120(5), 2421-2424, 2006
(CC BY 4.0). Mandarin: AISHELL-3 audio (Apache-2.0) with charsiu alignments (MIT).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from corpus_tools.aligner import (
    Audio,
    align_audio,
    even_alignment,
    hmm_features,
    load_audio,
    mfcc,
)
from unitsel.alignment import read_alignment
from unitsel.text.english import GRID_LETTER_NAMES
from unitsel.text.pinyin import spell

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
WITHIN = 0.040
TARGET_GRID, TARGET_ZH = 0.80, 0.70
LONG_SECONDS = 60.0


def grid_words(path: Path) -> list[tuple[float, float, str]]:
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    return [(int(a) / 25000, int(b) / 25000, w) for a, b, w in rows if w not in ("sil", "sp")]


def summary(errors) -> str:
    e = np.abs(np.asarray(errors, float))
    if not len(e):
        return "n/a"
    return (f"median {np.median(e) * 1000:5.1f} ms, within 40 ms "
            f"{np.mean(e <= WITHIN + 1e-6) * 100:5.1f} %  (n={len(e)})")


def share(errors) -> float:
    return float(np.mean(np.abs(np.asarray(errors, float)) <= WITHIN + 1e-6))


def word_errors(words, utterance) -> tuple[list[float], list[float]]:
    """(inner, edge) boundary errors of one clip: every word's start and end."""
    errors = []
    for (start, end, text), word in zip(words, utterance.words, strict=True):
        assert word.text == text, (word.text, text)
        errors += [word.start - start, word.end - end]
    return errors[1:-1], [errors[0], errors[-1]]


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def bench_grid(data: Path, n_clips: int | None) -> dict:
    align_dir, video_dir = data / "grid_s1" / "align", data / "grid_s1" / "video"
    names = sorted(p.stem for p in align_dir.glob("*.align"))
    if n_clips:
        names = names[::max(1, len(names) // n_clips)][:n_clips]
    print(f"GRID speaker 1: {len(names)} clips")
    words, texts, audios = [], [], []
    decode = floor_mfcc = 0.0
    for name in names:
        w = grid_words(align_dir / f"{name}.align")
        audio, seconds = timed(load_audio, video_dir / f"{name}.mpg")
        _, mfcc_seconds = timed(mfcc, audio.samples)
        decode += seconds
        floor_mfcc += mfcc_seconds
        words.append(w)
        texts.append(" ".join(t for *_, t in w))
        audios.append(audio)
    total_audio = sum(a.duration for a in audios)

    alone, alone_seconds = [], 0.0
    for audio, text in zip(audios, texts, strict=True):
        result, seconds = timed(align_audio, [audio], [text], "en",
                                letter_names=GRID_LETTER_NAMES)
        alone.append(result[0])
        alone_seconds += seconds
    together, together_seconds = timed(align_audio, audios, texts, "en",
                                       letter_names=GRID_LETTER_NAMES)
    baseline = [even_alignment(a, t, "en", letter_names=GRID_LETTER_NAMES)
                for a, t in zip(audios, texts, strict=True)]

    rows = {}
    for label, results in (("aligned together", together), ("each clip alone", alone),
                           ("naive baseline", baseline)):
        inner, edge = [], []
        for w, utterance in zip(words, results, strict=True):
            i, e = word_errors(w, utterance)
            inner += i
            edge += e
        rows[label] = inner + edge
        print(f"  {label:17s} all: {summary(inner + edge)}")
        print(f"  {'':17s} inner: {summary(inner)} | speech edges: {summary(edge)}")
    print(f"  target: >= {TARGET_GRID:.0%} within 40 ms -> aligned together "
          f"{share(rows['aligned together']):.1%}, each clip alone "
          f"{share(rows['each clip alone']):.1%}")
    return {"audio": total_audio, "decode": decode, "mfcc": floor_mfcc,
            "alone": alone_seconds, "together": together_seconds, "audios": audios,
            "texts": texts}


def charsiu_transcript(reference) -> str:
    if reference.words:
        return "".join(w.text for w in reference.words)
    spoken = [u for u in reference.units if u.label != "sil"]
    syllables, i = [], 0
    while i < len(spoken):
        if spoken[i].kind.value == "initial":
            syllables.append(spell(spoken[i].label, spoken[i + 1].label, spoken[i + 1].tone))
            i += 2
        else:
            syllables.append(spell("", spoken[i].label, spoken[i].tone))
            i += 1
    return " ".join(syllables)


def bench_mandarin(data: Path) -> None:
    folder = data / "charsiu_zh"
    ours, naive = [], []
    print("Mandarin (charsiu), initial/final boundaries, each utterance aligned alone")
    for grid in sorted(folder.glob("*.TextGrid")):
        reference = read_alignment(grid, "zh")
        text = charsiu_transcript(reference)
        audio = load_audio(folder / f"{grid.stem}_16k.wav")
        result = align_audio([audio], [text], "zh")[0]
        baseline = even_alignment(audio, text, "zh")
        if result.labels != reference.labels:
            print(f"  {grid.stem}: our units differ from the reference's; skipped")
            continue
        mine, even = [], []
        for ref, a, b in zip(reference.units, result.units, baseline.units, strict=True):
            if ref.label != "sil":
                mine += [a.start - ref.start, a.end - ref.end]
                even += [b.start - ref.start, b.end - ref.end]
        print(f"  {grid.stem} {text}: {summary(mine)}")
        ours += mine
        naive += even
    print(f"  {'aligner':17s} {summary(ours)}")
    print(f"  {'naive baseline':17s} {summary(naive)}")
    print(f"  target: >= {TARGET_ZH:.0%} within 40 ms -> {share(ours):.1%}")


def bench_speed(grid: dict) -> None:
    audio, floor = grid["audio"], grid["decode"] + grid["mfcc"]
    print("Speed (seconds of audio per second of work)")
    print(f"  floor (decode + MFCCs):       {audio / floor:7.1f} x real time")
    for label, seconds in (("aligner, each clip alone", grid["alone"] + grid["decode"]),
                           ("aligner, clips together", grid["together"] + grid["decode"])):
        print(f"  {label + ':':29s} {audio / seconds:7.1f} x real time "
              f"({seconds / floor:.1f} x the floor)")
    # one long recording: GRID clips joined into LONG_SECONDS
    pieces, texts, length = [], [], 0.0
    for a, t in zip(grid["audios"], grid["texts"], strict=True):
        if length >= LONG_SECONDS:
            break
        pieces.append(a.samples)
        texts.append(t)
        length += a.duration
    if length < LONG_SECONDS * 0.9:
        return
    long_audio = Audio(np.concatenate(pieces), grid["audios"][0].sample_rate, "joined GRID")
    text = ". ".join(texts) + "."
    _, dtw_seconds = timed(align_audio, [long_audio], [text], "en",
                           letter_names=GRID_LETTER_NAMES, adapt=False)
    _, all_seconds = timed(align_audio, [long_audio], [text], "en",
                           letter_names=GRID_LETTER_NAMES)
    _, features_seconds = timed(hmm_features, long_audio.samples)
    print(f"  one {length:.0f} s recording: {all_seconds:.2f} s ({dtw_seconds:.2f} s DTW stage, "
          f"{features_seconds:.2f} s of it HMM features), {length / all_seconds:.1f} x real time")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="30 GRID clips instead of all")
    parser.add_argument("--clips", type=int, default=None, help="number of GRID clips")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA,
                        help=f"the shared data folder (default {DEFAULT_DATA})")
    args = parser.parse_args(argv)
    if not (args.data / "grid_s1").is_dir() or not (args.data / "charsiu_zh").is_dir():
        print(f"bench_align: the test data is not at {args.data}; give --data", file=sys.stderr)
        return 2
    n_clips = args.clips or (30 if args.quick else None)
    # compile the numba kernels outside the timings
    first = sorted((args.data / "grid_s1" / "align").glob("*.align"))[0]
    align_audio([load_audio(args.data / "grid_s1" / "video" / f"{first.stem}.mpg")],
                [" ".join(w for *_, w in grid_words(first))], "en",
                letter_names=GRID_LETTER_NAMES)
    grid = bench_grid(args.data, n_clips)
    print()
    bench_mandarin(args.data)
    print()
    bench_speed(grid)
    print()
    print("GRID: Cooke, Barker, Cunningham & Shao, J. Acoust. Soc. Am. 120(5) 2421-2424 (2006), "
          "CC BY 4.0. Mandarin: AISHELL-3 (Apache-2.0), charsiu alignments (MIT).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
