"""``unitsel synth``: text or an alignment (+ audio) → lip-synced video of the corpus speaker.

Registered on the ``unitsel`` command by :func:`add_synth_command`.

Cues
    The result's mouth track (``result.cues``, a :class:`unitsel.export.track.MouthTrack`) is
    written by the ``--cues`` options of :mod:`unitsel.cli.cues` after the video is saved; the
    options are checked with the others before any work.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from unitsel.cli.cues import (
    add_cue_arguments,
    check_cue_arguments,
    write_requested_cues,
)
from unitsel.errors import UnitselError
from unitsel.files import is_stream, write_stdout

#: Most frames each side of a join that ``--morph-frames`` may ask for.
MAX_MORPH_FRAMES = 50

#: ``--blend``'s choices: :data:`unitsel.render.composite.BLENDS`, spelt out so that building
#: the parser does not load OpenCV (a test checks they agree).
BLEND_CHOICES = ("feather", "poisson")


def add_search_weights(parser: argparse.ArgumentParser) -> None:
    """Add the search's ``--alpha`` and ``--beta`` (DESIGN.md §4) to a subcommand."""
    from unitsel.select.costs import DEFAULT_ALPHA, DEFAULT_BETA

    parser.add_argument("--alpha", type=float, default=DEFAULT_ALPHA,
                        help=f"context weight of the search in [0, 1] (default {DEFAULT_ALPHA})")
    parser.add_argument("--beta", type=float, default=DEFAULT_BETA,
                        help="weight of the trajectory-guide term, >= 0 (0: the seed's cost; "
                        f"default {DEFAULT_BETA})")


def add_tier_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--speaker NAME`` and ``--tier NAME`` (which tiers of a TextGrid alignment to read)."""
    parser.add_argument("--speaker", metavar="NAME", default=None,
                        help="in a multi-speaker TextGrid (MFA's 'NAME - phones' tiers), the "
                        "speaker to read")
    parser.add_argument("--tier", metavar="NAME", default=None,
                        help="the TextGrid tier with the phone labels (default: 'phones', "
                        "else the only interval tier)")


def check_tier_arguments(args: argparse.Namespace) -> None:
    """``--speaker``/``--tier`` need an ``--alignment`` (checked before any work)."""
    for flag in ("speaker", "tier"):
        if getattr(args, flag, None) is not None and not getattr(args, "alignment", None):
            raise UnitselError(f"--{flag} chooses tiers of the --alignment FILE: give one "
                               "(a TextGrid)")


def add_synth_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``unitsel synth`` to the ``unitsel`` subcommands; returns its parser."""
    p = subparsers.add_parser(
        "synth",
        help="make a video of the corpus speaker saying TEXT or an aligned recording",
        description="Synthesise a lip-synced video of the corpus speaker: from TEXT (spoken by "
        "espeak-ng, or timed by the corpus's duration model with --no-audio), or from an "
        "alignment file with its --audio. Writes an H.264 mp4 (with AAC audio when there is "
        "sound) or PNG frames with --frames.",
    )
    p.add_argument("text", nargs="?", help="the sentence, in the corpus's language")
    p.add_argument("-c", "--corpus", metavar="CORPUS",
                   help="corpus directory (written by `corpus-tools build`); not needed with "
                   "--method dvm")
    p.add_argument("--method", choices=("unitsel", "dvm"), default="unitsel",
                   help="unitsel: unit selection from the corpus (default); dvm: the seed's "
                   "parametric WB-DVM on the built-in demo speaker (the baseline)")
    p.add_argument("-o", "--output", metavar="OUT.mp4", help="the video to write")
    p.add_argument("--alignment", metavar="FILE",
                   help="timed units to follow (TextGrid, .lab, .json, GRID .align)")
    p.add_argument("--audio", metavar="FILE",
                   help="sound to mux: wav, mp3, flac, or a video's audio track")
    add_tier_arguments(p)
    p.add_argument("--fit-audio", action="store_true",
                   help="pad or trim audio much shorter or longer than the alignment "
                   "(otherwise an error)")
    p.add_argument("--no-audio", action="store_true",
                   help="for TEXT: time the units with the duration model, no sound")
    p.add_argument("--lang", choices=("zh", "en"), default=None,
                   help="language of the input (default: the corpus's)")
    p.add_argument("--rate", type=float, default=1.0,
                   help="speaking-rate factor for TEXT (2 = twice as fast)")
    p.add_argument("--fps", type=float, default=None,
                   help="output frame rate (default: the corpus's)")
    p.add_argument("--morph-frames", type=int, default=2, metavar="N",
                   help="frames each side of a join over which the mouth is morphed "
                   "(default 2; 0 = hard cuts)")
    p.add_argument("--blend", choices=BLEND_CHOICES, default="feather",
                   help="how the lower face is blended in (default feather)")
    p.add_argument("--background", metavar="FILE",
                   help="photo or video of the speaker to composite onto (default: a still "
                   "stretch of a corpus recording)")
    p.add_argument("--frames", metavar="DIR",
                   help="write PNG frames (and audio.wav) into DIR instead of an mp4")
    add_search_weights(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_cue_arguments(p)
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``unitsel synth`` (see :func:`add_synth_command`)."""
    check_synth_args(args)
    if args.method == "dvm":
        from unitsel.parametric.synthesizer import ParametricSynthesizer

        if args.corpus:
            raise UnitselError("--method dvm renders the demo speaker: leave out -c CORPUS")
        return synthesize_and_save(ParametricSynthesizer(args.lang or "zh", fps=args.fps),
                                   args, "synth")
    if not args.corpus:
        raise UnitselError("give the corpus to draw from with -c CORPUS (or --method dvm)")
    return synthesize_from_corpus(args.corpus, args, "synth", fps=args.fps,
                                  morph_frames=args.morph_frames, blend=args.blend,
                                  background=args.background)


def synthesize_from_corpus(corpus_path, args: argparse.Namespace, command: str,
                           **options) -> int:
    """Open the corpus, synthesise and save what ``args`` ask for with a
    :class:`~unitsel.synthesizer.Synthesizer` (``options`` beyond ``args.alpha`` and
    ``args.beta``), close."""
    from unitsel.corpus import Corpus
    from unitsel.synthesizer import Synthesizer

    with Corpus.open(corpus_path) as corpus:
        synthesizer = Synthesizer(corpus, alpha=args.alpha, beta=args.beta, **options)
        try:
            return synthesize_and_save(synthesizer, args, command)
        finally:
            synthesizer.close()


def check_synth_args(args: argparse.Namespace) -> None:
    """Mistakes in the options of ``synth``/``say``, found before any work; the output path
    is checked too."""
    from unitsel.media.encode import check_frames_dir, check_video_path
    from unitsel.synthesis.inputs import MAX_FPS

    if getattr(args, "alignment", None) and args.text:
        raise UnitselError("give either TEXT or --alignment FILE, not both")
    if not getattr(args, "alignment", None) and args.text is None:
        raise UnitselError("give a TEXT to say, or --alignment FILE (with --audio FILE)")
    if args.output and args.frames:
        raise UnitselError("give either -o OUT.mp4 or --frames DIR, not both")
    if not args.output and not args.frames:
        raise UnitselError("give the video to write with -o OUT.mp4 (or --frames DIR)")
    if args.no_audio and getattr(args, "audio", None):
        raise UnitselError("--no-audio and --audio contradict each other; give one")
    if not 0.0 <= args.alpha <= 1.0:
        raise UnitselError(f"--alpha must be in [0, 1], got {args.alpha}")
    if not args.beta >= 0.0:
        raise UnitselError(f"--beta must be 0 or more, got {args.beta}")
    fps = getattr(args, "fps", None)
    if fps is not None and not 0 < fps <= MAX_FPS:
        raise UnitselError(f"--fps must be in (0, {MAX_FPS:g}], got {fps:g}")
    morph = getattr(args, "morph_frames", None)
    if morph is not None and not 0 <= morph <= MAX_MORPH_FRAMES:
        raise UnitselError(f"--morph-frames must be in 0..{MAX_MORPH_FRAMES}, got {morph}")
    check_tier_arguments(args)
    if args.output:
        check_video_path(args.output)
    else:
        check_frames_dir(args.frames)
    check_cue_arguments(args)


def synthesize_and_save(synthesizer, args: argparse.Namespace, command: str) -> int:
    """Synthesise what ``args`` ask for, save it with a progress bar, write the requested cue
    files, and print the one-line summary.

    ``synthesizer`` is a :class:`~unitsel.synthesizer.Synthesizer` or a
    :class:`~unitsel.parametric.synthesizer.ParametricSynthesizer`: both take the same inputs and
    return a :class:`~unitsel.synthesis.result.VideoResult`, all that is used here.
    """
    result = synthesizer.synthesize(
        text=args.text, **_alignment_input(synthesizer, args),
        audio=getattr(args, "audio", None), lang=args.lang, no_audio=args.no_audio,
        fit_audio=getattr(args, "fit_audio", False), rate=args.rate)
    for note in result.notes:
        print(f"unitsel {command}: note: {note}", file=sys.stderr)
    bar = _progress(result.n_frames, args.quiet)
    try:
        result.save(args.output, frames_dir=args.frames,
                    progress=None if bar is None else lambda n: bar.update(1))
    finally:
        if bar is not None:
            bar.close()
    written = write_requested_cues(args, result.cues, sound_file=_sound_file(args, result))
    # the video or cues may go to standard output: then the summary goes to stderr
    to_stdout = any(str(p) in ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")
                    for p in [args.output, *(getattr(args, "cues", None) or [])])
    lines = [f"{result.summary()} -> {args.output or str(Path(args.frames)) + '/'}",
             *(f"cues -> {'stdout' if str(path) == '-' else path}" for path in written)]
    if to_stdout:
        print("\n".join(lines), file=sys.stderr)
    else:
        write_stdout("\n".join(lines) + "\n")
    return 0


def _sound_file(args: argparse.Namespace, result) -> str | None:
    """What Rhubarb's ``soundFile`` names: the audio given, else the written file that carries
    the sound (the mp4, or ``audio.wav`` beside the frames); None without sound."""
    if getattr(args, "audio", None):
        return args.audio
    if result.audio is None:
        return None
    from unitsel.media.encode import AUDIO_FILE

    if args.output:
        return None if is_stream(args.output) else args.output  # a streamed mp4 has no name
    return str(Path(args.frames) / AUDIO_FILE)


def _alignment_input(synthesizer, args: argparse.Namespace) -> dict:
    """``alignment=FILE`` for ``synthesize``, or the units read with ``--speaker``/``--tier``."""
    path = getattr(args, "alignment", None)
    speaker, tier = getattr(args, "speaker", None), getattr(args, "tier", None)
    if path is None or (speaker is None and tier is None):
        return {"alignment": path}
    from unitsel.alignment import alignment_language
    from unitsel.synthesis.inputs import read_checked_alignment

    lang = (args.lang or getattr(synthesizer, "lang", None) or alignment_language(path)
            or synthesizer.corpus.language)
    return {"utterance": read_checked_alignment(path, lang, speaker=speaker, tier=tier)}


def _progress(total: int, quiet: bool):
    from unitsel.progress import progress_bar

    return progress_bar("rendering", "frame", total, enabled=not quiet, leave=False)


__all__ = ["BLEND_CHOICES", "MAX_MORPH_FRAMES", "add_search_weights", "add_synth_command",
           "add_tier_arguments", "check_synth_args",
           "check_tier_arguments", "run",
           "synthesize_and_save", "synthesize_from_corpus"]
