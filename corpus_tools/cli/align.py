"""``corpus-tools align``: time-align transcripts to recordings (DESIGN.md §10).

::

    corpus-tools align MEDIA TRANSCRIPT --lang zh|en -o OUT.TextGrid
    corpus-tools align MEDIA TRANSCRIPT [MEDIA TRANSCRIPT ...] --lang en -o DIR

MEDIA is a wav (any audio file FFmpeg reads) or a video with an audio track. TRANSCRIPT is a
text file, or the text itself when no file of that name exists (see
:mod:`corpus_tools.aligner`). OUT's suffix chooses the format (``.TextGrid``, ``.json``, ``.lab``,
GRID's ``.align``; none gets ``.TextGrid`` added, any other is refused). With several pairs
(recordings of one speaker: they are aligned together and share the speaker adaptation) OUT is
a folder that receives ``MEDIA-stem.TextGrid`` for each; so does a single pair whose OUT is an
existing folder.

:func:`add_align_command` registers the sub-command; :func:`run_align` runs it and raises
:class:`~unitsel.errors.UnitselError` for the user's mistakes (the ``corpus-tools`` main prints
the message as one line and exits 2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from unitsel.errors import UnitselError

_SUFFIXES = {".textgrid": "textgrid", ".json": "json", ".lab": "htk", ".align": "grid"}


def add_align_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``align`` to a ``corpus-tools`` sub-parser set; returns its parser."""
    p = subparsers.add_parser(
        "align",
        help="time-align transcripts to recordings (TextGrid out)",
        description="Time-align each transcript to the speech of its recording. English: "
        "PocketSphinx's en-us model with our pronunciations (a long recording in chunks). "
        "Otherwise espeak-ng speaks the transcript, dynamic time warping carries its unit "
        "boundaries onto the recording, and unit models trained on the recordings refine "
        "them. Pauses between words are found from the audio. Writes words and "
        "phones tiers in unitsel's unit inventory. Several MEDIA TRANSCRIPT pairs (one "
        "speaker) are aligned together, which adapts better; OUT is then a folder.",
    )
    p.add_argument("pairs", nargs="+", metavar="MEDIA TRANSCRIPT",
                   help="a recording (wav or video with audio) and its transcript (a text "
                   "file, or the text itself); repeat for more recordings")
    p.add_argument("--lang", required=True, choices=("zh", "en"),
                   help="language of the speech")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="alignment file to write (.TextGrid, .json, .lab or .align), or a folder")
    p.add_argument("--zed", action="store_true",
                   help="English: GRID's letter words: every one-letter word is a letter name "
                   "('a' too, not the article) and 'z' is said 'zed' (British, as in GRID)")
    p.add_argument("--no-adapt", action="store_true",
                   help="skip the speaker adaptation (stage 2) after the DTW: the DTW "
                   "alignment only")
    p.set_defaults(run=run_align, command="align")
    return p


def _pairs(arguments: list[str]) -> list[tuple[str, str]]:
    if len(arguments) % 2:
        raise UnitselError(
            f"give MEDIA TRANSCRIPT pairs: got {len(arguments)} argument(s), the last "
            f"({arguments[-1]!r}) has no partner; quote a transcript that is text, e.g. "
            "corpus-tools align talk.mp4 \"Hello world.\" --lang en -o talk.TextGrid")
    return [(arguments[i], arguments[i + 1]) for i in range(0, len(arguments), 2)]


def _output_paths(pairs: list[tuple[str, str]], output: Path) -> list[Path]:
    """Where each pair's alignment goes."""
    if len(pairs) > 1 or output.is_dir():
        if output.exists() and not output.is_dir():
            raise UnitselError(f"{output}: with several recordings -o must be a folder, and "
                               "this is a file")
        stems = [Path(media).stem for media, _ in pairs]
        clashes = sorted({s for s in stems if stems.count(s) > 1})
        if clashes:
            raise UnitselError(f"several recordings are called {clashes[0]!r}; their "
                               "alignments would overwrite each other in "
                               f"{output}: align them separately")
        return [output / f"{stem}.TextGrid" for stem in stems]
    if not output.suffix:
        output = output.with_name(output.name + ".TextGrid")
    elif output.suffix.lower() not in _SUFFIXES:
        raise UnitselError(f"{output}: unknown alignment suffix {output.suffix!r}; give one "
                           f"of .TextGrid, .json, .lab or .align (none: .TextGrid)")
    return [output]


def run_align(args: argparse.Namespace) -> int:
    """Run ``corpus-tools align`` (see the module docstring); 0 on success.

    Raises
    ------
    UnitselError
        For bad arguments, an unreadable or silent recording, a transcript that cannot be read,
        pronounced or fitted to its recording, or an output that cannot be written.
    """
    from corpus_tools.aligner import align_many
    from unitsel.alignment import write_alignment
    from unitsel.text.english import GRID_LETTER_NAMES

    pairs = _pairs(list(args.pairs))
    outputs = _output_paths(pairs, Path(args.output))
    letter_names = GRID_LETTER_NAMES if args.zed else None
    if args.zed and args.lang != "en":
        raise UnitselError("--zed is about English letter names; leave it out for --lang zh")
    for out in outputs:  # the output (a folder for several) is made in a folder that exists
        folder = out.parent.parent if len(pairs) > 1 else out.parent
        if not folder.is_dir():
            raise UnitselError(f"{folder}: no such folder for the output "
                               f"{out.parent.name if len(pairs) > 1 else out.name}")
        out.parent.mkdir(exist_ok=True)
    utterances = align_many(pairs, args.lang, letter_names=letter_names,
                            adapt=not args.no_adapt, notes=lambda n, message: print(
                                f"corpus-tools align: note: {pairs[n][0]}: {message}",
                                file=sys.stderr))
    for (media, _), utterance, out in zip(pairs, utterances, outputs, strict=True):
        write_alignment(utterance, out, _SUFFIXES[out.suffix.lower()])
        spoken = [u for u in utterance.units if u.label != "sil"]
        print(f"wrote {out}: {len(utterance.units)} units, {len(utterance.words)} words, "
              f"speech {spoken[0].start:.2f}-{spoken[-1].end:.2f} s of {utterance.end:.2f} s "
              f"({media})", file=sys.stdout)
    return 0


__all__ = ["add_align_command", "run_align"]
