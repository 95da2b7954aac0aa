"""``corpus-tools design-script``: choose sentences to record (:mod:`corpus_tools.design`)."""

from __future__ import annotations

import argparse
import sys

from corpus_tools.design import BUILTIN, DEFAULT_POOL_SIZE, design_script


def add_design_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``corpus-tools design-script POOL -n N [-o SCRIPT.txt]``."""
    p = subparsers.add_parser(
        "design-script", help="choose sentences to record for the best context coverage",
        description="Choose N sentences from POOL (a UTF-8 file, one sentence per line, or "
        f"'{BUILTIN}' for a pool the tool makes itself) that together cover the most (unit, "
        "viseme class before, viseme class after) combinations: what to record before a "
        "recording session. Prints the coverage reached.")
    p.add_argument("pool", metavar="POOL", help=f"pool file or '{BUILTIN}'")
    p.add_argument("-n", type=int, default=100, metavar="N", help="sentences to choose "
                   "(default 100)")
    p.add_argument("-o", "--output", metavar="SCRIPT.txt",
                   help="write the script here (default: print it)")
    p.add_argument("--lang", default="zh", choices=("zh", "en"), help="language (default zh)")
    p.add_argument("--seed", type=int, default=0, help="seed of the built-in pool (default 0)")
    p.add_argument("--pool-size", type=int, default=DEFAULT_POOL_SIZE, metavar="M",
                   help=f"size of the built-in pool (default {DEFAULT_POOL_SIZE})")
    p.add_argument("--per-label", action="store_true", help="coverage of every label")
    p.set_defaults(run=_run_design)
    return p


def _run_design(args: argparse.Namespace) -> int:
    script = design_script(args.pool, args.n, args.lang, args.seed, args.pool_size)
    for message in script.skipped[:5]:
        print(f"corpus-tools design-script: skipped {message}", file=sys.stderr)
    if len(script.skipped) > 5:
        print(f"corpus-tools design-script: skipped {len(script.skipped) - 5} more line(s)",
              file=sys.stderr)
    report = sys.stdout
    if args.output:
        script.write(args.output)
        print(f"wrote {args.output}: {len(script.sentences)} sentence(s) chosen from "
              f"{script.pool_size}")
    else:
        for sentence in script.sentences:
            print(sentence)
        report = sys.stderr
    print(script.coverage.summary(per_label=args.per_label), file=report)
    return 0


__all__ = ["add_design_command"]
