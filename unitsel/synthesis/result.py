"""What every synthesiser returns: an utterance as video, rendered on demand (DESIGN.md §5, §10).

:class:`VideoResult` is the one contract of :class:`unitsel.synthesizer.SynthesisResult` (unit
selection) and :class:`unitsel.parametric.synthesizer.ParametricResult` (the DVM on the demo
speaker): ``unitsel synth`` and ``unitsel say`` use nothing else. A synthesiser's result adds
what it knows (the selection, the parameter track) and says how a frame is made
(:meth:`VideoResult.frames`) and what made them (:meth:`VideoResult.describe`).

Saving (:meth:`VideoResult.save`)
    The frames are rendered one at a time and streamed to the encoder (:mod:`unitsel.media.encode`,
    written atomically): an H.264 mp4 with AAC audio when there is sound, or PNG frames (and
    ``audio.wav``) into a folder. A result whose :attr:`VideoResult.renders_ahead` is true renders
    on a worker thread beside the encoder (:func:`unitsel.media.encode.render_ahead`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from unitsel.errors import UnitselError
from unitsel.media.audio import AudioTrack
from unitsel.media.encode import EncodeStats, encode_video, render_ahead, write_frames
from unitsel.text.utterance import Utterance

if TYPE_CHECKING:
    from unitsel.export.track import MouthTrack


@dataclass
class VideoResult:
    """One synthesised utterance, rendered on demand (module docstring).

    Attributes
    ----------
    utterance : Utterance
        The timed target units.
    cues : MouthTrack
        Cues and the per-frame mouth shape, for the cue exporters (:mod:`unitsel.export`).
    fps : float
    n_frames : int
    audio : AudioTrack or None
        The sound muxed by :meth:`save` (cut or padded to the video).
    notes : list of str
        Things the user should hear about (audio fitted, background frames without a face).
    timings : dict
        Wall-clock seconds: ``synthesize`` (inputs, selection or parameters, plan), then
        ``save``.
    """

    renders_ahead: ClassVar[bool] = False
    """Whether :meth:`save` renders on a worker thread ahead of the encoder."""

    utterance: Utterance
    cues: MouthTrack
    fps: float
    n_frames: int
    audio: AudioTrack | None
    notes: list[str] = field(default_factory=list, kw_only=True)
    timings: dict[str, float] = field(default_factory=dict, kw_only=True)

    @property
    def duration(self) -> float:
        """Length of the video in seconds (``n_frames / fps``)."""
        return self.n_frames / self.fps

    def frames(self) -> Iterator[np.ndarray]:
        """The RGB frames (H, W, 3) uint8, rendered one at a time."""
        raise NotImplementedError

    def describe(self) -> str:
        """What made the frames, the start of :meth:`summary` (e.g. ``"12 units, 3 joins, 0
        backoffs"``)."""
        raise NotImplementedError

    def save(self, path: str | Path | None = None, *, frames_dir: str | Path | None = None,
             progress: Callable[[int], None] | None = None) -> EncodeStats:
        """Render and write the video: an H.264 mp4 with AAC audio at ``path``, or PNG frames
        (and ``audio.wav``) into ``frames_dir``. Written atomically (:mod:`unitsel.media.encode`).

        Parameters
        ----------
        path : path, optional
            The ``.mp4`` to write.
        frames_dir : path, optional
            The folder to write PNG frames into (instead of ``path``).
        progress : callable, optional
            Called with the number of frames written so far, after each frame.
        """
        if (path is None) == (frames_dir is None):
            raise UnitselError("give either an output file (.mp4) or frames_dir, not "
                               f"{'both' if path is not None else 'neither'}")
        clock = time.perf_counter()
        frames = self.frames()
        if self.renders_ahead:
            frames = render_ahead(frames)  # rendering beside the encoder, on another core
        try:
            if frames_dir is not None:
                stats = write_frames(frames, frames_dir, self.fps, self.audio,
                                     on_frame=progress)
            else:
                stats = encode_video(frames, path, self.fps, self.audio, on_frame=progress)
        finally:
            if self.renders_ahead:
                frames.close()
        self.timings["save"] = time.perf_counter() - clock
        return stats

    def summary(self) -> str:
        """One line: :meth:`describe`, frames, and the real-time factor when saved."""
        line = (f"{self.describe()}; "
                f"{self.n_frames} frames ({self.duration:.2f} s at {self.fps:g} fps)")
        if "save" in self.timings:
            seconds = self.timings.get("synthesize", 0.0) + self.timings["save"]
            line += (f"; {seconds:.2f} s to make, "
                     f"{self.duration / max(seconds, 1e-9):.1f}x real time")
        return line


__all__ = ["VideoResult"]
