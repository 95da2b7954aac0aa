"""The ``unitsel`` command line.

Subcommands are small functions over the library API. A mistake in the user's input raises a
:class:`~unitsel.errors.UnitselError`; :func:`main` runs every subcommand inside the error
boundary of :mod:`unitsel.cli.boundary` (one ``error:`` line and exit 2 for the user's input or
environment, a traceback and a request for a report for a bug).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections.abc import Sequence
from pathlib import Path

from unitsel import __version__
from unitsel.cli.batch import add_batch_command
from unitsel.cli.boundary import CommandParser, run_command
from unitsel.cli.studio import add_studio_command
from unitsel.cli.synth import add_synth_command, add_tier_arguments, check_tier_arguments
from unitsel.errors import UnitselError
from unitsel.files import write_stdout
from unitsel.text.utterance import Utterance

SAMPLE_SENTENCE = "你好，欢迎使用视觉语音合成。"


def _add_units(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "units",
        help="print the timed target units of a text or an alignment",
        description="Print or write the timed target units (with viseme classes and context) "
        "of TEXT, or of an alignment file with --alignment.",
    )
    p.add_argument("text", nargs="?", help="Mandarin (Hanzi or tone-numbered pinyin) or English")
    p.add_argument("--alignment", metavar="FILE", help="read units from an alignment instead")
    add_tier_arguments(p)
    p.add_argument("--lang", choices=("zh", "en"), default=None,
                   help="language (default: zh; en for GRID .align files)")
    p.add_argument("--rate", type=float, default=1.0,
                   help="speaking-rate factor for text input (2 = twice as fast)")
    p.add_argument("--format", choices=("table", "json", "textgrid"), default="table")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write here instead of stdout ('-': stdout; a FIFO is written in place)")
    p.set_defaults(run=_run_units)


def _utterance_from_args(args: argparse.Namespace) -> Utterance:
    if args.alignment and args.text:
        raise UnitselError("give either TEXT or --alignment FILE, not both")
    check_tier_arguments(args)
    if args.alignment:
        from unitsel.alignment import alignment_language, read_alignment

        # GRID .align files are English by definition; everything else defaults to Mandarin.
        lang = args.lang or alignment_language(args.alignment) or "zh"
        return read_alignment(args.alignment, lang, speaker=args.speaker, tier=args.tier)
    if args.text is None:
        raise UnitselError("give a TEXT to convert (or --alignment FILE); "
                           f"for example: unitsel units \"{SAMPLE_SENTENCE}\"")
    from unitsel.text import text_to_utterance

    if not args.rate > 0:
        raise UnitselError(f"--rate must be a positive number, got {args.rate}")
    return text_to_utterance(args.text, args.lang or "zh", rate=args.rate)


def _check_output(output: str | None) -> None:
    if output:
        from unitsel.export.output import check_output_path

        check_output_path(output, "output")


def _run_units(args: argparse.Namespace) -> int:
    _check_output(args.output)
    utterance = _utterance_from_args(args)
    if args.format == "table":
        text = utterance.describe() + "\n"
    elif args.format == "json":
        text = json.dumps(utterance.to_dict(details=True), ensure_ascii=False, indent=1) + "\n"
    else:
        from unitsel.alignment.textgrid import write_textgrid

        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d) / "units.TextGrid"
            write_textgrid(utterance, tmp)
            text = tmp.read_text(encoding="utf-8")
    _emit(args.output, text, f"{len(utterance)} units")
    return 0


def _emit(output: str | None, text: str, what: str) -> None:
    """``text`` to ``output`` (stdout without one or for ``-``; a FIFO or device in place; a
    regular file atomically), then, for a regular file, ``WHAT -> OUTPUT`` on stdout as the
    other commands confirm what they wrote."""
    if output:
        from unitsel.export.output import write_output

        write_output(output, text, "output")
        if Path(output).is_file():  # not -, a FIFO or /dev/stdout: the text went there
            write_stdout(f"{what} -> {output}\n")
    else:
        write_stdout(text)


def _add_select(sub: argparse._SubParsersAction) -> None:
    from unitsel.cli.synth import add_search_weights
    from unitsel.select.costs import DEFAULT_BACKOFF_WEIGHT

    p = sub.add_parser(
        "select",
        help="choose one corpus clip per target unit (the unit-selection search)",
        description="Choose one clip of CORPUS for every target unit of TEXT (times from the "
        "corpus's fitted duration model) or of an alignment file, minimising "
        "alpha*VD + beta*TG + (1-alpha)*SD (+ gamma*duration + w_b*backoff). Prints a summary; "
        "--explain "
        "prints the table of choices, --json the whole selection.",
    )
    p.add_argument("text", nargs="?", help="the sentence (in the corpus's language)")
    p.add_argument("-c", "--corpus", required=True, metavar="CORPUS",
                   help="corpus directory (written by `corpus-tools build`)")
    p.add_argument("--alignment", metavar="FILE", help="read the target units from an alignment")
    add_tier_arguments(p)
    p.add_argument("--lang", choices=("zh", "en"), default=None,
                   help="language of the input (default: the corpus's)")
    add_search_weights(p)
    p.add_argument("--gamma", type=float, default=0.0,
                   help="weight of the duration term, >= 0 (default 0: the seed's cost)")
    p.add_argument("--backoff-weight", type=float, default=DEFAULT_BACKOFF_WEIGHT,
                   metavar="W", help="weight of the backoff penalty, >= 0 "
                   f"(default {DEFAULT_BACKOFF_WEIGHT})")
    p.add_argument("--prune", type=int, default=None, metavar="K",
                   help="search only the K lowest target costs per column (default: exact)")
    p.add_argument("--hardness", choices=("corpus", "default"), default="corpus",
                   help="hardness: estimated on the corpus, or the inventory defaults")
    p.add_argument("--trees", choices=("corpus", "default"), default="corpus",
                   help="confusion trees: clustered on the corpus, or the static-viseme ones")
    p.add_argument("--rate", type=float, default=1.0,
                   help="speaking-rate factor for text input (2 = twice as fast)")
    shown = p.add_mutually_exclusive_group()
    shown.add_argument("--explain", action="store_true", help="print the table of choices")
    shown.add_argument("--json", action="store_true", help="print the selection as JSON")
    p.add_argument("-o", "--output", metavar="FILE", help="write here instead of stdout")
    p.set_defaults(run=_run_select)


def _run_select(args: argparse.Namespace) -> int:
    from unitsel.corpus import Corpus
    from unitsel.select.lattice import select_units

    if args.alignment and args.text:
        raise UnitselError("give either TEXT or --alignment FILE, not both")
    if not args.alignment and args.text is None:
        raise UnitselError("give a TEXT to select clips for (or --alignment FILE)")
    check_tier_arguments(args)
    _check_output(args.output)
    with Corpus.open(args.corpus) as corpus:
        from unitsel.alignment import alignment_language

        lang = args.lang or alignment_language(args.alignment) or corpus.language
        if args.alignment:
            from unitsel.alignment import read_alignment

            utterance = read_alignment(args.alignment, lang, speaker=args.speaker,
                                       tier=args.tier)
        else:
            from unitsel.text import text_to_utterance

            if not args.rate > 0:
                raise UnitselError(f"--rate must be a positive number, got {args.rate}")
            # The corpus's fitted durations; another language's input fails in select_units
            # with a message naming both languages.
            model = corpus.duration_model if lang == corpus.language else None
            utterance = text_to_utterance(args.text, lang, rate=args.rate, model=model)
        try:
            selection = select_units(
                corpus, utterance, alpha=args.alpha, beta=args.beta, gamma=args.gamma,
                backoff_weight=args.backoff_weight, prune_to=args.prune,
                hardness=args.hardness, trees=args.trees)
        except UnitselError:
            raise
        except ValueError as error:  # weights or --prune out of range
            message = str(error).replace("or None for the exact search",
                                         "or leave --prune out for the exact search")
            for name, flag in (("alpha", "--alpha"), ("beta", "--beta"), ("gamma", "--gamma"),
                               ("backoff_weight", "--backoff-weight"), ("prune_to", "--prune")):
                if message.startswith(f"{name}="):  # name the option the user typed
                    message = f"{flag} {message[len(name) + 1:]}"
                    break
            raise UnitselError(message) from None
    if args.json:
        text = json.dumps(selection.to_dict(), ensure_ascii=False, indent=1)
    elif args.explain:
        text = selection.explain()
    else:
        text = selection.summary()
    _emit(args.output, text + "\n", f"the selection of {len(selection.units)} units")
    return 0


def _add_plugin_commands(sub: argparse._SubParsersAction) -> None:
    """Commands other packages add through the ``unitsel.commands`` entry point group: each
    entry is a function that registers a subcommand. ``unitsel say`` comes from corpus_tools
    this way, since it builds the demo corpus and unitsel never imports corpus_tools."""
    from importlib.metadata import entry_points

    for entry in sorted(entry_points(group="unitsel.commands"), key=lambda e: e.name):
        try:
            register = entry.load()
        except ImportError:  # a plugin whose package is not installed
            continue
        register(sub)


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog="unitsel",
        description="Unit-selection visual speech synthesis: make a recorded speaker say new "
        "sentences.",
    )
    parser.add_argument("--version", action="version", version=f"unitsel {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_units(sub)
    _add_select(sub)
    add_synth_command(sub)
    add_studio_command(sub)
    add_batch_command(sub)
    _add_plugin_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help()
        return 2
    return run_command("unitsel", args, args.run)
