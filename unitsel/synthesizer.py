"""The synthesis API: target units → selected clips → rendered video (DESIGN.md §5, §10).

::

    from unitsel import Corpus, Synthesizer
    result = Synthesizer(Corpus.open("CORPUS")).synthesize(text="你好")
    result.save("out.mp4"); result.selection.explain(); result.cues

Where the target units come from (:meth:`Synthesizer.synthesize`)
    - ``utterance=``: ready timed units;
    - ``alignment=FILE`` (TextGrid, HTK .lab, JSON, GRID .align), usually with ``audio=FILE``;
    - ``text=``: with ``no_audio=True`` (or when :mod:`unitsel.speech.espeak` is unavailable) the
      corpus's duration model gives the times and the video is silent; otherwise espeak-ng
      speaks the text (:func:`unitsel.speech.espeak.speak`) and its timings and audio are used.
      Text with an audio file needs an alignment of that audio (``corpus-tools align``).

    The inputs are read and checked by :func:`unitsel.synthesis.inputs.read_inputs`, as for the
    parametric synthesiser.

Audio and alignment lengths
    The video lasts ``round(end * fps)`` frames, ``end`` being the last unit's end. Audio within
    :data:`unitsel.synthesis.inputs.AUDIO_TOLERANCE` seconds (or
    :data:`unitsel.synthesis.inputs.AUDIO_TOLERANCE_SHARE` of the length, whichever is larger)
    of that is cut or padded to it silently — rounding and trailing silence. A larger difference
    means the audio and the alignment probably do not belong together: an error that says by
    how much, unless ``fit_audio=True`` asks for the padding or cutting anyway.

Rendering (per output frame, on the fly)
    :class:`unitsel.render.frames.FrameRenderer`: :func:`unitsel.render.timewarp.time_warp` says
    which corpus frames, and with what weights, make the frame; one frame is used as it is,
    several (a join) are morphed to their weighted in-between shape and cross-dissolved
    (:func:`unitsel.render.morph.morph_layers`); the patch is composited onto the background
    frame (:mod:`unitsel.render.background`, :mod:`unitsel.render.composite`) and streamed to
    the encoder (:mod:`unitsel.media.encode`) by :meth:`SynthesisResult.save`
    (:class:`unitsel.synthesis.result.VideoResult`, rendering on a second thread). Nothing but
    the per-frame plan (a few numbers a frame) is held in memory.

Mouth track (``result.cues``)
    A :class:`unitsel.export.track.MouthTrack`: one cue per target unit
    (:func:`unitsel.export.cues.cues_from_utterance`: ``sil`` cues fill any gap), and per
    output frame the mouth landmarks 48–67 and the lip measures of the shape the frame shows
    (canonical units) — what the cue exporters (``unitsel.export``) write.
"""
from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from unitsel.corpus.clips import ClipTimes, output_frame_count
from unitsel.errors import UnitselError
from unitsel.export.cues import cues_from_utterance
from unitsel.export.track import MouthTrack
from unitsel.face.canonical import LOWER_FACE, PatchGeometry, lip_measurements
from unitsel.media.audio import AudioTrack
from unitsel.render.background import (
    BACKGROUND_SECONDS,
    BackgroundStretch,
    BackgroundTrack,
    choose_background_stretch,
    corpus_background,
    file_background,
)
from unitsel.render.composite import BLENDS, CompositeLayers, Compositor
from unitsel.render.frames import FrameRenderer
from unitsel.render.morph import MorphMesh
from unitsel.render.timewarp import TimeWarp, time_warp
from unitsel.select.costs import DEFAULT_ALPHA, DEFAULT_BACKOFF_WEIGHT, DEFAULT_BETA, CostWeights
from unitsel.select.hardness import Hardness, corpus_hardness
from unitsel.select.lattice import corpus_fps, select_units
from unitsel.select.selection import Selection
from unitsel.synthesis.inputs import read_inputs
from unitsel.synthesis.result import VideoResult
from unitsel.text.utterance import Utterance

DEFAULT_JOIN_HARDNESS = 0.5
"""Hardness assumed for a target label the corpus's statistics do not list (join windows)."""

# --- the result ----------------------------------------------------------------------------------


@dataclass
class SynthesisResult(VideoResult):
    """One utterance synthesised by unit selection, rendered on demand.

    The contract of :class:`unitsel.synthesis.result.VideoResult` (``utterance``, ``cues``,
    ``fps``, ``n_frames``, ``audio``, ``notes``, ``timings``, :meth:`frames`, :meth:`save`,
    :meth:`summary`), and:

    Attributes
    ----------
    selection : Selection
        The chosen clips (``selection.explain()`` prints them).
    background : BackgroundTrack
    warp : TimeWarp
        Which corpus frames make each output frame.
    renderer : FrameRenderer
        Renders output frame ``k``.
    """

    renders_ahead: ClassVar[bool] = True

    selection: Selection
    background: BackgroundTrack
    warp: TimeWarp
    renderer: FrameRenderer = field(repr=False)

    @property
    def join_frames(self) -> np.ndarray:
        """First output frame after every join (where two clips are morphed)."""
        return self.warp.join_frames

    def frames(self) -> Iterator[np.ndarray]:
        """The RGB frames, rendered one at a time."""
        for k in range(self.n_frames):
            yield self.renderer.frame(k)

    def layers(self) -> Iterator[CompositeLayers]:
        """Every frame with its blend weights (``alpha``, ``box``) and colour correction."""
        for k in range(self.n_frames):
            yield self.renderer.layers(k)

    def background_frames(self) -> Iterator[np.ndarray]:
        """The background frames the video is composited onto (RGB, read-only)."""
        for k in range(self.n_frames):
            yield self.background.frame(k).image

    def describe(self) -> str:
        """Units, joins and backoffs of the selection (the start of :meth:`summary`)."""
        s = self.selection
        return f"{len(s)} units, {s.n_joins} joins, {len(s.backoffs)} backoffs"


# --- the synthesiser -----------------------------------------------------------------------------


class Synthesizer:
    """Make a corpus's speaker say new sentences (module docstring).

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus or path
    fps : float, optional
        Output frame rate; default the corpus's.
    morph_frames : int
        Frames on each side of a join over which the mouth is morphed (0: hard cuts).
    blend : {"feather", "poisson"}
        How the lower face is blended into the background (:mod:`unitsel.render.composite`).
    background : path, optional
        A photo or video of the speaker to composite onto; default the corpus stretch that
        needs the least correction (:func:`unitsel.render.background.choose_background_stretch`).
    alpha, beta, gamma, backoff_weight, prune_to
        The selection's weights (:func:`unitsel.select.lattice.select_units`).
    colour_match : bool
        Match the patch's colour and brightness to the background around the mask.
    background_seconds : float
        Length of the default background stretch.
    geometry : PatchGeometry
        The corpus's patch geometry (read from the corpus; rarely given).
    lean_joins : bool
        Share each join's morph window between its two units by their softness, so a hard
        unit (a bilabial closure, a rounded vowel) keeps its frames
        (:func:`unitsel.render.timewarp.join_windows`); False: symmetric windows, each run
        still keeping one frame unblended. Either way a hard unit shorter than a frame is
        shown (:func:`unitsel.corpus.clips.visible_times`).
    """

    def __init__(
        self,
        corpus,
        *,
        fps: float | None = None,
        morph_frames: int = 2,
        blend: str = "feather",
        background: str | Path | None = None,
        alpha: float = DEFAULT_ALPHA,
        beta: float = DEFAULT_BETA,
        gamma: float = 0.0,
        backoff_weight: float = DEFAULT_BACKOFF_WEIGHT,
        prune_to: int | None = None,
        colour_match: bool = True,
        background_seconds: float = BACKGROUND_SECONDS,
        geometry: PatchGeometry | None = None,
        lean_joins: bool = True,
    ):
        if isinstance(corpus, (str, Path)):
            from unitsel.corpus import Corpus

            corpus = Corpus.open(corpus)
        self.corpus = corpus
        self.fps = float(fps) if fps is not None else corpus_fps(corpus)
        if not (self.fps > 0 and np.isfinite(self.fps)):
            raise UnitselError(f"fps must be a positive number, got {fps!r}")
        if morph_frames < 0:
            raise UnitselError(f"morph_frames must be 0 or more, got {morph_frames}")
        if blend not in BLENDS:
            raise UnitselError(f"blend={blend!r}: use one of {', '.join(BLENDS)}")
        if not background_seconds > 0:
            raise UnitselError(f"background_seconds must be positive, got {background_seconds}")
        try:
            CostWeights(alpha, gamma, backoff_weight, beta)
        except ValueError as error:
            raise UnitselError(str(error)) from None
        if prune_to is not None and prune_to < 1:
            raise UnitselError(f"prune_to must be at least 1 (or None), got {prune_to}")
        self.morph_frames = morph_frames
        self.lean_joins = lean_joins
        self.blend = blend
        self.background = None if background is None else Path(background)
        self.alpha, self.gamma, self.backoff_weight = alpha, gamma, backoff_weight
        self.beta = beta
        self.prune_to = prune_to
        self.background_seconds = float(background_seconds)
        self.geometry = geometry or self._corpus_geometry(corpus)
        self.mesh = MorphMesh.build(self.geometry)
        self.compositor = Compositor(self.geometry, blend, colour_match)
        self._background: BackgroundTrack | None = None
        self._stretch: BackgroundStretch | None = None
        self._hardness: Hardness | None = None

    @staticmethod
    def _corpus_geometry(corpus) -> PatchGeometry:
        geometry = getattr(corpus, "geometry", None)  # unitsel.corpus.Corpus.geometry
        return geometry if isinstance(geometry, PatchGeometry) else LOWER_FACE

    # --- the background (expensive: chosen or tracked once per synthesiser) ---

    @property
    def background_stretch(self) -> BackgroundStretch | None:
        """The corpus stretch used as the default background (None with a background file)."""
        if self.background is None and self._stretch is None:
            self._stretch = choose_background_stretch(self.corpus, self.background_seconds)
        return self._stretch

    def background_track(self) -> BackgroundTrack:
        """The background for this synthesiser's frame rate (tracked or chosen once)."""
        if self._background is None:
            if self.background is None:
                self._background = corpus_background(self.corpus, self.fps,
                                                      self.background_stretch)
            else:
                self._background = file_background(self.background, self.fps, self.geometry)
        return self._background

    def close(self) -> None:
        """Close the background's decoder."""
        if self._background is not None:
            self._background.close()

    # --- synthesis ---

    def synthesize(
        self,
        text: str | None = None,
        alignment: str | Path | None = None,
        audio: str | Path | AudioTrack | None = None,
        lang: str | None = None,
        utterance: Utterance | None = None,
        *,
        no_audio: bool = False,
        fit_audio: bool = False,
        rate: float = 1.0,
    ) -> SynthesisResult:
        """Select clips for an utterance and plan its frames (rendering happens on demand).

        Parameters
        ----------
        text : str, optional
            A sentence in the corpus's language.
        alignment : path, optional
            Timed units (TextGrid, .lab, .json, GRID .align).
        audio : path or AudioTrack, optional
            The sound to mux (a wav, mp3, flac, or a video's audio).
        lang : {"zh", "en"}, optional
            Language of the input; default the alignment file's own where its format fixes
            one (GRID's ``.align``: English, :func:`unitsel.alignment.alignment_language`),
            else the corpus's.
        utterance : Utterance, optional
            Ready timed units (instead of text or alignment).
        no_audio : bool
            With ``text``: times from the duration model and no sound, even when espeak-ng is
            available.
        fit_audio : bool
            Cut or pad audio that is much longer or shorter than the units (else an error).
        rate : float
            Speaking-rate factor for ``text`` (2 = twice as fast).

        Raises
        ------
        UnitselError
            For missing or conflicting inputs, unreadable audio, audio whose length does not
            match, selection failures and background problems (the message says which).
        """
        clock = time.perf_counter()
        if not lang and alignment is not None:  # GRID's .align files are English
            from unitsel.alignment import alignment_language

            lang = alignment_language(alignment)
        lang = lang or self.corpus.language
        inputs = read_inputs(text=text, alignment=alignment, audio=audio, utterance=utterance,
                             lang=lang, fps=self.fps, no_audio=no_audio, fit_audio=fit_audio,
                             rate=rate, duration_model=self._duration_model)
        utterance, audio_track = inputs.utterance, inputs.audio
        selection = select_units(self.corpus, utterance, alpha=self.alpha, beta=self.beta,
                                 gamma=self.gamma,
                                 backoff_weight=self.backoff_weight, prune_to=self.prune_to,
                                 output_fps=self.fps)
        result = self.render(utterance, selection, audio_track)
        result.notes[:0] = inputs.notes
        result.timings["synthesize"] = time.perf_counter() - clock
        return result

    def render(self, utterance: Utterance, selection: Selection,
               audio: AudioTrack | None = None) -> SynthesisResult:
        """The result of a selection made elsewhere (baselines, sweeps over one lattice): the
        time-warp, mouth track, background and frame renderer :meth:`synthesize` uses after
        its search, so the frames are exactly what it would render for that selection.

        ``audio`` is muxed as given (cut or padded to the video; no length check).
        """
        n_frames = output_frame_count(utterance.end, self.fps)
        warp = self._time_warp(utterance, selection, n_frames)
        background = self.background_track()
        if background.fps != self.fps:
            background = background.with_fps(self.fps)
        renderer = FrameRenderer(self.corpus, warp, background, self.mesh, self.compositor)
        cues = self._mouth_track(utterance, renderer)
        return SynthesisResult(utterance=utterance, selection=selection, cues=cues,
                               fps=self.fps, n_frames=n_frames, audio=audio,
                               background=background, warp=warp, renderer=renderer,
                               notes=list(background.notes), timings={})

    # --- steps ---

    def _duration_model(self, lang: str):
        return self.corpus.duration_model if lang == self.corpus.language else None

    def _time_warp(self, utterance: Utterance, selection: Selection, n_frames: int) -> TimeWarp:
        return time_warp(
            starts=np.array([u.start for u in utterance.units]),
            ends=np.array([u.end for u in utterance.units]),
            clips=ClipTimes.from_corpus(self.corpus, selection.clips),
            run_of_unit=np.array([u.run for u in selection.units]),
            n_frames=n_frames, fps=self.fps, morph_frames=self.morph_frames,
            hardness=self._unit_hardness(selection), lean_joins=self.lean_joins)

    def _unit_hardness(self, selection: Selection) -> np.ndarray:
        """Hardness of each target unit (the corpus's, DESIGN.md §4) for the join windows."""
        if self._hardness is None:
            self._hardness = corpus_hardness(self.corpus)
        return np.array([self._hardness.get(u.label, DEFAULT_JOIN_HARDNESS)
                         for u in selection.units])

    def _mouth_track(self, utterance: Utterance, renderer: FrameRenderer) -> MouthTrack:
        """The shapes the frames show (``FrameRenderer.shape``)."""
        shapes = np.stack([renderer.shape(k) for k in range(renderer.warp.n_frames)])
        return MouthTrack(language=utterance.language, fps=self.fps,
                          cues=cues_from_utterance(utterance),
                          mouth=shapes[:, 48:68].astype(np.float32),
                          lips=lip_measurements(shapes))


__all__ = ["SynthesisResult", "Synthesizer"]
