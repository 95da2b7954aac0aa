"""The ``corpus-tools`` command line (DESIGN.md §10).

::

    corpus-tools build VIDEO --alignment FILE [VIDEO --alignment FILE ...] --lang en -o CORPUS
    corpus-tools build VIDEO --transcript FILE [VIDEO --transcript FILE ...] --lang zh -o CORPUS
    corpus-tools build FOLDER --lang en -o CORPUS [--workers N] [--append]
    corpus-tools build FOLDER --lang en -o CORPUS [--dask [--workers N] | --scheduler ADDRESS]
    corpus-tools info CORPUS
    corpus-tools report CORPUS -o DIR

A mistake in the user's input raises a :class:`~unitsel.errors.UnitselError`; :func:`main` runs
every subcommand inside the error boundary of :mod:`unitsel.cli.boundary`: ``corpus-tools
COMMAND: error: ...`` (no traceback) and exit 2. A build in which a recording fails writes
nothing (an existing corpus stays as it was), names every recording that failed and exits 2;
with ``--keep-going`` it indexes the others, lists the failures on stderr and exits 0 when it
wrote something.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from corpus_tools.cli.align import add_align_command
from corpus_tools.cli.demo import add_demo_corpus_command
from corpus_tools.cli.design import add_design_command
from unitsel import __version__
from unitsel.batch.dask import add_engine_arguments
from unitsel.cli.boundary import CommandParser, run_command
from unitsel.cli.synth import add_tier_arguments
from unitsel.errors import UnitselError
from unitsel.files import write_stdout

EXIT_USER_ERROR = 2


# --- build ------------------------------------------------------------------------------------


def _add_build(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "build",
        help="index recordings and their alignments into a corpus",
        description="Index recordings into a corpus directory. Give each VIDEO with its "
        "--alignment FILE (paired in order), or a FOLDER whose recordings have same-named "
        "alignment files (GRID's video/NAME.mpg with align/NAME.align, or NAME.mp4 next to "
        "NAME.TextGrid). The corpus is written to a temporary directory next to CORPUS and "
        "renamed into place when complete, so an interrupted build leaves an existing corpus "
        "as it was.",
    )
    p.add_argument("inputs", nargs="+", metavar="VIDEO|FOLDER",
                   help="a recording (followed by --alignment FILE) or a folder of them")
    p.add_argument("--alignment", action="append", default=[], metavar="FILE",
                   help="alignment of the preceding VIDEO (TextGrid, HTK .lab, GRID .align, "
                   "JSON); once per VIDEO")
    p.add_argument("--transcript", action="append", default=[], metavar="FILE",
                   help="instead of --alignment: the text spoken in the preceding VIDEO; the "
                   "built-in aligner makes the alignment (kept in CORPUS.alignments/)")
    p.add_argument("--lang", required=True, choices=("zh", "en"),
                   help="language of the recordings")
    add_tier_arguments(p)
    p.add_argument("-o", "--output", required=True, metavar="CORPUS",
                   help="corpus directory to write")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="measure recordings in N processes while this one writes (default 1)")
    p.add_argument("--append", action="store_true",
                   help="add the recordings to the existing corpus CORPUS")
    p.add_argument("--keep-going", action="store_true",
                   help="index the recordings that can be and list the others (default: a "
                   "failure writes nothing)")
    add_engine_arguments(p, "measure the recordings (this process writes the corpus)",
                         "the recordings")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.set_defaults(run=_run_build, command="build")
    return p


def jobs_from_args(inputs: Sequence[str], alignments: Sequence[str]):
    """Pair the command line's inputs: each VIDEO with the next --alignment, FOLDERs expanded.

    Returns ``(jobs, failures)`` (failures: recordings of a folder without an alignment).
    """
    from corpus_tools.build import BuildFailure, RecordingJob, pair_folder

    videos = [Path(x) for x in inputs if not Path(x).is_dir()]
    folders = [x for x in inputs if Path(x).is_dir()]
    if len(alignments) != len(videos):
        absent = [str(v) for v in videos if not v.exists()]
        if absent:
            raise UnitselError(f"{absent[0]}: no such file or folder (give a FOLDER of "
                               "recordings and their alignments, or each VIDEO with its "
                               "--alignment FILE)")
        if folders and alignments:
            raise UnitselError(
                f"{folders[0]} is a folder, not a VIDEO: --alignment goes with a VIDEO; a "
                "FOLDER's recordings are paired with their same-named alignment files (leave "
                "--alignment out)")
        raise UnitselError(
            f"{len(videos)} video(s) but {len(alignments)} --alignment file(s): give each VIDEO "
            "followed by its --alignment FILE, e.g. `corpus-tools build a.mp4 --alignment "
            "a.TextGrid b.mp4 --alignment b.TextGrid --lang zh -o CORPUS`")
    jobs, failures = [], []
    pairs = iter(zip(videos, alignments, strict=True))
    for x in inputs:
        path = Path(x)
        if path.is_dir():
            found, missing = pair_folder(path)
            jobs.extend(found)
            failures.extend(missing)
        else:
            video, alignment = next(pairs)
            if video.is_file():
                jobs.append(RecordingJob(video, Path(alignment)))
            else:
                failures.append(BuildFailure(str(video), "no such file or folder"))
    return jobs, failures


def aligned_jobs(inputs: Sequence[str], transcripts: Sequence[str], language: str,
                 output: Path):
    """Align each VIDEO to its transcript (all recordings together, so the aligner's speaker
    adaptation sees all of them) and pair the videos with the TextGrids written to
    ``OUTPUT.alignments/``; returns ``(jobs, failures)`` like :func:`jobs_from_args` (a
    recording that cannot be aligned is a failure, the others aligned without it)."""
    from corpus_tools.aligner import align_many
    from corpus_tools.build import BuildFailure, RecordingJob
    from unitsel.alignment.textgrid import write_textgrid

    videos = [Path(x) for x in inputs]
    if any(v.is_dir() for v in videos):
        raise UnitselError("--transcript goes with a VIDEO, not a FOLDER")
    if len(transcripts) != len(videos):
        raise UnitselError(
            f"{len(videos)} video(s) but {len(transcripts)} --transcript file(s): give each VIDEO "
            "followed by its --transcript FILE")
    failures = [BuildFailure(str(v), "no such file") for v in videos if not v.is_file()]
    pairs = [(v, t) for v, t in zip(videos, transcripts, strict=True) if v.is_file()]
    if not pairs:
        return [], failures
    utterances = align_many(pairs, language, failed=lambda n, error: failures.append(
        BuildFailure(str(pairs[n][0]), str(error))), notes=lambda n, message: print(
            f"corpus-tools build: note: {pairs[n][0]}: {message}", file=sys.stderr))
    folder = output.with_name(output.name + ".alignments")
    folder.mkdir(parents=True, exist_ok=True)
    jobs = []
    for (video, _), utterance in zip(pairs, utterances, strict=True):
        if utterance is None:
            continue
        textgrid = folder / f"{video.stem}.TextGrid"
        tmp = textgrid.with_name(f".{textgrid.name}.part")
        write_textgrid(utterance, tmp)
        tmp.replace(textgrid)
        jobs.append(RecordingJob(video, textgrid))
    return jobs, failures


def check_corpus_output(output: str | Path, append: bool = False) -> Path:
    """Raise ``UnitselError`` unless a corpus can be written at ``output`` (checked before any
    work); return where it goes (a symlink's target)."""
    import os

    from unitsel.corpus import is_corpus

    path = Path(output)
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    folder = target.parent
    if not folder.is_dir():
        raise UnitselError(f"{output}: the folder {folder} does not exist; create it first")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UnitselError(f"{output}: the folder {folder} is not writable; write the corpus "
                           "elsewhere")
    if target.exists() and not target.is_dir():
        raise UnitselError(f"{output} is a file, not a corpus; choose another output path (it "
                           "is not replaced)")
    if target.is_dir() and any(target.iterdir()) and not is_corpus(target):
        raise UnitselError(f"{output} exists and is not a unitsel corpus; choose another "
                           "output path (it is not replaced)")
    if append and not is_corpus(target):
        raise UnitselError(f"{output}: no corpus to append to; build it first (without "
                           "--append)")
    return target


def dask_target(args: argparse.Namespace) -> str | None:
    """Where ``--dask``/``--scheduler`` send the measuring (None: this machine's processes)."""
    from corpus_tools.pool import LOCAL_CLUSTER

    if args.scheduler:
        return args.scheduler
    return LOCAL_CLUSTER if args.dask else None


def _run_build(args: argparse.Namespace) -> int:
    from corpus_tools.build import build_corpus

    if args.transcript and args.alignment:
        raise UnitselError("give each VIDEO either --alignment or --transcript, not a mix")
    if args.transcript and (args.speaker is not None or args.tier is not None):
        raise UnitselError("--speaker and --tier choose tiers of the --alignment files; with "
                           "--transcript the aligner writes one speaker's tiers")
    if args.workers < 1:
        raise UnitselError(f"--workers must be at least 1, got {args.workers}")
    check_corpus_output(args.output, args.append)
    if args.dask or args.scheduler:  # before any alignment is read or made
        from unitsel.batch.dask import check_distributed

        check_distributed()
    if args.transcript:
        jobs, failures = aligned_jobs(args.inputs, args.transcript, args.lang,
                                      Path(args.output))
    else:
        jobs, failures = jobs_from_args(args.inputs, args.alignment)
        if args.speaker is not None or args.tier is not None:
            jobs = [replace(job, speaker=args.speaker, tier=args.tier) for job in jobs]
    result = build_corpus(jobs, args.lang, Path(args.output), workers=args.workers,
                          append=args.append, show_progress=not args.quiet,
                          failures=failures, keep_going=args.keep_going,
                          dask=dask_target(args))
    for note in result.notes:
        print(f"corpus-tools build: {note}", file=sys.stderr)
    if result.failures:
        listing = "".join(f"\n  {failure}" for failure in result.failures)
        print(f"corpus-tools build: {len(result.failures)} of "
              f"{len(result.failures) + result.recordings} recordings could not be indexed "
              f"(--keep-going: the others are in the corpus):{listing}", file=sys.stderr)
    verb = "extended" if args.append else "wrote"
    write_stdout(f"{verb} {result.output}: {result.recordings} recording(s), {result.frames} "
                 f"frames ({result.lost_frames} without a face), {result.units} units "
                 f"({result.unusable} unusable, {result.short} shorter than a frame)\n")
    return 0


# --- info -------------------------------------------------------------------------------------


def _add_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="summarise a corpus",
                       description="Recordings, frames, units per label, poorly covered labels, "
                       "lost-face frames, unusable units, hardness and confusion trees.")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p.add_argument("--check", action="store_true",
                   help="verify the whole corpus (tables against arrays, every array byte, "
                   "the statistics the search decodes); exit 2 naming what is damaged")
    p.set_defaults(run=_run_info)


def describe_corpus(corpus) -> str:
    """The ``info`` text of an open corpus."""
    from unitsel.select.confusion import corpus_trees
    from unitsel.select.hardness import corpus_hardness

    units = corpus.units
    counts = corpus.stats.get("counts", {})
    coverage = corpus.coverage
    lines = [
        f"corpus {corpus.path}",
        f"  language {corpus.language}, schema {corpus.schema_version}, unitsel "
        f"{corpus.unitsel_version}, created {corpus.created}",
        f"  patches {corpus.patch_shape[1]} x {corpus.patch_shape[0]} pixels (width x height)",
        f"recordings: {len(corpus.recordings)}",
    ]
    for r in corpus.recordings[:10]:
        lines.append(f"  {r.id:>4}  {r.path}  {r.n_frames} frames @ {r.fps:g} fps, "
                     f"{r.n_units} units" + (f"  [{'; '.join(r.notes)}]" if r.notes else ""))
    if len(corpus.recordings) > 10:
        lines.append(f"  ... and {len(corpus.recordings) - 10} more")
    lines += [
        f"frames: {corpus.n_frames} ({counts.get('lost_frames', 0)} with the face lost, "
        f"{counts.get('unreliable_frames', 0)} unreliable)",
        f"units: {len(units)} ({int((~units['usable']).sum())} unusable, "
        f"{int(units['short'].sum())} shorter than a frame)",
    ]
    reasons: dict[str, int] = {}
    for reason in corpus.reasons.values():
        key = reason.split(" (")[0]
        reasons[key] = reasons.get(key, 0) + 1
    for reason, n in sorted(reasons.items(), key=lambda kv: -kv[1]):
        lines.append(f"  unusable: {n} x {reason}")
    lines.append("usable clips per label:")
    present = [(label, n) for label, n in coverage.items() if n]
    for i in range(0, len(present), 8):
        lines.append("  " + "  ".join(f"{label:>4} {n:<5}" for label, n in present[i:i + 8]))
    few = corpus.few_clips
    lines.append(f"labels with fewer than 3 clips ({len(few)}): "
                 + (" ".join(f"{label}({coverage[label]})" for label in few) or "none"))
    hardness = corpus_hardness(corpus)
    lines.append(f"hardness: {len(hardness.estimated)} labels estimated from the corpus, "
                 "the others keep their defaults (estimated / default):")
    est = sorted(hardness.estimated, key=lambda label: -hardness[label])
    for i in range(0, len(est), 6):
        lines.append("  " + "  ".join(
            f"{label:>4} {hardness[label]:.2f}/{hardness.defaults.get(label, float('nan')):.2f}"
            for label in est[i:i + 6]))
    trees = corpus_trees(corpus)
    for name, tree in trees.trees.items():
        lines.append(f"confusion tree {name} ({trees.source}): {len(tree)} leaves"
                     + _closest_pairs(tree, skip=set(trees.imputed)))
    if trees.imputed:
        lines.append("  placed by their viseme class (too few clips): "
                     + " ".join(sorted(trees.imputed)))
    r = corpus.shape_ranges
    lines.append(f"shape ranges: inner height {r.h_min:.3f}–{r.h_max:.3f}, width "
                 f"{r.w_min:.3f}–{r.w_max:.3f}, outer height {r.o_min:.3f}–{r.o_max:.3f}")
    return "\n".join(lines)


def _closest_pairs(tree, skip: set[str], n: int = 4) -> str:
    """The ``n`` closest pairs of measured leaves (imputed leaves in ``skip`` left out)."""
    import numpy as np

    keep = [k for k, label in enumerate(tree.labels) if label not in skip]
    if len(keep) < 2:
        return ""
    m = np.array(tree.matrix)[np.ix_(keep, keep)]
    i, j = np.triu_indices(len(keep), k=1)
    order = np.argsort(m[i, j], kind="stable")[:n]
    pairs = ", ".join(f"{tree.labels[keep[i[k]]]}-{tree.labels[keep[j[k]]]} {m[i[k], j[k]]:.2f}"
                      for k in order)
    return f"; closest measured: {pairs}"


def check_corpus(corpus) -> str:
    """Verify an open corpus fully (``unitsel.corpus.validate.verify_corpus`` and the search's
    hardness and confusion trees decoded); return a one-line summary, or raise
    ``CorpusDamagedError`` naming the first problem (and listing the others)."""
    from unitsel.corpus.validate import CorpusDamagedError, verify_corpus
    from unitsel.select.confusion import corpus_trees
    from unitsel.select.hardness import corpus_hardness

    problems = verify_corpus(corpus)
    for decode in (corpus_hardness, corpus_trees):
        try:
            decode(corpus)
        except UnitselError as error:
            problems.append(getattr(error, "what", str(error)))
    if problems:
        more = "".join(f"\n  {p}" for p in problems[1:])
        raise CorpusDamagedError(corpus.path, problems[0] + (
            f" (and {len(problems) - 1} more problem(s) below)" if more else "")) from None
    return (f"{corpus.path}: ok ({len(corpus.recordings)} recordings, {corpus.n_frames} "
            f"frames, {corpus.n_units} units; every table, array and statistic checked)")


def _run_info(args: argparse.Namespace) -> int:
    from unitsel.corpus import Corpus

    with Corpus.open(args.corpus) as corpus:
        if args.check:
            text = check_corpus(corpus)
        elif args.json:
            text = json.dumps({"meta": corpus.meta, "stats": corpus.stats}, indent=1,
                              ensure_ascii=False)
        else:
            text = describe_corpus(corpus)
    write_stdout(text + "\n")
    return 0


# --- report -----------------------------------------------------------------------------------


def _add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="write PNG plots of a corpus",
                       description="Write PNG plots (lip tracks with unit boundaries, clips per "
                       "label, confusion-tree dendrograms, hardness) and an index.html into DIR.")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("--recording", action="append", default=[], metavar="ID|NAME",
                   help="recording(s) whose lip tracks to plot (default: the first)")
    p.set_defaults(run=_run_report)


def _run_report(args: argparse.Namespace) -> int:
    from corpus_tools.report import write_report
    from unitsel.corpus import Corpus

    output = Path(args.output)
    if not output.exists() and not output.parent.is_dir():  # README Conventions: outputs
        raise UnitselError(f"{output}: the folder {output.parent} does not exist; create it "
                           "or write the report elsewhere")
    with Corpus.open(args.corpus) as corpus:
        written = write_report(corpus, output, recordings=args.recording or None)
    for path in written:
        print(path)
    return 0


# --- main -------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog="corpus-tools",
        description="Build and inspect unitsel corpora: recordings + alignments -> mouth clips.",
    )
    parser.add_argument("--version", action="version", version=f"corpus-tools {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parser.build_parser = _add_build(sub)  # type: ignore[attr-defined]
    _add_info(sub)
    _add_report(sub)
    add_design_command(sub)
    add_demo_corpus_command(sub)
    add_align_command(sub)
    return parser


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse a ``corpus-tools`` command line."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    # `build` mixes positionals and options (VIDEO --alignment FILE VIDEO --alignment FILE),
    # which argparse reads only with parse_intermixed_args, and that refuses sub-commands: so
    # the build sub-parser reads its own arguments.
    if argv and argv[0] == "build":
        return parser.build_parser.parse_intermixed_args(argv[1:])  # type: ignore[attr-defined]
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help()
        return EXIT_USER_ERROR
    return run_command("corpus-tools", args, args.run)


__all__ = ["build_parser", "check_corpus", "check_corpus_output", "describe_corpus",
           "jobs_from_args", "main", "parse_args"]
