"""The seed's static viseme ids per cue, as CSV (DESIGN.md §3).

One row per cue of the track::

    start,end,label,viseme,viseme_name,classes
    0.000,0.250,sil,0,neutral,seed-zh
    0.250,0.325,n,3,d t n l,seed-zh

``viseme`` is the seed's Mandarin static class (0–19, DESIGN.md §3 table) for ``zh``. English
has no seed classes: its rows carry our English class ids (Jeffers & Barley's 11 classes plus 0
for silence, ``unitsel.text.inventory``), and the ``classes`` column says which scheme a
row uses (``seed-zh`` or ``jeffers-barley-en``) so that nobody reads an English id as a
Mandarin one. Times are seconds with three decimals, exactly the cues' (no shape mapping, no
merging).
"""

from __future__ import annotations

import csv
import io
import os

from unitsel.export.base import Exporter
from unitsel.export.options import CueOptions
from unitsel.export.track import MouthTrack
from unitsel.text.inventory import get_language

#: The value of the ``classes`` column per language.
CLASS_SCHEMES = {"zh": "seed-zh", "en": "jeffers-barley-en"}

COLUMNS = ("start", "end", "label", "viseme", "viseme_name", "classes")


class SeedVisemesExporter(Exporter):
    name = "seed-visemes"
    suffix = ".visemes.csv"
    description = ("CSV of start, end, unit, static viseme id per cue (the seed's 0-19 "
                   "Mandarin classes; English: our Jeffers-Barley ids)")

    def to_text(self, track: MouthTrack, *, sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> str:
        names = get_language(track.language).viseme_names
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(COLUMNS)
        scheme = CLASS_SCHEMES[track.language]
        for cue in track.cues:
            writer.writerow((f"{cue.start:.3f}", f"{cue.end:.3f}", cue.label, int(cue.viseme),
                             names[int(cue.viseme)], scheme))
        return out.getvalue()
