"""Corpus building speed next to its floor, measured in the same run (DESIGN.md §9, issue #15).

The floor is what measuring cannot be faster than on one core: decoding every frame and running
dlib's 68-point shape predictor on it (``benchmarks/bench_floor.py::measure_floor``), measured
before and after the builds (their mean is the floor). Each build is a whole process, as a user
runs ``corpus-tools build FOLDER --workers N`` (imports, dlib's models, worker start-up, probe,
measuring, writing, statistics), the worker counts alternating round by round so that each
sees the same machine load; the figures are medians over the rounds.

Figures, each next to its floor:

- wall time of ``N`` workers / wall time of one worker (target ≤ 0.65 for 2 workers on two
  cores);
- frames/s per worker (frames / wall seconds / N) / the floor, and frames per CPU second of
  the measurements (wherever they ran) / the floor (target ≥ 0.6: each worker keeps its pace).

    python benchmarks/bench_index.py                   # 40 clips of ../shared/data/grid_s1
    python benchmarks/bench_index.py --clips 10 --repeat 1
    python benchmarks/bench_index.py --data FOLDER      # any GRID-layout folder (e.g. 720p)
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRID = ROOT.parent / "shared" / "data" / "grid_s1"
QUICK_CLIPS = 20
CLIPS = 40
FLOOR_CLIPS = 40
TARGET_TIME_RATIO = 0.65
TARGET_PER_WORKER = 0.6


def grid_jobs(folder: Path, quick: bool, clips: int | None = None):
    """The paired recordings of ``folder``: ``clips`` of them evenly spaced (``quick``:
    :data:`QUICK_CLIPS`; neither: all)."""
    from corpus_tools.build import pair_folder

    jobs, failures = pair_folder(folder)
    if failures:
        raise SystemExit(f"unpaired recordings in {folder}: {failures[:3]}")
    n = QUICK_CLIPS if quick else clips
    if n:
        step = max(1, len(jobs) // n)
        jobs = jobs[::step][:n]
    return jobs


def floor_frames_per_second(paths: list[Path]) -> dict[str, float]:
    """Decode, predictor and floor rates (frames/s) of ``bench_floor.measure_floor``.

    The floor is a rate, so it is measured on at most :data:`FLOOR_CLIPS` of the clips, spread
    evenly (``measure_floor`` holds every decoded frame in memory).
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_floor import measure_floor

    step = max(1, len(paths) // FLOOR_CLIPS)
    return measure_floor(paths[::step][:FLOOR_CLIPS], repeat=1)


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its finished children."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                          resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def index_once(jobs, workers: int, dask: str | None = None) -> tuple[float, object]:
    """Build a corpus of ``jobs`` into a temporary directory, in this process;
    ``(seconds, BuildResult)``; ``timings["cpu"]``: CPU seconds of this process plus those of
    the measurements made elsewhere (pool or Dask workers)."""
    from corpus_tools.build import build_corpus

    with tempfile.TemporaryDirectory(prefix="bench_index_") as tmp:
        cpu = _cpu_seconds()
        start = time.perf_counter()
        result = build_corpus(jobs, "en", Path(tmp) / "CORPUS", workers=workers,
                              show_progress=False, dask=dask)
        seconds = time.perf_counter() - start
        elsewhere = result.timings["measure_cpu"] if (workers > 1 or dask) else 0.0
        result.timings["cpu"] = _cpu_seconds() - cpu + elsewhere
    if result.failures:
        raise SystemExit(f"indexing failed: {result.failures[:3]}")
    return seconds, result


def child_build(spec: str) -> None:
    """Entry point of one whole-process build (``spec``: JSON of videos, alignments,
    workers, output); prints the build's counts and timings as JSON."""
    from corpus_tools.build import RecordingJob, build_corpus

    args = json.loads(spec)
    jobs = [RecordingJob(Path(v), Path(a)) for v, a in args["jobs"]]
    result = build_corpus(jobs, "en", Path(args["output"]), workers=args["workers"],
                          show_progress=False)
    print(json.dumps({"frames": result.frames, "timings": result.timings}))


def run_build_process(jobs, workers: int) -> dict:
    """One whole-process build of ``jobs`` (a fresh interpreter, as the CLI); its wall
    seconds measured from here, with the child's counts and timings."""
    with tempfile.TemporaryDirectory(prefix="bench_index_") as tmp:
        spec = json.dumps({"jobs": [[str(j.video), str(j.alignment)] for j in jobs],
                           "workers": workers, "output": str(Path(tmp) / "CORPUS")})
        code = ("import sys; sys.path.insert(0, sys.argv[1]); from benchmarks.bench_index "
                "import child_build; child_build(sys.argv[2])")
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", code, str(ROOT), spec],
                              capture_output=True, text=True, check=False)
        seconds = time.perf_counter() - start
    if done.returncode:
        raise SystemExit(f"the build failed:\n{done.stderr[-2000:]}")
    report = json.loads(done.stdout.strip().splitlines()[-1])
    report["seconds"] = seconds
    return report


def compare_builds(jobs, worker_counts: list[int], repeat: int) -> dict[int, list[dict]]:
    """Whole-process builds for each worker count, alternating, ``repeat`` rounds."""
    runs: dict[int, list[dict]] = {w: [] for w in worker_counts}
    for _ in range(repeat):
        for workers in worker_counts:
            runs[workers].append(run_build_process(jobs, workers))
    return runs


def summarise(runs: dict[int, list[dict]], floor: float) -> list[dict]:
    """Median figures per worker count (module docstring), the first count as the base."""
    rows = []
    base = statistics.median(r["seconds"] for r in next(iter(runs.values())))
    for workers, reports in runs.items():
        seconds = statistics.median(r["seconds"] for r in reports)
        frames = reports[0]["frames"]
        per_cpu = statistics.median(r["frames"] / r["timings"]["measure_cpu"] for r in reports)
        rows.append({"workers": workers, "frames": frames, "seconds": seconds,
                     "all_seconds": [round(r["seconds"], 2) for r in reports],
                     "fps": frames / seconds, "time_ratio": seconds / base,
                     "per_worker_fps": frames / seconds / workers,
                     "per_worker_ratio": frames / seconds / workers / floor,
                     "frames_per_cpu_s": per_cpu, "cpu_ratio": per_cpu / floor,
                     "write_s": statistics.median(r["timings"]["write"] for r in reports),
                     "stats_s": statistics.median(r["timings"]["stats"] for r in reports)})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"{QUICK_CLIPS} clips and one round")
    parser.add_argument("--clips", type=int, default=CLIPS,
                        help=f"clips to build from, evenly spaced (default {CLIPS})")
    parser.add_argument("--repeat", type=int, default=3, help="rounds (default 3; medians)")
    parser.add_argument("--data", type=Path, default=GRID,
                        help="GRID-layout folder (video/, align/); default ../shared/data/grid_s1")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], metavar="N",
                        help="worker counts to time (default: 1 2); the first is the base")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"bench_index: no data at {args.data} (see README.md: Getting the test data)",
              file=sys.stderr)
        return 2
    repeat = 1 if args.quick else args.repeat
    jobs = grid_jobs(args.data, args.quick, args.clips)
    paths = [job.video for job in jobs]
    print(f"bench_index: {len(jobs)} clips from {args.data}, {repeat} round(s), whole-process "
          "builds")
    run_build_process(jobs[:1], 1)  # warm the file pages and the numba cache
    floor_before = floor_frames_per_second(paths)
    runs = compare_builds(jobs, args.workers, repeat)
    floor_after = floor_frames_per_second(paths)
    floor = 0.5 * (floor_before["floor"] + floor_after["floor"])
    rows = summarise(runs, floor)

    print()
    print(f"floor = decode + 68-point shape predictor in sequence, one process: {floor:.0f} "
          f"frames/s (before the builds {floor_before['floor']:.0f}, after "
          f"{floor_after['floor']:.0f}; decode {floor_before['decode']:.0f}, predictor "
          f"{floor_before['predictor']:.0f} frames/s)")
    header = (f"{'workers':>7} {'frames':>7} {'seconds':>8} {'time ratio':>10} "
              f"{'f/s/worker':>10} {'/ floor':>7} {'f/CPU s':>8} {'/ floor':>7} "
              f"{'write s':>7} {'stats s':>7}  rounds")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r['workers']:>7} {r['frames']:>7} {r['seconds']:>8.2f} {r['time_ratio']:>10.2f}"
              f" {r['per_worker_fps']:>10.0f} {r['per_worker_ratio']:>7.2f}"
              f" {r['frames_per_cpu_s']:>8.0f} {r['cpu_ratio']:>7.2f} {r['write_s']:>7.2f}"
              f" {r['stats_s']:>7.2f}  {r['all_seconds']}")
    print(f"time ratio: median wall seconds / those of {rows[0]['workers']} worker(s) (target "
          f"≤ {TARGET_TIME_RATIO} for 2 workers on 2 cores); f/s/worker: frames / wall s / "
          f"workers; f/CPU s: frames per CPU second of the measurements (target ≥ "
          f"{TARGET_PER_WORKER} of the floor)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
