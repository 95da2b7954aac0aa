"""Moho / OpenToonz switch data (``rhubarb --exportFormat dat``).

Checked against ``rhubarb/src/exporters/dat-exporter.cpp`` and the "Moho and OpenToonz" part of
Rhubarb's ``README.adoc`` (DanielSWolf/rhubarb-lip-sync): a ``MohoSwitch1`` line, then
``frame shape`` lines where each key switches the mouth layer to ``shape`` from that frame on;
frames are numbered from 1 (Rhubarb: ``1 + int(fps * time)``); the last line switches to the
idle shape after the end of the speech. For example::

    MohoSwitch1
    1 X
    3 D
    8 C
    12 X

The frame rate is :attr:`CueOptions.dat_frame_rate` (``--dat-frame-rate``, Rhubarb's
``--datFrameRate``); by default the track's, so a key falls on the frame of our rendered video
that shows the shape (Rhubarb, which makes no video, defaults to 24). Frame numbers and the
closing line follow Rhubarb (``1 + int(rate * t)``; the last key one frame later when it would
share a frame), with 1e-6 of slack before the truncation where Rhubarb has none (its ``25 * 1.16
= 28.999999999999996`` puts a key one frame early). Each frame shows the shape that covers most
of its time (ties: the earlier), so a shape shorter than a frame may not appear; Rhubarb instead
keeps whichever cue starts first in a frame — for cues that start and end on frame boundaries
both give the same file. Shapes are limited to :attr:`CueOptions.extended_shapes` (``--extended-
shapes``) like the other Rhubarb formats. Shape names are Rhubarb's letters (Moho); ``opentoonz-
dat``, or moho-dat with :attr:`CueOptions.dat_preston_blair` (``--dat-preston-blair``, Rhubarb's
``--datUsePrestonBlair``), writes the Preston Blair names (MBP, etc, E, AI, O, U, FV, L, rest),
which OpenToonz needs.
Shapes come from :mod:`unitsel.export.rhubarb_shapes` (DESIGN.md §1).
"""

from __future__ import annotations

import math
import os

from unitsel.export.base import Exporter
from unitsel.export.options import CueOptions
from unitsel.export.rhubarb_shapes import (
    PRESTON_BLAIR_NAMES,
    ShapeCue,
    shape_timeline,
    to_shape_set,
)
from unitsel.export.track import MouthTrack

_EPS = 1e-6


def frame_shapes(timeline: list[ShapeCue], fps: float) -> list[str]:
    """The shape each frame ``[i / fps, (i + 1) / fps)`` shows: the one covering most of it."""
    end = timeline[-1].end
    n_frames = max(0, math.ceil(end * fps - _EPS))
    shapes: list[str] = []
    k = 0
    for i in range(n_frames):
        lo, hi = i / fps, min((i + 1) / fps, end)
        while k < len(timeline) - 1 and timeline[k].end <= lo + _EPS:
            k += 1
        best, best_overlap = timeline[k].shape, -1.0
        j = k
        while j < len(timeline) and timeline[j].start < hi - _EPS:
            overlap = min(hi, timeline[j].end) - max(lo, timeline[j].start)
            if overlap > best_overlap + _EPS:
                best, best_overlap = timeline[j].shape, overlap
            j += 1
        shapes.append(best)
    return shapes


def switch_keys(track: MouthTrack, options: CueOptions | None = None) -> list[tuple[int, str]]:
    """``(frame, shape)`` keys, frames from 1, ending with the idle shape after the speech."""
    options = options or CueOptions()
    rate = options.dat_frame_rate or float(track.fps)
    timeline = shape_timeline(track, options.extended_shapes, track.media_duration)
    keys: list[tuple[int, str]] = []
    for i, shape in enumerate(frame_shapes(timeline, rate)):
        if not keys or keys[-1][1] != shape:
            keys.append((i + 1, shape))
    last = 1 + math.floor(rate * timeline[-1].end + _EPS)
    if keys and last <= keys[-1][0]:
        last = keys[-1][0] + 1
    keys.append((last, to_shape_set("X", options.extended_shapes)))
    return keys


class MohoDatExporter(Exporter):
    name = "moho-dat"
    suffix = ".dat"
    description = "Moho switch data (MohoSwitch1, frame shape), shapes A-H and X"
    shape_names: dict[str, str] | None = None

    def to_text(self, track: MouthTrack, *, sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> str:
        options = options or CueOptions()
        names = self.shape_names or (PRESTON_BLAIR_NAMES if options.dat_preston_blair else {})
        lines = ["MohoSwitch1"]
        lines += [f"{frame} {names.get(shape, shape)}"
                  for frame, shape in switch_keys(track, options)]
        return "\n".join(lines) + "\n"


class OpenToonzDatExporter(MohoDatExporter):
    name = "opentoonz-dat"
    suffix = ".dat"
    description = "Moho/OpenToonz switch data with Preston Blair shape names (MBP, etc, AI, ...)"
    shape_names = PRESTON_BLAIR_NAMES
