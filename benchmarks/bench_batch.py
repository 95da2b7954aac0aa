"""Throughput of ``unitsel batch`` (issue #15), next to N x the single-process warm rate
measured in the same run.

Run from the repository root::

    python benchmarks/bench_batch.py               # 20-clip corpus, 12 held-out jobs, N = 2
    python benchmarks/bench_batch.py --jobs 8 --workers 2 --dask

The jobs are held-out GRID sentences (their alignments and audio). The **single-process warm
rate** is seconds of video made per second by one warm :class:`~unitsel.synthesizer.Synthesizer`
in this process (after one warm-up job): synthesis and save of each job, one after another.
The **batch throughput** is seconds of video per wall-clock second of the whole command,
``unitsel batch JOBS -c CORPUS -o OUTDIR --workers N`` in a fresh process (start-up, corpus
opened in every worker, the summary written), into an empty OUTDIR; and the same over the jobs'
own span (first job's start to last job's end, from the summary), which leaves out the
process's start as the warm rate does. On a shared machine the wall-clock rates depend on what
else runs, so the CPU seconds per second of video of the batch (all its processes) are given
next to one warm synthesiser's: how much the batch's processes cost beyond the work itself.
The target is throughput ≥ 0.8 x N x the single rate; ``--dask`` also times ``--dask`` (a
LocalCluster of N workers: the cluster's start is part of its time).

One warm synthesiser is not one core: it renders on a second thread beside its encoder, and on
GRID keeps ~1.8 cores busy when the machine lets it (its main thread, the encoder, is ~55 % of
its CPU). N x its rate then needs N x 1.8 cores, more than a 2-core machine has. So the batch
is also given next to **what the cores can give** at one warm synthesiser's cost:
``min(N, cores) / (its CPU seconds per second of video)`` — the rate of every core busy
rendering exactly as efficiently as it does — which measures the batch's own overheads (start,
hand-over, idle workers) apart from the machine's size.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

DATA = Path(__file__).resolve().parents[1].parent / "shared/data/grid_s1"
TARGET = 0.8


def write_jobs(names: Sequence[str], data: Path, path: Path) -> Path:
    """A JSONL of alignment + audio jobs, one per GRID recording of ``names``."""
    data = data.resolve()
    path.write_text("".join(json.dumps({
        "name": name, "alignment": str(data / "align" / f"{name}.align"),
        "audio": str(data / "video" / f"{name}.mpg")}) + "\n" for name in names),
        encoding="utf-8")
    return path


def single_rate(corpus: Path, names: Sequence[str], data: Path, folder: Path) -> dict:
    """Seconds of video per second of one warm synthesiser (module docstring)."""
    from unitsel.corpus import Corpus
    from unitsel.synthesizer import Synthesizer

    with Corpus.open(corpus) as opened:
        synthesizer = Synthesizer(opened)
        try:
            def make(name: str, out: Path) -> float:
                result = synthesizer.synthesize(alignment=data / "align" / f"{name}.align",
                                                audio=data / "video" / f"{name}.mpg")
                result.save(out)
                return result.duration

            make(names[0], folder / "warm.mp4")
            clock, cpu = time.perf_counter(), time.process_time()
            video = sum(make(name, folder / f"single-{name}.mp4") for name in names)
            seconds, cpu = time.perf_counter() - clock, time.process_time() - cpu
        finally:
            synthesizer.close()
    return {"video_seconds": video, "seconds": seconds, "rate": video / seconds,
            "cores": cpu / seconds, "cpu_per_video_second": cpu / video}


def batch_rate(corpus: Path, jobs: Path, workers: int, folder: Path, *extra: str) -> dict:
    """Seconds of video per wall second of a whole ``unitsel batch`` process."""
    out = folder / f"batch-{workers}{''.join(extra).replace('-', '')}"
    command = [sys.executable, "-m", "unitsel", "batch", str(jobs), "-c", str(corpus), "-o",
               str(out), "--workers", str(workers), "--quiet", *extra]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    clock = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - clock
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stdout}\n{done.stderr}")
    summary = json.loads((out / "batch-summary.json").read_text(encoding="utf-8"))
    done = [j for j in summary["jobs"] if j["status"] == "done"]
    video = sum(j["duration"] for j in done)
    # the jobs' own span: from the first job's start to the last one's end (no process start)
    span = max(j["finished"] for j in done) - min(j["started"] for j in done)
    return {"video_seconds": video, "seconds": seconds, "rate": video / seconds,
            "span_seconds": span, "span_rate": video / span, "workers": workers,
            "cpu_per_video_second": cpu / video,
            "engine": "dask" if extra else "local"}


def batch_speed(corpus: Path, names: Sequence[str], data: Path, folder: Path,
                workers: int = 2, dask: bool = False,
                log: Callable[[str], None] = print) -> tuple[list[dict], dict]:
    """The rows of the speed table (:func:`benchmarks.speed.row`) and the raw figures."""
    from benchmarks.speed import row

    jobs = write_jobs(names, data, folder / "jobs.jsonl")
    log(f"batch: {len(names)} jobs, one warm synthesiser")
    single = single_rate(corpus, names, data, folder)
    log(f"batch: unitsel batch --workers {workers}")
    local = batch_rate(corpus, jobs, workers, folder)
    floor = workers * single["rate"]
    label = f"{workers} x one warm process"
    cores = min(workers, len(os.sched_getaffinity(0)))
    capacity = cores / single["cpu_per_video_second"]
    capacity_label = (f"{cores} cores at one warm synthesiser's "
                      f"{single['cpu_per_video_second']:.3f} CPU s per video s")
    rows = [row("batch", f"one warm synthesiser, in process ({single['cores']:.1f} cores busy)",
                single["rate"], "x real time"),
            row("batch", f"unitsel batch, {len(names)} jobs, --workers {workers}, whole "
                "process", local["rate"], "x real time", floor, label, f"≥ {TARGET:g}"),
            row("batch", "the same, first job's start to last job's end",
                local["span_rate"], "x real time", floor, label, f"≥ {TARGET:g}"),
            row("batch", f"unitsel batch --workers {workers}, whole process, against what the "
                "cores can give", local["rate"], "x real time", capacity, capacity_label),
            row("batch", "the same over the jobs' span, against what the cores can give",
                local["span_rate"], "x real time", capacity, capacity_label),
            row("batch", f"CPU per second of video, unitsel batch --workers {workers} (whole "
                "process, all workers)", local["cpu_per_video_second"], "CPU s",
                single["cpu_per_video_second"], "one warm synthesiser", "≈ 1 (+ start-up)",
                higher_is_better=False)]
    raw = {"single": single, "local": local, "jobs": len(names), "cores": cores,
           "capacity": capacity}
    if dask:
        log(f"batch: unitsel batch --dask --workers {workers}")
        raw["dask"] = batch_rate(corpus, jobs, workers, folder, "--dask")
        rows.append(row("batch", f"unitsel batch --dask (LocalCluster of {workers}), whole "
                        "process", raw["dask"]["rate"], "x real time", floor, label))
    return rows, raw


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=20, help="GRID recordings in the corpus")
    parser.add_argument("--jobs", type=int, default=12, help="held-out sentences to render")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--dask", action="store_true", help="also time --dask")
    parser.add_argument("--data", type=Path, default=DATA)
    args = parser.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.bench_render import build_grid_corpus, grid_names

    names = grid_names(args.data)
    corpus_names, held = names[::2][:args.clips], names[1::2][:args.jobs]
    with tempfile.TemporaryDirectory(prefix="unitsel_batch_") as tmp:
        corpus = build_grid_corpus(corpus_names, args.data, Path(tmp))
        rows, _ = batch_speed(corpus, held, args.data, Path(tmp), args.workers, args.dask,
                              log=lambda m: print(m, file=sys.stderr))
    for r in rows:
        floor = "" if r["floor"] is None else (f"; floor {r['floor']:.2f} ({r['floor_label']}); "
                                               f"ratio {r['ratio']:.2f}")
        print(f"{r['figure']}: {r['value']:.2f} {r['unit']}{floor}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
