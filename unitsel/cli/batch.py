"""``unitsel batch JOBS -c CORPUS -o OUTDIR [--workers N] [--dask | --scheduler ADDRESS]``:
every job of a CSV/JSONL list rendered from one loaded corpus (:mod:`unitsel.batch`).

Prints a summary table (per job: seconds, real-time factor, joins, backoffs, status) and writes
it to ``OUTDIR/batch-summary.json`` and ``OUTDIR/batch-summary.csv``. Exit status 0 when every
job is done (or was already), 2 when some were invalid or failed on their input, 1 when one hit
a unitsel bug or its worker died.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import time
from pathlib import Path

from unitsel.batch.dask import add_engine_arguments
from unitsel.errors import UnitselError
from unitsel.files import write_atomically, write_stdout

SUMMARY_NAME = "batch-summary"


def add_batch_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``unitsel batch`` to the ``unitsel`` subcommands; returns its parser."""
    from unitsel.cli.synth import add_search_weights

    p = subparsers.add_parser(
        "batch", help="render every job of a CSV/JSONL list with one loaded corpus",
        description="Render every job of JOBS (a .csv with a header, or .jsonl: text, lang, "
        "name, rate, alpha, beta; or alignment and audio) into OUTDIR/NAME.mp4 from one "
        "loaded corpus, in N processes or on Dask. Finished outputs are skipped, so a "
        "killed batch resumes where it stopped; invalid jobs are reported with their line "
        "and do not stop the others.")
    p.add_argument("jobs", metavar="JOBS", help="the job list (.csv or .jsonl)")
    p.add_argument("-c", "--corpus", required=True, metavar="CORPUS",
                   help="corpus directory (written by `corpus-tools build`); with Dask, a "
                   "path every worker sees")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR",
                   help="folder for the videos and the summary (created if missing, in a "
                   "folder that exists)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="processes rendering at once (default 1; with --dask the "
                   "LocalCluster's workers)")
    add_engine_arguments(p, "run the jobs", "the corpus and OUTDIR")
    add_search_weights(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_batch_command)
    return p


def _check(args: argparse.Namespace) -> Path:
    if args.workers < 1:
        raise UnitselError(f"--workers must be at least 1, got {args.workers}")
    if not 0.0 <= args.alpha <= 1.0:
        raise UnitselError(f"--alpha must be in [0, 1], got {args.alpha}")
    if not args.beta >= 0.0:
        raise UnitselError(f"--beta must be 0 or more, got {args.beta}")
    if not Path(args.corpus).is_dir():
        raise UnitselError(f"{args.corpus}: no such corpus folder")
    outdir = Path(args.output)
    if outdir.exists() and not outdir.is_dir():
        raise UnitselError(f"{outdir} is not a folder; -o names the folder for the videos")
    parent = outdir if outdir.exists() else outdir.parent
    if not parent.is_dir():  # as for every output: its folder must exist (README Conventions)
        raise UnitselError(f"{outdir}: the folder {parent} does not exist; create it or give "
                           "another OUTDIR")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UnitselError(f"{outdir}: the folder {parent} is not writable")
    return outdir


def run_batch_command(args: argparse.Namespace) -> int:
    """Run ``unitsel batch`` (module docstring)."""
    from unitsel.batch.jobs import read_jobs
    from unitsel.batch.runner import (
        BatchSettings,
        exit_status,
        invalid_outcomes,
        print_progress_bar,
        run_batch,
        summary_table,
    )
    from unitsel.corpus import Corpus

    outdir = _check(args)
    jobs, invalid = read_jobs(args.jobs)
    with Corpus.open(args.corpus):  # a damaged corpus fails here, before any worker starts
        pass
    engine = "dask" if args.dask or args.scheduler else "local"
    if engine == "dask":
        from unitsel.batch.dask import check_distributed

        check_distributed()
    settings = BatchSettings(corpus=str(Path(args.corpus).resolve()),
                             outdir=str(outdir.resolve()), alpha=args.alpha, beta=args.beta,
                             jobs_file=str(args.jobs))
    bar, update = print_progress_bar(len(jobs), args.quiet)
    clock = time.perf_counter()
    try:
        outcomes = run_batch(jobs, settings, workers=args.workers, engine=engine,
                             scheduler=args.scheduler, progress=update)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - clock
    outcomes = sorted([*outcomes, *invalid_outcomes(invalid)], key=lambda o: o.line)
    write_summary(outdir, outcomes, {"engine": engine, "workers": args.workers,
                                     "scheduler": args.scheduler, "wall_seconds": wall,
                                     "jobs_file": str(args.jobs), "corpus": settings.corpus})
    made = sum(o.duration or 0.0 for o in outcomes if o.status == "done")
    rendered = sum(o.status == "done" for o in outcomes)
    total = (f"{made:.1f} s of video in {wall:.1f} s ({made / max(wall, 1e-9):.2f}x real time, "
             f"{args.workers} worker{'s' * (args.workers > 1)}, {engine})" if rendered else
             "nothing rendered" + (" (every valid job's video was there from an earlier run)"
                                   if any(o.status == "skipped" for o in outcomes) else ""))
    write_stdout(summary_table(outcomes) + f"\n{total}; summary -> "
                 f"{outdir / (SUMMARY_NAME + '.json')}\n")
    return exit_status(outcomes)


def write_summary(outdir: Path, outcomes, run: dict) -> None:
    """``OUTDIR/batch-summary.json`` (every field of every job, and the run) and ``.csv``
    (one row a job), each written atomically."""
    document = {"format": "unitsel-batch-summary", "run": run,
                "jobs": [o.to_dict() for o in outcomes]}
    text = json.dumps(document, ensure_ascii=False, indent=1) + "\n"
    write_atomically(outdir / f"{SUMMARY_NAME}.json",
                     lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    columns = ("name", "line", "status", "seconds", "duration", "real_time_factor", "joins",
               "backoffs", "reason")
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(columns)
    for outcome in outcomes:
        row = outcome.to_dict()
        row["reason"] = row["reason"].splitlines()[0] if row["reason"] else ""
        writer.writerow(["" if row[c] is None else row[c] for c in columns])
    csv_text = buffer.getvalue()
    write_atomically(outdir / f"{SUMMARY_NAME}.csv",
                     lambda tmp: Path(tmp).write_text(csv_text, encoding="utf-8"))


__all__ = ["SUMMARY_NAME", "add_batch_command", "run_batch_command", "write_summary"]
