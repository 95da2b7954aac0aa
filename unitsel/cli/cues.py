"""The ``--cues FILE`` / ``--cues-format NAME`` options of the commands that synthesise.

::

    add_cue_arguments(parser)                 # when building the subcommand
    check_requested_cues(args)                # with the other options, before any work
    write_requested_cues(args, result.cues)   # after the synthesis

The formats themselves are :mod:`unitsel.export`'s.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from unitsel.errors import UnitselError
from unitsel.export import (
    MouthTrack,
    exporter_for_path,
    exporter_names,
    get_exporter,
    known_formats,
)


def add_cue_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--cues FILE`` (repeatable) and ``--cues-format NAME`` to a subcommand."""
    group = parser.add_argument_group("mouth cues and lip parameters")
    group.add_argument(
        "--cues", metavar="FILE", action="append", default=None,
        help="also write the mouth timeline/parameters to FILE, in the format its suffix "
        "names (repeat for several files): " + known_formats(),
    )
    group.add_argument(
        "--cues-format", metavar="NAME", default=None,
        help=f"format of the --cues file when its suffix does not say: "
        f"{', '.join(exporter_names())}",
    )


def check_requested_cues(args: argparse.Namespace) -> list:
    """The exporters of the ``--cues`` files, every option and output path checked before any
    work (an unknown suffix or format, a folder, a missing folder); raises ``UnitselError``."""
    from unitsel.files import check_output_file

    paths = getattr(args, "cues", None) or []
    fmt = getattr(args, "cues_format", None)
    if fmt is not None and not paths:
        raise UnitselError("--cues-format needs a --cues FILE to write")
    if fmt is not None and len(paths) > 1:
        raise UnitselError("--cues-format applies to one --cues file; with several, let each "
                           "file's suffix name its format")
    exporters = [get_exporter(fmt) if fmt is not None else exporter_for_path(p) for p in paths]
    for path in paths:
        check_output_file(path, "cues")
    return exporters


def write_requested_cues(args: argparse.Namespace, track: MouthTrack, *,
                         sound_file: str | os.PathLike | None = None) -> list[Path]:
    """Write the files asked for by :func:`add_cue_arguments` options.

    ``sound_file`` defaults to ``args.audio`` when the subcommand has that option.

    Returns
    -------
    list of Path
        The files written (empty without ``--cues``).

    Raises
    ------
    UnitselError
        For ``--cues-format`` without ``--cues`` or with several ``--cues``, an unknown format
        or suffix, or a file that cannot be written.
    """
    paths = getattr(args, "cues", None) or []
    exporters = check_requested_cues(args)
    if sound_file is None:
        sound_file = getattr(args, "audio", None)
    for exporter, path in zip(exporters, paths, strict=True):
        exporter.export(track, path, sound_file=sound_file)
    return [Path(p) for p in paths]


__all__ = ["add_cue_arguments", "check_requested_cues", "write_requested_cues"]
