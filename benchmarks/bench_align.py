"""Evaluation of the built-in aligner (DESIGN.md §8 "Aligner", §9; issue #14's set-ups).

**GRID** (../shared/data/grid_s1): audio from ``video/NAME.mpg``, transcript = the ``.align``
words without sil/sp, reference = their ``.align`` times; the start and end of every word.
The held-out clips of the documented split (every 10th file in sorted order, README
"Results"), in four set-ups as a user brings them:

1. one 3 s clip at a time;
2. 12 clips in one call (the speaker adaptation shared);
3. one recording of the held-out clips joined (87 s, 29 sentences), transcript with full stops;
4. the same recording, transcript without punctuation (and, as a diagnosis, the clips joined
   each padded to whole 10 ms: GRID's times lie on its clips' 10 ms frame grid, which a
   joined recording's frames miss by 0-10 ms).

Each next to the naive even split (units spread evenly between the start and end of the
speech) and, from the same run, PocketSphinx alone as a user would run it (its own dictionary,
GRID's letter names added, word segments); ours both as it runs by default (PocketSphinx's
phone alignment with our pronunciations, the boundaries between pauses and words refined on
the audio, in chunks for a long recording) and with the DTW against espeak-ng as its first
pass (``first_pass="dtw"``, the aligner without PocketSphinx), and (set-ups 1, 3 and 4) without
the word boundaries' shifts (``corpus_tools/aligner/calibration.py``).

Tuning uses the other clips only (the refinement's thresholds, the words' onsets,
PocketSphinx's ``topn`` and the word boundaries' shifts, ``benchmarks/fit_align_shifts.py``,
were chosen on the 257 clips outside the held-out ones, one by one and joined into nine
recordings of 29).

**English synthetic speech**: espeak-ng's speech of 10 sentences at three rates against its own
unit times, with and without the word boundaries' shifts (fitted on GRID: do they carry to
another reference?).

**Mandarin** initial/final boundaries on the two charsiu utterances, each aligned alone, next to
the naive split (no PocketSphinx model for Mandarin).

**Long recordings**: GRID clips joined into 1, 5 and 10 minutes (all clips, in sorted order),
each aligned in a fresh process: CPU seconds (the machine may be shared), peak memory (RSS),
seconds per minute of audio, and the floor (decoding the audio and its MFCCs) measured in the
same process.

Figures: median absolute boundary error and the share within 40 ms (one video frame at 25 fps).
Targets (issue #14): one clip >= 85 %, 12 clips >= 90 %, the joined recording >= 90 % with or
without punctuation; Mandarin >= 70 %.

    python benchmarks/bench_align.py            # everything (several minutes)
    python benchmarks/bench_align.py --quick    # no 5- and 10-minute recordings

GRID: M. Cooke, J. Barker, S. Cunningham and X. Shao, "An audio-visual corpus for speech
perception and automatic speech recognition", J. Acoust. Soc. Am. 120(5), 2421-2424, 2006
(CC BY 4.0). Mandarin: AISHELL-3 audio (Apache-2.0) with charsiu alignments (MIT).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from corpus_tools.aligner import Audio, align_audio, even_alignment, load_audio, mfcc, sphinx_align
from unitsel.alignment import read_alignment
from unitsel.speech import target_units
from unitsel.text.english import GRID_LETTER_NAMES
from unitsel.text.pinyin import spell

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
WITHIN = 0.040
HELD_OUT_EVERY = 10
TOGETHER_CLIPS = 12
LONG_MINUTES = (1, 5, 10)


def grid_words(path: Path) -> list[tuple[float, float, str]]:
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    return [(int(a) / 25000, int(b) / 25000, w) for a, b, w in rows if w not in ("sil", "sp")]


def summary(errors) -> str:
    e = np.abs(np.asarray(errors, float))
    if not len(e):
        return "n/a"
    return (f"within 40 ms {np.mean(e <= WITHIN + 1e-6) * 100:5.1f} %, median "
            f"{np.median(e) * 1000:5.1f} ms (n={len(e)})")


def share(errors) -> float:
    return float(np.mean(np.abs(np.asarray(errors, float)) <= WITHIN + 1e-6))


def word_errors(words, timed) -> list[float]:
    """Start and end errors of every word; ``timed`` is (text, start, end) per word."""
    if not timed:  # the aligner failed: every boundary missed
        return [float("inf")] * (2 * len(words))
    errors = []
    for (start, end, text), (got, got_start, got_end) in zip(words, timed, strict=True):
        assert got == text, (got, text)
        errors += [got_start - start, got_end - end]
    return errors


def words_of(utterance) -> list[tuple[str, float, float]]:
    """The words of an aligned utterance; none when the aligner gave none (PocketSphinx failed:
    every boundary then counts as missed)."""
    return [] if utterance is None else [(w.text, w.start, w.end) for w in utterance.words]


def unshifted(audio: Audio, text: str):
    """The default aligner's English path (PocketSphinx, pause edges refined) without the word
    boundaries' shifts: ``align_audio``'s result before ``shift_word_boundaries``, for a
    recording shorter than ``LONG_RECORDING_SECONDS`` that PocketSphinx aligns."""
    return sphinx_align(audio, target_units(text, "en", letter_names=GRID_LETTER_NAMES),
                        boundary_shifts={})


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


# --- PocketSphinx alone, as a user runs it ---------------------------------------------------


class PlainSphinx:
    """PocketSphinx 5 with its en-us model and dictionary (GRID's letter names replacing the
    letters' entries), word segments of ``set_align_text``: the anchor of issue #14."""

    def __init__(self) -> None:
        import pocketsphinx

        pocketsphinx.set_loglevel("FATAL")
        dictionary = Path(pocketsphinx.get_model_path("en-us/cmudict-en-us.dict"))
        lines = [line for line in dictionary.read_text().splitlines(keepends=True)
                 if line.split()[0].split("(")[0] not in GRID_LETTER_NAMES]
        lines += [f"{k} {' '.join(v)}\n" for k, v in GRID_LETTER_NAMES.items()]
        with tempfile.TemporaryDirectory(prefix="bench-sphinx-") as folder:
            path = Path(folder) / "grid.dict"
            path.write_text("".join(lines))
            self.decoder = pocketsphinx.Decoder(samprate=16000, bestpath=False,
                                                dict=str(path), loglevel="FATAL")

    def align(self, audio: Audio, text: str) -> list[tuple[str, float, float]]:
        pcm = (np.clip(audio.samples, -1, 1) * 32767).astype("<i2").tobytes()
        self.decoder.set_align_text(text)
        self.decoder.start_utt()
        self.decoder.process_raw(pcm, full_utt=True)
        self.decoder.end_utt()
        return [(s.word.split("(")[0], s.start_frame / 100, (s.end_frame + 1) / 100)
                for s in self.decoder.seg() if s.word[0] not in "<[+"]  # white(2) is white


# --- GRID set-ups -----------------------------------------------------------------------------


def held_out(data: Path) -> list[str]:
    names = sorted(p.stem for p in (data / "grid_s1" / "align").glob("*.align"))
    return names[::HELD_OUT_EVERY]


def joined(audios: list[Audio], words: list[list], grid: float | None = None
           ) -> tuple[Audio, list]:
    """One recording of the clips end to end, and their words on its clock; with ``grid``
    (s), each clip padded with its own last samples mirrored to a whole number of ``grid``
    (so that GRID's times, on each clip's 10 ms grid, lie on the recording's)."""
    shifted, offset, pieces = [], 0.0, []
    for audio, w in zip(audios, words, strict=True):
        shifted += [(s + offset, e + offset, t) for s, e, t in w]
        pad = 0 if grid is None else -len(audio.samples) % round(grid * audio.sample_rate)
        tail = audio.samples[len(audio.samples) - pad:][::-1]
        pieces.append(np.concatenate([audio.samples, tail]))
        offset += len(pieces[-1]) / audio.sample_rate
    samples = np.concatenate(pieces)
    return Audio(samples, audios[0].sample_rate, "joined GRID clips"), shifted


def bench_grid(data: Path) -> None:
    names = held_out(data)
    words = [grid_words(data / "grid_s1" / "align" / f"{n}.align") for n in names]
    audios = [load_audio(data / "grid_s1" / "video" / f"{n}.mpg") for n in names]
    texts = [" ".join(t for *_, t in w) for w in words]
    sphinx = PlainSphinx()
    en = {"letter_names": GRID_LETTER_NAMES}
    print(f"GRID speaker 1, {len(names)} held-out clips (every {HELD_OUT_EVERY}th in sorted "
          "order); word starts and ends against GRID's alignments")

    def row(label: str, errors: list[float], seconds: float | None = None) -> None:
        speed = "" if seconds is None else f"  [{seconds:.1f} s]"
        print(f"    {label:34s} {summary(errors)}{speed}")

    # 1. one clip at a time
    print("  1. one 3 s clip at a time")
    for label, first_pass in (("aligner (default)", "auto"), ("aligner, DTW first pass", "dtw")):
        errors, seconds = [], 0.0
        for audio, text, w in zip(audios, texts, words, strict=True):
            result, s = timed(align_audio, [audio], [text], "en", first_pass=first_pass, **en)
            errors += word_errors(w, words_of(result[0]))
            seconds += s
        row(label, errors, seconds)
    errors = [x for audio, text, w in zip(audios, texts, words, strict=True)
              for x in word_errors(w, words_of(unshifted(audio, text)))]
    row("aligner, boundaries unshifted", errors)
    errors, seconds = [], 0.0
    for audio, text, w in zip(audios, texts, words, strict=True):
        segments, s = timed(sphinx.align, audio, text)
        errors += word_errors(w, segments)
        seconds += s
    row("PocketSphinx alone", errors, seconds)
    errors = []
    for audio, text, w in zip(audios, texts, words, strict=True):
        errors += word_errors(w, words_of(even_alignment(audio, text, "en", **en)))
    row("naive even split", errors)

    # 2. twelve clips in one call
    k = TOGETHER_CLIPS
    print(f"  2. {k} clips in one call")
    for label, first_pass in (("aligner (default)", "auto"), ("aligner, DTW first pass", "dtw")):
        results, seconds = timed(align_audio, audios[:k], texts[:k], "en",
                                 first_pass=first_pass, **en)
        errors = [x for w, r in zip(words[:k], results, strict=True)
                  for x in word_errors(w, words_of(r))]
        row(label, errors, seconds)
    errors = [x for a, t, w in zip(audios[:k], texts[:k], words[:k], strict=True)
              for x in word_errors(w, words_of(align_audio([a], [t], "en", **en)[0]))]
    row("aligner, the same clips one by one", errors)

    # 3, 4. one recording, with and without full stops
    recording, reference = joined(audios, words)
    for n, (what, text) in enumerate((("with full stops", ". ".join(texts) + "."),
                                      ("without punctuation", " ".join(texts))), start=3):
        print(f"  {n}. one {recording.duration:.0f} s recording of {len(names)} sentences, "
              f"transcript {what}")
        for label, first_pass in (("aligner (default)", "auto"),
                                  ("aligner, DTW first pass", "dtw")):
            result, seconds = timed(align_audio, [recording], [text], "en",
                                    first_pass=first_pass, **en)
            row(label, word_errors(reference, words_of(result[0])), seconds)
        row("aligner, boundaries unshifted",
            word_errors(reference, words_of(unshifted(recording, text))))
        segments, seconds = timed(sphinx.align, recording, " ".join(texts))
        row("PocketSphinx alone", word_errors(reference, segments), seconds)
        row("naive even split", word_errors(
            reference, words_of(even_alignment(recording, text, "en", **en))))
    # the 10 ms grid: GRID's times lie on each clip's, the joined recording's frames are offset
    # from it; with every clip padded to whole 10 ms they are not (a diagnosis, not a set-up)
    on_grid, reference = joined(audios, words, grid=0.01)
    result = align_audio([on_grid], [" ".join(texts)], "en", **en)
    row("aligner, clips joined on the grid", word_errors(reference, words_of(result[0])))


# --- English synthetic speech ----------------------------------------------------------------

ESPEAK_SENTENCES = (
    "bin blue at f three soon", "place red by z nine again",
    "the quick brown fox jumps over the lazy dog", "she sells sea shells by the sea shore",
    "we were away a year ago",
    "please call stella ask her to bring these things with her from the store",
    "six spoons of fresh snow peas", "five thick slabs of blue cheese",
    "a big toy frog for her brother bob", "my mother makes lemon pie on monday")
ESPEAK_RATES = (0.8, 1.0, 1.2)


def bench_espeak() -> None:
    """The word boundaries' shifts on another reference than GRID's: espeak-ng's speech (0.4 s
    in, light noise) against its own unit times, PocketSphinx's path with and without them."""
    from scipy.signal import resample_poly

    from unitsel.speech import speak

    rng = np.random.default_rng(0)
    errors: dict[str, list[float]] = {"shifted": [], "unshifted": []}
    for rate in ESPEAK_RATES:
        for text in ESPEAK_SENTENCES:
            speech = speak(text, "en", rate=rate)
            voice = resample_poly(speech.samples, 16000, speech.sample_rate)
            samples = np.concatenate([np.zeros(6400), voice, np.zeros(4000)])
            samples += rng.normal(0, 0.002, len(samples))
            audio = Audio(samples.astype(np.float32), 16000, "espeak-ng speech")
            truth = speech.utterance.shifted(0.4)
            template = target_units(text, "en", letter_names=GRID_LETTER_NAMES)
            for key, shifts in (("shifted", None), ("unshifted", {})):
                result = sphinx_align(audio, template, boundary_shifts=shifts)
                if result is not None:
                    errors[key] += [x for a, b in zip(result.words, truth.words, strict=True)
                                    for x in (a.start - b.start, a.end - b.end)]
    print(f"English espeak-ng speech ({len(ESPEAK_SENTENCES)} sentences at rates "
          f"{', '.join(map(str, ESPEAK_RATES))}) against its own times, word boundaries")
    for key, e in errors.items():
        within20 = np.mean(np.abs(e) <= 0.02 + 1e-6) * 100
        print(f"    {'aligner, ' + key:34s} {summary(e)}, within 20 ms {within20:.1f} %")


# --- Mandarin ---------------------------------------------------------------------------------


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
        spoken = [u for u in result.units if u.label != "sil"]  # pauses it found left out
        ref = [u for u in reference.units if u.label != "sil"]
        even = [u for u in baseline.units if u.label != "sil"]
        if [u.label for u in spoken] != [u.label for u in ref]:
            print(f"  {grid.stem}: our units differ from the reference's; skipped")
            continue
        mine = [x for r, a in zip(ref, spoken, strict=True)
                for x in (a.start - r.start, a.end - r.end)]
        flat = [x for r, b in zip(ref, even, strict=True)
                for x in (b.start - r.start, b.end - r.end)]
        print(f"  {grid.stem} {text}: {summary(mine)}")
        ours += mine
        naive += flat
    print(f"    {'aligner':34s} {summary(ours)}")
    print(f"    {'naive even split':34s} {summary(naive)}")


# --- long recordings --------------------------------------------------------------------------


def long_recording(data: Path, minutes: float) -> dict:
    """Align GRID clips joined into ``minutes`` (in this process) and measure it."""
    import resource

    names = sorted(p.stem for p in (data / "grid_s1" / "align").glob("*.align"))
    audios, words, seconds = [], [], 0.0
    start = time.process_time()  # CPU time: the machine's other work does not count
    for name in names:
        if seconds >= minutes * 60:
            break
        audios.append(load_audio(data / "grid_s1" / "video" / f"{name}.mpg"))
        words.append(grid_words(data / "grid_s1" / "align" / f"{name}.align"))
        seconds += audios[-1].duration
    recording, reference = joined(audios, words)
    mfcc(recording.samples)
    floor = time.process_time() - start
    text = " ".join(t for w in words for *_, t in w)
    start = time.process_time()
    result = align_audio([recording], [text], "en", letter_names=GRID_LETTER_NAMES)
    aligned = time.process_time() - start
    return {"seconds": recording.duration, "align": aligned, "floor": floor,
            "share": share(word_errors(reference, words_of(result[0]))),
            "rss_mb": peak_rss_mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)}


def peak_rss_mb(maxrss_mb: float) -> float:
    """This process's peak RSS (MB): Linux's VmHWM, which starts afresh at exec (ru_maxrss
    carries the forking parent's peak into the child), else ``maxrss_mb``."""
    try:
        status = Path("/proc/self/status").read_text()
    except OSError:
        return maxrss_mb
    line = next((x for x in status.splitlines() if x.startswith("VmHWM:")), None)
    return int(line.split()[1]) / 1024 if line else maxrss_mb


def bench_long(data: Path, minutes: tuple[float, ...]) -> None:
    print("Long recordings (GRID clips joined, transcript without punctuation), each in a "
          "fresh process")
    for m in minutes:
        out = subprocess.run([sys.executable, __file__, "--data", str(data), "--long-one",
                              str(m)], capture_output=True, text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"  {r['seconds'] / 60:4.1f} min: {r['align']:6.1f} s of CPU "
              f"({r['align'] / (r['seconds'] / 60):4.1f} s per minute of audio; floor, decode + "
              f"MFCCs: {r['floor']:.1f} s, ratio {r['align'] / r['floor']:.1f}), peak RSS "
              f"{r['rss_mb']:.0f} MB, {r['share'] * 100:.1f} % within 40 ms")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"long recordings of {LONG_MINUTES[0]} minute only")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA,
                        help=f"the shared data folder (default {DEFAULT_DATA})")
    parser.add_argument("--long-one", type=float, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if not (args.data / "grid_s1").is_dir() or not (args.data / "charsiu_zh").is_dir():
        print(f"bench_align: the test data is not at {args.data}; give --data", file=sys.stderr)
        return 2
    if args.long_one is not None:
        print(json.dumps(long_recording(args.data, args.long_one)))
        return 0
    # compile the numba kernels outside the timings
    first = held_out(args.data)[0]
    align_audio([load_audio(args.data / "grid_s1" / "video" / f"{first}.mpg")],
                [" ".join(w for *_, w in grid_words(args.data / "grid_s1" / "align"
                                                     / f"{first}.align"))], "en",
                letter_names=GRID_LETTER_NAMES, first_pass="dtw")
    bench_grid(args.data)
    print()
    bench_espeak()
    print()
    bench_mandarin(args.data)
    print()
    bench_long(args.data, LONG_MINUTES[:1] if args.quick else LONG_MINUTES)
    print()
    print("GRID: Cooke, Barker, Cunningham & Shao, J. Acoust. Soc. Am. 120(5) 2421-2424 (2006), "
          "CC BY 4.0. Mandarin: AISHELL-3 (Apache-2.0), charsiu alignments (MIT).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
