"""Rhubarb Lip Sync's JSON mouth cues (``rhubarb --exportFormat json``).

Checked against ``rhubarb/src/exporters/json-exporter.cpp`` and the "JSON format" section of
Rhubarb's ``README.adoc`` (DanielSWolf/rhubarb-lip-sync)::

    {
      "metadata": {
        "soundFile": "C:\\\\Users\\\\Daniel\\\\Desktop\\\\av\\\\hi\\\\hi.wav",
        "duration": 0.47
      },
      "mouthCues": [
        { "start": 0.00, "end": 0.05, "value": "X" },
        { "start": 0.05, "end": 0.27, "value": "D" }
      ]
    }

``soundFile`` is the absolute path of the audio: the commands give the audio file the user
gave, else the written mp4 (which carries the sound), empty without sound. ``duration`` is the
video's length (:attr:`~unitsel.export.track.MouthTrack.media_duration`) truncated to 0.01 s, as
Rhubarb's is its recording's; each cue's end is the next cue's start, the first starts at 0 and
the last ends at ``duration``. Like Rhubarb we write the text by hand to keep
its layout (times with two decimals, one cue per line). Shapes come from
:mod:`unitsel.export.rhubarb_shapes` (DESIGN.md §1).
"""

from __future__ import annotations

import json
import os

from unitsel.export.base import Exporter
from unitsel.export.options import CueOptions
from unitsel.export.rhubarb_shapes import format_centiseconds, rhubarb_cues
from unitsel.export.track import MouthTrack


def sound_file_path(sound_file: str | os.PathLike | None) -> str:
    """The absolute path Rhubarb records as ``soundFile`` ("" without audio)."""
    return "" if sound_file is None else os.path.abspath(os.fspath(sound_file))


class RhubarbJsonExporter(Exporter):
    name = "rhubarb-json"
    suffix = ".json"
    description = "Rhubarb Lip Sync JSON mouth cues ({metadata, mouthCues}), for web and games"

    def to_text(self, track: MouthTrack, *, sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> str:
        cues = rhubarb_cues(track, options)
        sound = json.dumps(sound_file_path(sound_file), ensure_ascii=False)
        rows = ",\n".join(
            f'    {{ "start": {format_centiseconds(c.start)}, "end": '
            f'{format_centiseconds(c.end)}, "value": "{c.shape}" }}'
            for c in cues
        )
        return (
            "{\n"
            '  "metadata": {\n'
            f'    "soundFile": {sound},\n'
            f'    "duration": {format_centiseconds(cues[-1].end)}\n'
            "  },\n"
            '  "mouthCues": [\n'
            f"{rows}\n"
            "  ]\n"
            "}\n"
        )
