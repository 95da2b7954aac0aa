"""Rhubarb Lip Sync's tab-separated mouth cues (``rhubarb --exportFormat tsv``).

Checked against ``rhubarb/src/exporters/tsv-exporter.cpp`` and the "Tab-separated values"
section of Rhubarb's ``README.adoc`` (DanielSWolf/rhubarb-lip-sync): one line per cue, its start
in seconds with two decimals, a tab, the shape; then one last line with the end of the recording
and the idle shape (X, or A without extended shapes)::

    0.00	X
    0.05	D
    0.27	C
    0.43	X
    0.47	X

Shapes come from :mod:`unitsel.export.rhubarb_shapes` (DESIGN.md §1).
"""

from __future__ import annotations

import os

from unitsel.export.base import Exporter
from unitsel.export.options import CueOptions
from unitsel.export.rhubarb_shapes import format_centiseconds, rhubarb_cues, to_shape_set
from unitsel.export.track import MouthTrack


class RhubarbTsvExporter(Exporter):
    name = "rhubarb-tsv"
    suffix = ".tsv"
    description = "Rhubarb Lip Sync TSV mouth cues (time<TAB>shape), for game engines and scripts"

    def to_text(self, track: MouthTrack, *, sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> str:
        options = options or CueOptions()
        cues = rhubarb_cues(track, options)
        lines = [f"{format_centiseconds(c.start)}\t{c.shape}" for c in cues]
        idle = to_shape_set("X", options.extended_shapes)
        lines.append(f"{format_centiseconds(cues[-1].end)}\t{idle}")
        return "\n".join(lines) + "\n"
