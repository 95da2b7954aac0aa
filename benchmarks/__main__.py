"""``python -m benchmarks``: run the quality and speed suites and write the results.

Writes into the output folder (``-o``, default ``results/``, which git ignores):
``results.md`` (every table), ``results.json`` (every number, per sentence and summarised),
``README-results.md`` (the section for the README, with the GRID attribution) and the figures
``contact_sheet.png``, ``lip_tracks.png``, ``methods.png``, ``alpha_tradeoff*.png``,
``alpha_quality*.png`` and ``search_speed.png``.

Modes: ``--tiny`` (the test suite's: a 12-recording corpus, 2 held-out sentences, 3 values of
α, a minimal speed suite), ``--quick`` (a 43-recording corpus, 6 held-out sentences, the whole
α sweep rendered, a 12-sentence demo corpus, the speed suite on small sets) and the default,
full mode (GRID by 5-fold cross-validation over all 286 sentences, each fold synthesised from a
corpus of the other four; a 60-sentence demo corpus).
Seeds are fixed (``--seed``): two runs give the same selections and planned metrics bit for
bit; rendered metrics can differ in the third or fourth digit (libx264 does not always encode
the same frames to the same bitstream within one process; see ``results.md``).

The run recommends a default α (``unitsel.select.costs.DEFAULT_ALPHA``) from the GRID sweep:
of the α whose mean mouth LMD (re-detected on the rendered output; planned in full mode, where
the sweep is not rendered) is within one paired standard error of the lowest, the one with the
fewest joins (:func:`benchmarks.quality.choose_alpha`). It does not edit the source: a person
does, pointing to the result.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from benchmarks import quality, report, speed

DEFAULT_OUTPUT = Path("results")
SUITES = ("quality", "speed")


def _commit() -> str:
    """The repository's current commit (read only), or ``unknown``."""
    try:
        done = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=quality.ROOT,
                              capture_output=True, text=True, timeout=10, check=True)
        return done.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    return f"{os.cpu_count()} cores ({cpu}), Python {platform.python_version()}"


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description="unitsel's benchmarks: quality on held-out sentences against the real "
                    "recordings, with the baselines, the α sweep and the tracker floor; speed "
                    "next to measured floors (DESIGN.md §8, §9).")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="subsets: about 3 minutes on 2 cores")
    size.add_argument("--tiny", action="store_true",
                      help="the smallest run that exercises everything (the test suite's)")
    parser.add_argument("-o", "--output", type=Path, default=DEFAULT_OUTPUT, metavar="DIR",
                        help="folder for the results (default results/)")
    parser.add_argument("--suite", choices=SUITES, action="append",
                        help="run only this suite (repeatable; default both)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random choice "
                        "(default 0)")
    parser.add_argument("--workers", type=int, default=2,
                        help="processes that index corpora (default 2)")
    parser.add_argument("--data", type=Path, default=quality.GRID,
                        help="the grid_s1 folder (default ../shared/data/grid_s1)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    mode = "tiny" if args.tiny else "quick" if args.quick else "full"
    suites = args.suite or list(SUITES)
    if not (args.data / "video").is_dir() or not (args.data / "align").is_dir():
        print(f"benchmarks: no GRID data at {args.data} (it needs video/ and align/; see "
              "../shared/data/README.md)", file=sys.stderr)
        return 2
    start = time.perf_counter()

    def log(message: str) -> None:
        if not args.quiet:
            print(f"[{time.perf_counter() - start:6.1f} s] {message}", file=sys.stderr,
                  flush=True)

    from unitsel import __version__

    output = args.output
    output.mkdir(parents=True, exist_ok=True)
    command = "python -m benchmarks" + {"tiny": " --tiny", "quick": " --quick", "full": ""}[mode]
    results: dict = {"run": {
        "mode": mode, "seed": args.seed, "suites": suites, "command": command,
        "date": _dt.date.today().isoformat(), "machine": _machine(), "unitsel": __version__,
        "commit": _commit(), "workers": args.workers, "data": str(args.data)}}
    showcase = None
    with tempfile.TemporaryDirectory(prefix="unitsel_bench_") as tmp:
        work = Path(tmp)
        grid = None
        if "quality" in suites:
            results["quality"] = quality.run_quality(mode, work, args.workers, args.seed, log,
                                                     args.data)
            grid = results["quality"]["grid"]
            showcase = grid.pop("_showcase", None)
        if "speed" in suites:
            if grid is None:
                size = quality.SIZES[mode]
                dataset = quality.grid_dataset(size, work, args.workers, log, args.data)
                corpus_path, names = dataset.corpus, dataset.corpus_recordings
                held = [h.name for h in dataset.held_out]
            else:
                corpus_path, names = Path(grid["corpus_path"]), grid["corpus_recordings"]
                held = [n for n in grid["held_out"] if n not in set(names)]
            results["speed"] = speed.run_speed(mode, corpus_path, names, held, args.data,
                                               args.seed, log)
    results["run"]["seconds"] = time.perf_counter() - start
    log("writing the results")
    figures = report.write_figures(results, showcase, output)
    report.write_json(results, output / "results.json")
    report.write_markdown(results, output / "results.md", figures)
    report.write_readme_section(results, output / "README-results.md")
    choice = results.get("quality", {}).get("grid", {}).get("alpha_choice", {})
    if choice.get("alpha") is not None:
        log(f"recommended α on GRID: {choice['alpha']:g} (lowest mean {choice['metric']} at "
            f"{choice['best']:g}; within one standard error: "
            f"{', '.join(f'{a:g}' for a in choice['candidates'])})")
    log(f"wrote {output / 'results.md'} and the figures ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
