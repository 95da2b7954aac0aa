"""``corpus-tools demo-corpus``: render and index the demo speaker's corpus
(:mod:`corpus_tools.demo_corpus`)."""

from __future__ import annotations

import argparse
import sys

from corpus_tools.demo_cache import MAX_WORKERS, demo_workers
from corpus_tools.demo_corpus import DEFAULT_SENTENCES, build_demo_corpus


def add_demo_corpus_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``corpus-tools demo-corpus -o CORPUS [--lang zh] [--sentences N]``."""
    p = subparsers.add_parser(
        "demo-corpus", help="render and index a corpus of the built-in demo speaker",
        description="Design a script, render the demo speaker (a public-domain NASA portrait "
        "moved by the dynamic viseme model) saying it, with espeak-ng audio when available, "
        "and index the recordings like any others. The recordings, their TextGrids and "
        "ground-truth lip CSVs are kept in CORPUS.recordings/ next to the corpus.")
    p.add_argument("-o", "--output", required=True, metavar="CORPUS",
                   help="corpus directory to write")
    p.add_argument("--lang", default="zh", choices=("zh", "en"), help="language (default zh)")
    defaults = ", ".join(f"{n} for {language}" for language, n in DEFAULT_SENTENCES.items())
    p.add_argument("--sentences", type=int, default=None, metavar="N",
                   help=f"sentences to record (default {defaults})")
    p.add_argument("--seed", type=int, default=0, help="seed of the script, head motion and "
                   "blinks (default 0)")
    p.add_argument("--workers", type=int, default=demo_workers(), metavar="N",
                   help="processes that render the sentences and measure the recordings "
                   f"(default {demo_workers()}: every CPU, at most {MAX_WORKERS}, as unitsel say "
                   "builds)")
    p.add_argument("--no-speech", action="store_true",
                   help="time the units with the duration model, no audio")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    p.set_defaults(run=_run_demo_corpus)
    return p


def _run_demo_corpus(args: argparse.Namespace) -> int:
    def log(message: str) -> None:
        if not args.quiet:
            print(f"corpus-tools demo-corpus: {message}", file=sys.stderr)

    result = build_demo_corpus(args.output, args.lang, args.sentences, args.seed, args.workers,
                               speech=False if args.no_speech else None,
                               show_progress=not args.quiet, log=log)
    build = result.build
    t = result.timings
    print(f"wrote {result.output}: {build.recordings} recording(s) of the demo speaker "
          f"({'espeak-ng audio' if result.speech else 'no audio'}), {build.frames} frames, "
          f"{build.units} units; recordings in {result.recordings_folder}")
    print(result.coverage_summary)
    print(f"took {t['total']:.1f} s (design {t['design']:.1f}, render {t['render']:.1f}, "
          f"index {t['index']:.1f})")
    for failure in build.failures:
        print(f"corpus-tools demo-corpus: error: {failure}", file=sys.stderr)
    return 1 if build.failures else 0


__all__ = ["add_demo_corpus_command"]
