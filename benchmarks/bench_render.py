"""Speed and memory of rendering and the whole synthesis (DESIGN.md §5, §9).

Run from the repository root::

    python benchmarks/bench_render.py              # 20-clip corpus, 10 held-out sentences
    python benchmarks/bench_render.py --quick      # 10-clip corpus, 4 sentences, no 60 s run

It builds a GRID corpus from ``--clips`` recordings of ``../shared/data/grid_s1`` in a
temporary folder, then synthesises held-out sentences (their real alignments and audio) and
reports, in one run:

- **render + encode** (``SynthesisResult.save`` without audio) in frames/s, next to the
  **encode-only floor**: the same frames, rendered beforehand and held in memory, through the
  same encoder with the same settings (:func:`unitsel.media.encode.encode_video`), and their ratio
  (target >= 0.5); and rendering alone;
- the **real-time factor** of the whole synthesis with audio (alignment and audio read,
  selection, rendering, H.264 + AAC encoding, the mp4 written): seconds of video per second of
  work, warm (target >= 10x at 360x288) and, separately, the first synthesis of a fresh
  process (corpus opened, front end and compiled search loaded);
- the **peak resident memory** of a 60 s synthesis at 360x288 in a subprocess (target
  < 600 MB), next to a 3 s one measured the same way (memory must not grow with the length).
  The child reports ``resource.getrusage`` and, where Linux has it, ``VmHWM`` of
  ``/proc/self/status``, which is the figure used: Linux carries ``ru_maxrss`` over an exec, so
  a child started by a large parent would report the parent's size.

Each timing is the best of ``--repeat`` rounds (the machines are shared).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
import wave
from collections.abc import Sequence
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1].parent / "shared/data/grid_s1"
TARGET_RATIO, TARGET_RTF, TARGET_RSS_MB = 0.5, 10.0, 600.0


def grid_names(data: Path) -> list[str]:
    return sorted(p.stem for p in (data / "video").glob("*.mpg")
                  if (data / "align" / f"{p.stem}.align").is_file())


def build_grid_corpus(names: Sequence[str], data: Path, folder: Path) -> Path:
    """A corpus of the GRID recordings ``names`` (symlinked into ``folder``)."""
    from corpus_tools.build import build_corpus, pair_folder

    (folder / "in" / "video").mkdir(parents=True)
    (folder / "in" / "align").mkdir()
    for name in names:
        (folder / "in" / "video" / f"{name}.mpg").symlink_to(data / "video" / f"{name}.mpg")
        (folder / "in" / "align" / f"{name}.align").symlink_to(data / "align" / f"{name}.align")
    jobs, failures = pair_folder(folder / "in")
    result = build_corpus(jobs, "en", folder / "CORPUS", show_progress=False, failures=failures)
    if not result.recordings:
        raise SystemExit("the benchmark corpus could not be built")
    return folder / "CORPUS"


def _best(values: list[float]) -> float:
    return max(values) if values else float("nan")


def render_rates(synthesizer, sentences: Sequence[str], data: Path, out: Path,
                 repeat: int) -> dict[str, float]:
    """Frames/s of render + encode, of the encode-only floor and of rendering alone."""
    from unitsel.media.encode import encode_video

    results = [synthesizer.synthesize(alignment=data / "align" / f"{name}.align")
               for name in sentences]
    frames = sum(r.n_frames for r in results)
    full, floor, render = [], [], []
    for _ in range(max(1, repeat)):
        clock = time.perf_counter()
        held = [list(r.frames()) for r in results]
        render.append(frames / (time.perf_counter() - clock))
        clock = time.perf_counter()
        for r, pictures in zip(results, held, strict=True):
            encode_video(iter(pictures), out, r.fps)
        floor.append(frames / (time.perf_counter() - clock))
        del held
        clock = time.perf_counter()
        for r in results:
            r.save(out)
        full.append(frames / (time.perf_counter() - clock))
    return {"full": _best(full), "floor": _best(floor), "render": _best(render),
            "frames": frames, "ratios": [f / e for f, e in zip(full, floor, strict=True)]}


def real_time_factor(synthesizer, sentences: Sequence[str], data: Path, out: Path,
                     repeat: int) -> float:
    """Seconds of video per second of the whole synthesis with audio (best round)."""
    rates = []
    for _ in range(max(1, repeat)):
        seconds = video = 0.0
        for name in sentences:
            clock = time.perf_counter()
            result = synthesizer.synthesize(alignment=data / "align" / f"{name}.align",
                                            audio=data / "video" / f"{name}.mpg")
            result.save(out)
            seconds += time.perf_counter() - clock
            video += result.duration
        rates.append(video / seconds)
    return _best(rates)


# --- the subprocess runs (cold start, memory) ---------------------------------------------------

_CHILD = r"""
import json, resource, sys, time
clock = time.perf_counter()
from unitsel.corpus import Corpus
from unitsel.synthesizer import Synthesizer
from unitsel.text.utterance import Utterance
job = json.loads(sys.argv[1])
corpus = Corpus.open(job["corpus"])
synthesizer = Synthesizer(corpus)
if "units" in job:
    utterance = Utterance.from_labels("en", [tuple(u) for u in job["units"]])
    result = synthesizer.synthesize(utterance=utterance, audio=job.get("audio"))
else:
    result = synthesizer.synthesize(alignment=job["alignment"], audio=job.get("audio"))
result.save(job["out"])
seconds = time.perf_counter() - clock
rusage = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
peak = rusage
try:  # Linux keeps ru_maxrss across exec (the parent's size at the fork counts): VmHWM does not
    with open("/proc/self/status") as status:
        peak = next(int(line.split()[1]) / 1024.0 for line in status
                    if line.startswith("VmHWM:"))
except (OSError, StopIteration):
    pass
print(json.dumps({"seconds": seconds, "duration": result.duration, "frames": result.n_frames,
                  "peak_mb": peak, "rusage_mb": rusage}))
"""


def run_child(job: dict) -> dict:
    done = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(job)], check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def long_job(sentences: Sequence[str], data: Path, folder: Path, seconds: float) -> dict:
    """Units and a wav of held-out sentences one after another, ``seconds`` long or more."""
    from unitsel.alignment import read_alignment
    from unitsel.media.audio import AUDIO_RATE, AudioFeed, AudioTrack

    units: list[list] = []
    wav = folder / "long.wav"
    offset = 0.0
    with wave.open(str(wav), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(AUDIO_RATE)
        while offset < seconds:
            for name in sentences:
                utterance = read_alignment(data / "align" / f"{name}.align", "en")
                units.extend([u.label, u.start + offset, u.end + offset]
                             for u in utterance.units)
                feed = AudioFeed(AudioTrack.from_file(data / "video" / f"{name}.mpg"))
                samples = feed.until(utterance.end)
                mono = samples.mean(axis=0) if samples is not None else np.zeros(0)
                out.writeframes(np.clip(np.round(mono * 32767), -32768, 32767)
                                .astype("<i2").tobytes())
                offset += utterance.end
                if offset >= seconds:
                    break
    return {"units": units, "audio": str(wav)}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clips", type=int, default=20, help="corpus recordings (default 20)")
    parser.add_argument("--sentences", type=int, default=10,
                        help="held-out sentences timed (default 10)")
    parser.add_argument("--repeat", type=int, default=2, help="rounds; the best is kept")
    parser.add_argument("--long", type=float, default=60.0,
                        help="seconds of the memory run (default 60; 0 skips it)")
    parser.add_argument("--quick", action="store_true",
                        help="10 clips, 4 sentences, one round, no memory run")
    parser.add_argument("--data", type=Path, default=DATA, help="the grid_s1 folder")
    args = parser.parse_args(argv)
    if args.quick:
        args.clips, args.sentences, args.repeat, args.long = 10, 4, 1, 0.0
    names = grid_names(args.data)
    if len(names) < args.clips + args.sentences:
        print(f"not enough GRID clips in {args.data} (see README.md: Getting the test data)",
              file=sys.stderr)
        return 2
    rng = np.random.default_rng(0)
    chosen = [names[i] for i in rng.permutation(len(names))]
    corpus_names, held_out = chosen[:args.clips], chosen[args.clips:args.clips + args.sentences]

    from unitsel.corpus import Corpus
    from unitsel.synthesizer import Synthesizer

    with tempfile.TemporaryDirectory(prefix="bench_render.") as tmp:
        folder = Path(tmp)
        clock = time.perf_counter()
        corpus_path = build_grid_corpus(corpus_names, args.data, folder)
        built = time.perf_counter() - clock
        out = folder / "out.mp4"
        cold = run_child({"corpus": str(corpus_path), "out": str(out),
                          "alignment": str(args.data / "align" / f"{held_out[0]}.align"),
                          "audio": str(args.data / "video" / f"{held_out[0]}.mpg")})
        with Corpus.open(corpus_path) as corpus:
            synthesizer = Synthesizer(corpus)
            synthesizer.synthesize(alignment=args.data / "align" / f"{held_out[0]}.align"
                                   ).save(out)  # warm-up: compiled search, background decoded
            rates = render_rates(synthesizer, held_out, args.data, out, args.repeat)
            rtf = real_time_factor(synthesizer, held_out, args.data, out, args.repeat)
            synthesizer.close()
        memory = {}
        if args.long > 0:
            short = run_child({"corpus": str(corpus_path), "out": str(out),
                               "alignment": str(args.data / "align" / f"{held_out[0]}.align"),
                               "audio": str(args.data / "video" / f"{held_out[0]}.mpg")})
            job = long_job(held_out, args.data, folder, args.long)
            long = run_child({"corpus": str(corpus_path), "out": str(out), **job})
            memory = {"short": short, "long": long}

    print(f"GRID corpus of {args.clips} clips (built in {built:.1f} s), {args.sentences} "
          f"held-out sentences ({rates['frames']} frames at 360x288); best of "
          f"{max(1, args.repeat)} rounds")
    print(f"{'step':<44}{'frames/s':>10}{'floor':>10}{'ratio':>8}{'target':>9}")
    print(f"{'render + encode (save, no audio)':<44}{rates['full']:>10.0f}{rates['floor']:>10.0f}"
          f"{rates['full'] / rates['floor']:>8.2f}{'>= ' + str(TARGET_RATIO):>9}")
    print(f"{'encode only (same frames, pre-rendered)':<44}{rates['floor']:>10.0f}"
          f"{rates['floor']:>10.0f}{1.0:>8.2f}")
    print(f"{'render only (frames into memory)':<44}{rates['render']:>10.0f}"
          f"{rates['floor']:>10.0f}{rates['render'] / rates['floor']:>8.2f}")
    print("render + encode / encode floor per round: "
          + " ".join(f"{x:.2f}" for x in rates["ratios"]))
    print(f"whole synthesis with audio (warm): {rtf:.1f}x real time (target >= {TARGET_RTF:g}x)")
    print(f"first synthesis in a fresh process (imports, corpus, front end, compiled search "
          f"loaded): {cold['duration'] / cold['seconds']:.1f}x real time "
          f"({cold['seconds']:.2f} s for {cold['duration']:.2f} s of video)")
    if memory:
        s, lo = memory["short"], memory["long"]
        print(f"peak RSS: {lo['peak_mb']:.0f} MB for {lo['duration']:.1f} s ({lo['frames']} "
              f"frames, {lo['duration'] / lo['seconds']:.1f}x real time), {s['peak_mb']:.0f} MB "
              f"for {s['duration']:.1f} s (target < {TARGET_RSS_MB:g} MB; getrusage in the "
              f"child: {lo['rusage_mb']:.0f} and {s['rusage_mb']:.0f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
