"""Corpus indexing speed next to its floor, measured in the same run (DESIGN.md §9).

The floor is what indexing cannot be faster than on one core: decoding every frame and running
dlib's 68-point shape predictor on it (``benchmarks/bench_floor.py::measure_floor``). Indexing
adds face detection where the track is lost, smoothing, pose normalisation, patches and masks,
and writing the corpus. Targets: at least 0.6 of the floor with one worker, close to 2x that
with two workers on two cores.

    python benchmarks/bench_index.py --quick          # ~20 clips of ../shared/data/grid_s1
    python benchmarks/bench_index.py                  # all 286 clips
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRID = ROOT.parent / "shared" / "data" / "grid_s1"
QUICK_CLIPS = 20
FLOOR_CLIPS = 40


def grid_jobs(folder: Path, quick: bool):
    from corpus_tools.build import pair_folder

    jobs, failures = pair_folder(folder)
    if failures:
        raise SystemExit(f"unpaired recordings in {folder}: {failures[:3]}")
    if quick:
        step = max(1, len(jobs) // QUICK_CLIPS)
        jobs = jobs[::step][:QUICK_CLIPS]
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


def index_once(jobs, workers: int) -> tuple[float, object]:
    """Build a corpus of ``jobs`` into a temporary directory; ``(seconds, BuildResult)``."""
    from corpus_tools.build import build_corpus

    with tempfile.TemporaryDirectory(prefix="bench_index_") as tmp:
        cpu = _cpu_seconds()
        start = time.perf_counter()
        result = build_corpus(jobs, "en", Path(tmp) / "CORPUS", workers=workers,
                              show_progress=False)
        seconds = time.perf_counter() - start
        result.timings["cpu"] = _cpu_seconds() - cpu
    if result.failures:
        raise SystemExit(f"indexing failed: {result.failures[:3]}")
    return seconds, result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"index a subset of {QUICK_CLIPS} clips instead of all of them")
    parser.add_argument("--data", type=Path, default=GRID,
                        help="GRID-layout folder (video/, align/); default ../shared/data/grid_s1")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], metavar="N",
                        help="worker counts to time (default: 1 2)")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"bench_index: no data at {args.data} (see README.md: Getting the test data)",
              file=sys.stderr)
        return 2

    jobs = grid_jobs(args.data, args.quick)
    paths = [job.video for job in jobs]
    print(f"bench_index: {len(jobs)} GRID clips from {args.data}")
    # Warm caches (file pages, dlib model, imports) so neither side pays the first read.
    index_once(jobs[:1], 1)

    floor_before = floor_frames_per_second(paths)
    rows = []
    for workers in args.workers:
        seconds, result = index_once(jobs, workers)
        rows.append((workers, result, seconds))
    floor_after = floor_frames_per_second(paths)
    floor = 0.5 * (floor_before["floor"] + floor_after["floor"])

    print()
    print(f"floor = decode + 68-point shape predictor in sequence, one process: {floor:.0f} "
          f"frames/s (before the runs {floor_before['floor']:.0f}, after "
          f"{floor_after['floor']:.0f}; decode {floor_before['decode']:.0f}, predictor "
          f"{floor_before['predictor']:.0f} frames/s)")
    header = (f"{'workers':>7} {'frames':>7} {'seconds':>8} {'frames/s':>9} {'ratio':>6}  "
              f"{'measure s':>9} {'write s':>8} {'stats s':>8} {'cores':>5}  target")
    print(header)
    print("-" * len(header))
    for workers, result, seconds in rows:
        fps = result.frames / seconds
        t = result.timings
        target = "ratio ≥ 0.6" if workers == 1 else f"≈ {workers}x one worker"
        print(f"{workers:>7} {result.frames:>7} {seconds:>8.2f} {fps:>9.0f} {fps / floor:>6.2f}  "
              f"{t.get('measure', 0):>9.2f} {t.get('write', 0):>8.2f} {t.get('stats', 0):>8.2f}"
              f" {t.get('cpu', 0) / seconds:>5.2f}  {target}")
    print("measure s: waiting for measurements (the main process); write s: units and arrays "
          "into the corpus; cores: CPU seconds of all build processes / wall seconds")
    if len(rows) >= 2:
        base = rows[0][1].frames / rows[0][2]
        for workers, result, seconds in rows[1:]:
            print(f"speed-up {workers} workers / {rows[0][0]}: "
                  f"{(result.frames / seconds) / base:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
