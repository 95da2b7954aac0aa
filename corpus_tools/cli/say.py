"""``unitsel say``: the main job — the built-in demo speaker says a sentence.

The demo corpus (:mod:`corpus_tools.demo_corpus`) is built on first use into the user cache and
reused afterwards; where it lives and when it is rebuilt is :mod:`corpus_tools.demo_cache`'s.

The command lives in ``corpus_tools`` because building a corpus is ``corpus_tools``'s job and
``unitsel`` never imports ``corpus_tools``; it is registered on the ``unitsel`` command through
the ``unitsel.commands`` entry point (``pyproject.toml``).
"""

from __future__ import annotations

import argparse

from unitsel.cli.cues import add_cue_arguments
from unitsel.cli.synth import (
    add_search_weights,
    check_synth_args,
    synthesize_and_save,
    synthesize_from_corpus,
)

SAMPLE = "你好，欢迎使用视觉语音合成。"


def add_say_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``unitsel say`` (the ``unitsel.commands`` entry point)."""
    p = subparsers.add_parser(
        "say",
        help="the built-in demo speaker says TEXT (the main job)",
        description="Make a video of the built-in demo speaker saying TEXT: spoken by espeak-ng "
        "and lip-synced by unit selection from the demo corpus, which is built into the user "
        "cache on first use (about a minute). Example: unitsel say \"" + SAMPLE + "\" -o "
        "hello.mp4",
    )
    p.add_argument("text", help="what to say (Mandarin by default)")
    p.add_argument("-o", "--output", metavar="OUT.mp4", help="the video to write")
    p.add_argument("--frames", metavar="DIR", help="write PNG frames (and audio.wav) instead")
    p.add_argument("--lang", choices=("zh", "en"), default="zh",
                   help="language of TEXT and of the demo speaker (default zh: Mandarin; en: "
                   "English, with its own demo corpus)")
    p.add_argument("--method", choices=("unitsel", "dvm"), default="unitsel",
                   help="unitsel: unit selection from the demo corpus (default); dvm: the "
                   "parametric WB-DVM directly (the baseline)")
    p.add_argument("--no-audio", action="store_true",
                   help="time the units with the duration model; no sound")
    p.add_argument("--rate", type=float, default=1.0, help="speaking-rate factor")
    add_search_weights(p)
    p.add_argument("--rebuild", action="store_true", help="rebuild the cached demo corpus")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_cue_arguments(p)
    p.set_defaults(run=run_say)
    return p


def run_say(args: argparse.Namespace) -> int:
    """Run ``unitsel say``."""
    check_synth_args(args)
    if args.method == "dvm":
        from unitsel.parametric.synthesizer import ParametricSynthesizer

        return synthesize_and_save(ParametricSynthesizer(args.lang), args, "say")
    # the front end's errors (e.g. English words in Mandarin mode) come before any building
    from unitsel.text import text_to_utterance

    text_to_utterance(args.text, args.lang)
    from corpus_tools.demo_cache import ensure_demo_corpus  # lazy: it loads the corpus builder

    corpus_path = ensure_demo_corpus(args.lang, rebuild=args.rebuild, quiet=args.quiet)
    return synthesize_from_corpus(corpus_path, args, "say")

__all__ = ["add_say_command", "run_say"]
