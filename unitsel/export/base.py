"""The one interface every mouth-cue, lip-parameter and FAP exporter implements (DESIGN.md §1, §11).

Like Rhubarb Lip Sync's ``rhubarb/src/exporters/`` (an ``Exporter`` with one
``exportAnimation(input, stream)`` per format), each format here is one small module with an
:class:`Exporter` subclass whose :meth:`Exporter.to_text` turns a
:class:`~unitsel.export.track.MouthTrack` into the file's text; :meth:`Exporter.export` checks
the track and writes that text (:func:`unitsel.export.output.write_output`: ``-`` is stdout, a
FIFO or device is written in place, a regular file atomically). The user's choices (extended
shapes, .dat frame rate and names) arrive as :class:`~unitsel.export.options.CueOptions`.
Adding a format is adding one module and listing an instance in ``unitsel.export.EXPORTERS``.
"""

from __future__ import annotations

import math
import os
from abc import ABC, abstractmethod

import numpy as np

from unitsel.errors import UnitselError
from unitsel.export.options import CueOptions
from unitsel.export.output import check_output_path, write_output
from unitsel.export.track import MouthTrack
from unitsel.text.inventory import LANGUAGES

#: Slack (seconds) when checking that cues are sorted and do not overlap.
TIME_TOLERANCE = 1e-6


class Exporter(ABC):
    """A file format for the mouth of one synthesised utterance.

    Attributes
    ----------
    name : str
        Short name used by ``--cues-format`` (``rhubarb-json``, ``fap``, ...).
    suffix : str
        File name ending this format claims (lower case, with the dot; may have two parts, like
        ``.lips.csv``). :func:`unitsel.export.export_cues` picks the format by it.
    description : str
        One line for people: what the file is and which tools read it.
    """

    name: str
    suffix: str
    description: str

    @abstractmethod
    def to_text(self, track: MouthTrack, *, sound_file: str | os.PathLike | None = None,
                options: CueOptions | None = None) -> str:
        """The file's content for ``track`` (already checked by :func:`check_track`)."""

    def export(self, track: MouthTrack, path: str | os.PathLike, *,
               sound_file: str | os.PathLike | None = None,
               options: CueOptions | None = None) -> None:
        """Check ``track`` and write it to ``path``.

        Parameters
        ----------
        track : MouthTrack
        path : str or PathLike
            The file to write (a regular file is replaced atomically; its folder must exist),
            ``-`` for stdout, or a FIFO / device / symlink, written in place.
        sound_file : str or PathLike, optional
            The audio the cues belong to; formats with metadata (Rhubarb JSON/XML) record it.
        options : CueOptions, optional
            Extended shapes and .dat settings (default: Rhubarb's defaults).

        Raises
        ------
        UnitselError
            For a malformed track or a path that cannot be written; the message names the cue,
            frame or file at fault.
        """
        check_track(track)
        check_output_path(path, "cues")
        write_output(path, self.to_text(track, sound_file=sound_file,
                                        options=options or CueOptions()), "cues")


def check_track(track: MouthTrack) -> None:
    """Check the :class:`MouthTrack` contract.

    Known language, positive finite frame rate, ``mouth`` (F, 20, 2) and ``lips`` (F, 3) with the
    same F, cues with finite times, ``end >= start >= 0``, in time order without overlaps, and
    viseme ids of the language. Gaps between cues are allowed (exporters that need a full
    timeline fill them with silence).

    Raises
    ------
    UnitselError
        Naming the cue (1-based) or the array at fault.
    """
    if track.language not in LANGUAGES:
        raise UnitselError(f"mouth track: unknown language {track.language!r}; use one of "
                           f"{', '.join(LANGUAGES)}")
    try:
        fps = float(track.fps)
    except (TypeError, ValueError):
        fps = math.nan
    if not (math.isfinite(fps) and fps > 0):
        raise UnitselError(f"mouth track: the frame rate must be a positive number, "
                           f"got {track.fps!r}")
    mouth = np.asarray(track.mouth)
    lips = np.asarray(track.lips)
    if mouth.ndim != 3 or mouth.shape[1:] != (20, 2):
        raise UnitselError(f"mouth track: mouth landmarks must have shape (F, 20, 2) "
                           f"(points 48–67 per frame), got {mouth.shape}")
    if lips.ndim != 2 or lips.shape[1] != 3:
        raise UnitselError(f"mouth track: lips must have shape (F, 3) (outer height, inner "
                           f"height, width), got {lips.shape}")
    if mouth.shape[0] != lips.shape[0]:
        raise UnitselError(f"mouth track: {mouth.shape[0]} frames of mouth landmarks but "
                           f"{lips.shape[0]} frames of lip measures")
    n_visemes = len(LANGUAGES[track.language].viseme_names)
    previous = None
    for n, cue in enumerate(track.cues, start=1):
        where = f"mouth track: cue {n} ({cue.label!r}, {cue.start:.3f}–{cue.end:.3f} s)"
        if not (math.isfinite(cue.start) and math.isfinite(cue.end)):
            raise UnitselError(f"{where} has a time that is not a number")
        if cue.start < -TIME_TOLERANCE or cue.end < cue.start:
            raise UnitselError(f"{where} must have 0 <= start <= end")
        if previous is not None and cue.start < previous.end - TIME_TOLERANCE:
            raise UnitselError(f"{where} starts before cue {n - 1} ({previous.label!r}) ends "
                               f"at {previous.end:.3f} s; cues must be in time order without "
                               f"overlaps")
        if not (isinstance(cue.viseme, int | np.integer) and 0 <= cue.viseme < n_visemes):
            raise UnitselError(f"{where} has viseme class {cue.viseme!r}; {track.language} "
                               f"classes are 0–{n_visemes - 1}")
        previous = cue


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` with :func:`unitsel.export.output.write_output` (``-``: stdout;
    a FIFO, device or symlink target in place; a regular file atomically).

    Raises
    ------
    UnitselError
        When the folder does not exist, ``path`` is a folder, or the write fails.
    """
    write_output(path, text, "cues")
