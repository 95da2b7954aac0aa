"""Exports of a synthesis's mouth: cue timelines, lip parameters, MPEG-4 FAPs (DESIGN.md §1, §11).

One module per format, each an :class:`~unitsel.export.base.Exporter` reading a
:class:`~unitsel.export.track.MouthTrack`:

=============  ================  ===========================================================
name           suffix            module
=============  ================  ===========================================================
rhubarb-tsv    ``.tsv``          :mod:`~unitsel.export.rhubarb_tsv` (Rhubarb Lip Sync TSV)
rhubarb-json   ``.json``         :mod:`~unitsel.export.rhubarb_json` (Rhubarb JSON)
rhubarb-xml    ``.xml``          :mod:`~unitsel.export.rhubarb_xml` (Rhubarb XML)
moho-dat       ``.dat``          :mod:`~unitsel.export.moho_dat` (Moho switch data)
opentoonz-dat  ``.dat``          :mod:`~unitsel.export.moho_dat` (Preston Blair names)
seed-visemes   ``.visemes.csv``  :mod:`~unitsel.export.seed_visemes` (static viseme ids)
lip-csv        ``.lips.csv``     :mod:`~unitsel.export.lip_csv` (per-frame lips, landmarks)
fap            ``.fap``          :mod:`~unitsel.export.fap` (MPEG-4 mouth FAPs)
=============  ================  ===========================================================

The Rhubarb-style formats share the unit → mouth-shape map of
:mod:`~unitsel.export.rhubarb_shapes`. :func:`export_cues` picks a format by name or by the
file's suffix (the longest that matches; ``.dat`` means ``moho-dat``). Adding a format is adding
one module and listing an instance in :data:`EXPORTERS`.

The user's choices (Rhubarb's ``--extendedShapes``, ``--datFrameRate``, ``--datUsePrestonBlair``)
are a :class:`~unitsel.export.options.CueOptions`. Where the text goes (``-`` for stdout, a FIFO
or device written in place, a regular file atomically) is :mod:`~unitsel.export.output`'s.
The command-line options (``--cues FILE``, ``--cues-format NAME``, ``--extended-shapes``, ...)
live in :mod:`unitsel.cli.cues`.
"""

from __future__ import annotations

import os
from pathlib import Path

from unitsel.errors import UnitselError
from unitsel.export.base import Exporter, check_track, write_atomic
from unitsel.export.cues import cues_from_utterance, frame_cues
from unitsel.export.fap import FapExporter
from unitsel.export.lip_csv import LipCsvExporter
from unitsel.export.moho_dat import MohoDatExporter, OpenToonzDatExporter
from unitsel.export.options import CueOptions
from unitsel.export.output import check_output_path, is_stdout, write_output
from unitsel.export.rhubarb_json import RhubarbJsonExporter
from unitsel.export.rhubarb_tsv import RhubarbTsvExporter
from unitsel.export.rhubarb_xml import RhubarbXmlExporter
from unitsel.export.seed_visemes import SeedVisemesExporter
from unitsel.export.track import MouthCue, MouthTrack

#: Every known format by name, in the order listed to users.
EXPORTERS: dict[str, Exporter] = {
    e.name: e
    for e in (RhubarbTsvExporter(), RhubarbJsonExporter(), RhubarbXmlExporter(),
              MohoDatExporter(), OpenToonzDatExporter(), SeedVisemesExporter(),
              LipCsvExporter(), FapExporter())
}


def exporter_names() -> list[str]:
    """Names of the known formats."""
    return list(EXPORTERS)


def known_formats() -> str:
    """The known formats with their suffixes, for messages and help texts."""
    return "; ".join(f"{e.name} ({e.suffix})" for e in EXPORTERS.values())


def get_exporter(name: str) -> Exporter:
    """The format called ``name`` (case-insensitive).

    Raises
    ------
    UnitselError
        For an unknown name, listing the known formats.
    """
    exporter = EXPORTERS.get(name.strip().lower())
    if exporter is None:
        raise UnitselError(f"unknown cue format {name!r}; known formats: {known_formats()}")
    return exporter


def exporter_for_path(path: str | os.PathLike) -> Exporter:
    """The format whose suffix ends ``path``'s name (the longest match; first listed on a tie).

    Raises
    ------
    UnitselError
        When no suffix matches, listing the known formats.
    """
    if is_stdout(path):
        raise UnitselError(f"-: standard output has no suffix to tell the cue format; name it "
                           f"(--cues-format): {known_formats()}")
    name = Path(path).name.lower()
    matches = [e for e in EXPORTERS.values() if name.endswith(e.suffix)]
    if not matches:
        raise UnitselError(f"{path}: cannot tell the cue format from the file name; use one of "
                           f"the suffixes or name the format: {known_formats()}")
    longest = max(len(e.suffix) for e in matches)
    return next(e for e in matches if len(e.suffix) == longest)


def export_cues(track: MouthTrack, path: str | os.PathLike, format: str | None = None, *,
                sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> Path:
    """Write ``track`` to ``path`` in ``format`` (a name from :func:`exporter_names`), else in
    the format of the file's suffix (``-``, stdout, needs ``format``); a regular file
    atomically.

    Parameters
    ----------
    track : MouthTrack
    path : str or PathLike
    format : str, optional
    sound_file : str or PathLike, optional
        The audio the cues belong to (recorded by the Rhubarb JSON/XML metadata, names the FAP
        header).
    options : CueOptions, optional
        Extended shapes and .dat settings (default Rhubarb's: GHX; the track's frame rate).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    UnitselError
        For an unknown format or suffix (listing the known formats), a malformed track, or a
        file that cannot be written.
    """
    exporter = get_exporter(format) if format is not None else exporter_for_path(path)
    exporter.export(track, path, sound_file=sound_file, options=options)
    return Path(path)


__all__ = [
    "EXPORTERS",
    "CueOptions",
    "Exporter",
    "MouthCue",
    "MouthTrack",
    "check_output_path",
    "check_track",
    "cues_from_utterance",
    "export_cues",
    "exporter_for_path",
    "exporter_names",
    "frame_cues",
    "get_exporter",
    "is_stdout",
    "known_formats",
    "write_atomic",
    "write_output",
]
