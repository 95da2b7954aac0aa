"""Rhubarb Lip Sync's XML mouth cues (``rhubarb --exportFormat xml``).

Checked against ``rhubarb/src/exporters/xml-exporter.cpp`` (a Boost property tree under
``rhubarbResult``, written with two-space indentation) and the "XML format" section of Rhubarb's
``README.adoc`` (DanielSWolf/rhubarb-lip-sync)::

    <?xml version="1.0" encoding="utf-8"?>
    <rhubarbResult>
      <metadata>
        <soundFile>C:\\Users\\Daniel\\Desktop\\av\\hi\\hi.wav</soundFile>
        <duration>0.47</duration>
      </metadata>
      <mouthCues>
        <mouthCue start="0.00" end="0.05">X</mouthCue>
        <mouthCue start="0.05" end="0.27">D</mouthCue>
      </mouthCues>
    </rhubarbResult>

The root element is ``rhubarbResult`` (the name Rhubarb writes; readers look for it). Metadata
and times as in :mod:`unitsel.export.rhubarb_json`; shapes from
:mod:`unitsel.export.rhubarb_shapes` (DESIGN.md §1).
"""

from __future__ import annotations

import os

from unitsel.export.base import Exporter
from unitsel.export.options import CueOptions
from unitsel.export.rhubarb_json import sound_file_path
from unitsel.export.rhubarb_shapes import format_centiseconds, rhubarb_cues
from unitsel.export.track import MouthTrack


class RhubarbXmlExporter(Exporter):
    name = "rhubarb-xml"
    suffix = ".xml"
    description = "Rhubarb Lip Sync XML mouth cues (<rhubarbResult>), for tools that read XML"

    def to_text(self, track: MouthTrack, *, sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> str:
        # lazy: xml.sax.saxutils imports urllib, http and email (~0.1 s for every command)
        from xml.sax.saxutils import escape, quoteattr

        cues = rhubarb_cues(track, options)
        lines = [
            '<?xml version="1.0" encoding="utf-8"?>',
            "<rhubarbResult>",
            "  <metadata>",
            f"    <soundFile>{escape(sound_file_path(sound_file))}</soundFile>",
            f"    <duration>{format_centiseconds(cues[-1].end)}</duration>",
            "  </metadata>",
            "  <mouthCues>",
            *(f"    <mouthCue start={quoteattr(format_centiseconds(c.start))} "
              f"end={quoteattr(format_centiseconds(c.end))}>{c.shape}</mouthCue>" for c in cues),
            "  </mouthCues>",
            "</rhubarbResult>",
        ]
        return "\n".join(lines) + "\n"
