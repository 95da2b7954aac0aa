"""The cue-file options of the commands that synthesise: ``--cues FILE``, ``--cues-format NAME``
and Rhubarb's ``--extended-shapes``, ``--dat-frame-rate``, ``--dat-preston-blair``.

::

    add_cue_arguments(parser)                 # when building the subcommand
    check_cue_arguments(args)                 # with the other checks, before any work
    write_requested_cues(args, result.cues)   # after the synthesis

``--cues -`` writes to standard output (the format named by ``--cues-format``); a FIFO, a
device or a symlink is written in place (:mod:`unitsel.export.output`). The formats themselves
are :mod:`unitsel.export`'s.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from unitsel.errors import UnitselError
from unitsel.export import (
    CueOptions,
    Exporter,
    MouthTrack,
    check_output_path,
    exporter_for_path,
    exporter_names,
    get_exporter,
    is_stdout,
    known_formats,
)
from unitsel.export.options import EXTENDED_SHAPES

_DAT_FORMATS = ("moho-dat", "opentoonz-dat")


def add_cue_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the cue-file options (module docstring) to a subcommand."""
    group = parser.add_argument_group("mouth cues and lip parameters")
    group.add_argument(
        "--cues", metavar="FILE", action="append", default=None,
        help="also write the mouth timeline/parameters to FILE, in the format its suffix "
        "names (repeat for several files; '-' for stdout, with --cues-format): "
        + known_formats(),
    )
    group.add_argument(
        "--cues-format", metavar="NAME", default=None,
        help=f"format of the --cues file when its suffix does not say: "
        f"{', '.join(exporter_names())}",
    )
    group.add_argument(
        "--extended-shapes", metavar="SHAPES", default=EXTENDED_SHAPES,
        help="which of Rhubarb's optional mouth shapes G, H, X the Rhubarb and .dat cues use "
        f"(as Rhubarb's --extendedShapes; default {EXTENDED_SHAPES}; \"\" for the six basic "
        "shapes A-F only)",
    )
    group.add_argument(
        "--dat-frame-rate", metavar="FPS", type=float, default=None,
        help="frame rate of .dat keys (Rhubarb's --datFrameRate; default: the video's)",
    )
    group.add_argument(
        "--dat-preston-blair", action="store_true",
        help="write Preston Blair shape names (MBP, etc, E, AI, O, U, FV, L, rest) in .dat "
        "cues, as OpenToonz needs (Rhubarb's --datUsePrestonBlair)",
    )


def cue_options(args: argparse.Namespace) -> CueOptions:
    """The :class:`~unitsel.export.options.CueOptions` of ``args`` (checked)."""
    return CueOptions(
        extended_shapes=getattr(args, "extended_shapes", EXTENDED_SHAPES),
        dat_frame_rate=getattr(args, "dat_frame_rate", None),
        dat_preston_blair=getattr(args, "dat_preston_blair", False),
    )


def check_cue_arguments(args: argparse.Namespace) -> list[tuple[Exporter, str]]:
    """Check the cue options of ``args`` without writing anything: call it before any work.

    Returns
    -------
    list of (Exporter, str)
        The format and path of each ``--cues`` file.

    Raises
    ------
    UnitselError
        For ``--cues-format`` without ``--cues`` or with several ``--cues``, an unknown format
        or suffix, ``-`` more than once or without a format, a folder that does not exist, a
        cue file that is the video, a bad ``--extended-shapes`` or ``--dat-frame-rate``, or
        .dat options without a .dat file.
    """
    paths = [os.fspath(p) for p in (getattr(args, "cues", None) or [])]
    fmt = getattr(args, "cues_format", None)
    if fmt is not None and not paths:
        raise UnitselError("--cues-format needs a --cues FILE to write")
    if fmt is not None and len(paths) > 1:
        raise UnitselError("--cues-format applies to one --cues file; with several, let each "
                           "file's suffix name its format")
    if sum(is_stdout(p) for p in paths) > 1:
        raise UnitselError("--cues - (stdout) can be given once; write the other cues to files")
    targets = [(get_exporter(fmt) if fmt is not None else exporter_for_path(p), p)
               for p in paths]
    video = getattr(args, "output", None)
    if video and is_stdout(video) and any(is_stdout(p) for p in paths):
        raise UnitselError("-o - and --cues - both write to standard output; send one of them "
                           "to a file")
    for _, path in targets:
        check_output_path(path, "cues")
        if video and not is_stdout(path) and _same_file(path, video):
            raise UnitselError(f"{path}: this is the video's -o path too; give the cues "
                               "another file name")
    options = cue_options(args)
    names = {exporter.name for exporter, _ in targets}
    for flag, given in (("--dat-frame-rate", options.dat_frame_rate is not None),
                        ("--dat-preston-blair", options.dat_preston_blair)):
        if given and not names & set(_DAT_FORMATS):
            raise UnitselError(f"{flag} applies to .dat cues: add --cues FILE.dat (or "
                               "--cues-format moho-dat)")
    return targets


def _same_file(a: str, b: str) -> bool:
    return os.path.realpath(a) == os.path.realpath(b)


def write_requested_cues(args: argparse.Namespace, track: MouthTrack, *,
                         sound_file: str | os.PathLike | None = None) -> list[Path]:
    """Write the files asked for by :func:`add_cue_arguments` options.

    ``sound_file`` (recorded in Rhubarb JSON/XML ``soundFile``) defaults to ``args.audio``;
    ``synth`` and ``say`` pass the audio given, else the video written when it has sound (the
    mp4 carries it).

    Returns
    -------
    list of Path
        The files written (empty without ``--cues``; ``-`` for stdout).

    Raises
    ------
    UnitselError
        As :func:`check_cue_arguments`, or for a file that cannot be written.
    """
    targets = check_cue_arguments(args)
    options = cue_options(args)
    if sound_file is None:
        sound_file = getattr(args, "audio", None)
    for exporter, path in targets:
        exporter.export(track, path, sound_file=sound_file, options=options)
    return [Path(p) for _, p in targets]


__all__ = ["add_cue_arguments", "check_cue_arguments", "cue_options",
           "write_requested_cues"]
