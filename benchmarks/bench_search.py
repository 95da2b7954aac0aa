"""Benchmark of the unit-selection search (DESIGN.md §4 "Search", §9).

Times one utterance's Viterbi search on synthetic lattices, as the number of candidates per unit
grows and as the utterance grows, with the compiled search (numba) next to the vectorised numpy
reference in the same run, their ratio, and the numba compile time reported separately.

Target: a 20-unit utterance with 2 000 candidates per unit in under 50 ms on one core, time
linear in the utterance length.

    python benchmarks/bench_search.py            # full run (a few minutes)
    python benchmarks/bench_search.py --quick    # fewer sizes and repeats (well under a minute)
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from unitsel.select.costs import CostWeights, ShapeRanges
from unitsel.select.viterbi import Lattice, LatticeColumn, viterbi, viterbi_numpy, warm_up

TARGET_UNITS, TARGET_CANDIDATES, TARGET_MS = 20, 2000, 50.0


def synthetic_lattice(n_units: int, n_candidates: int, rng: np.random.Generator) -> Lattice:
    """A lattice shaped like a real one: lip sizes in pixels, a few dozen recordings, and about
    5 % of candidates being the clip that follows some candidate of the previous column."""
    columns = []
    previous = None
    for _ in range(n_units):
        recording = rng.integers(0, 60, n_candidates)
        position = rng.integers(0, 400, n_candidates)
        if previous is not None:
            follow = rng.random(n_candidates) < 0.05
            source = rng.integers(0, n_candidates, n_candidates)
            recording = np.where(follow, previous[0][source], recording)
            position = np.where(follow, previous[1][source] + 1, position)
        columns.append(LatticeColumn(
            visual=rng.random(n_candidates) * 2.0,
            h_first=rng.normal(12.0, 6.0, n_candidates).clip(0.0, 35.0),
            w_first=rng.normal(55.0, 5.0, n_candidates).clip(40.0, 70.0),
            h_last=rng.normal(12.0, 6.0, n_candidates).clip(0.0, 35.0),
            w_last=rng.normal(55.0, 5.0, n_candidates).clip(40.0, 70.0),
            recording=recording,
            position=position,
            duration=np.abs(rng.normal(0.0, 0.3, n_candidates)),
            backoff=np.zeros(n_candidates),
        ))
        previous = (recording, position)
    return Lattice.from_columns(columns)


def run_times(run, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return times


def median_seconds(run, repeats: int) -> float:
    return statistics.median(run_times(run, repeats))


def cold_compile_seconds() -> float:
    """Compile time of the kernel in a fresh process with an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        code = "from unitsel.select.viterbi import warm_up; print(warm_up())"
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                             capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def measure(n_units, n_candidates, rng, ranges, weights, repeats, numpy_repeats):
    lattice = synthetic_lattice(n_units, n_candidates, rng)
    joins = int(np.sum(lattice.sizes[:-1] * lattice.sizes[1:]))
    fast = median_seconds(lambda: viterbi(lattice, ranges, weights), repeats)
    reference = None
    if numpy_repeats:
        reference = median_seconds(lambda: viterbi_numpy(lattice, ranges, weights), numpy_repeats)
        same = (viterbi(lattice, ranges, weights).choice.tolist()
                == viterbi_numpy(lattice, ranges, weights).choice.tolist())
        if not same:
            raise SystemExit(f"numba and numpy paths differ at {n_units}x{n_candidates}")
    return lattice, joins, fast, reference


def row(label, joins, fast, reference) -> str:
    ns = fast / joins * 1e9
    if reference is None:
        ref, ratio = f"{'(skipped)':>12}", f"{'':>7}"
    else:
        ref, ratio = f"{reference * 1e3:10.1f}ms", f"{reference / fast:6.1f}x"
    return f"{label:<22}{fast * 1e3:10.2f}ms {ns:8.2f}ns {ref} {ratio}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer sizes and repeats")
    parser.add_argument("--repeats", type=int, default=None, help="timed runs per size (median)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 7)
    numpy_repeats = 1 if args.quick else 3
    rng = np.random.default_rng(args.seed)
    ranges = ShapeRanges(0.0, 35.0, 40.0, 70.0)
    weights = CostWeights(gamma=0.5)

    print("unitsel search benchmark (one core; numba kernel is single-threaded)")
    print(f"compile, cold cache (fresh process): {cold_compile_seconds():.2f} s")
    print(f"first call in this process (cache load or compile): {warm_up():.2f} s")
    print("times: median per utterance; ns per join = time / sum K_n K_(n+1); "
          "numpy = vectorised reference (the floor), ratio = numpy / numba\n")

    header = f"{'lattice':<22}{'numba':>12} {'per join':>10} {'numpy':>12} {'ratio':>7}"
    print("candidates per unit grow (20 units)")
    print(header)
    sizes = (100, 1000, 2000, 10000)
    for k in sizes:
        numpy_runs = 0 if (args.quick and k > 2000) else numpy_repeats
        _, joins, fast, reference = measure(20, k, rng, ranges, weights, repeats, numpy_runs)
        print(row(f"20 x {k}", joins, fast, reference))

    print("\nutterance length grows (2000 candidates per unit)")
    print(header + f" {'ms per unit':>12}")
    per_unit = []
    for n in (10, 20, 40, 80):
        numpy_runs = 0 if (args.quick and n > 20) else numpy_repeats
        _, joins, fast, reference = measure(n, 2000, rng, ranges, weights, repeats, numpy_runs)
        per_unit.append(fast / n)
        print(row(f"{n} x 2000", joins, fast, reference) + f" {fast / n * 1e3:11.2f}")
    spread = max(per_unit) / min(per_unit)
    print(f"time per unit varies by {spread:.2f}x from 10 to 80 units (1.0 = exactly linear)")

    lattice = synthetic_lattice(20, 10000, rng)
    pruned = median_seconds(lambda: viterbi(lattice, ranges, weights, prune_to=500), repeats)
    print(f"\noption: 20 x 10000 pruned to the 500 lowest target costs: {pruned * 1e3:.2f} ms")

    lattice = synthetic_lattice(TARGET_UNITS, TARGET_CANDIDATES, rng)
    times = run_times(lambda: viterbi(lattice, ranges, weights), max(repeats, 7))
    headline = statistics.median(times)
    verdict = "met" if headline * 1e3 < TARGET_MS else "MISSED"
    print(f"\ntarget: {TARGET_UNITS} units x {TARGET_CANDIDATES} candidates in "
          f"{headline * 1e3:.1f} ms median, {min(times) * 1e3:.1f} ms best "
          f"(< {TARGET_MS:.0f} ms: {verdict}; a busy shared machine inflates the median)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
