"""Speed suite: every figure next to its floor, measured in the same run (DESIGN.md §9).

It runs the functions of the stand-alone benchmark scripts (``bench_floor``, ``bench_index``,
``bench_search``, ``bench_render``), so the harness and the scripts measure the same thing:

indexing (``bench_floor.measure_floor``, ``bench_floor.measure_rate``,
``bench_index.index_once``)
    frames/s of ``measure_recording`` and of whole corpus builds (1 and 2 workers) next to the
    floor, decoding plus the 68-point shape predictor in sequence on one core, measured before
    and after the builds (the mean of the two is the floor).
search (``bench_search.measure``)
    time of one 20-unit utterance's Viterbi as the candidates per unit grow, next to the
    vectorised numpy reference of the same search (the ratio is the compiled kernel's
    speed-up; the target is 20 x 2000 in under 50 ms); and the real lattices of the GRID
    held-out sentences on the quality corpus.
rendering (``bench_render.render_rates``, ``bench_render.real_time_factor``)
    render + encode frames/s next to the encode-only floor (the same frames pre-rendered,
    same encoder), rendering alone, and the real-time factor of the whole synthesis with audio
    next to the encode floor's real-time factor.
memory and cold start (``bench_render.run_child``, ``bench_render.long_job``)
    peak resident memory of a long synthesis in a fresh process next to a 3 s one (memory must
    not grow with the length), and the first synthesis of a fresh process.
start-up and batch (``bench_cli.startup_speed``)
    whole-process ``unitsel units``, ``synth`` and ``say`` next to the interpreter's start and
    the plain transcode of the same clip, and ``unitsel batch --workers 2`` next to twice one
    warm synthesiser (``bench_batch``).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import bench_cli, bench_floor, bench_index, bench_render, bench_search

Log = Callable[[str], None]


@dataclass(frozen=True)
class SpeedSize:
    """How much of the speed suite a mode runs."""

    index_clips: int
    index_workers: tuple[int, ...]
    search_candidates: tuple[int, ...]
    numpy_up_to: int
    search_repeats: int
    render_sentences: int
    render_repeat: int
    long_seconds: float
    cold_compile: bool


SIZES = {
    "tiny": SpeedSize(index_clips=4, index_workers=(1,), search_candidates=(100, 1000),
                      numpy_up_to=1000, search_repeats=3, render_sentences=2, render_repeat=1,
                      long_seconds=6.0, cold_compile=False),
    "quick": SpeedSize(index_clips=10, index_workers=(1, 2),
                       search_candidates=(100, 1000, 2000, 10000), numpy_up_to=2000,
                       search_repeats=3, render_sentences=4, render_repeat=1, long_seconds=20.0,
                       cold_compile=False),
    "full": SpeedSize(index_clips=40, index_workers=(1, 2),
                      search_candidates=(100, 1000, 2000, 5000, 10000), numpy_up_to=5000,
                      search_repeats=7, render_sentences=10, render_repeat=2, long_seconds=60.0,
                      cold_compile=True),
}


def row(suite: str, figure: str, value: float, unit: str, floor: float | None = None,
        floor_label: str = "", target: str = "", higher_is_better: bool = True
        ) -> dict[str, Any]:
    """One figure of the report: value, its floor, their ratio (value / floor), target."""
    ratio = value / floor if floor else None
    return {"suite": suite, "figure": figure, "value": float(value), "unit": unit,
            "floor": None if floor is None else float(floor), "floor_label": floor_label,
            "ratio": ratio, "target": target, "higher_is_better": higher_is_better}


def index_speed(paths: Sequence[Path], alignments: Sequence[Path], size: SpeedSize, log: Log
                ) -> tuple[list[dict], dict]:
    """Indexing frames/s against the decode + predictor floor (module docstring)."""
    from corpus_tools.build import RecordingJob

    jobs = [RecordingJob(Path(v), Path(a)) for v, a in zip(paths, alignments, strict=True)]
    log(f"speed: indexing {len(jobs)} GRID clips")
    bench_index.index_once(jobs[:1], 1)  # warm file pages, the dlib model and imports
    before = bench_index.floor_frames_per_second(list(paths))
    measure = bench_floor.measure_rate(list(paths), repeat=1)
    builds = []
    for workers in size.index_workers:
        seconds, result = bench_index.index_once(jobs, workers)
        builds.append((workers, result.frames / seconds, result.timings.get("cpu", 0) / seconds,
                       seconds, result.frames / max(result.timings["measure_cpu"], 1e-9)))
    after = bench_index.floor_frames_per_second(list(paths))
    floor = 0.5 * (before["floor"] + after["floor"])
    label = "decode + 68-point predictor, one core"
    rows = [row("index", "decode (PyAV)", before["decode"], "frames/s"),
            row("index", "68-point shape predictor", before["predictor"], "frames/s"),
            row("index", "HOG detection, no upsampling", before["detector"], "frames/s"),
            row("index", "measure_recording, one process", measure, "frames/s", floor, label,
                "≥ 0.6")]
    for workers, fps, cores, _seconds, _per_cpu in builds:
        rows.append(row("index", f"corpus build, {workers} worker{'s' * (workers > 1)} "
                        f"({cores:.1f} cores busy)", fps, "frames/s", floor, label,
                        "≥ 0.6" if workers == 1 else ""))
    one = next((b for b in builds if b[0] == 1), None)
    for workers, _fps, _cores, seconds, per_cpu in builds:
        if workers == 1 or one is None:
            continue
        rows.append(row("index", f"corpus build, {workers} workers: wall time", seconds, "s",
                        one[3], "the same build with 1 worker",
                        f"≤ {bench_index.TARGET_TIME_RATIO:g}", higher_is_better=False))
        rows.append(row("index", f"corpus build, {workers} workers: frames per measuring CPU "
                        "second (per worker)", per_cpu, "frames/s", floor, label,
                        f"≥ {bench_index.TARGET_PER_WORKER:g}"))
    raw = {"floor_before": before, "floor_after": after, "measure_recording": measure,
           "builds": [{"workers": w, "fps": f, "cores": c, "seconds": t, "frames_per_cpu_s": p}
                      for w, f, c, t, p in builds],
           "clips": len(jobs)}
    return rows, raw


def search_speed(size: SpeedSize, corpus_path: Path | None, alignments: Sequence[Path],
                 seed: int, log: Log) -> tuple[list[dict], dict]:
    """Viterbi time against the numpy reference, synthetic and real lattices."""
    from unitsel.select.costs import CostWeights, ShapeRanges
    from unitsel.select.viterbi import viterbi, viterbi_numpy, warm_up

    log("speed: search")
    rng = np.random.default_rng(seed)
    ranges = ShapeRanges(0.0, 35.0, 40.0, 70.0)
    weights = CostWeights(gamma=0.5)
    raw: dict[str, Any] = {"first_call_seconds": warm_up()}
    if size.cold_compile:
        raw["cold_compile_seconds"] = bench_search.cold_compile_seconds()
    rows, synthetic = [], []
    for k in size.search_candidates:
        numpy_runs = 1 if k <= size.numpy_up_to else 0
        _, joins, fast, reference = bench_search.measure(20, k, rng, ranges, weights,
                                                         size.search_repeats, numpy_runs)
        synthetic.append({"units": 20, "candidates": k, "joins": joins, "numba_s": fast,
                          "numpy_s": reference})
        target = (f"< {bench_search.TARGET_MS:g} ms" if k == bench_search.TARGET_CANDIDATES
                  else "")
        rows.append(row("search", f"20 units x {k} candidates", fast * 1e3, "ms",
                        None if reference is None else reference * 1e3,
                        "numpy reference (same search)", target, higher_is_better=False))
    raw["synthetic"] = synthetic
    if corpus_path is not None and alignments:
        from unitsel.alignment import read_alignment
        from unitsel.corpus import Corpus
        from unitsel.select.lattice import build_lattice

        with Corpus.open(corpus_path) as corpus:
            build, fast, slow, candidates = [], [], [], []
            for path in alignments:
                utterance = read_alignment(path, corpus.language)
                clock = time.perf_counter()
                lattice = build_lattice(corpus, utterance)
                build.append(time.perf_counter() - clock)
                fast.append(bench_search.median_seconds(
                    lambda lattice=lattice: viterbi(lattice.lattice, lattice.ranges),
                    size.search_repeats))
                slow.append(bench_search.median_seconds(
                    lambda lattice=lattice: viterbi_numpy(lattice.lattice, lattice.ranges), 1))
                candidates.append(float(np.mean(lattice.lattice.sizes)))
        raw["real"] = {"sentences": len(alignments), "lattice_s": build, "numba_s": fast,
                       "numpy_s": slow, "candidates_per_unit": candidates}
        rows.append(row("search", f"GRID held-out sentence ({np.mean(candidates):.0f} "
                        "candidates per unit), search", statistics.median(fast) * 1e3, "ms",
                        statistics.median(slow) * 1e3, "numpy reference (same search)",
                        higher_is_better=False))
        rows.append(row("search", "GRID held-out sentence, building its lattice",
                        statistics.median(build) * 1e3, "ms", higher_is_better=False))
    return rows, raw


def render_speed(size: SpeedSize, corpus_path: Path, sentences: Sequence[str], data: Path,
                 log: Log) -> tuple[list[dict], dict]:
    """Render, real-time factor, cold start and memory (module docstring)."""
    from unitsel.corpus import Corpus
    from unitsel.synthesizer import Synthesizer

    sentences = list(sentences)[:size.render_sentences]
    log(f"speed: rendering {len(sentences)} held-out sentences")
    with tempfile.TemporaryDirectory(prefix="unitsel_speed_") as tmp:
        folder = Path(tmp)
        out = folder / "out.mp4"
        first = {"corpus": str(corpus_path), "out": str(out),
                 "alignment": str(data / "align" / f"{sentences[0]}.align"),
                 "audio": str(data / "video" / f"{sentences[0]}.mpg")}
        cold = bench_render.run_child(first)
        with Corpus.open(corpus_path) as corpus:
            synthesizer = Synthesizer(corpus)
            try:
                synthesizer.synthesize(alignment=first["alignment"]).save(out)  # warm-up
                rates = bench_render.render_rates(synthesizer, sentences, data, out,
                                                  size.render_repeat)
                rtf = bench_render.real_time_factor(synthesizer, sentences, data, out,
                                                    size.render_repeat)
                fps = synthesizer.fps
            finally:
                synthesizer.close()
        log(f"speed: memory of a {size.long_seconds:g} s synthesis")
        short = bench_render.run_child(first)
        job = bench_render.long_job(sentences, data, folder, size.long_seconds)
        long = bench_render.run_child({"corpus": str(corpus_path), "out": str(out), **job})
    encode_rtf = rates["floor"] / fps
    rows = [
        row("render", "render + encode (save, no audio)", rates["full"], "frames/s",
            rates["floor"], "encode only, same frames and encoder",
            f"≥ {bench_render.TARGET_RATIO:g}"),
        row("render", "render only (frames into memory)", rates["render"], "frames/s",
            rates["floor"], "encode only, same frames and encoder"),
        row("render", "whole synthesis with audio, warm", rtf, "x real time", encode_rtf,
            "encode only, as x real time", f"≥ {bench_render.TARGET_RTF:g}x real time"),
        row("render", "first synthesis in a fresh process", cold["duration"] / cold["seconds"],
            "x real time", rtf, "the same, warm"),
        row("memory", f"peak RSS, {long['duration']:.0f} s synthesis", long["peak_mb"], "MB",
            short["peak_mb"], f"the same for {short['duration']:.0f} s",
            f"< {bench_render.TARGET_RSS_MB:g} MB, flat in length", higher_is_better=False),
    ]
    raw = {"rates": rates, "real_time_factor": rtf, "cold": cold, "short": short, "long": long,
           "sentences": sentences, "fps": fps}
    return rows, raw


def run_speed(mode: str, corpus_path: Path, corpus_recordings: Sequence[str],
              held_out: Sequence[str], data: Path, seed: int, log: Log) -> dict[str, Any]:
    """The whole speed suite of a mode (module docstring); rows and the raw figures."""
    size = SIZES[mode]
    clock = time.perf_counter()
    names = list(corpus_recordings)
    step = max(1, len(names) // size.index_clips)
    chosen = names[::step][:size.index_clips]
    index_rows, index_raw = index_speed(
        [data / "video" / f"{n}.mpg" for n in chosen],
        [data / "align" / f"{n}.align" for n in chosen], size, log)
    search_rows, search_raw = search_speed(
        size, corpus_path, [data / "align" / f"{n}.align" for n in held_out], seed, log)
    render_rows, render_raw = render_speed(size, corpus_path, held_out, data, log)
    startup_rows, startup_raw = bench_cli.startup_speed(mode, corpus_path, held_out, data, log)
    return {"rows": index_rows + search_rows + render_rows + startup_rows,
            "raw": {"index": index_raw, "search": search_raw, "render": render_raw,
                    "startup": startup_raw},
            "seconds": time.perf_counter() - clock}


__all__ = ["SIZES", "SpeedSize", "index_speed", "render_speed", "row", "run_speed",
           "search_speed"]
