"""Per-frame lip parameters and mouth landmarks, as CSV (DESIGN.md §1, §6).

One row per output frame::

    frame,time,outer_height,inner_height,width,x48,y48,x49,y49,...,x67,y67

``frame`` counts from 0, ``time`` is ``frame / fps`` seconds; the lip measures and the 20 mouth
landmarks (dlib points 48–67) are in canonical units: inter-ocular distance 1, origin midway
between the eyes, x towards the subject's left eye, y down (``unitsel.face.canonical``). Values
have six decimals; a missing value (NaN) is an empty field.
"""

from __future__ import annotations

import os

import numpy as np

from unitsel.export.base import Exporter
from unitsel.export.options import CueOptions
from unitsel.export.track import MouthTrack
from unitsel.face.canonical import LIP_COLUMNS

MOUTH_POINTS = tuple(range(48, 68))
COLUMNS = ("frame", "time", *LIP_COLUMNS,
           *(f"{axis}{p}" for p in MOUTH_POINTS for axis in ("x", "y")))


def _value(v: float) -> str:
    return f"{v:.6f}" if np.isfinite(v) else ""


class LipCsvExporter(Exporter):
    name = "lip-csv"
    suffix = ".lips.csv"
    description = ("CSV per frame: outer/inner lip height, width and mouth landmarks 48-67 "
                   "(canonical units)")

    def to_text(self, track: MouthTrack, *, sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> str:
        lips = np.asarray(track.lips, dtype=np.float64)
        mouth = np.asarray(track.mouth, dtype=np.float64).reshape(track.n_frames, 40)
        rows = [",".join(COLUMNS)]
        for i in range(track.n_frames):
            values = (*lips[i], *mouth[i])
            rows.append(f"{i},{i / track.fps:.6f}," + ",".join(map(_value, values)))
        return "\n".join(rows) + "\n"
